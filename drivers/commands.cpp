#include "drivers/commands.hpp"

#include <utility>
#include <vector>

namespace shaker {

namespace {
/// The registration table: (subcommand, runner), filled once by register_commands.
std::vector<std::pair<CLI::App*, std::function<int()>>> commands;
}  // namespace

void register_commands(CLI::App& app) {
  using Add = std::function<int()> (*)(CLI::App&);
  for (Add add :
       {&add_merge_command, &add_analyze_command, &add_study_command, &add_tradeoff_command,
        &add_export_command, &add_scene_reference_command}) {
    const std::size_t before = app.get_subcommands({}).size();
    std::function<int()> run = add(app);
    const auto subs = app.get_subcommands({});
    if (subs.size() > before) commands.emplace_back(subs.back(), std::move(run));
  }
}

int run_commands(CLI::App&) {
  for (auto& [sub, run] : commands)
    if (sub->parsed()) return run();
  return 0;
}

}  // namespace shaker
