#pragma once
/// \file
/// Further subcommands (merging, analysis, studies), one registration table (commands.cpp).
/// Each drivers/<name>.cpp adds its subcommand and returns the function that runs it.
#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>

namespace shaker {
/// Adds every further subcommand to the app (called before parsing).
void register_commands(CLI::App& app);
/// Runs whichever of them was parsed; returns the exit code.
int run_commands(CLI::App& app);

/// `shaker merge A.h5 B.h5 ... -o C.h5` (drivers/merge.cpp).
std::function<int()> add_merge_command(CLI::App& app);
/// `shaker analyze FILE ...` (drivers/analyze.cpp).
std::function<int()> add_analyze_command(CLI::App& app);
/// `shaker study KIND --budget B --out DIR` (drivers/study.cpp).
std::function<int()> add_study_command(CLI::App& app);
/// What a study directory holds while the study is unfinished: its arguments, for
/// `shaker resume DIR` (drivers/resume.cpp).
inline constexpr const char* study_resume_file = "study_resume.json";
/// Plans and runs a study from its arguments (the flags of `shaker study`, as JSON);
/// resume: continue the study in args["out"] (drivers/study.cpp).
int run_study_with(const nlohmann::json& args, bool dry_run, bool analyze_only, bool resume);
/// `shaker resume FILE|DIR` (drivers/resume.cpp).
std::function<int()> add_resume_command(CLI::App& app);
/// `shaker tradeoff` (drivers/tradeoff.cpp): soft-sphere speed-accuracy sweep.
std::function<int()> add_tradeoff_command(CLI::App& app);
/// `shaker export FILE --format F` (drivers/export.cpp).
std::function<int()> add_export_command(CLI::App& app);
/// `shaker scene-reference` (drivers/scene_reference.cpp).
std::function<int()> add_scene_reference_command(CLI::App& app);
}  // namespace shaker
