// When and how h(r, t) is sampled: the fronts grid planned from the physics, the baseline
// before the quench, the wide bins (their counts and exact normalisation against brute force
// in both geometries), and the paired change Delta h with its covariance against a direct
// computation.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "core/analysis/pair_correlation.hpp"
#include "core/analysis/radial_bins.hpp"
#include "core/ensemble/ensemble_data.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/observe/correlation_grid.hpp"
#include "core/observe/pair_correlation_observer.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/scene/steady_estimates.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_corrplan_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

ParticleSnapshot uniform_snapshot(const Scene& s, std::mt19937_64& rng, double t) {
  const double lo = s.periodic_x() ? 0.0 : 0.5, hi = s.periodic_x() ? s.Lx : s.Lx - 0.5;
  std::uniform_real_distribution<double> ux(lo, hi), uy(0.0, s.Ly);
  ParticleSnapshot p;
  p.resize(s.N);
  p.time = t;
  for (std::size_t i = 0; i < s.N; ++i) {
    p.x[i] = ux(rng);
    p.y[i] = uy(rng);
  }
  return p;
}

double minimum_image(double d, double l) { return d - l * std::nearbyint(d / l); }

}  // namespace

TEST(CorrelationPlan, FrontsGridFollowsTheFrontSpeed) {
  // A1 -> A3 heating at L = 100: from three collision times at A3 to r_max / v_F plus the
  // temperature's relaxation time at A3, 20 times per decade, windows a tenth of t.
  const Scene s = parse_scene("", "t",
                              {"geometry.L=100", "driving.amplitude=0.002", "driving.quench_to=0.05",
                               "protocol.time=5", "observers.correlation_grid=\"fronts\"",
                               "observers.correlation_samples=3"});
  const observe::CorrelationPlan p = observe::plan_correlation(s);
  const SteadyEstimate a3 = estimate_steady_state(s, 0.05);
  EXPECT_NEAR(a3.front_speed(), 7.62 + 0.874 * 24.3, 1e-9);  // the calibration at A3
  const double t_first = 3.0 / a3.collision_rate;
  const double t_exit = 50.0 / a3.front_speed() + a3.relaxation_time(0.95);
  EXPECT_DOUBLE_EQ(p.t_first, t_first);
  EXPECT_NEAR(p.t_exit, t_exit, 1e-12);
  EXPECT_NEAR(p.front_speed, a3.front_speed(), 1e-12);
  const auto n = static_cast<std::size_t>(std::floor(20 * std::log10(t_exit / t_first))) + 1;
  ASSERT_EQ(p.times.size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(p.times[i], t_first * std::pow(10.0, i / 20.0), 1e-12 * p.times[i]);
    // Each bin spans at most a tenth of its time and lies inside the production window.
    ASSERT_EQ(p.samples[i].size(), 3u);
    EXPECT_LE(p.samples[i].back() - p.samples[i].front(), 0.1 * p.times[i] + 1e-12);
    EXPECT_GE(p.samples[i].front(), 0.0);
    EXPECT_LE(p.samples[i].back(), s.protocol.time);
    EXPECT_NEAR((p.samples[i][0] + p.samples[i][1] + p.samples[i][2]) / 3, p.times[i], 1e-12);
  }
  EXPECT_LE(p.times.back(), t_exit);
  EXPECT_GT(p.times.back() * std::pow(10.0, 1 / 20.0), t_exit);
  // A box four times larger has the same times up to its own, later exit.
  const Scene big = parse_scene("", "t",
                                {"geometry.L=400", "driving.amplitude=0.002",
                                 "driving.quench_to=0.05", "protocol.time=12",
                                 "observers.correlation_grid=\"fronts\""});
  const observe::CorrelationPlan q = observe::plan_correlation(big);
  ASSERT_GT(q.times.size(), p.times.size());
  for (std::size_t i = 0; i < p.times.size(); ++i) EXPECT_EQ(q.times[i], p.times[i]);
  // The baseline is resolved at parse time: 8 snapshots over ten collision times at A1.
  ASSERT_EQ(p.baseline.size(), 8u);
  const double w = 10.0 / estimate_steady_state(s, 0.002).collision_rate;
  EXPECT_NEAR(s.observers.correlation_baseline_window, w, 1e-12);
  EXPECT_NEAR(p.baseline.front(), -w * 7.5 / 8, 1e-12);
  EXPECT_LT(p.baseline.back(), 0.0);
}

TEST(CorrelationPlan, CoolingEndsAtTheSlowFrontAndAddsLateTimes) {
  // A2 -> A1: the front slows from v_F(A2) to v_F(A1) (the grid plans with their mean); no
  // relaxation term for cooling; late points extend the grid to protocol.time.
  const Scene s = parse_scene("", "t",
                              {"geometry.L=100", "driving.amplitude=0.005", "driving.quench_to=0.002",
                               "protocol.time=80", "observers.correlation_grid=\"fronts\"",
                               "observers.correlation_points_per_decade=5",
                               "observers.correlation_late_points=4"});
  const observe::CorrelationPlan p = observe::plan_correlation(s);
  const SteadyEstimate a1 = estimate_steady_state(s, 0.002), a2 = estimate_steady_state(s, 0.005);
  EXPECT_DOUBLE_EQ(p.times.front(), 3.0 / a2.collision_rate);  // the faster collisions, at A_I
  EXPECT_NEAR(p.t_exit, 50.0 / (0.5 * (a1.front_speed() + a2.front_speed())), 1e-9);
  const auto n = static_cast<std::size_t>(std::floor(5 * std::log10(p.t_exit / p.t_first))) + 1;
  ASSERT_EQ(p.times.size(), n + 4);
  EXPECT_DOUBLE_EQ(p.times.back(), 80.0);
  for (std::size_t i = 1; i < p.times.size(); ++i) EXPECT_GT(p.times[i], p.times[i - 1]);
  // A given front speed replaces the estimate.
  const Scene q = parse_scene("", "t",
                              {"geometry.L=100", "driving.amplitude=0.005", "driving.quench_to=0.002",
                               "protocol.time=80", "observers.correlation_grid=\"fronts\"",
                               "observers.correlation_front_speed=2.0"});
  EXPECT_NEAR(observe::plan_correlation(q).t_exit, 25.0, 1e-12);
}

TEST(CorrelationPlan, ExplicitGridAndValidation) {
  const Scene s = parse_scene("", "t",
                              {"geometry.L=40", "protocol.time=10",
                               "observers.correlation_times=[2.0, 6.0]",
                               "observers.correlation_window=2", "observers.correlation_samples=2"});
  const observe::CorrelationPlan p = observe::plan_correlation(s);
  EXPECT_EQ(p.times, (std::vector<double>{2.0, 6.0}));
  EXPECT_EQ(p.samples[1], (std::vector<double>{5.5, 6.5}));
  EXPECT_TRUE(p.baseline.empty()) << "no quench, no baseline";
  // Off: no plan and no observer stop.
  EXPECT_TRUE(observe::plan_correlation(parse_scene("", "t", {"geometry.L=40"})).times.empty());
  EXPECT_THROW(parse_scene("", "t", {"observers.correlation_grid=\"fronts\"",
                                     "observers.correlation_times=[1.0]"}),
               SceneError);
  EXPECT_THROW(parse_scene("", "t", {"observers.correlation_window_fraction=0.3"}), SceneError);
  EXPECT_THROW(parse_scene("", "t", {"observers.correlation_grid=\"log\""}), SceneError);
  // A baseline longer than the equilibration (or a branch interval) cannot be sampled.
  EXPECT_THROW(parse_scene("", "t", {"driving.quench_to=0.05", "protocol.equilibrate=5",
                                     "observers.correlation_grid=\"fronts\"",
                                     "observers.correlation_baseline_window=8"}),
               SceneError);
  EXPECT_THROW(parse_scene("", "t", {"driving.quench_to=0.05", "protocol.branch_interval=2",
                                     "observers.correlation_grid=\"fronts\"",
                                     "observers.correlation_baseline_window=3"}),
               SceneError);
}

TEST(CorrelationPlan, WideBinsCoverWholeFineBinsAndWiden) {
  const analysis::WideBins w = analysis::make_wide_bins(0.1, 500, 4.0, 0.05);
  ASSERT_GT(w.size(), 10u);
  EXPECT_EQ(w.first.front(), 40u);
  EXPECT_EQ(w.first.back(), 500u);
  for (std::size_t j = 0; j < w.size(); ++j) {
    const double width = w.upper(j) - w.lower(j);
    EXPECT_GE(width, 0.1 - 1e-12);
    if (j + 1 < w.size())
      EXPECT_NEAR(width, std::max(1.0, std::round(0.05 * double(w.first[j]))) * 0.1, 1e-9);
  }
  EXPECT_GT(w.upper(w.size() - 1) - w.lower(w.size() - 1), 1.0) << "bins widen with r";
}

class WideBinNormalisation : public ::testing::TestWithParam<const char*> {};

TEST_P(WideBinNormalisation, CountsAndExpectationsEqualBruteForce) {
  // Bulk and slit: the wide bins' pair counts equal an all-pairs count with the wide edges,
  // their expectations equal M times the exact uniform-pair fraction of the wide annulus, and
  // uniform points give h = 0 within the (binomial) errors.
  const bool slit = std::string(GetParam()) == "slit";
  const Scene s = parse_scene(
      "", "t",
      slit ? std::vector<std::string>{"geometry.kind=slit", "geometry.Lx=15", "geometry.Ly=40",
                                      "protocol.time=4", "observers.correlation_times=[1.0]",
                                      "observers.correlation_dr=0.1", "observers.correlation_wide_from=2",
                                      "observers.correlation_relative_width=0.1"}
           : std::vector<std::string>{"geometry.L=30", "protocol.time=4",
                                      "observers.correlation_times=[1.0]",
                                      "observers.correlation_dr=0.1", "observers.correlation_wide_from=2",
                                      "observers.correlation_relative_width=0.1"});
  const analysis::WideBins w = observe::PairCorrelationObserver::wide_bins(s);
  ASSERT_GT(w.size(), 5u);
  std::mt19937_64 rng(5);
  const int K = 6;
  std::vector<double> brute(w.size(), 0.0);
  ensemble::EnsembleData data;
  for (int k = 0; k < K; ++k) {
    observe::PairCorrelationObserver obs(s);
    const ParticleSnapshot p = uniform_snapshot(s, rng, 1.0);
    obs.on_snapshot(p);
    ensemble::EnsembleData d;
    obs.save(d);
    data.combine(d);
    for (std::size_t i = 0; i < s.N; ++i)
      for (std::size_t j = i + 1; j < s.N; ++j) {
        double dx = p.x[i] - p.x[j];
        if (!slit) dx = minimum_image(dx, s.Lx);
        const double dy = minimum_image(p.y[i] - p.y[j], s.Ly);
        const double r = std::hypot(dx, dy);
        for (std::size_t b = 0; b < w.size(); ++b)
          if (r >= w.lower(b) && r < w.upper(b)) brute[b] += 1;
      }
  }
  const auto& pairs = data.at("pair_correlation/pairs").data;
  const auto& ideal = data.at("pair_correlation/ideal").data;
  const std::vector<double> wp = analysis::sum_into(w, pairs), we = analysis::sum_into(w, ideal);
  const double m = 0.5 * double(s.N) * double(s.N - 1) * K;
  // The uniform expectation is that of the centres' band: width Lx in the bulk, Lx - sigma
  // between the slit's walls.
  const double band = slit ? s.Lx - s.diameter : s.Lx;
  for (std::size_t b = 0; b < w.size(); ++b) {
    // A pair at a distance within rounding of an edge can fall either side: allow one.
    EXPECT_NEAR(wp[b], brute[b], 1.0) << "bin " << b;
    const double exact =
        m * analysis::uniform_pair_fraction(w.lower(b), w.upper(b), band, s.Ly, !slit);
    EXPECT_NEAR(we[b], exact, 1e-9 * exact) << "bin " << b;
  }
  observe::PairCorrelationObserver obs(s);
  const auto path = scratch(std::string("wide_") + GetParam() + ".h5");
  {
    io::H5mdWriter wr(path.string(), true, "test", "0");
    nlohmann::json j;
    obs.write(data, K, wr, j);
    wr.finalize();
  }
  const io::H5mdReader r(path.string());
  const auto h = r.read_doubles("/results/pair_correlation/wide/value");
  const auto e = r.read_doubles("/results/pair_correlation/wide/error");
  const auto rc = r.read_doubles("/results/pair_correlation/wide/r");
  double chi2 = 0;
  for (std::size_t b = 0; b < h.size(); ++b) {
    EXPECT_GT(rc[b], w.lower(b));
    EXPECT_LT(rc[b], w.upper(b));
    chi2 += (h[b] / e[b]) * (h[b] / e[b]);
  }
  EXPECT_LT(chi2 / h.size(), 2.0);
  EXPECT_GT(chi2 / h.size(), 0.3);
}

INSTANTIATE_TEST_SUITE_P(BothGeometries, WideBinNormalisation, ::testing::Values("bulk", "slit"));

TEST(CorrelationPlan, DeltaAndItsCovarianceEqualADirectComputation) {
  // Six realizations, each with a baseline and two correlation times: the observer's Delta h
  // and the covariance of its mean equal those computed directly from per-realization
  // all-pairs histograms.
  const Scene s = parse_scene("", "t",
                              {"geometry.L=24", "driving.quench_to=0.05", "protocol.time=4",
                               "protocol.equilibrate=5", "observers.correlation_times=[1.0, 3.0]",
                               "observers.correlation_baseline_samples=2",
                               "observers.correlation_baseline_window=2",
                               "observers.correlation_wide_from=3"});
  const auto o = observe::PairCorrelationObserver::options(s);
  const analysis::WideBins w = observe::PairCorrelationObserver::wide_bins(s);
  const std::size_t nw = w.size(), K = 6;
  std::mt19937_64 rng(9);
  ensemble::EnsembleData data;
  std::vector<std::vector<double>> deltas[2];
  for (std::size_t k = 0; k < K; ++k) {
    observe::PairCorrelationObserver obs(s);
    const std::vector<double> times = obs.snapshot_times();
    ASSERT_EQ(times, (std::vector<double>{-1.5, -0.5, 1.0, 3.0}));
    analysis::PairHistogram base = analysis::make_pair_histogram(o), at[2] = {base, base};
    for (double t : times) {
      const ParticleSnapshot p = uniform_snapshot(s, rng, t);
      obs.on_snapshot(p);
      analysis::accumulate_pairs_reference(p.x, p.y, o, t < 0 ? base : at[t < 2 ? 0 : 1]);
    }
    ensemble::EnsembleData d;
    obs.save(d);
    data.combine(d);
    auto wide_h = [&](const analysis::PairHistogram& h) {
      const auto n = analysis::sum_into(w, h.pairs), e = analysis::sum_into(w, h.ideal);
      std::vector<double> v(nw);
      for (std::size_t b = 0; b < nw; ++b) v[b] = n[b] / e[b] - 1.0;
      return v;
    };
    const std::vector<double> hb = wide_h(base);
    for (int i = 0; i < 2; ++i) {
      std::vector<double> d_k = wide_h(at[i]);
      for (std::size_t b = 0; b < nw; ++b) d_k[b] -= hb[b];
      deltas[i].push_back(d_k);
    }
  }
  observe::PairCorrelationObserver obs(s);
  const auto path = scratch("delta.h5");
  {
    io::H5mdWriter wr(path.string(), true, "test", "0");
    nlohmann::json j;
    obs.write(data, static_cast<int>(K), wr, j);
    wr.finalize();
  }
  const io::H5mdReader r(path.string());
  const auto delta = r.read_doubles("/results/pair_correlation/wide/delta");
  const auto cov = r.read_doubles("/results/pair_correlation/wide/delta_covariance");
  ASSERT_EQ(delta.size(), 2 * nw);
  for (int i = 0; i < 2; ++i) {
    std::vector<double> mean(nw, 0.0);
    for (const auto& d : deltas[i])
      for (std::size_t b = 0; b < nw; ++b) mean[b] += d[b] / K;
    for (std::size_t a = 0; a < nw; ++a) {
      EXPECT_NEAR(delta[i * nw + a], mean[a], 1e-12);
      for (std::size_t b = 0; b < nw; ++b) {
        double c = 0;
        for (const auto& d : deltas[i]) c += (d[a] - mean[a]) * (d[b] - mean[b]);
        c /= double(K - 1) * double(K);
        EXPECT_NEAR(cov[(i * nw + a) * nw + b], c, 1e-12 + 1e-9 * std::abs(c));
      }
    }
  }
}
