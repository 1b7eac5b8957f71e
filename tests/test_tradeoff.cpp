// The soft-sphere engine converges to the exact event-driven results, and the trade-off
// sweep writes its table and figure.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/tradeoff/tradeoff.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {
fs::path scratch() {
  fs::path d = fs::temp_directory_path() / ("shaker_test_tradeoff_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST(Tradeoff, BinaryRestitutionConvergesToTheTargetAsTheStepShrinks) {
  Scene s = parse_scene("", "t", {"restitution.pair=0.9", "soft.max_overlap=0.01"});
  double previous = 1.0;
  for (double spc : {10.0, 30.0, 100.0}) {
    s.soft.steps_per_contact = spc;
    const double err = std::abs(tradeoff::binary_restitution(s, 1.0) - 0.9);
    EXPECT_LT(err, previous) << spc;
    previous = err;
  }
  EXPECT_LT(previous, 1e-3);
}

TEST(Tradeoff, StiffSoftSpheresReproduceTheEventDrivenSteadyState) {
  // Bulk A3 steady state, N = 128. Stiff springs (0.3% overlap) and 50 steps per contact:
  // T, P_int and the collision rate agree with the exact engine within 3 combined sigma.
  const auto dir = scratch();
  Scene s = parse_scene("[geometry]\nL = 16\n", "t",
                        {"driving.amplitude=0.05", "protocol.equilibrate=5", "protocol.time=30",
                         "protocol.sample_interval=0.5", "soft.max_overlap=0.003",
                         "soft.steps_per_contact=50"});
  RunOptions opt;
  opt.overwrite = true;
  Scene ed = s, soft = s;
  ed.output = (dir / "ed.h5").string();
  soft.output = (dir / "soft.h5").string();
  soft.engine = EngineKind::soft_sphere;
  const auto a = run_scene(ed, opt), b = run_scene(soft, opt);
  for (const char* key : {"temperature", "temperature_z", "pressure_internal"}) {
    const double x = a[key]["mean"], y = b[key]["mean"];
    const double sigma = std::hypot(a[key]["stderr"].get<double>(), b[key]["stderr"].get<double>());
    EXPECT_LT(std::abs(x - y), 3 * sigma) << key << ": event-driven " << x << ", soft " << y;
    EXPECT_LT(sigma / x, 0.1) << key << " (the comparison must be informative)";
  }
  const double ra = a["collision_rate"], rb = b["collision_rate"];
  EXPECT_NEAR(rb / ra, 1.0, 0.08);
}

TEST(Tradeoff, SweepWritesTableAndFigure) {
  const auto dir = scratch() / "sweep";
  Scene s = parse_scene("[geometry]\nL = 10\n", "t",
                        {"protocol.equilibrate=1", "protocol.time=2", "protocol.sample_interval=0.5"});
  tradeoff::Options opt;
  opt.max_overlaps = {0.02};
  opt.steps_per_contact = {10, 30};
  opt.out_dir = dir.string();
  const auto j = tradeoff::run_tradeoff(s, opt);
  ASSERT_EQ(j["soft"].size(), 2u);
  for (const auto& p : j["soft"]) {
    ASSERT_TRUE(p.contains("cost")) << p.dump();
    EXPECT_GT(p["cost"].get<double>(), 0.0);
    EXPECT_TRUE(p["errors"].contains("temperature"));
    EXPECT_NEAR(p["restitution"]["effective"].get<double>(), 0.95, 0.02);
  }
  // Finer steps cost more.
  EXPECT_GT(j["soft"][1]["cost"].get<double>(), j["soft"][0]["cost"].get<double>());
  EXPECT_TRUE(fs::exists(dir / "tradeoff.csv"));
  EXPECT_TRUE(fs::exists(dir / "tradeoff.json"));
  EXPECT_GT(fs::file_size(dir / "tradeoff.png"), 1000u);
}
