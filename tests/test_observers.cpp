// Observers (core/observe/): each against a brute-force reference on small systems fed with
// synthetic snapshots; uniform points give h = 0 within the error bars; Voronoi areas tile the
// box; observers that are off cost nothing; a full run is independent of the thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <filesystem>
#include <numbers>
#include <random>

#include "core/analysis/msd.hpp"
#include "core/analysis/pair_correlation.hpp"
#include "core/analysis/structure_factor.hpp"
#include "core/ensemble/ensemble_data.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/observe/collision_observer.hpp"
#include "core/observe/msd_observer.hpp"
#include "core/observe/pair_correlation_observer.hpp"
#include "core/observe/structure_factor_observer.hpp"
#include "core/observe/time_series_observer.hpp"
#include "core/observe/voronoi_observer.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_observers_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

Scene box_scene(double L, std::vector<std::string> sets = {}) {
  sets.push_back("geometry.L=" + std::to_string(L));
  sets.push_back("protocol.time=10");
  sets.push_back("protocol.equilibrate=0");
  return parse_scene("", "test", sets);
}

ParticleSnapshot uniform_snapshot(std::size_t n, double lx, double ly, std::mt19937_64& rng,
                                  double t = 0.0) {
  std::uniform_real_distribution<double> ux(0.0, lx), uy(0.0, ly), uz(-0.5, 0.5);
  std::normal_distribution<double> g(0.0, 1.0);
  ParticleSnapshot s;
  s.resize(n);
  s.time = t;
  for (std::size_t i = 0; i < n; ++i) {
    s.x[i] = ux(rng);
    s.y[i] = uy(rng);
    s.z[i] = uz(rng);
    s.vx[i] = g(rng);
    s.vy[i] = g(rng);
    s.vz[i] = g(rng);
    s.image_x[i] = s.image_y[i] = 0;
  }
  return s;
}

/// Writes one observer's ensemble results of the given data to a scratch file and opens it.
io::H5mdReader write_and_read(const observe::Observer& obs, const ensemble::EnsembleData& data,
                              int k, const std::string& name, nlohmann::json* summary = nullptr) {
  const auto path = scratch(name);
  {
    io::H5mdWriter w(path.string(), true, "test", "0");
    nlohmann::json j;
    obs.write(data, k, w, j);
    if (summary) *summary = j;
    w.finalize();
  }
  return io::H5mdReader(path.string());
}

}  // namespace

TEST(Observers, OffCostsNothing) {
  Scene s = box_scene(10, {"observers.time_series=false", "observers.collisions=false"});
  EXPECT_TRUE(observe::make_observers(s).empty());
  s = box_scene(10, {"observers.correlation_times=[1.0]", "observers.msd=true",
                     "observers.structure_factor=true", "observers.dynamic_structure_factor=true",
                     "observers.voronoi=true", "protocol.snapshots=[2.0]",
                     "observers.density_profile_bins=5"});
  EXPECT_EQ(observe::make_observers(s).size(), 8u);
}

TEST(Observers, TimeSeriesTemperatureAndPressureFromTheirDefinitions) {
  const Scene s = box_scene(10, {"protocol.sample_interval=5"});
  observe::TimeSeriesObserver obs(s);
  ASSERT_EQ(obs.snapshot_times(), (std::vector<double>{2.5, 7.5}));
  std::mt19937_64 rng(1);
  double t_expected[2];
  for (int b = 0; b < 2; ++b) {
    const ParticleSnapshot snap = uniform_snapshot(s.N, s.Lx, s.Ly, rng, 2.5 + 5 * b);
    double sxy = 0;
    for (std::size_t i = 0; i < snap.size(); ++i)
      sxy += snap.vx[i] * snap.vx[i] + snap.vy[i] * snap.vy[i];
    t_expected[b] = sxy / (2.0 * s.N);
    Tally half;
    half.pair = 10;
    half.virial = 3.0;
    obs.on_tally(5 * b, 5 * b + 2.5, half);
    obs.on_snapshot(snap);
    obs.on_tally(5 * b + 2.5, 5 * b + 5, half);
  }
  ensemble::EnsembleData d;
  obs.save(d);
  const io::H5mdReader r = write_and_read(obs, d, 1, "ts.h5");
  const auto T = r.read_doubles("/results/temperature/value");
  EXPECT_DOUBLE_EQ(T[0], t_expected[0]);
  EXPECT_DOUBLE_EQ(T[1], t_expected[1]);
  const auto p = r.read_doubles("/results/pressure_internal/value");
  EXPECT_DOUBLE_EQ(p[0], 6.0 / (2.0 * s.area() * 5.0));
  EXPECT_DOUBLE_EQ(r.read_doubles("/results/collision_rate/value")[1], 2.0 * 20 / (s.N * 5.0));
}

TEST(Observers, CollisionRateAndContactDistance) {
  const Scene s = box_scene(10);
  observe::CollisionObserver obs(s);
  const auto stops = obs.tally_times();
  ASSERT_EQ(stops.size(), observe::CollisionObserver::blocks);
  double t0 = 0, pairs = 0, dist = 0;
  for (std::size_t b = 0; b < stops.size(); ++b) {
    Tally t;
    t.pair = 100 + 7 * b;
    t.contact_distance = 0.9 * t.pair + 0.01 * b;
    pairs += t.pair;
    dist += t.contact_distance;
    obs.on_tally(t0, stops[b], t);
    t0 = stops[b];
  }
  ensemble::EnsembleData d;
  obs.save(d);
  nlohmann::json j;
  const io::H5mdReader r = write_and_read(obs, d, 1, "coll.h5", &j);
  EXPECT_NEAR(r.read_doubles("/results/collisions/rate")[0],
              2.0 * pairs / (s.N * s.protocol.time), 1e-12);
  EXPECT_NEAR(r.read_doubles("/results/collisions/contact_distance")[0], dist / pairs, 1e-12);
  EXPECT_GT(j["collision_rate_error"].get<double>(), 0.0);
}

TEST(Observers, PairCorrelationEqualsAllPairsReference) {
  // Two realizations of two snapshots each, binned like the scene; pooled counts and the
  // normalised h must equal the all-pairs reference over the same four snapshots.
  const Scene s =
      box_scene(12, {"observers.correlation_times=[4.0]", "observers.correlation_window=2",
                     "observers.correlation_samples=2", "observers.correlation_dr=0.25"});
  const auto o = observe::PairCorrelationObserver::options(s);
  analysis::PairHistogram ref = analysis::make_pair_histogram(o);
  ensemble::EnsembleData data;
  std::mt19937_64 rng(7);
  for (int k = 0; k < 2; ++k) {
    observe::PairCorrelationObserver obs(s);
    ASSERT_EQ(obs.snapshot_times(), (std::vector<double>{3.5, 4.5}));
    for (double t : obs.snapshot_times()) {
      const ParticleSnapshot snap = uniform_snapshot(s.N, s.Lx, s.Ly, rng, t);
      obs.on_snapshot(snap);
      analysis::accumulate_pairs_reference(snap.x, snap.y, o, ref);
    }
    ensemble::EnsembleData d;
    obs.save(d);
    data.combine(d);
  }
  EXPECT_EQ(data.at("pair_correlation/pairs").data, ref.pairs);
  const analysis::PairCorrelation g = analysis::normalise_pairs(ref, o);
  observe::PairCorrelationObserver obs(s);
  const io::H5mdReader r = write_and_read(obs, data, 2, "pc.h5");
  const auto h = r.read_doubles("/results/pair_correlation/value");
  const auto e = r.read_doubles("/results/pair_correlation/error");
  ASSERT_EQ(h.size(), g.h.size());
  for (std::size_t b = 0; b < h.size(); ++b) {
    EXPECT_NEAR(h[b], g.h[b], 1e-12) << b;
    EXPECT_NEAR(e[b], g.h_error[b], 1e-12) << b;  // K < 4: binomial errors
  }
  EXPECT_DOUBLE_EQ(r.read_doubles("/results/pair_correlation/time")[0], 4.0);
}

TEST(Observers, PairCorrelationOfUniformPointsIsZeroWithinErrors) {
  // Eight realizations (scatter errors) of uniform points: pulls h/err ~ N(0, 1).
  const Scene s =
      box_scene(20, {"observers.correlation_times=[5.0]", "observers.correlation_dr=0.5",
                     "observers.correlation_samples=3", "observers.correlation_window=3"});
  ensemble::EnsembleData data;
  std::mt19937_64 rng(11);
  const int K = 8;
  for (int k = 0; k < K; ++k) {
    observe::PairCorrelationObserver obs(s);
    for (double t : obs.snapshot_times())
      obs.on_snapshot(uniform_snapshot(s.N, s.Lx, s.Ly, rng, t));
    ensemble::EnsembleData d;
    obs.save(d);
    data.combine(d);
  }
  observe::PairCorrelationObserver obs(s);
  const io::H5mdReader r = write_and_read(obs, data, K, "uniform.h5");
  const auto h = r.read_doubles("/results/pair_correlation/value");
  const auto e = r.read_doubles("/results/pair_correlation/error");
  double chi2 = 0;
  int n = 0, beyond4 = 0;
  for (std::size_t b = 2; b < h.size(); ++b) {
    const double pull = h[b] / e[b];
    chi2 += pull * pull;
    beyond4 += std::abs(pull) > 4;
    ++n;
  }
  EXPECT_EQ(beyond4, 0);
  EXPECT_NEAR(chi2 / n, 1.0, 0.5);  // the scatter error of 8 samples is itself uncertain
}

TEST(Observers, StructureFactorAgreesWithDirectSum) {
  const Scene s =
      box_scene(16, {"observers.structure_factor=true", "observers.structure_factor_interval=5",
                     "observers.structure_factor_k_max=3"});
  observe::StructureFactorObserver obs(s);
  ASSERT_EQ(obs.snapshot_times(), (std::vector<double>{2.5, 7.5}));
  const auto o = observe::StructureFactorObserver::options(s);
  analysis::StructureFactorSums ref = analysis::make_structure_factor_sums(o);
  std::mt19937_64 rng(3);
  for (double t : obs.snapshot_times()) {
    const ParticleSnapshot snap = uniform_snapshot(s.N, s.Lx, s.Ly, rng, t);
    obs.on_snapshot(snap);
    analysis::accumulate_structure_factor_direct(snap.x, snap.y, o, ref);
  }
  ensemble::EnsembleData d;
  obs.save(d);
  const analysis::StructureFactor f = analysis::finish_structure_factor(ref, o);
  const io::H5mdReader r = write_and_read(obs, d, 1, "sk.h5");
  const auto v = r.read_doubles("/results/structure_factor/value");
  ASSERT_EQ(v.size(), f.s.size());
  for (std::size_t b = 0; b < v.size(); ++b) EXPECT_NEAR(v[b], f.s[b], 2e-3 * f.s[b] + 1e-9) << b;
  EXPECT_NEAR(r.read_doubles("/results/structure_factor/s0")[0], f.s0, 2e-3 * f.s0);
}

TEST(Observers, DensityModesEqualBruteForceSums) {
  const Scene s = box_scene(10, {"observers.dynamic_structure_factor=true",
                                 "observers.dynamic_interval=1", "observers.dynamic_shells=2"});
  observe::DynamicStructureFactorObserver obs(s);
  const auto modes = observe::smallest_shells(s.Lx, s.Ly, 2);
  ASSERT_EQ(modes.size(), 4u);  // (1,0), (0,1); (1,1), (1,-1)
  std::mt19937_64 rng(5);
  std::vector<ParticleSnapshot> snaps;
  for (double t : obs.snapshot_times()) {
    snaps.push_back(uniform_snapshot(s.N, s.Lx, s.Ly, rng, t));
    obs.on_snapshot(snaps.back());
  }
  ensemble::EnsembleData d;
  obs.save(d);
  const auto& rows = d.at("dynamic_structure_factor/rho_k");
  ASSERT_EQ(rows.shape, (std::vector<std::size_t>{1, 4, snaps.size(), 2}));
  for (std::size_t m = 0; m < modes.size(); ++m)
    for (std::size_t j = 0; j < snaps.size(); ++j) {
      std::complex<double> sum = 0;
      const double kx = 2 * std::numbers::pi * modes[m].nx / s.Lx,
                   ky = 2 * std::numbers::pi * modes[m].ny / s.Ly;
      for (std::size_t i = 0; i < snaps[j].size(); ++i)
        sum += std::exp(std::complex<double>(0, -(kx * snaps[j].x[i] + ky * snaps[j].y[i])));
      EXPECT_NEAR(rows.data[(m * snaps.size() + j) * 2], sum.real(), 1e-9);
      EXPECT_NEAR(rows.data[(m * snaps.size() + j) * 2 + 1], sum.imag(), 1e-9);
    }
}

TEST(Observers, MsdUnwrapsImagesAndEqualsDirectReference) {
  const Scene s = box_scene(
      10, {"observers.msd=true", "observers.msd_interval=0.5", "observers.msd_particles=20"});
  observe::MsdObserver obs(s);
  const auto times = obs.snapshot_times();
  ASSERT_EQ(times.size(), 21u);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> step(0.0, 0.7);
  ParticleSnapshot snap = uniform_snapshot(s.N, s.Lx, s.Ly, rng);
  std::vector<double> ux(snap.x.begin(), snap.x.begin() + 20),
      uy(snap.y.begin(), snap.y.begin() + 20);
  std::vector<double> fx, fy;
  for (double t : times) {
    snap.time = t;
    for (std::size_t i = 0; i < 20; ++i) {  // wrap into the box, count images
      snap.x[i] = ux[i] - s.Lx * std::floor(ux[i] / s.Lx);
      snap.image_x[i] = static_cast<std::int32_t>(std::floor(ux[i] / s.Lx));
      snap.y[i] = uy[i] - s.Ly * std::floor(uy[i] / s.Ly);
      snap.image_y[i] = static_cast<std::int32_t>(std::floor(uy[i] / s.Ly));
      fx.push_back(ux[i]);
      fy.push_back(uy[i]);
    }
    obs.on_snapshot(snap);
    for (std::size_t i = 0; i < 20; ++i) {
      ux[i] += step(rng) * 4;  // long steps: many periodic wraps
      uy[i] += step(rng) * 4;
    }
  }
  ensemble::EnsembleData d;
  obs.save(d);
  analysis::MsdOptions o;
  o.dt = 0.5;
  o.max_lag = 10;
  o.fit_t_min = 1.25;
  o.fit_t_max = 5.0 * (1 + 1e-9);
  const analysis::Msd ref = analysis::mean_squared_displacement_reference(fx, fy, times.size(), o);
  const auto& m = d.at("msd/sum").data;
  ASSERT_EQ(m.size(), ref.msd.size());
  for (std::size_t j = 0; j < m.size(); ++j)
    EXPECT_NEAR(m[j], ref.msd[j], 1e-9 * (1 + ref.msd[j])) << j;
  EXPECT_NEAR(d.at("msd/diffusion").data[0], ref.d, 1e-9 * ref.d);
}

TEST(Observers, VoronoiAreasTileTheBoxAndAreStoredWithSnapshots) {
  const Scene s = box_scene(12, {"observers.voronoi=true", "protocol.snapshots=[1.0, 2.0]"});
  observe::VoronoiObserver obs(s);
  std::mt19937_64 rng(4);
  for (double t : obs.snapshot_times()) {
    const ParticleSnapshot snap = uniform_snapshot(s.N, s.Lx, s.Ly, rng, t);
    obs.on_snapshot(snap);
    const auto fields = obs.particle_fields(snap);
    ASSERT_EQ(fields.size(), 1u);
    EXPECT_EQ(fields[0].first, "voronoi_density");
    double area = 0;
    for (double rho : fields[0].second.second) area += 1.0 / rho;
    EXPECT_NEAR(area, s.area(), 1e-9 * s.area());
  }
  ensemble::EnsembleData d;
  obs.save(d);
  const io::H5mdReader r = write_and_read(obs, d, 1, "vor.h5");
  const auto pdf = r.read_doubles("/results/voronoi_density/pdf");
  double norm = 0;
  for (std::size_t b = 0; b < observe::VoronoiObserver::bins; ++b)
    norm += pdf[b] * observe::VoronoiObserver::bin_width;
  EXPECT_NEAR(norm, 1.0, 1e-12);
  // Mean local density = N / sum of areas only on average; here just in a sane range.
  EXPECT_GT(r.read_doubles("/results/voronoi_density/mean")[0], 0.5 * s.density());
}

TEST(Observers, SlitVoronoiTilesTheSlit) {
  const Scene s =
      parse_scene("[geometry]\nkind = \"slit\"\nLx = 6\nLy = 20\n", "t",
                  {"observers.voronoi=true", "protocol.snapshots=[1.0]", "protocol.time=2"});
  std::mt19937_64 rng(8);
  ParticleSnapshot snap = uniform_snapshot(s.N, s.Lx, s.Ly, rng, 1.0);
  snap.x[0] = s.Lx + 1e-15;  // a sphere touching a wall, a rounding beyond it
  const auto rho = observe::VoronoiObserver::local_density(s, snap);
  double area = 0;
  for (double x : rho) area += 1.0 / x;
  EXPECT_NEAR(area, s.area(), 1e-9 * s.area());
}

TEST(Observers, FullRunIsIndependentOfTheThreadCount) {
  const std::vector<std::string> sets = {"geometry.L=14",
                                         "driving.amplitude=0.005",
                                         "protocol.equilibrate=2",
                                         "protocol.time=8",
                                         "protocol.sample_interval=1",
                                         "protocol.realizations=3",
                                         "protocol.snapshots=[0.0, 8.0]",
                                         "observers.correlation_times=[2.0, 6.0]",
                                         "observers.correlation_window=1",
                                         "observers.correlation_samples=2",
                                         "observers.structure_factor=true",
                                         "observers.dynamic_structure_factor=true",
                                         "observers.dynamic_interval=0.2",
                                         "observers.msd=true",
                                         "observers.voronoi=true",
                                         "observers.density_profile_bins=8"};
  RunOptions opt;
  opt.overwrite = true;
  std::vector<std::string> paths;
  for (int threads : {1, 2}) {
    auto s = sets;
    paths.push_back(scratch("threads" + std::to_string(threads) + ".h5").string());
    s.push_back("run.threads=" + std::to_string(threads));
    s.push_back("run.output=\"" + paths.back() + "\"");
    run_scene(parse_scene("", "t", s), opt);
  }
  io::H5mdReader a(paths[0]), b(paths[1]);
  for (const char* ds :
       {"/results/pair_correlation/value", "/results/pair_correlation/error",
        "/results/structure_factor/value", "/results/dynamic_structure_factor/value",
        "/results/msd/value", "/results/msd/d", "/results/collisions/rate",
        "/results/voronoi_density/pdf", "/particles/all/voronoi_density/value",
        "/results/density_profile/value", "/results/temperature/value"}) {
    ASSERT_TRUE(a.exists(ds)) << ds;
    EXPECT_EQ(a.read_doubles(ds), b.read_doubles(ds)) << ds;
  }
  EXPECT_EQ(a.read_doubles("/ensemble/realizations/stream"), (std::vector<double>{0, 1, 2}));
}

TEST(Observers, SceneFieldsRoundTripAndAreValidated) {
  const Scene a = box_scene(
      20, {"observers.correlation_times=[3.0, 1.0]", "observers.correlation_window=0.5",
           "observers.correlation_samples=3", "observers.structure_factor=true",
           "observers.structure_factor_interval=2", "observers.structure_factor_k_max=3",
           "observers.dynamic_structure_factor=true", "observers.dynamic_interval=0.25",
           "observers.dynamic_shells=4", "observers.msd=true", "observers.msd_interval=0.5",
           "observers.msd_particles=50", "observers.collisions=false"});
  EXPECT_EQ(a.observers.correlation_times, (std::vector<double>{1.0, 3.0}));  // sorted
  const Scene b = parse_scene(scene_to_toml(a), "roundtrip");
  EXPECT_EQ(scene_to_toml(b), scene_to_toml(a));
  EXPECT_EQ(b.observers.dynamic_shells, 4);
  EXPECT_FALSE(b.observers.collisions);
  auto error_of = [](std::vector<std::string> sets) {
    try {
      box_scene(20, sets);
    } catch (const SceneError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(
      error_of({"observers.msd=true", "observers.msd_interval=5"}).find("observers.msd_interval"),
      std::string::npos);
  EXPECT_NE(error_of({"observers.correlation_samples=0"}).find("observers.correlation_samples"),
            std::string::npos);
  EXPECT_NE(error_of({"observers.dynamic_structure_factor=true", "observers.dynamic_interval=5"})
                .find("observers.dynamic_interval"),
            std::string::npos);
  EXPECT_EQ(error_of({"observers.msd_interval=5"}), "");  // only checked when the MSD is on
  const std::string slit = "[geometry]\nkind = \"slit\"\n";
  EXPECT_THROW(parse_scene(slit, "t", {"observers.structure_factor=true"}), SceneError);
}

