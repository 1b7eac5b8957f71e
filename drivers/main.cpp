/// shaker: command-line driver. Subcommands only wire scene -> run -> output together; all
/// physics lives in core/.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <iostream>
#include <unistd.h>

#include "core/io/h5md_reader.hpp"
#include "core/run/protocol.hpp"
#include "core/run/ranks.hpp"
#include "core/scene/scene_toml.hpp"
#include "drivers/commands.hpp"

namespace {

using namespace shaker;

/// Flags common to every run command; each maps onto one scene field (--set key=value).
struct CommonFlags {
  std::vector<std::string> sets;
  std::string out;
  bool overwrite = false, quiet = false, json = false;
  std::optional<std::int64_t> seed;
  std::optional<int> threads, domains;
  std::optional<std::string> engine;
  std::optional<double> amplitude, quench_to, equilibrate, time, restitution, density,
      sample_interval, stiffness, dt, steps_per_contact, max_overlap;
  std::optional<std::int64_t> n;
  std::optional<int> realizations;
  int first_realization = 0;
  std::string core_check = "load";

  void add_to(CLI::App& app) {
    app.add_option("--set", sets, "Override any scene field: key=value (e.g. driving.omega=40)");
    app.add_option("--out,-o", out, "Output HDF5 file (run.output)");
    app.add_flag("--overwrite", overwrite, "Replace an existing output file");
    app.add_flag("--quiet,-q", quiet, "No progress line");
    app.add_flag("--json", json, "Print a JSON summary on stdout at the end");
    app.add_option("--seed", seed, "Random seed (run.seed)");
    app.add_option("--threads", threads, "Threads (run.threads)");
    app.add_option("--domains", domains, "Event-driven domains (strips of cells)");
    app.add_option("--engine", engine, "event-driven | soft (run.engine)");
    app.add_option("--amplitude", amplitude, "Plate amplitude A_I in sigma (driving.amplitude)");
    app.add_option("--quench-to", quench_to, "Amplitude A_F from t = 0 (driving.quench_to)");
    app.add_option("--equilibrate", equilibrate, "Equilibration time (protocol.equilibrate)");
    app.add_option("--time", time, "Production time (protocol.time)");
    app.add_option("--sample-interval", sample_interval, "Time-series bin (protocol.sample_interval)");
    app.add_option("--realizations", realizations, "Independent realizations (protocol.realizations)");
    app.add_option("--first-realization", first_realization,
                   "Stream of the first realization (more realizations later, for shaker merge)");
    app.add_option("--core-check", core_check,
                   "How a single system's engine threads are capped: load (at the cores other "
                   "work leaves idle, and the affinity mask and cgroup quota), limits (those two "
                   "only) or off")
        ->check(CLI::IsMember({"load", "limits", "off"}))
        ->capture_default_str();
    app.add_option("--restitution", restitution, "Restitution for pair, plate and wall contacts");
    app.add_option("--density", density, "Area density N/(Lx Ly) (particles.density)");
    app.add_option("--N", n, "Number of spheres (particles.N)");
    app.add_option("--stiffness", stiffness, "Soft-sphere spring constant (soft.stiffness)");
    app.add_option("--dt", dt, "Soft-sphere time step (soft.dt)");
    app.add_option("--steps-per-contact", steps_per_contact, "Soft-sphere steps per contact time");
    app.add_option("--max-overlap", max_overlap, "Soft-sphere target max overlap (soft.max_overlap)");
  }
  void append_sets(std::vector<std::string>& o) const {
    auto num = [&](const char* key, const auto& v) {
      if (v) o.push_back(std::string(key) + "=" + CLI::detail::to_string(*v));
    };
    num("run.seed", seed);
    num("run.threads", threads);
    num("driving.amplitude", amplitude);
    num("driving.quench_to", quench_to);
    num("protocol.equilibrate", equilibrate);
    num("protocol.time", time);
    num("protocol.sample_interval", sample_interval);
    num("protocol.realizations", realizations);
    num("particles.density", density);
    num("particles.N", n);
    num("soft.stiffness", stiffness);
    num("soft.dt", dt);
    num("soft.steps_per_contact", steps_per_contact);
    num("soft.max_overlap", max_overlap);
    if (restitution)
      for (const char* k : {"restitution.pair", "restitution.plate", "restitution.wall"})
        o.push_back(std::string(k) + "=" + CLI::detail::to_string(*restitution));
    if (engine) o.push_back("run.engine=\"" + *engine + "\"");
    if (!out.empty()) o.push_back("run.output=\"" + out + "\"");
    o.insert(o.end(), sets.begin(), sets.end());
  }
};

int execute(const Scene& scene, const CommonFlags& f) {
  RunOptions opt;
  opt.overwrite = f.overwrite;
  opt.progress = !f.quiet && isatty(STDERR_FILENO);
  opt.verbose = !f.quiet && !f.json;
  if (f.domains) opt.domains = *f.domains;
  opt.first_realization = f.first_realization;
  opt.warnings = !f.quiet;
  opt.core_check = f.core_check == "off"      ? CoreCheck::off
                   : f.core_check == "limits" ? CoreCheck::limits
                                              : CoreCheck::load;
  const nlohmann::json summary = run_scene(scene, opt);
  if (!ranks::root()) return 0;  // rank 0 reports for the whole MPI job
  if (f.json) {
    std::cout << summary.dump(2) << std::endl;
  } else if (!f.quiet) {
    std::fprintf(stderr, "shaker: wrote %s: %s %s, N = %zu, %.3g events/s, T = %.6g\n",
                 scene.output.c_str(), to_string(scene.engine), to_string(scene.geometry),
                 scene.N, summary["events_per_second"].get<double>(),
                 summary["temperature"]["mean"].is_number()
                     ? summary["temperature"]["mean"].get<double>() : 0.0);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // In an MPI job (mpirun -np R shaker run|bulk|slit|study ...) the ranks share the
  // realizations and rank 0 writes the output and reports (docs/cluster.md).
  std::unique_ptr<ranks::Session> mpi;
  try {
    mpi = std::make_unique<ranks::Session>(&argc, &argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "shaker: error: %s\n", e.what());
    return 1;
  }
  const bool root = ranks::root();
  CLI::App app{"shaker: event-driven and soft-sphere simulations of vibrated quasi-2D granular layers"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "shaker 0.1.0");

  CommonFlags run_flags, bulk_flags, slit_flags;
  std::string scene_path;
  CLI::App* run = app.add_subcommand("run", "Run a scene file (TOML), or repeat a run from its HDF5 output");
  run->add_option("scene", scene_path, "Scene TOML file or a shaker .h5 output")->required();
  run_flags.add_to(*run);

  double L = 100.0, Lx = 20.0, Ly = 400.0;
  CLI::App* bulk = app.add_subcommand("bulk", "Bulk box, periodic in x and y");
  bulk->add_option("--L", L, "Box side (geometry.L)")->capture_default_str();
  bulk_flags.add_to(*bulk);
  CLI::App* slit = app.add_subcommand("slit", "Slit: side walls in x, periodic in y");
  slit->add_option("--Lx", Lx, "Wall separation (geometry.Lx)")->capture_default_str();
  slit->add_option("--Ly", Ly, "Periodic length (geometry.Ly)")->capture_default_str();
  slit_flags.add_to(*slit);

  shaker::register_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (!root) return e.get_exit_code();
    return app.exit(e);
  }

  try {
    if (run->parsed()) {
      std::vector<std::string> sets;
      run_flags.append_sets(sets);
      Scene scene;
      if (scene_path.size() > 3 && scene_path.substr(scene_path.size() - 3) == ".h5") {
        // The scene stored in /parameters reproduces the run.
        shaker::io::H5mdReader in(scene_path);
        scene = parse_scene(in.read_string("/parameters/scene_toml"), scene_path + ":/parameters", sets);
      } else {
        scene = load_scene_file(scene_path, sets);
      }
      return execute(scene, run_flags);
    }
    if (bulk->parsed() || slit->parsed()) {
      const bool is_bulk = bulk->parsed();
      CommonFlags& f = is_bulk ? bulk_flags : slit_flags;
      std::vector<std::string> sets;
      std::string base;
      if (is_bulk) {
        base = "[geometry]\nkind = \"bulk\"\nL = " + CLI::detail::to_string(L) + "\n[run]\nname = \"bulk\"\n";
      } else {
        base = "[geometry]\nkind = \"slit\"\nLx = " + CLI::detail::to_string(Lx) +
               "\nLy = " + CLI::detail::to_string(Ly) + "\n[run]\nname = \"slit\"\n";
      }
      f.append_sets(sets);
      const Scene scene = parse_scene(base, is_bulk ? "shaker bulk" : "shaker slit", sets);
      return execute(scene, f);
    }
    return shaker::run_commands(app);
  } catch (const SceneError& e) {
    // Every rank fails alike (same input, or rank 0's outcome shared); rank 0 says why.
    if (root) std::fprintf(stderr, "shaker: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    if (root) std::fprintf(stderr, "shaker: error: %s\n", e.what());
    return 1;
  }
}
