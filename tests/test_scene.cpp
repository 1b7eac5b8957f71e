// Scene parsing and validation: every bad-input class names the field and the allowed range.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/scene/scene_toml.hpp"

using namespace shaker;

namespace {
std::string error_of(const std::string& toml, const std::vector<std::string>& sets = {}) {
  try {
    parse_scene(toml, "test.toml", sets);
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Scene, DefaultsAreTheReferenceStudy) {
  const Scene s = parse_scene("", "empty");
  EXPECT_EQ(s.geometry, Geometry::bulk);
  EXPECT_DOUBLE_EQ(s.Lx, 100.0);
  EXPECT_DOUBLE_EQ(s.Lz, 2.0);
  EXPECT_EQ(s.N, 5000u);  // density 0.5 in 100 x 100
  EXPECT_DOUBLE_EQ(s.driving.omega, 50.0);
  EXPECT_DOUBLE_EQ(s.restitution.pair, 0.95);
  EXPECT_FALSE(s.driving.phase.has_value());  // random per realization
}

TEST(Scene, SlitAndOverrides) {
  const Scene s = parse_scene("[geometry]\nkind = \"slit\"\nLx = 10\nLy = 50\n", "t",
                              {"particles.density=0.25", "driving.quench_to=0.002",
                               "driving.phase=1.5", "run.engine=soft", "protocol.snapshots=[1.0, 2.0]"});
  EXPECT_EQ(s.geometry, Geometry::slit);
  EXPECT_EQ(s.N, 125u);
  ASSERT_TRUE(s.driving.quench_amplitude);
  EXPECT_DOUBLE_EQ(*s.driving.quench_amplitude, 0.002);
  EXPECT_DOUBLE_EQ(*s.driving.phase, 1.5);
  EXPECT_EQ(s.engine, EngineKind::soft_sphere);
  EXPECT_EQ(s.protocol.snapshots.size(), 2u);
  EXPECT_DOUBLE_EQ(s.amplitude_at(-1.0), 0.05);
  EXPECT_DOUBLE_EQ(s.amplitude_at(0.0), 0.002);
}

TEST(Scene, CanonicalTomlRoundTrips) {
  const Scene a = parse_scene("[geometry]\nkind = \"slit\"\nLx = 7.5\n[driving]\nquench_to = 0.005\n", "t",
                              {"protocol.snapshots=[0.5]", "collapse.tc=2e-5", "soft.dt=0.001"});
  const std::string text = scene_to_toml(a);
  const Scene b = parse_scene(text, "roundtrip");
  EXPECT_EQ(scene_to_toml(b), text);
  EXPECT_EQ(b.N, a.N);
  EXPECT_DOUBLE_EQ(b.Lx, 7.5);
  EXPECT_DOUBLE_EQ(*b.soft.dt, 0.001);
  EXPECT_DOUBLE_EQ(b.collapse.tc, 2e-5);
}

TEST(SceneErrors, NegativeSizes) {
  const std::string e = error_of("[geometry]\nL = -5\n");
  EXPECT_NE(e.find("geometry.L"), std::string::npos) << e;
  EXPECT_NE(e.find("-5"), std::string::npos) << e;
  EXPECT_NE(e.find("allowed"), std::string::npos) << e;
  EXPECT_NE(error_of("[geometry]\nkind=\"slit\"\nLx = -1\n").find("geometry.Lx"), std::string::npos);
  EXPECT_NE(error_of("", {"particles.diameter=-1"}).find("particles.diameter"), std::string::npos);
}

TEST(SceneErrors, RestitutionOutsideUnitInterval) {
  for (const char* key : {"restitution.pair", "restitution.plate", "restitution.wall"}) {
    for (const char* v : {"0", "1.01", "-0.5"}) {
      const std::string e = error_of("", {std::string(key) + "=" + v});
      EXPECT_NE(e.find(key), std::string::npos) << e;
      EXPECT_NE(e.find("(0, 1]"), std::string::npos) << e;
    }
  }
  EXPECT_EQ(error_of("", {"restitution.pair=1.0"}), "");
}

TEST(SceneErrors, PlateGapSmallerThanDiameter) {
  const std::string e = error_of("[geometry]\nLz = 0.8\n");
  EXPECT_NE(e.find("geometry.Lz"), std::string::npos) << e;
  EXPECT_NE(e.find("0.8"), std::string::npos) << e;
}

TEST(SceneErrors, DensityThatCannotBePacked) {
  const std::string e = error_of("[particles]\ndensity = 1.3\n");
  EXPECT_NE(e.find("particles.density"), std::string::npos) << e;
  EXPECT_NE(e.find("close packing"), std::string::npos) << e;
  EXPECT_NE(error_of("[particles]\nN = 20000\n").find("particles.N"), std::string::npos);
  EXPECT_NE(error_of("[particles]\nN = 10\ndensity = 0.5\n").find("exclusive"), std::string::npos);
}

TEST(SceneErrors, UnknownKeys) {
  const std::string e = error_of("[driving]\namplitud = 0.05\n");
  EXPECT_NE(e.find("driving.amplitud"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown"), std::string::npos) << e;
  EXPECT_NE(error_of("", {"nonsense.key=1"}).find("nonsense.key"), std::string::npos);
}

TEST(SceneErrors, MalformedTomlNamesTheLine) {
  const std::string e = error_of("[geometry]\nkind = \"bulk\"\nL = = 3\n");
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_NE(e.find("test.toml"), std::string::npos) << e;
}

TEST(SceneErrors, WrongTypesAndEnums) {
  EXPECT_NE(error_of("[geometry]\nkind = \"cylinder\"\n").find("geometry.kind"), std::string::npos);
  EXPECT_NE(error_of("[geometry]\nL = \"big\"\n").find("geometry.L"), std::string::npos);
  EXPECT_NE(error_of("", {"driving.phase=7"}).find("driving.phase"), std::string::npos);
  EXPECT_NE(error_of("", {"driving.amplitude=0.6"}).find("driving.amplitude"), std::string::npos);
  EXPECT_NE(error_of("", {"protocol.time=0"}).find("protocol.time"), std::string::npos);
  EXPECT_NE(error_of("", {"run.engine=magic"}).find("run.engine"), std::string::npos);
  EXPECT_NE(error_of("[geometry]\nkind=\"slit\"\nL = 5\n").find("geometry.L"), std::string::npos);
}

TEST(Scene, ShippedScenesAllParse) {
  int count = 0;
  for (const auto& f : std::filesystem::directory_iterator(SHAKER_SOURCE_DIR "/scenes")) {
    if (f.path().extension() != ".toml") continue;
    EXPECT_NO_THROW(load_scene_file(f.path().string())) << f.path();
    ++count;
  }
  EXPECT_GE(count, 13);
}
