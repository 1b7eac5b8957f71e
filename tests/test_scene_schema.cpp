// The scene schema (core/scene/scene_schema.cpp) and the parser agree: the same keys, the
// parser's defaults are the table's, every stored parameter is typed by the table, and
// docs/scenes.md is what `shaker scene-reference` generates from it.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "core/scene/scene_schema.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;

TEST(SceneSchema, TheParserReadsExactlyTheSchemaKeys) {
  std::set<std::string> read;
  // Scenes that between them take every branch of the parser.
  for (const char* text :
       {"", "[geometry]\nkind = \"slit\"\n", "[particles]\nN = 100\n[driving]\nphase = 1.0\nquench_to = 0.002\n",
        "[run]\nengine = \"soft\"\n[soft]\nstiffness = 1e5\ndt = 1e-4\n",
        "[observers]\ncorrelation_times = [1.0]\n", "[observers]\ncorrelation_grid = \"fronts\"\n"}) {
    const auto keys = scene_keys_read(text);
    read.insert(keys.begin(), keys.end());
  }
  std::set<std::string> schema;
  for (const auto& k : scene_schema()) schema.insert(k.key);
  EXPECT_EQ(read, schema);
}

TEST(SceneSchema, LiteralDefaultsAreTheParsersDefaults) {
  // Each key with a literal default, set to that default, gives the same scene as leaving it out.
  const std::string bulk = scene_to_toml(parse_scene("", "t"));
  const std::string slit = scene_to_toml(parse_scene("[geometry]\nkind = \"slit\"\n", "t"));
  int checked = 0;
  for (const auto& k : scene_schema()) {
    if (!k.literal_default) continue;
    const std::string key = k.key;
    const bool is_slit = key == "geometry.Lx" || key == "geometry.Ly";
    const std::string base = is_slit ? "[geometry]\nkind = \"slit\"\n" : "";
    const std::string set = key + "=" + k.default_text;
    EXPECT_EQ(scene_to_toml(parse_scene(base, "t", {set})), is_slit ? slit : bulk) << set;
    ++checked;
  }
  EXPECT_GT(checked, 50);
}

TEST(SceneSchema, StoredParametersCarryTheSchemaTypes) {
  const Scene s = parse_scene("[driving]\nquench_to = 0.002\nphase = 0.5\n", "t",
                              {"protocol.snapshots=[1.0, 2.0]"});
  int n = 0;
  for (const auto& [key, value] : scene_parameters(s)) {
    const SceneKey* k = find_scene_key(key);
    ASSERT_NE(k, nullptr) << key << " is stored but not in the schema";
    const std::size_t want = k->type == KeyType::integer   ? 0
                             : k->type == KeyType::number  ? 1
                             : k->type == KeyType::boolean ? 2
                             : k->type == KeyType::string  ? 3
                                                           : 4;
    EXPECT_EQ(value.index(), want) << key;
    ++n;
  }
  EXPECT_GT(n, 50);
  // The one key that takes two types: driving.phase is "random" or a number.
  for (const auto& [key, value] : scene_parameters(parse_scene("", "t")))
    if (key == "driving.phase") EXPECT_EQ(std::get<std::string>(value), "random");
}

TEST(SceneSchema, ReferenceDocIsGeneratedFromTheSchema) {
  std::ifstream in(std::string(SHAKER_SOURCE_DIR) + "/docs/scenes.md");
  ASSERT_TRUE(in) << "docs/scenes.md is missing: run `shaker scene-reference > docs/scenes.md`";
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), scene_reference_markdown())
      << "docs/scenes.md differs from the schema: run `build/drivers/shaker scene-reference > "
         "docs/scenes.md`";
  for (const auto& k : scene_schema())
    EXPECT_NE(ss.str().find(std::string(k.key).substr(std::string(k.key).find('.') + 1)),
              std::string::npos);
}

TEST(SceneSchema, UnknownKeysNameTheNearestOne) {
  auto message = [](const std::string& set) {
    try {
      parse_scene("", "t", {set});
    } catch (const SceneError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("protocol.tme=3").find("did you mean 'protocol.time'?"), std::string::npos);
  EXPECT_NE(message("driving.amplitud=0.01").find("did you mean 'driving.amplitude'?"),
            std::string::npos);
  // The right name in the wrong section.
  EXPECT_NE(message("run.realizations=3").find("did you mean 'protocol.realizations'?"),
            std::string::npos);
  EXPECT_NE(message("observers.zzzzzzzzzzzz=1").find("docs/scenes.md"), std::string::npos);
  EXPECT_EQ(message("observers.zzzzzzzzzzzz=1").find("did you mean"), std::string::npos);
}
