// `shaker study KIND --budget B --out DIR`: the simulations, analyses and figures of one study
// of docs/model.md (core/study/studies.hpp).
#include <iostream>
#include <memory>

#include "core/run/ranks.hpp"
#include "core/study/studies.hpp"
#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_study_command(CLI::App& app) {
  struct Flags {
    std::string kind, budget = "small", out, python = "/usr/bin/python3", scripts;
    int threads = 1, ranks = 0;
    bool json = false, quiet = false, no_figures = false, dry_run = false, analyze_only = false,
         overwrite = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* sub =
      app.add_subcommand("study", "Run a whole study: simulations, analysis and figures");
  sub->add_option("kind", f->kind, "bulk-steady | bulk-quench | slit-steady | slit-quench")
      ->required()
      ->check(CLI::IsMember({"bulk-steady", "bulk-quench", "slit-steady", "slit-quench"}));
  sub->add_option("--budget", f->budget,
                  "tiny (tests) | small (minutes) | medium | paper (reference sizes)")
      ->check(CLI::IsMember({"tiny", "small", "medium", "paper"}))
      ->capture_default_str();
  sub->add_option("--threads", f->threads, "Threads (realizations run one per thread)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  sub->add_option("--ranks", f->ranks,
                  "MPI ranks to plan for (with --dry-run: the cost on a cluster job; under "
                  "mpirun the job's own rank count is used)")
      ->check(CLI::Range(1, 1 << 20));
  sub->add_option("--out,-o", f->out, "Output directory (runs/, figures/, *.json)")->required();
  sub->add_flag("--overwrite", f->overwrite,
                "Replace the runs of an existing, non-empty output directory");
  sub->add_flag("--json", f->json, "Print the headline numbers with errors as JSON on stdout");
  sub->add_flag("--quiet,-q", f->quiet, "No progress messages");
  sub->add_flag("--no-figures", f->no_figures, "Skip the plot scripts");
  sub->add_flag("--dry-run", f->dry_run, "Print the plan and its estimated cost, run nothing");
  sub->add_flag("--analyze-only", f->analyze_only,
                "Run nothing: analyse the study's existing runs/*.h5 again (e.g. after `shaker "
                "merge` added realizations), rewrite the headline and redraw the figures");
  sub->add_option("--python", f->python, "Python with matplotlib and h5py")->capture_default_str();
  sub->add_option("--scripts", f->scripts,
                  "Directory of plot_study.py (default: found from the executable)");
  return [f]() {
    if (ranks::distributed() && f->ranks > 0 && f->ranks != ranks::size())
      throw std::invalid_argument("--ranks " + std::to_string(f->ranks) + " under an MPI job of " +
                                  std::to_string(ranks::size()) + " ranks: leave --ranks out");
    const int r = ranks::distributed() ? ranks::size() : std::max(1, f->ranks);
    const study::StudyPlan plan = study::plan_study(study::parse_study_kind(f->kind),
                                                    study::parse_budget(f->budget), f->out,
                                                    f->threads, r);
    const bool root = ranks::root();
    // Before any work: an earlier study's directory is never replaced without --overwrite.
    if (!f->dry_run && !f->analyze_only) study::check_study_output(f->out, f->overwrite);
    if (root) std::cerr << study::describe_cost(plan) << std::flush;
    if (f->dry_run) return 0;
    study::StudyOptions o;
    o.figures = !f->no_figures;
    o.quiet = f->quiet;
    o.python = f->python;
    o.script_dir = f->scripts;
    o.analyze_only = f->analyze_only;
    o.overwrite = f->overwrite;
    const nlohmann::json h = study::run_study(plan, o);
    if (!root) return 0;
    if (f->json)
      std::cout << h.dump(2) << std::endl;
    else if (!f->quiet)
      std::cerr << "shaker study: done in " << h["wall_seconds"].get<double>() << " s; results in "
                << f->out << "/headline.json\n";
    return 0;
  };
}

}  // namespace shaker
