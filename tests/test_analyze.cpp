// The analyses of `shaker analyze` (core/study/) on synthetic data with known answers: a
// travelling extremum of h(r, t) with known r_E(t) (v_E, alpha, beta, crossover, collapse), a
// Gaussian Brownian h_D(r, t) with known r_D(t), exponential and Haff relaxations, a slit
// finite-size law, a slit quench with known s_Y(Lx) and extrema of Delta P_wall; then the
// command end to end on a small run (results written back under /analysis).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <random>

#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/study/analyze.hpp"

using namespace shaker;
using namespace shaker::study;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_analyze_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

/// h(r, t) = -amp(t) exp(-(r - r_E(t))^2 / (2 w^2)) plus Gaussian noise of sd `noise`.
CorrelationData travelling_dip(const std::vector<double>& t, double (*r_e)(double),
                               double (*amp)(double), double w, double noise, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, noise);
  CorrelationData c;
  for (double r = 0.05; r < 60; r += 0.1) c.r.push_back(r);
  c.t = t;
  for (double ti : t) {
    std::vector<double> h, e;
    for (double r : c.r) {
      h.push_back(-amp(ti) * std::exp(-std::pow(r - r_e(ti), 2) / (2 * w * w)) + g(rng));
      e.push_back(noise);
    }
    c.h.push_back(h);
    c.error.push_back(e);
    c.offset.push_back(0.0);
    c.offset_error.push_back(0.0);
  }
  return c;
}

}  // namespace

TEST(Analyze, LinearPropagationGivesVe) {
  const std::vector<double> t = {2, 4, 6, 8, 10, 12, 14, 16};
  const auto c = travelling_dip(
      t, [](double x) { return 6.0 + 2.5 * x; }, [](double) { return 0.01; }, 3.0, 2e-4, 1);
  const ExtremumTrack e =
      track_extremum(c, {.r_min = 5, .n_sigma = 4, .half_width = 2, .subtract_offset = true});
  ASSERT_EQ(e.size(), t.size());
  for (std::size_t i = 0; i < e.size(); ++i) {
    EXPECT_NEAR(e.r[i], 6.0 + 2.5 * t[i], 4 * e.r_error[i] + 0.02);
    EXPECT_NEAR(e.h[i], -0.01, 5 * e.h_error[i]);
    EXPECT_FALSE(e.is_maximum[i]);
  }
  const PropagationResult p = analyse_propagation(e, 3.0, 15.0);
  ASSERT_TRUE(p.ok);
  EXPECT_NEAR(p.v_e, 2.5, 4 * p.v_e_error + 0.01);
  EXPECT_EQ(p.window_min, 4.0);
  EXPECT_EQ(p.window_max, 14.0);
}

TEST(Analyze, PowerLawRegimesAndCrossover) {
  // r_E = 4 t^0.5 for t < 16, 0.25 t^1.5 beyond (continuous at t = 16, r_E = 16); |h_E| = r_E^-1.
  std::vector<double> t;
  for (double x = 1; x < 100; x *= 1.35) t.push_back(x);
  ExtremumTrack e;
  for (double x : t) {
    const double r = x < 16 ? 4 * std::sqrt(x) : 0.25 * std::pow(x, 1.5);
    e.t.push_back(x);
    e.r.push_back(r);
    e.r_error.push_back(0.01 * r);
    e.h.push_back(-1.0 / r);
    e.h_error.push_back(0.01 / r);
    e.is_maximum.push_back(0);
  }
  const PropagationResult p = analyse_propagation(e);
  ASSERT_EQ(p.regimes.size(), 2u);
  EXPECT_NEAR(p.crossover, 16.0, 4.0);
  EXPECT_NEAR(p.regimes[0].alpha.exponent, 0.5, 0.02);
  EXPECT_NEAR(p.regimes[1].alpha.exponent, 1.5, 0.02);
  EXPECT_NEAR(p.regimes[0].beta.exponent, -1.0, 0.02);
  EXPECT_NEAR(p.regimes[1].beta.exponent, -1.0, 0.02);
  // A given crossover is used as given.
  const PropagationResult q = analyse_propagation(e, 0, 1e300, 16.0);
  EXPECT_DOUBLE_EQ(q.crossover, 16.0);
  EXPECT_NEAR(q.regimes[1].alpha.exponent, 1.5, 1e-6);
}

TEST(Analyze, CollapseRescalesOntoOneCurve) {
  const std::vector<double> t = {2, 5, 10};
  auto r_e = [](double x) { return 5.0 + 2.0 * x; };
  auto amp = [](double x) { return 0.02 / x; };
  const auto c = travelling_dip(t, r_e, amp, 2.0, 1e-7, 2);
  const ExtremumTrack e = track_extremum(c);
  ASSERT_EQ(e.size(), 3u);
  const RescaledCorrelation col = rescale(c, e);
  ASSERT_EQ(col.y.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    // At r = r_E the rescaled curve is -1.
    const auto b = static_cast<std::size_t>(std::lround((e.r[i] - 0.05) / 0.1));
    EXPECT_NEAR(col.y[i][b], -1.0, 0.01);
    EXPECT_NEAR(col.x[i][b], 1.0, 0.01);
  }
}

TEST(Analyze, BrownianReferenceOfAGaussian) {
  // h_D(r, t) = ((S_I - S_F)/rho) exp(-r^2/(2 r_D^2)) / (2 pi r_D^2), r_D = sqrt(4 D t).
  CorrelationData c;
  for (double r = 0.05; r < 30; r += 0.1) c.r.push_back(r);
  c.t = {0.0, 1.0, 4.0};
  c.h.assign(3, std::vector<double>(c.r.size(), 0.0));
  const double s_i = 0.3, s_f = 0.1, rho = 0.5, d = 2.0;
  const BrownianReference b = brownian_reference(c, s_i, s_f, rho, d);
  EXPECT_EQ(b.r_d[0], 0.0);
  EXPECT_NEAR(b.r_d[2], std::sqrt(4 * d * 4.0), 1e-12);
  const double rd2 = 4 * d * 4.0;
  EXPECT_NEAR(b.h[2][0],
              (s_i - s_f) / rho * std::exp(-0.05 * 0.05 / (2 * rd2)) / (2 * std::numbers::pi * rd2),
              1e-12);
  EXPECT_NEAR(b.h_d_at_r_d[2],
              (s_i - s_f) / (rho * std::sqrt(std::exp(1.0)) * 2 * std::numbers::pi * rd2), 1e-12);
  // The Gaussian's inflection point (the extremum of r h_D) sits at r_D.
  std::size_t best = 0;
  for (std::size_t k = 0; k < c.r.size(); ++k)
    if (c.r[k] * b.h[2][k] > c.r[best] * b.h[2][best]) best = k;
  EXPECT_NEAR(c.r[best], b.r_d[2], 0.06);
}

TEST(Analyze, ExponentialAndHaffRelaxations) {
  Series ex, hf;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  for (double t = 0.25; t < 60; t += 0.5) {
    ex.t.push_back(t);
    ex.value.push_back(2.0 + 3.0 * std::exp(-t / 4.0) + 0.01 * g(rng));
    ex.error.push_back(0.01);
    hf.t.push_back(t);
    hf.value.push_back(0.1 + 5.0 / std::pow(1 + t / 2.0, 2) + 0.002 * g(rng));
    hf.error.push_back(0.002);
  }
  const RelaxationResult a = analyse_relaxation(ex);
  ASSERT_TRUE(a.ok);
  EXPECT_EQ(a.model, "exponential");
  EXPECT_NEAR(a.time, 4.0, 4 * a.time_error);
  EXPECT_NEAR(a.y_inf, 2.0, 4 * a.y_inf_error);
  const RelaxationResult b = analyse_relaxation(hf);
  ASSERT_TRUE(b.ok);
  EXPECT_EQ(b.model, "haff");
  EXPECT_NEAR(b.time, 2.0 * (std::sqrt(std::exp(1.0)) - 1.0), 4 * b.time_error);
  // A flat series is no relaxation.
  Series flat;
  for (double t = 0.25; t < 20; t += 0.5) {
    flat.t.push_back(t);
    flat.value.push_back(1.0 + 0.01 * g(rng));
  }
  EXPECT_FALSE(analyse_relaxation(flat).ok);
}

namespace {
RunData slit_run(double lx, double a_i, std::optional<double> a_f,
                 double (*y)(double t, double lx)) {
  RunData r;
  r.scene =
      parse_scene("[geometry]\nkind = \"slit\"\nLx = " + std::to_string(lx) + "\nLy = 40\n", "t",
                  {"driving.amplitude=" + std::to_string(a_i), "protocol.sample_interval=0.25",
                   "protocol.time=40"});
  if (a_f) r.scene.driving.quench_amplitude = *a_f;
  r.path = "slit" + std::to_string(lx);
  for (double t = 0.125; t < 40; t += 0.25) {
    for (Series* s : {&r.temperature, &r.pressure_internal, &r.pressure_wall}) {
      s->t.push_back(t);
      s->value.push_back(y(t, lx) * (s == &r.pressure_wall ? 0.5 : 1.0));
      s->error.push_back(1e-4);
    }
  }
  return r;
}
}  // namespace

TEST(Analyze, SlitSteadyFiniteSizeLaw) {
  // Y(Lx) = Y_bulk (1 + a sigma / Lx) with Y_bulk = 2, a = 3 (exact, tiny errors).
  std::vector<RunData> runs;
  for (double lx : {5.0, 10.0, 20.0, 40.0})
    runs.push_back(
        slit_run(lx, 0.005, std::nullopt, [](double, double l) { return 2.0 * (1 + 3.0 / l); }));
  std::vector<const RunData*> ptr;
  for (const auto& r : runs) ptr.push_back(&r);
  const SlitSteadyResult res = analyse_slit_steady(ptr, nullptr);
  ASSERT_EQ(res.fits.size(), 4u);  // T, P_int, P_wall, P = rho T + P_int (no stress profile)
  EXPECT_NEAR(res.fits[0].fit.y_bulk, 2.0, 1e-6);
  EXPECT_NEAR(res.fits[0].fit.a, 3.0, 1e-5);
  EXPECT_NEAR(res.fits[2].fit.y_bulk, 1.0, 1e-6);  // P_wall = Y / 2 in the synthetic runs
  EXPECT_EQ(res.fits[3].quantity, "pressure_total");
  EXPECT_NEAR(res.fits[3].fit.y_bulk, 3.0, 1e-6);  // rho = 0.5: P = 0.5 Y + Y
  EXPECT_NEAR(res.fits[3].fit.a, 3.0, 1e-5);
  EXPECT_TRUE(res.balance.empty());
}

TEST(Analyze, SlitQuenchExtrapolationAndCollapse) {
  // Y(t, Lx) = Y_inf(t) (1 + 2/Lx): linear in 1/Lx, so Y(t, inf) = Y_inf(t) exactly, the collapse
  // gives s_t = 1 and s_Y = 1 + 2/Lx, hence a_t = 0 and a_Y = 2.
  auto y = [](double t, double lx) { return (1.0 + 0.5 * std::exp(-t / 5)) * (1 + 2.0 / lx); };
  std::vector<RunData> runs;
  for (double lx : {5.0, 10.0, 20.0}) runs.push_back(slit_run(lx, 0.002, 0.05, y));
  std::vector<const RunData*> ptr;
  for (const auto& r : runs) ptr.push_back(&r);
  const SlitQuenchResult res = analyse_slit_quench(ptr);
  ASSERT_EQ(res.scaling.size(), 2u);
  const ScalingResult& tq = res.scaling[0];
  EXPECT_EQ(tq.quantity, "temperature");
  for (std::size_t j = 0; j < tq.bulk.t.size(); j += 17)
    EXPECT_NEAR(tq.bulk.value[j], y(tq.bulk.t[j], 1e300), 1e-9);
  ASSERT_EQ(tq.collapse.size(), 3u);
  for (const auto& c : tq.collapse) {
    EXPECT_NEAR(c.fit.s_t, 1.0, 0.01);
    EXPECT_NEAR(c.fit.s_y, 1 + 2.0 / c.lx, 1e-3);
  }
  ASSERT_TRUE(tq.slopes_ok);
  EXPECT_NEAR(tq.s_t_fit.b, 0.0, 0.05);
  EXPECT_NEAR(tq.s_y_fit.b, 2.0, 0.01);
  EXPECT_NEAR(tq.delta[0].value[10], y(tq.bulk.t[10], 1e300) - y(tq.bulk.t[10], 5.0), 1e-9);
}

TEST(Analyze, SlitQuenchExtremaOfDeltaWallPressure) {
  // P_wall(t, Lx) = P_inf(t) + g(t)/Lx with g a dip at t = 10 and a bump at t = 25: Delta P_wall
  // = -g/Lx has a maximum at 10 and a minimum at 25 for every Lx.
  auto y = [](double t, double lx) {
    const double g =
        -0.5 * std::exp(-std::pow(t - 10, 2) / 8) + 0.3 * std::exp(-std::pow(t - 25, 2) / 8);
    return 1.0 + 0.2 * std::exp(-t / 5) + g / lx;
  };
  std::vector<RunData> runs;
  for (double lx : {5.0, 10.0, 20.0}) runs.push_back(slit_run(lx, 0.05, 0.002, y));
  std::vector<const RunData*> ptr;
  for (const auto& r : runs) ptr.push_back(&r);
  const SlitQuenchResult res = analyse_slit_quench(ptr);
  ASSERT_EQ(res.t_e.size(), 3u);
  for (const auto& list : res.t_e) {
    ASSERT_EQ(list.size(), 2u);
    EXPECT_NEAR(list[0].r, 10.0, 0.1);
    EXPECT_TRUE(list[0].is_maximum);
    EXPECT_NEAR(list[1].r, 25.0, 0.1);
    EXPECT_FALSE(list[1].is_maximum);
  }
}

TEST(Analyze, CommandWritesResultsBackIntoTheFile) {
  const auto q = scratch("q.h5").string(), s1 = scratch("s1.h5").string(),
             s2 = scratch("s2.h5").string();
  RunOptions o;
  o.overwrite = true;
  auto scene = [](const std::string& out, std::vector<std::string> extra) {
    extra.insert(extra.end(), {"geometry.L=14", "protocol.equilibrate=2", "protocol.time=6",
                               "protocol.sample_interval=0.25", "run.output=\"" + out + "\""});
    return parse_scene("", "t", extra);
  };
  run_scene(scene(q, {"driving.amplitude=0.002", "driving.quench_to=0.05",
                      "protocol.realizations=2", "observers.correlation_times=[1.0, 3.0, 6.0]"}),
            o);
  for (const auto& [path, a] : {std::pair{s1, "0.002"}, std::pair{s2, "0.05"}})
    run_scene(scene(path, {std::string("driving.amplitude=") + a, "observers.structure_factor=true",
                           "observers.msd=true"}),
              o);
  const std::string cmd =
      std::string(SHAKER_BINARY) + " analyze " + q + " --reference " + s1 + " " + s2 + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string text;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) text += buf.data();
  ASSERT_EQ(WEXITSTATUS(pclose(p)), 0) << text;
  const auto j = nlohmann::json::parse(text);
  const auto& f = j["files"][q];
  EXPECT_TRUE(f["relaxation"]["temperature"].contains("model"));
  ASSERT_TRUE(f["correlation"]["brownian"].is_object()) << f.dump();
  EXPECT_EQ(f["correlation"]["brownian"]["references"][1], s2);
  io::H5mdReader r(q);
  EXPECT_TRUE(r.exists("/analysis/relaxation/temperature/exponential"));
  EXPECT_TRUE(r.exists("/analysis/brownian/h"));
  EXPECT_EQ(nlohmann::json::parse(r.read_string_attribute("/analysis", "json")), f);
  EXPECT_TRUE(r.exists("/results/temperature/value"));  // the run's data are intact
  // References are read, never written.
  EXPECT_FALSE(io::H5mdReader(s1).exists("/analysis"));
  // Analysing again replaces /analysis.
  p = popen(cmd.c_str(), "r");
  while (std::fgets(buf.data(), buf.size(), p)) {
  }
  EXPECT_EQ(WEXITSTATUS(pclose(p)), 0);
}

TEST(Analyze, UpdatedFileIsReplacedOnlyWhenComplete) {
  const auto f = scratch("update.h5").string();
  {
    io::H5mdWriter w(f, true, "test", "0");
    w.write_array("/data/x", std::vector<double>{1, 2, 3}, {3}, "1");
    w.finalize();
  }
  {
    io::H5mdWriter u(f, io::H5mdWriter::Update{});
    u.write_array("/analysis/y", std::vector<double>{4}, {1}, "1");
    // destroyed without finalize: the original stays as it was
  }
  EXPECT_FALSE(io::H5mdReader(f).exists("/analysis"));
  {
    io::H5mdWriter u(f, io::H5mdWriter::Update{});
    u.write_array("/analysis/y", std::vector<double>{4}, {1}, "1");
    u.remove("/data/x");
    u.finalize();
  }
  io::H5mdReader r(f);
  EXPECT_EQ(r.read_doubles("/analysis/y"), (std::vector<double>{4}));
  EXPECT_FALSE(r.exists("/data/x"));
  EXPECT_THROW(io::H5mdWriter(scratch("missing.h5").string(), io::H5mdWriter::Update{}),
               std::runtime_error);
}

TEST(Analyze, OneQuenchInTwoBoxesIsCombined) {
  // The paper budget's scheme at a toy size: A2 -> A3 fronts in L = 12 and L = 24 boxes; the
  // analysis combines them (the small box below r = 6, the large one beyond) into the large
  // file's /analysis/combined, with the small box's grid a prefix of the large one's.
  auto fronts = [](double L, const std::string& out) {
    return parse_scene("", "combined",
                       {"geometry.L=" + std::to_string(L), "driving.amplitude=0.005",
                        "driving.quench_to=0.05", "protocol.equilibrate=5", "protocol.time=1.2",
                        "protocol.sample_interval=0.1", "protocol.realizations=6",
                        "protocol.branch_interval=1", "protocol.branch_chains=2",
                        "observers.correlation_grid=\"fronts\"",
                        "observers.correlation_points_per_decade=6",
                        "observers.correlation_wide_from=2", "run.output=\"" + out + "\""});
  };
  const std::string small = scratch("combined_small.h5").string(),
                    large = scratch("combined_large.h5").string();
  RunOptions ro;
  ro.overwrite = true;
  run_scene(fronts(12, small), ro);
  run_scene(fronts(24, large), ro);
  const nlohmann::json j = analyze_files({small, large}, {});
  ASSERT_EQ(j["combined_fronts"].size(), 1u) << j.dump();
  const auto& c = j["combined_fronts"][0];
  EXPECT_EQ(c["r_split"], 6.0);
  EXPECT_EQ(c["files"][1], large);
  EXPECT_TRUE(c["correlation"].contains("propagation"));
  EXPECT_EQ(c["correlation"]["times_searched"],
            j["files"][large]["correlation"]["times_searched"])
      << "every time of the large box's grid";
  const io::H5mdReader r(large);
  EXPECT_TRUE(r.exists("/analysis/combined/correlation/t"));
  EXPECT_TRUE(j["files"][large].contains("combined_fronts"));
}
