// libFuzzer target of the scene parser (issue 18, part 6): any bytes as a scene file, and the
// part after a NUL byte as one `--set key=value` override. What the parser may do: return a
// Scene or throw SceneError naming the field. What is a bug: any other exception, a crash, a
// sanitizer report, or a scene whose canonical TOML does not parse back to itself.
// Built by -DSHAKER_FUZZ=ON with clang (scripts/fuzz.sh); corpus: scenes/*.toml.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/scene/scene_toml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const auto nul = bytes.find('\0');
  const std::string text = bytes.substr(0, nul);
  std::vector<std::string> sets;
  if (nul != std::string::npos) sets.push_back(bytes.substr(nul + 1));
  shaker::Scene scene;
  try {
    scene = shaker::parse_scene(text, "fuzz", sets);
  } catch (const shaker::SceneError&) {
    return 0;  // refused with a message: fine
  }
  // Accepted: the canonical TOML must reproduce the scene (what /parameters relies on).
  const std::string canonical = shaker::scene_to_toml(scene);
  std::string again;
  try {
    again = shaker::scene_to_toml(shaker::parse_scene(canonical, "canonical"));
  } catch (const shaker::SceneError& e) {
    std::fprintf(stderr, "canonical TOML refused: %s\n%s\n", e.what(), canonical.c_str());
    std::abort();
  }
  if (again != canonical) {
    std::fprintf(stderr, "canonical TOML not a fixed point:\n%s\n---\n%s\n", canonical.c_str(),
                 again.c_str());
    std::abort();
  }
  return 0;
}
