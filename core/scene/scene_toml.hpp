#pragma once
/// \file
/// TOML scene files -> validated Scene, and back. Every field is checked once here, so the
/// engines never see an invalid value; errors name the field, the value and the allowed range.

#include <cstdint>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker {

/// A scene that cannot be run. what() names the field, the value and what is allowed.
class SceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Parses TOML text; `overrides` are "dotted.key=value" strings (value in TOML syntax, bare
/// words taken as strings) applied before validation, as from `--set`.
Scene parse_scene(const std::string& toml_text, const std::string& source_name,
                  const std::vector<std::string>& overrides = {});
/// The text of a scene file; SceneError for a directory, an unreadable file, or a file
/// without any key (which would run the default scene).
std::string read_scene_file(const std::string& path);
Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides = {});

/// Canonical TOML of a scene: parse_scene(scene_to_toml(s)) == s field by field.
std::string scene_to_toml(const Scene& scene);
/// The scene as ("section.key", "value") pairs, for /parameters in the output file.
std::vector<std::pair<std::string, std::string>> scene_flatten(const Scene& scene);

/// A scene value with its type (the type of the key in the scene schema).
using SceneValue = std::variant<std::int64_t, double, bool, std::string, std::vector<double>>;
/// scene_flatten with each value typed by the schema, for the /parameters attributes.
std::vector<std::pair<std::string, SceneValue>> scene_parameters(const Scene& scene);
/// The keys the parser reads for the scene `toml_text` (tests: parser and schema agree).
std::set<std::string> scene_keys_read(const std::string& toml_text);

}  // namespace shaker
