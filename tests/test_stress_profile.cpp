// The pressure tensor across the box (core/observe/stress_profile_observer.hpp): the
// Irving-Kirkwood deposit against hand-computed splits and a brute-force reference, the
// collision rules' deposits against their virial, the parallel engine against the serial one
// through rollbacks, and momentum balance in runs: the total P_xx(x) uniform and equal to
// P_wall in an elastic and in driven slits, uniform and isotropic in the bulk, whose trace is
// rho T + P_int. Fixed seeds; the uniformity and balance tests use Hotelling p-values.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>

#include "core/analysis/block_profile.hpp"
#include "core/edmd/collision_rules.hpp"
#include "core/edmd/stress_deposit.hpp"
#include "core/ensemble/merge.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/pedmd/parallel_engine.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"
#include "edmd_test_util.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_stress_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

/// Brute force: the segment [x0, x0 + rx] sampled at M evenly spaced points (midpoints of M
/// equal pieces), each point's weight to the bin it falls in (wrapped or clamped).
std::vector<double> brute_force_split(int bins, double lx, bool periodic, double x0, double rx) {
  constexpr int M = 200000;
  std::vector<double> f(bins, 0.0);
  for (int k = 0; k < M; ++k) {
    double x = x0 + rx * (k + 0.5) / M;
    if (periodic) x -= lx * std::floor(x / lx);
    const int b = std::clamp(static_cast<int>(std::floor(x / lx * bins)), 0, bins - 1);
    f[b] += 1.0 / M;
  }
  return f;
}

double sum(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s;
}

/// Runs a scene given as --set assignments and returns the reader of its output.
io::H5mdReader run(const std::string& name, std::vector<std::string> sets,
                   nlohmann::json* summary = nullptr) {
  const std::string path = scratch(name + ".h5").string();
  sets.push_back("run.output=\"" + path + "\"");
  RunOptions o;
  o.overwrite = true;
  const nlohmann::json j = run_scene(parse_scene("", name, sets), o);
  if (summary) *summary = j;
  return io::H5mdReader(path);
}

double scalar(const io::H5mdReader& r, const std::string& name) {
  return r.read_doubles("/results/stress_profile/" + name).at(0);
}

}  // namespace

// ---- the deposit --------------------------------------------------------------------------

TEST(CollisionalStress, SplitsASegmentOverTheBinsByItsLength) {
  CollisionalStressBins slit(4, 4.0, false);
  slit.add_segment(0.25, 1.5, 2.0, 1.0);   // [0.25, 1.75]: 0.75 in bin 0, 0.75 in bin 1
  slit.add_segment(3.75, -1.5, 4.0, 0.0);  // [2.25, 3.75], given from its other end
  slit.add_segment(2.5, 0.0, 1.0, 3.0);    // a collision along y: a point, all in bin 2
  EXPECT_DOUBLE_EQ(slit.xx()[0], 1.0);
  EXPECT_DOUBLE_EQ(slit.xx()[1], 1.0);
  EXPECT_DOUBLE_EQ(slit.xx()[2], 4.0 * 0.75 / 1.5 + 1.0);
  EXPECT_DOUBLE_EQ(slit.xx()[3], 2.0);
  EXPECT_DOUBLE_EQ(slit.yy()[0], 0.5);
  EXPECT_DOUBLE_EQ(slit.yy()[2], 3.0);
  // Periodic: a segment across the seam wraps; one starting left of 0 too.
  CollisionalStressBins bulk(4, 4.0, true);
  bulk.add_segment(3.5, 1.0, 1.0, 0.0);
  bulk.add_segment(-0.25, -0.5, 1.0, 0.0);  // [-0.75, -0.25] = [3.25, 3.75]
  EXPECT_DOUBLE_EQ(bulk.xx()[3], 1.5);
  EXPECT_DOUBLE_EQ(bulk.xx()[0], 0.5);
  EXPECT_DOUBLE_EQ(sum(bulk.xx()), 2.0);
  CollisionalStressBins other(5, 4.0, true);
  EXPECT_THROW(bulk += other, std::invalid_argument);
  EXPECT_THROW(CollisionalStressBins(0, 4.0, true), std::invalid_argument);
}

TEST(CollisionalStress, AgreesWithABruteForceSplitOnRandomSegments) {
  std::mt19937_64 rng(7);
  for (const bool periodic : {false, true}) {
    const int bins = 13;
    const double lx = 7.3;
    std::uniform_real_distribution<double> ux(periodic ? -1.0 : 1.0, periodic ? lx + 1.0 : lx - 1.0);
    std::uniform_real_distribution<double> ur(-1.0, 1.0);
    for (int trial = 0; trial < 50; ++trial) {
      const double x0 = ux(rng), rx = ur(rng);
      CollisionalStressBins d(bins, lx, periodic);
      d.add_segment(x0, rx, 1.0, 0.5);
      const std::vector<double> ref = brute_force_split(bins, lx, periodic, x0, rx);
      for (int b = 0; b < bins; ++b) {
        // Sampling puts at most one of M points on the wrong side of each bin edge.
        EXPECT_NEAR(d.xx()[b], ref[b], 2e-5) << "x0 " << x0 << " rx " << rx << " bin " << b;
        EXPECT_NEAR(d.yy()[b], 0.5 * ref[b], 1e-5);
      }
      EXPECT_NEAR(sum(d.xx()), 1.0, 1e-15);
    }
  }
}

TEST(CollisionalStress, PairAndWallDepositsCarryTheirVirialOnTheirSegments) {
  Scene s = parse_scene("[geometry]\nkind = \"slit\"\nLx = 4\nLy = 10\n", "t");
  const edmd::CollisionRules r = edmd::CollisionRules::of(s);
  // A pair approaching head on along a direction with x and y parts, contact distance 1.
  edmd::Sphere a{}, b{};
  edmd::Plan pa{}, pb{};
  pa.last_collision = pb.last_collision = -1e9;
  b.x = 1.2, b.y = 5.0, b.z = 0.0;
  a.x = b.x + 0.6, a.y = b.y + 0.8, a.z = 0.0;
  a.vx = -1.0, a.vy = -0.5, b.vx = 0.3, b.vy = 0.2;
  Tally tally;
  CollisionalStressBins bins(8, 4.0, false);  // h = 0.5: [1.2, 1.8] in bins 2 and 3
  ASSERT_TRUE(edmd::collide_pair_at_contact(a, b, pa, pb, 1.0, r, tally));
  edmd::deposit_pair_stress(a, b, -1.0, -0.5, r, bins);
  const double dpx = s.mass * (a.vx - (-1.0)), dpy = s.mass * (a.vy - (-0.5));
  EXPECT_NEAR(sum(bins.xx()) + sum(bins.yy()), tally.virial, 1e-14);
  EXPECT_NEAR(sum(bins.xx()), dpx * 0.6, 1e-14);
  EXPECT_NEAR(sum(bins.yy()), dpy * 0.8, 1e-14);
  EXPECT_GT(dpx * 0.6, 0.0);  // a repulsive impulse: positive pressure
  EXPECT_NEAR(bins.xx()[2], dpx * 0.6 * (0.3 / 0.6), 1e-14);
  EXPECT_NEAR(bins.xx()[3], dpx * 0.6 * (0.3 / 0.6), 1e-14);
  // Side walls: the impulse on the segment from the wall's surface to the centre.
  CollisionalStressBins fine(16, 4.0, false);  // h = 0.25: the half-diameter strip is 2 bins
  edmd::Sphere w{};
  edmd::Plan pw{};
  pw.last_collision = -1e9;
  w.x = 0.5, w.vx = -2.0, pw.wall_side = 0;
  Tally wt;
  edmd::collide_wall_at_contact(w, pw, 1.0, r, wt);
  edmd::deposit_wall_stress(w, -2.0, r, fine);
  const double impulse = s.mass * (1.0 + s.restitution.wall) * 2.0;
  EXPECT_DOUBLE_EQ(wt.wall_impulse, impulse);
  EXPECT_NEAR(fine.xx()[0], impulse * 0.25, 1e-14);
  EXPECT_NEAR(fine.xx()[1], impulse * 0.25, 1e-14);
  w.x = 3.5, w.vx = 1.0, pw.wall_side = 1, pw.last_collision = -1e9;
  edmd::collide_wall_at_contact(w, pw, 2.0, r, wt);
  edmd::deposit_wall_stress(w, 1.0, r, fine);
  edmd::deposit_wall_stress(w, w.vx, r, fine);  // no change of velocity: nothing deposited
  EXPECT_NEAR(fine.xx()[14] + fine.xx()[15], 0.5 * s.mass * (1.0 + s.restitution.wall), 1e-14);
  EXPECT_DOUBLE_EQ(sum(fine.yy()), 0.0);
  EXPECT_NEAR(sum(fine.xx()), 0.5 * wt.wall_impulse, 1e-14);  // |r_x| = sigma/2 for both
}

TEST(CollisionalStress, ParallelEngineDepositsTheSerialProfileThroughRollbacks) {
  // Windows far too long, so that some fail their check and are rolled back and re-run: the
  // rolled-back collisions must not be deposited twice. (The default halo of 4 columns: with
  // 2, this slit's parallel events leave the serial ones at t = 1.39996, a defect of the
  // window check that the deposit does not cause; reported separately.)
  const Scene s = parse_scene("[geometry]\nkind = \"slit\"\nLx = 48\nLy = 48\n", "t",
                              {"driving.amplitude=0.05"});
  const double phase = 0.7;
  shaker::testing::CalendarEngine serial(s, shaker::testing::start(s, phase, 0.0, 5), phase);
  pedmd::ParallelOptions o;
  o.threads = 2;
  o.domains = 3;
  o.window_events_per_sphere = 6.0;
  o.window_events = 1e9;
  pedmd::ParallelEventDrivenEngine par(s, shaker::testing::start(s, phase, 0.0, 5), phase, o);
  CollisionalStressBins a(96, s.Lx, false), b(96, s.Lx, false);
  serial.collect_collisional_stress(&a);
  par.collect_collisional_stress(&b);
  Tally ta, tb;
  for (double t = 0.25; t < 2.0 + 1e-9; t += 0.25) {
    serial.advance_to(t);
    par.advance_to(t);
    ta += serial.take_tally();
    tb += par.take_tally();
  }
  ASSERT_GT(par.stats().failed_windows, 0u);
  ASSERT_EQ(ta.pair, tb.pair);
  const double scale = *std::max_element(a.xx().begin(), a.xx().end());
  for (int k = 0; k < 96; ++k) {
    EXPECT_NEAR(a.xx()[k], b.xx()[k], 1e-11 * scale) << "bin " << k;  // summed in another order
    EXPECT_NEAR(a.yy()[k], b.yy()[k], 1e-11 * scale) << "bin " << k;
  }
  // Everything deposited: the pair virial plus the walls' sigma/2 lever.
  EXPECT_NEAR(sum(a.xx()) + sum(a.yy()), ta.virial + 0.5 * ta.wall_impulse, 1e-10 * ta.virial);
  // Detached: nothing more is deposited.
  serial.collect_collisional_stress(nullptr);
  par.collect_collisional_stress(nullptr);
  const std::vector<double> before = b.xx();
  serial.advance_to(2.5);
  par.advance_to(2.5);
  par.take_tally();
  EXPECT_EQ(b.xx(), before);
}

// ---- statistics ---------------------------------------------------------------------------

TEST(BlockProfile, IncompleteBetaAndFDistributionAgreeWithClosedForms) {
  using analysis::fisher_f_survival;
  using analysis::incomplete_beta;
  for (double x : {0.01, 0.3, 0.7, 0.99}) {
    EXPECT_NEAR(incomplete_beta(1, 1, x), x, 1e-14);
    EXPECT_NEAR(incomplete_beta(3, 1, x), x * x * x, 1e-14);
    EXPECT_NEAR(incomplete_beta(1, 2, x), 1 - (1 - x) * (1 - x), 1e-14);
  }
  EXPECT_NEAR(incomplete_beta(7.5, 7.5, 0.5), 0.5, 1e-14);
  // F(2, 2): P(F > f) = 1 / (1 + f); F(1, d) = t^2 of Student's t with d = 1: 1 - 2 atan(sqrt f)/pi.
  for (double f : {0.2, 1.0, 5.0}) {
    EXPECT_NEAR(fisher_f_survival(f, 2, 2), 1 / (1 + f), 1e-13);
    EXPECT_NEAR(fisher_f_survival(f, 1, 1), 1 - 2 * std::atan(std::sqrt(f)) / M_PI, 1e-13);
  }
}

TEST(BlockProfile, UniformTestIsCalibratedAndDetectsAStep) {
  // Gaussian blocks with a shared fluctuation and neighbour correlations: under the hypothesis
  // the p-values are uniform (mean 1/2, about 1 % below 0.01); a step of 5 standard errors
  // of one bin in 3 of 12 bins is found.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  auto blocks = [&](double step) {
    std::vector<std::vector<double>> s(64, std::vector<double>(12));
    for (auto& row : s) {
      const double common = 2.0 * g(rng);
      double prev = g(rng);
      for (int b = 0; b < 12; ++b) {
        const double own = g(rng);
        row[b] = 5.0 + common + own + 0.7 * prev + (b >= 9 ? step : 0.0);
        prev = own;
      }
    }
    return s;
  };
  double mean_p = 0;
  int low = 0;
  const int trials = 400;
  for (int k = 0; k < trials; ++k) {
    const analysis::ProfileTest t = analysis::test_uniform(blocks(0.0));
    EXPECT_EQ(t.dof, 11u);
    mean_p += t.p_value / trials;
    low += t.p_value < 0.01;
  }
  EXPECT_NEAR(mean_p, 0.5, 0.05);
  EXPECT_LE(low, 12);
  const double se = std::sqrt(1.0 + 0.49) / 8.0;  // standard error of one bin's mean
  EXPECT_LT(analysis::test_uniform(blocks(5.0 * se)).p_value, 1e-3);
  const analysis::ProfileTest z = analysis::test_zero(blocks(0.0));
  EXPECT_LT(z.p_value, 1e-6);  // the profile is 5, not 0
}

// ---- momentum balance in runs ---------------------------------------------------------------

TEST(StressProfile, ElasticSlitTotalPxxIsUniformAndEqualsTheWallPressure) {
  // Elastic spheres, walls and static plates: no energy enters or leaves, any state is steady.
  // Bins of sigma/2: the outer two hold only the walls' impulses (no centre is nearer a wall
  // than sigma/2), so their mean is P_wall of the same collisions exactly.
  nlohmann::json j;
  const io::H5mdReader r =
      run("elastic_slit",
          {"geometry.kind=slit", "geometry.Lx=10", "geometry.Ly=20", "driving.amplitude=0",
           "restitution.pair=1", "restitution.plate=1", "restitution.wall=1",
           "protocol.equilibrate=20", "protocol.time=200", "protocol.sample_interval=1",
           "protocol.realizations=2", "run.threads=2", "observers.stress_profile_bins=20",
           "observers.stress_profile_interval=0.5"},
          &j);
  const std::string g = "/results/stress_profile/";
  const auto kin = r.read_doubles(g + "xx_kinetic"), col = r.read_doubles(g + "xx_collisional");
  const auto tot = r.read_doubles(g + "xx_total"), err = r.read_doubles(g + "xx_total_error");
  const double pw = scalar(r, "pressure_wall"), pw_e = scalar(r, "pressure_wall_error");
  EXPECT_EQ(kin.front(), 0.0);
  EXPECT_EQ(kin.back(), 0.0);
  EXPECT_NEAR(0.5 * (col.front() + col.back()), pw, 1e-12 * pw);
  // The time series' P_wall is the same sum over the same window.
  EXPECT_NEAR(j["pressure_wall"]["mean"].get<double>(), pw, 1e-12 * pw);
  const double p_uniform = scalar(r, "uniform_xx/p_value");
  const double res = scalar(r, "balance/residual"), res_e = scalar(r, "balance/residual_error");
  std::printf("  P_wall = %.5f +- %.5f, <P_xx> = %.5f +- %.5f, residual %.5f +- %.5f, uniform "
              "chi2 %.2f / %g (p %.3f), balance p %.3f\n",
              pw, pw_e, scalar(r, "xx_mean"), scalar(r, "xx_mean_error"), res, res_e,
              scalar(r, "uniform_xx/chi2"), scalar(r, "uniform_xx/dof"), p_uniform,
              scalar(r, "balance/p_value"));
  EXPECT_GT(p_uniform, 1e-3);
  EXPECT_GT(scalar(r, "balance/p_value"), 1e-3);
  EXPECT_LT(std::abs(res), 3.5 * res_e);
  EXPECT_LT(res_e, 0.01 * pw);  // a test with teeth: the balance is checked to 1 %
  for (std::size_t b = 0; b < tot.size(); ++b) EXPECT_LT(std::abs(tot[b] - pw), 4.5 * err[b] + 4 * pw_e);
  // P_yy is not uniform: it drops next to the walls (no collisional y-momentum crosses there).
  const auto yy = r.read_doubles(g + "yy_total");
  EXPECT_LT(yy.front(), 0.5 * yy[yy.size() / 2]);
}

TEST(StressProfile, DrivenSlitsBalanceAtEveryWallSeparation) {
  // e = 0.95 for pairs, plates and walls, driven at A3: a steady state with gradients of
  // density and temperature across the slit, and still a uniform P_xx = P_wall.
  for (const double lx : {5.0, 10.0, 20.0}) {
    const std::string name = "driven_Lx" + std::to_string(static_cast<int>(lx));
    const io::H5mdReader r =
        run(name, {"geometry.kind=slit", "geometry.Lx=" + std::to_string(lx), "geometry.Ly=20",
                   "driving.amplitude=0.05", "protocol.equilibrate=20", "protocol.time=40",
                   "protocol.sample_interval=0.5", "protocol.realizations=2", "run.threads=2",
                   "observers.stress_profile_bins=" + std::to_string(static_cast<int>(2 * lx)),
                   "observers.stress_profile_interval=0.1"});
    const double res = scalar(r, "balance/residual"), res_e = scalar(r, "balance/residual_error");
    const double pw = scalar(r, "pressure_wall");
    std::printf("  Lx %4.0f: P_wall = %.3f, residual %.4f +- %.4f (%.2f sigma), uniform chi2 "
                "%.2f / %g (p %.3f), balance chi2 %.2f / %g (p %.3f)\n",
                lx, pw, res, res_e, res / res_e, scalar(r, "uniform_xx/chi2"),
                scalar(r, "uniform_xx/dof"), scalar(r, "uniform_xx/p_value"),
                scalar(r, "balance/chi2"), scalar(r, "balance/dof"), scalar(r, "balance/p_value"));
    EXPECT_LT(std::abs(res), 3.5 * res_e) << name;
    EXPECT_LT(res_e, 0.02 * pw) << name;
    EXPECT_GT(scalar(r, "uniform_xx/p_value"), 1e-3) << name;
    EXPECT_GT(scalar(r, "balance/p_value"), 1e-3) << name;
  }
}

TEST(StressProfile, BulkTotalsAreUniformIsotropicAndTheirTraceIsRhoTPlusPint) {
  // Kinetic samples at the time series' bin centres (16 blocks of 5 tau0, 10 samples each,
  // every 0.5 tau0 from 0.25): the bin average of (P_xx + P_yy)/2 is rho T + P_int of the
  // time series, to rounding.
  nlohmann::json j;
  const io::H5mdReader r =
      run("bulk", {"geometry.L=20", "driving.amplitude=0.05", "protocol.equilibrate=20",
                   "protocol.time=80", "protocol.sample_interval=0.5", "protocol.realizations=2",
                   "run.threads=2", "observers.stress_profile_bins=10",
                   "observers.stress_profile_interval=0.5"},
          &j);
  const double rho = 200.0 / 400.0;
  const double trace = 0.5 * (scalar(r, "xx_mean") + scalar(r, "yy_mean"));
  const double expected = rho * j["temperature"]["mean"].get<double>() +
                          j["pressure_internal"]["mean"].get<double>();
  EXPECT_NEAR(trace, expected, 1e-10 * expected);
  std::printf("  trace %.6f = rho T + P_int %.6f; isotropy residual %.4f +- %.4f; uniform p xx "
              "%.3f yy %.3f\n",
              trace, expected, scalar(r, "isotropy/residual"), scalar(r, "isotropy/residual_error"),
              scalar(r, "uniform_xx/p_value"), scalar(r, "uniform_yy/p_value"));
  EXPECT_GT(scalar(r, "uniform_xx/p_value"), 1e-3);
  EXPECT_GT(scalar(r, "uniform_yy/p_value"), 1e-3);
  EXPECT_GT(scalar(r, "isotropy/p_value"), 1e-3);
  EXPECT_LT(std::abs(scalar(r, "isotropy/residual")), 3.5 * scalar(r, "isotropy/residual_error"));
}

// ---- scene, dynamics, merge ----------------------------------------------------------------

TEST(StressProfile, SceneFieldsAreValidatedAndWrittenOnlyWhenOn) {
  EXPECT_THROW(parse_scene("", "t", {"observers.stress_profile_bins=-1"}), SceneError);
  EXPECT_THROW(parse_scene("", "t", {"observers.stress_profile_bins=4", "run.engine=\"soft\""}),
               SceneError);
  try {
    parse_scene("", "t", {"observers.stress_profile_bins=4", "observers.stress_profile_interval=0"});
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("observers.stress_profile_interval"), std::string::npos);
  }
  const auto has = [](const Scene& s) {
    for (const auto& [k, v] : scene_flatten(s))
      if (k.rfind("observers.stress_profile", 0) == 0) return true;
    return false;
  };
  EXPECT_FALSE(has(parse_scene("", "t")));
  const Scene on = parse_scene("", "t", {"observers.stress_profile_bins=7"});
  EXPECT_TRUE(has(on));
  EXPECT_EQ(parse_scene(scene_to_toml(on), "round trip").observers.stress_profile_bins, 7);
}

TEST(StressProfile, CollectingTheProfileDoesNotChangeTheDynamics) {
  // Kinetic samples at the time series' stops: with and without the profile the runs stop at
  // the same times and must execute the same events, so the time series agree bit for bit.
  const std::vector<std::string> base = {"geometry.kind=slit", "geometry.Lx=8", "geometry.Ly=20",
                                         "driving.amplitude=0.05", "protocol.equilibrate=2",
                                         "protocol.time=8", "protocol.sample_interval=0.5"};
  auto with = base;
  with.push_back("observers.stress_profile_bins=8");
  with.push_back("observers.stress_profile_interval=0.5");
  const io::H5mdReader off = run("dyn_off", base), on = run("dyn_on", with);
  for (const char* ds : {"/results/temperature/value", "/results/pressure_wall/value",
                         "/results/pressure_internal/value", "/ensemble/realizations/tally"})
    EXPECT_EQ(off.read_doubles(ds), on.read_doubles(ds)) << ds;
  EXPECT_FALSE(off.exists("/results/stress_profile/x"));
}

TEST(StressProfile, MergedEnsembleEqualsOneRun) {
  const std::vector<std::string> sets = {"geometry.kind=slit", "geometry.Lx=6", "geometry.Ly=12",
                                         "driving.amplitude=0.05", "protocol.equilibrate=2",
                                         "protocol.time=4", "observers.stress_profile_bins=6",
                                         "observers.stress_profile_interval=0.25"};
  auto one = [&](const std::string& name, int k, int first) {
    auto s = sets;
    const std::string path = scratch(name + ".h5").string();
    s.push_back("protocol.realizations=" + std::to_string(k));
    s.push_back("run.output=\"" + path + "\"");
    RunOptions o;
    o.overwrite = true;
    o.first_realization = first;
    run_scene(parse_scene("", name, s), o);
    return path;
  };
  const std::string a = one("m_a", 1, 0), b = one("m_b", 1, 1), both = one("m_ab", 2, 0);
  const std::string merged = scratch("m_merged.h5").string();
  ensemble::merge_runs({a, b}, merged, true);
  const io::H5mdReader x(both), y(merged);
  for (const char* ds : {"xx_total", "xx_total_error", "yy_collisional", "balance/residual"}) {
    const auto u = x.read_doubles(std::string("/results/stress_profile/") + ds);
    const auto v = y.read_doubles(std::string("/results/stress_profile/") + ds);
    ASSERT_EQ(u.size(), v.size()) << ds;
    for (std::size_t k = 0; k < u.size(); ++k) EXPECT_NEAR(u[k], v[k], 1e-12 * std::abs(u[k])) << ds;
  }
}
