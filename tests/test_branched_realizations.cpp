// Realizations branched from long equilibrated chains (protocol.branch_interval): each chain
// hands on its state at the branch points, quenches fall at spread plate phases, nothing
// overlaps, the output does not depend on the thread count, a run of later streams replays
// the chains so that merges stay exact, and the independence check on the scatter tells
// branches that are far enough apart from branches that are not.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "core/ensemble/merge.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_branch_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

/// A2 -> A3 at L = 16 (128 spheres) with h(r, t) on the fronts grid and its baseline.
Scene branched(const std::string& out, int K, double interval, int threads = 1) {
  return parse_scene("", "branch-test",
                     {"geometry.L=16", "driving.amplitude=0.005", "driving.quench_to=0.05",
                      "protocol.equilibrate=20", "protocol.time=1", "protocol.sample_interval=0.25",
                      "protocol.realizations=" + std::to_string(K),
                      "protocol.branch_interval=" + std::to_string(interval),
                      "protocol.branch_chains=4", "observers.correlation_grid=\"fronts\"",
                      "observers.correlation_points_per_decade=4", "observers.correlation_wide_from=2",
                      "run.threads=" + std::to_string(threads), "run.output=\"" + out + "\""});
}

nlohmann::json run(const Scene& s, int first = 0) {
  RunOptions o;
  o.overwrite = true;
  o.first_realization = first;
  return run_scene(s, o);
}

}  // namespace

TEST(BranchedRealizations, ChainsHandOnStatesAtSpreadPhases) {
  const std::string out = scratch("chains.h5").string();
  const nlohmann::json j = run(branched(out, 24, 3.0));
  EXPECT_EQ(j["initial_states"], "branched");
  EXPECT_LE(j["max_overlap"].get<double>(), 1e-9);
  const io::H5mdReader r(out);
  const auto branch = r.read_doubles("/ensemble/realizations/branch");  // [K][3]
  const auto stream = r.read_doubles("/ensemble/realizations/stream");
  const auto phase = r.read_doubles("/ensemble/realizations/phase");
  ASSERT_EQ(branch.size(), 3u * 24);
  const double period = 2 * std::numbers::pi / 50.0;
  for (int s = 0; s < 24; ++s) {
    EXPECT_EQ(stream[s], s);
    EXPECT_EQ(branch[3 * s], s % 4) << "chain of stream " << s;
    EXPECT_EQ(branch[3 * s + 1], s / 4) << "branch index of stream " << s;
    if (s >= 4) {
      // Branch points follow each other by the interval plus a fraction of a plate period.
      const double gap = branch[3 * s + 2] - branch[3 * (s - 4) + 2];
      EXPECT_GE(gap, 3.0);
      EXPECT_LT(gap, 3.0 + period);
    }
  }
  // Quench phases spread over the circle (not all the chain's start phase): the mean
  // resultant length of 24 uniform phases is ~0.2, of equal ones 1.
  double c = 0, sn = 0;
  for (double p : phase) {
    c += std::cos(p) / phase.size();
    sn += std::sin(p) / phase.size();
  }
  EXPECT_LT(std::hypot(c, sn), 0.6);
  EXPECT_TRUE(r.exists("/results/pair_correlation/wide/delta"));
  EXPECT_NE(r.read_string_attribute("/", "initial_states").find("branched"), std::string::npos);
}

TEST(BranchedRealizations, IndependentOfTheThreadCountAndMergeable) {
  const std::string one = scratch("t1.h5").string(), two = scratch("t2.h5").string();
  const std::string a = scratch("a.h5").string(), b = scratch("b.h5").string(),
                    merged = scratch("ab.h5").string();
  run(branched(one, 12, 2.0, 1));
  run(branched(two, 12, 2.0, 2));
  run(branched(a, 6, 2.0), 0);
  run(branched(b, 6, 2.0), 6);
  ensemble::merge_runs({a, b}, merged, true);
  const io::H5mdReader r1(one), r2(two), rm(merged);
  for (const char* ds : {"/results/temperature/value", "/results/pair_correlation/wide/delta",
                         "/results/pair_correlation/wide/delta_covariance",
                         "/ensemble/realizations/branch"}) {
    EXPECT_EQ(r1.read_doubles(ds), r2.read_doubles(ds)) << ds << ": threads 1 vs 2";
    const auto x = r1.read_doubles(ds), y = rm.read_doubles(ds);
    ASSERT_EQ(x.size(), y.size()) << ds;
    for (std::size_t i = 0; i < x.size(); ++i)
      EXPECT_NEAR(x[i], y[i], 1e-9 * (std::abs(x[i]) + 1e-12)) << ds << "[" << i << "]: merge";
  }
}

TEST(BranchedRealizations, ScatterTellsCloseBranchesFromIndependentOnes) {
  // Far apart (4 tau0, ~20 collision times at A2): consecutive branches' baselines are
  // uncorrelated. A thousandth of a tau0 apart: nearly the same configuration, correlated.
  const auto far = run(branched(scratch("far.h5").string(), 64, 4.0));
  const auto close = run(branched(scratch("close.h5").string(), 64, 0.001));
  const auto& f = far["branch_independence"];
  const auto& c = close["branch_independence"];
  ASSERT_FALSE(f.is_null());
  ASSERT_FALSE(c.is_null());
  EXPECT_TRUE(f["consistent_with_independent"].get<bool>()) << f.dump();
  EXPECT_FALSE(c["consistent_with_independent"].get<bool>()) << c.dump();
  EXPECT_GT(c["lag1_correlation"][0].get<double>(), 0.5) << c.dump();
}
