// `shaker study KIND --budget B --out DIR`: the simulations, analyses and figures of one study
// of docs/model.md (core/study/studies.hpp).
#include <filesystem>
#include <fstream>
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
    std::vector<double> boxes;
    double checkpoint_every = 0.0, checkpoint_wall = 0.0;
    bool json = false, quiet = false, no_figures = false, dry_run = false, analyze_only = false,
         overwrite = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* sub =
      app.add_subcommand("study", "Run a whole study: simulations, analysis and figures");
  sub->add_option("kind", f->kind,
                  "bulk-steady | bulk-quench | slit-steady | slit-quench | immersed-steady | "
                  "immersed-quench | inclusions")
      ->required()
      ->check(CLI::IsMember({"bulk-steady", "bulk-quench", "slit-steady", "slit-quench",
                             "immersed-steady", "immersed-quench", "inclusions"}));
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
  sub->add_option("--boxes", f->boxes,
                  "bulk-steady, bulk-quench: bulk box sides L to run, comma separated (e.g. "
                  "800,1600; default: the budget's)")
      ->delimiter(',');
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
  sub->add_option("--checkpoint-every", f->checkpoint_every,
                  "Checkpoint times of every run, tau0 (run.checkpoint_every; a stopped study "
                  "continues with `shaker resume DIR`, docs/cluster.md)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--checkpoint-wall", f->checkpoint_wall,
                  "Write each run's checkpoint at most this often, seconds (run.checkpoint_wall)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--python", f->python, "Python with matplotlib and h5py")->capture_default_str();
  sub->add_option("--scripts", f->scripts,
                  "Directory of plot_study.py (default: found from the executable)");
  return [f]() {
    if (ranks::distributed() && f->ranks > 0 && f->ranks != ranks::size())
      throw std::invalid_argument("--ranks " + std::to_string(f->ranks) + " under an MPI job of " +
                                  std::to_string(ranks::size()) + " ranks: leave --ranks out");
    const nlohmann::json args = {{"kind", f->kind},
                                 {"budget", f->budget},
                                 {"out", f->out},
                                 {"threads", f->threads},
                                 {"ranks", f->ranks},
                                 {"boxes", f->boxes},
                                 {"overwrite", f->overwrite},
                                 {"checkpoint_every", f->checkpoint_every},
                                 {"checkpoint_wall", f->checkpoint_wall},
                                 {"json", f->json},
                                 {"quiet", f->quiet},
                                 {"figures", !f->no_figures},
                                 {"python", f->python},
                                 {"scripts", f->scripts}};
    return run_study_with(args, f->dry_run, f->analyze_only, false);
  };
}

int run_study_with(const nlohmann::json& args, bool dry_run, bool analyze_only, bool resume) {
  const int ranks_asked = args.at("ranks").get<int>();
  const int r = ranks::distributed() ? ranks::size() : std::max(1, ranks_asked);
  const std::string out = args.at("out").get<std::string>();
  const study::StudyPlan plan = study::plan_study(
      study::parse_study_kind(args.at("kind").get<std::string>()),
      study::parse_budget(args.at("budget").get<std::string>()), out, args.at("threads").get<int>(), r,
      args.value("boxes", std::vector<double>{}));
  const bool root = ranks::root();
  const bool quiet = args.at("quiet").get<bool>();
  // Before any work: an earlier study's directory is never replaced without --overwrite (a
  // resumed study continues its own). Rank 0 judges, before it creates the directory, and
  // every rank ends alike (a rank looking later would find rank 0's files).
  if (!dry_run && !analyze_only && !resume) {
    std::string refusal;
    if (root) {
      try {
        study::check_study_output(out, args.value("overwrite", false));
      } catch (const std::exception& e) {
        refusal = e.what();
      }
    }
    if (ranks::distributed()) refusal = ranks::broadcast_from_root(refusal);
    if (!refusal.empty()) throw std::runtime_error(refusal);
  }
  if (root && !(resume && quiet)) std::cerr << study::describe_cost(plan) << std::flush;
  if (dry_run) return 0;
  study::StudyOptions o;
  o.figures = args.at("figures").get<bool>();
  o.quiet = quiet;
  o.python = args.at("python").get<std::string>();
  o.script_dir = args.at("scripts").get<std::string>();
  o.analyze_only = analyze_only;
  o.checkpoint_every = args.at("checkpoint_every").get<double>();
  o.checkpoint_wall = args.at("checkpoint_wall").get<double>();
  o.resume = resume;
  o.overwrite = true;  // the directory was checked above (or is this study's own, resumed)
  if (root && !analyze_only && !resume) {
    // What `shaker resume DIR` needs to continue this study after a stop.
    std::filesystem::create_directories(out);
    std::ofstream(std::filesystem::path(out) / study_resume_file) << args.dump(2) << "\n";
  }
  const nlohmann::json h = study::run_study(plan, o);
  if (!root) return 0;
  std::error_code ec;
  std::filesystem::remove(std::filesystem::path(out) / study_resume_file, ec);
  if (args.at("json").get<bool>())
    std::cout << h.dump(2) << std::endl;
  else if (!quiet)
    std::cerr << "shaker study: done in " << h["wall_seconds"].get<double>() << " s; results in "
              << out << "/headline.json\n";
  return 0;
}

}  // namespace shaker
