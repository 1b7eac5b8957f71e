// `shaker tradeoff SCENE`: the soft-sphere engine's speed-accuracy trade on a scene.
#include <CLI/CLI.hpp>
#include <iostream>

#include "core/scene/scene_toml.hpp"
#include "core/tradeoff/tradeoff.hpp"
#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_tradeoff_command(CLI::App& app) {
  struct Args {
    std::string scene;
    std::vector<std::string> sets;
    tradeoff::Options opt;
    bool json = false, quiet = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* sub = app.add_subcommand(
      "tradeoff", "Sweep soft-sphere stiffness and time step against the event-driven engine");
  sub->add_option("scene", a->scene, "Scene TOML file")->required();
  sub->add_option("--set", a->sets, "Override a scene field: key=value");
  sub->add_option("--overlaps", a->opt.max_overlaps, "Target maximum overlaps (sigma)")
      ->delimiter(',')->capture_default_str();
  sub->add_option("--steps-per-contact", a->opt.steps_per_contact, "Steps per contact time")
      ->delimiter(',')->capture_default_str();
  sub->add_option("--out", a->opt.out_dir, "Output directory")->capture_default_str();
  sub->add_flag("--overwrite", a->opt.overwrite,
                "Replace the runs and tables of an existing, non-empty output directory");
  sub->add_flag("--json", a->json, "Print the result as JSON");
  sub->add_flag("--quiet,-q", a->quiet, "No progress messages");
  return [a]() {
    a->opt.verbose = !a->quiet;
    tradeoff::check_options(a->opt);  // flags and the output directory, before any run
    const Scene scene = load_scene_file(a->scene, a->sets);
    const nlohmann::json out = tradeoff::run_tradeoff(scene, a->opt);
    if (a->json) std::cout << out.dump(2) << std::endl;
    else
      std::cerr << "shaker tradeoff: wrote " << a->opt.out_dir << "/tradeoff.{json,csv,png}; "
                << "event-driven is cheaper below a relative error of "
                << out["event_driven_cheaper_below_relative_error"] << "\n";
    return 0;
  };
}

}  // namespace shaker
