#pragma once
/// \file
/// The scene schema: every key a scene file may set, with its type, default, allowed range
/// and meaning. The parser (scene_toml.cpp) validates; this table documents, types the
/// /parameters attributes of an output file, fills the defaults into `--help`, suggests the
/// nearest key for a typo, and generates docs/scenes.md (`shaker scene-reference`). Tests hold
/// the two together (tests/test_scene_schema.cpp): the same keys, the parser's defaults equal to
/// the table's, every flattened key typed by the table.

#include <optional>
#include <string>
#include <vector>

namespace shaker {

enum class KeyType { number, integer, boolean, string, numbers };
const char* to_string(KeyType t);

struct SceneKey {
  const char* key;          ///< "section.name"
  KeyType type;
  const char* default_text; ///< as TOML where it is a literal; words where it is derived
  bool literal_default;     ///< default_text is the TOML value the parser uses when the key is absent
  const char* allowed;      ///< the range or the choices, as the parser's errors state them
  const char* meaning;      ///< with units
};

/// Every key, in the order of the reference (by section).
const std::vector<SceneKey>& scene_schema();
/// The entry of `key`, or nullptr.
const SceneKey* find_scene_key(const std::string& key);
/// The known key nearest to `key` by edit distance, if it is close enough to be a typo.
std::optional<std::string> nearest_scene_key(const std::string& key);
/// Nearest of `candidates` to `word` (edit distance at most max(2, |word| / 3)), if any.
std::optional<std::string> nearest_word(const std::string& word,
                                        const std::vector<std::string>& candidates);
/// docs/scenes.md: the reference of every key, generated from the table.
std::string scene_reference_markdown();

}  // namespace shaker
