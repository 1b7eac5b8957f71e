#pragma once
/// \file
/// Further subcommands (analysis, merging, studies, trade-off sweeps), one registration table.
#include <CLI/CLI.hpp>

namespace shaker {
/// Adds every further subcommand to the app (called before parsing).
void register_commands(CLI::App& app);
/// Runs whichever of them was parsed; returns the exit code.
int run_commands(CLI::App& app);
}  // namespace shaker
