// `shaker resume FILE.ckpt | DIR`: continues a run stopped by a signal (or killed) from its
// checkpoint, or a study from its directory (core/run/checkpoint.hpp, docs/cluster.md).
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <unistd.h>

#include "core/run/checkpoint.hpp"
#include "core/run/ranks.hpp"
#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_resume_command(CLI::App& app) {
  struct Flags {
    std::string path;
    bool json = false, quiet = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* sub = app.add_subcommand(
      "resume", "Continue a stopped run from its checkpoint NAME.h5.ckpt, or a stopped study "
                "from its directory; the result equals the uninterrupted run's");
  sub->add_option("checkpoint", f->path, "NAME.h5.ckpt of a run, or a study's directory")->required();
  sub->add_flag("--json", f->json, "Print the run's JSON summary on stdout at the end");
  sub->add_flag("--quiet,-q", f->quiet, "No progress line");
  return [f]() {
    namespace fs = std::filesystem;
    if (fs::is_directory(f->path)) {
      const fs::path args_file = fs::path(f->path) / study_resume_file;
      std::ifstream in(args_file);
      if (!in)
        throw std::runtime_error("'" + f->path + "' is a directory without " + study_resume_file +
                                 ": not an unfinished study (a finished one has nothing to resume)");
      nlohmann::json args = nlohmann::json::parse(in);
      if (f->quiet) args["quiet"] = true;
      if (f->json) args["json"] = true;
      return run_study_with(args, false, false, true);
    }
    RunOptions opt;
    opt.progress = !f->quiet && isatty(STDERR_FILENO);
    opt.verbose = !f->quiet && !f->json;
    opt.warnings = !f->quiet;
    const nlohmann::json summary = resume_run(f->path, opt);
    if (!ranks::root()) return 0;
    if (f->json)
      std::cout << summary.dump(2) << std::endl;
    else if (!f->quiet)
      std::fprintf(stderr, "shaker: wrote %s\n", summary["output"].get<std::string>().c_str());
    return 0;
  };
}

}  // namespace shaker
