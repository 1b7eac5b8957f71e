#include "drivers/commands.hpp"

#include <cstdio>
#include <utility>
#include <vector>

#include "core/run/ranks.hpp"

namespace shaker {

namespace {
/// The registration table: (subcommand, runner), filled once by register_commands.
std::vector<std::pair<CLI::App*, std::function<int()>>> commands;
}  // namespace

void register_commands(CLI::App& app) {
  using Add = std::function<int()> (*)(CLI::App&);
  for (Add add :
       {&add_merge_command, &add_analyze_command, &add_study_command, &add_tradeoff_command,
        &add_export_command, &add_scene_reference_command, &add_resume_command}) {
    const std::size_t before = app.get_subcommands({}).size();
    std::function<int()> run = add(app);
    const auto subs = app.get_subcommands({});
    if (subs.size() > before) commands.emplace_back(subs.back(), std::move(run));
  }
}

int run_commands(CLI::App&) {
  for (auto& [sub, run] : commands) {
    if (!sub->parsed()) continue;
    // In an MPI job a study shares its runs' realizations over the ranks; the other commands
    // read or write files on one process: rank 0 runs them, the other ranks wait.
    if (ranks::distributed() && sub->get_name() != "study" && sub->get_name() != "resume") {
      if (!ranks::root()) return 0;
      std::fprintf(stderr, "shaker %s: runs on MPI rank 0 alone\n", sub->get_name().c_str());
    }
    return run();
  }
  return 0;
}

}  // namespace shaker
