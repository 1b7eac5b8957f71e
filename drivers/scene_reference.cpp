// `shaker scene-reference`: every scene key with its type, default, range and meaning, as the
// Markdown of docs/scenes.md (generated from core/scene/scene_schema.cpp).
#include <iostream>

#include "core/scene/scene_schema.hpp"
#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_scene_reference_command(CLI::App& app) {
  app.add_subcommand("scene-reference",
                     "Print the reference of every scene key (docs/scenes.md) as Markdown");
  return []() {
    std::cout << scene_reference_markdown();
    return 0;
  };
}

}  // namespace shaker
