/// shaker: command-line driver. Subcommands only wire scene -> run -> output together; all
/// physics lives in core/.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <unistd.h>

#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/run/input_checks.hpp"
#include "core/run/protocol.hpp"
#include "core/run/ranks.hpp"
#include "core/run/stop_signal.hpp"
#include "core/scene/scene_schema.hpp"
#include "core/scene/scene_toml.hpp"
#include "drivers/commands.hpp"

namespace {

using namespace shaker;

/// " [default: X]" of a scene key, from the scene schema.
std::string dflt(const char* key) {
  const SceneKey* k = find_scene_key(key);
  return k ? std::string(" [default: ") + k->default_text + "]" : std::string();
}

/// Flags common to every run command; each maps onto one scene field (--set key=value).
struct CommonFlags {
  std::vector<std::string> sets;
  std::string out;
  bool overwrite = false, quiet = false, json = false;
  std::optional<std::int64_t> seed;
  // 64-bit, so that the scene's range checks see the value as given (4294967298 is refused,
  // not cut to 2).
  std::optional<std::int64_t> threads;
  std::optional<std::string> domains;  ///< "N" (strips of the serial engine) or "AxB" (tiles)
  std::optional<std::string> engine;
  std::optional<double> amplitude, quench_to, equilibrate, time, restitution, density,
      sample_interval, stiffness, dt, steps_per_contact, max_overlap, snapshot_every;
  std::optional<std::int64_t> n;
  std::optional<std::int64_t> realizations;
  std::vector<double> snapshots;
  std::int64_t first_realization = 0;
  std::string core_check = "load";

  void add_to(CLI::App& app) {
    app.add_option("--set", sets,
                   "Override any scene field: key=value (e.g. driving.omega=40); every key: "
                   "docs/scenes.md or `shaker scene-reference`");
    app.add_option("--out,-o", out, "Output HDF5 file (run.output)" + dflt("run.output"));
    app.add_flag("--overwrite", overwrite, "Replace an existing output file");
    app.add_flag("--quiet,-q", quiet, "No progress line");
    app.add_flag("--json", json, "Print a JSON summary on stdout at the end");
    app.add_option("--seed", seed, "Random seed (run.seed)" + dflt("run.seed"));
    app.add_option("--threads", threads, "Threads (run.threads)" + dflt("run.threads"));
    app.add_option("--domains", domains,
                   "Event-driven domains: N strips of cells (the serial engine's calendars), or "
                   "AxB: the parallel engine's grid of A x B tiles (with --threads >= 2; "
                   "default: the scaling model's grid for the threads) [default: 1]");
    app.add_option("--engine", engine, "event-driven | soft (run.engine)" + dflt("run.engine"));
    app.add_option("--amplitude", amplitude,
                   "Plate amplitude A_I in sigma (driving.amplitude; A1 = 0.002, A2 = 0.005, "
                   "A3 = 0.05)" + dflt("driving.amplitude"));
    app.add_option("--quench-to", quench_to,
                   "Amplitude A_F from t = 0 (driving.quench_to) [default: no quench]");
    app.add_option("--equilibrate", equilibrate,
                   "Equilibration time in tau0 (protocol.equilibrate)" + dflt("protocol.equilibrate"));
    app.add_option("--time", time, "Production time in tau0 (protocol.time)" + dflt("protocol.time"));
    app.add_option("--sample-interval", sample_interval,
                   "Time-series bin in tau0 (protocol.sample_interval)" +
                       dflt("protocol.sample_interval"));
    app.add_option("--snapshots", snapshots,
                   "Store frames (positions, velocities, per-particle fields) at these "
                   "production times, comma-separated (protocol.snapshots); the final frame is "
                   "always stored")
        ->delimiter(',');
    app.add_option("--snapshot-every", snapshot_every,
                   "Store a frame every DT tau0 of production (DT, 2 DT, ... up to the end)")
        ->check(CLI::PositiveNumber);
    app.add_option("--realizations", realizations,
                   "Independent realizations (protocol.realizations)" + dflt("protocol.realizations"));
    app.add_option("--first-realization", first_realization,
                   "Stream of the first realization (more realizations later, for shaker merge)")
        ->capture_default_str();
    app.add_option("--core-check", core_check,
                   "How a single system's engine threads are capped: load (at the cores other "
                   "work leaves idle, and the affinity mask and cgroup quota), limits (those two "
                   "only) or off")
        ->check(CLI::IsMember({"load", "limits", "off"}))
        ->capture_default_str();
    app.add_option("--restitution", restitution,
                   "Restitution for pair, plate and wall contacts" + dflt("restitution.pair"));
    app.add_option("--density", density,
                   "Area density N/(Lx Ly) in sigma^-2 (particles.density)" + dflt("particles.density"));
    app.add_option("--N", n, "Number of spheres (particles.N) [default: density x area]");
    app.add_option("--stiffness", stiffness,
                   "Soft-sphere spring constant (soft.stiffness)" + dflt("soft.stiffness"));
    app.add_option("--dt", dt, "Soft-sphere time step (soft.dt)" + dflt("soft.dt"));
    app.add_option("--steps-per-contact", steps_per_contact,
                   "Soft-sphere steps per contact time" + dflt("soft.steps_per_contact"));
    app.add_option("--max-overlap", max_overlap,
                   "Soft-sphere target max overlap in sigma (soft.max_overlap)" + dflt("soft.max_overlap"));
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
    if (!snapshots.empty()) o.push_back("protocol.snapshots=" + toml_array(snapshots));
    o.insert(o.end(), sets.begin(), sets.end());
  }
  static std::string toml_array(const std::vector<double>& v) {
    std::string a = "[";
    for (std::size_t i = 0; i < v.size(); ++i) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.17g", v[i]);
      a += (i ? ", " : "") + std::string(buf);
    }
    return a + "]";
  }
  /// --snapshot-every DT: the frames DT, 2 DT, ... up to protocol.time, with the scene's own
  /// snapshots; the scene is parsed again with them.
  Scene with_frames(const Scene& scene, const std::string& text, const std::string& source,
                    std::vector<std::string> sets_so_far) const {
    if (!snapshot_every) return scene;
    std::vector<double> t = scene.protocol.snapshots;
    const double T = scene.protocol.time, dt = *snapshot_every;
    const auto n = static_cast<long long>(std::floor(T / dt + 1e-9));
    if (n > 1000000)
      throw SceneError("--snapshot-every " + CLI::detail::to_string(dt) + " asks for " +
                       std::to_string(n) + " frames: allowed at most 1e6 (raise DT)");
    for (long long k = 1; k <= n; ++k) t.push_back(std::min(T, static_cast<double>(k) * dt));
    sets_so_far.push_back("protocol.snapshots=" + toml_array(t));
    return parse_scene(text, source, sets_so_far);
  }
};

/// "did you mean" for a mistyped flag of `sub`: the nearest of its long option names.
std::string flag_hint(const CLI::App* sub, const std::vector<std::string>& extras) {
  if (sub == nullptr || extras.empty()) return {};
  std::vector<std::string> names;
  for (const CLI::Option* o : sub->get_options())
    for (const auto& l : o->get_lnames()) names.push_back("--" + l);
  for (const CLI::App* s : sub->get_subcommands({})) names.push_back(s->get_name());
  for (const auto& e : extras) {
    const std::string word = e.substr(0, e.find('='));
    if (auto n = nearest_word(word, names)) return "shaker: unknown argument '" + word + "'; did you mean '" + *n + "'?";
  }
  return {};
}

/// `--domains N` (strips of the serial engine, [1, 4096]) or `--domains AxB` (the parallel
/// engine's tile grid, A and B in [1, 64]); anything else is refused naming the forms.
void parse_domains(const std::string& text, std::int64_t& domains, std::int64_t& tiles_x,
                   std::int64_t& tiles_y) {
  const auto refuse = [&](const std::string& why) {
    throw SceneError("--domains = '" + text + "' " + why +
                     ": allowed N in [1, 4096] (strips) or AxB with A, B in [1, 64] (tiles)");
  };
  auto whole = [&](const std::string& s, std::int64_t& v) {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
      refuse("is not of that form");
    v = std::stoll(s);
  };
  const auto x = text.find_first_of("xX");
  if (x == std::string::npos) {
    whole(text, domains);
    if (domains < 1 || domains > 4096) refuse("is out of range");
    return;
  }
  whole(text.substr(0, x), tiles_x);
  whole(text.substr(x + 1), tiles_y);
  if (tiles_x < 1 || tiles_x > 64 || tiles_y < 1 || tiles_y > 64) refuse("is out of range");
}

int execute(const Scene& scene, const CommonFlags& f) {
  RunOptions opt;
  opt.overwrite = f.overwrite;
  opt.progress = !f.quiet && isatty(STDERR_FILENO);
  opt.verbose = !f.quiet && !f.json;
  // Range checks (core/run/input_checks.hpp) before the values are narrowed to int.
  std::int64_t domains = 1, tiles_x = 0, tiles_y = 0;
  if (f.domains) parse_domains(*f.domains, domains, tiles_x, tiles_y);
  if (f.first_realization < 0 || f.first_realization > std::numeric_limits<int>::max())
    (void)check_run_input(scene, f.first_realization, 1, 1);  // throws, naming the range
  opt.domains = static_cast<int>(domains);
  opt.tiles_x = static_cast<int>(tiles_x);
  opt.tiles_y = static_cast<int>(tiles_y);
  opt.first_realization = static_cast<int>(f.first_realization);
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

/// What became of a partial output when a run failed after opening it.
std::string discarded_note() {
  const std::string d = io::H5mdWriter::take_discarded();
  return d.empty() ? std::string() : " (the partial output '" + d + "' was removed; no earlier output was touched)";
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
  // SIGTERM / SIGINT: a checkpoint at the next safe point, then exit status 3 (a second
  // signal: at once).
  stop_signal::install();
  CLI::App app{"shaker: event-driven and soft-sphere simulations of vibrated quasi-2D granular layers"};
  app.require_subcommand(1);
  app.footer("Exit status: 0 done, 1 failure, 2 bad input, 3 stopped by SIGTERM/SIGINT after "
             "writing a checkpoint (continue with `shaker resume NAME.h5.ckpt`; docs/cluster.md, "
             "\"Checkpoints\"), 128 + signal after a second signal.");
  app.set_version_flag("--version", "shaker 0.1.0");

  CommonFlags run_flags, bulk_flags, slit_flags;
  std::string scene_path;
  CLI::App* run = app.add_subcommand("run", "Run a scene file (TOML), or repeat a run from its HDF5 output");
  run->add_option("scene", scene_path, "Scene TOML file or a shaker .h5 output")->required();
  run_flags.add_to(*run);

  double L = 100.0, Lx = 20.0, Ly = 400.0;
  CLI::App* bulk = app.add_subcommand("bulk", "Bulk box, periodic in x and y");
  bulk->add_option("--L", L, "Box side in sigma (geometry.L)")->capture_default_str();
  bulk_flags.add_to(*bulk);
  CLI::App* slit = app.add_subcommand("slit", "Slit: side walls in x, periodic in y");
  slit->add_option("--Lx", Lx, "Wall separation in sigma (geometry.Lx)")->capture_default_str();
  slit->add_option("--Ly", Ly, "Periodic length in sigma (geometry.Ly)")->capture_default_str();
  slit_flags.add_to(*slit);

  shaker::register_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (!root) return e.get_exit_code();
    const int rc = app.exit(e);
    if (rc == 0) return rc;  // --help, --version: nothing was mistyped
    // A mistyped flag or subcommand: name the nearest one.
    const CLI::App* sub = nullptr;
    for (const CLI::App* s : app.get_subcommands()) sub = s;
    std::vector<std::string> extras = sub ? sub->remaining() : app.remaining();
    if (extras.empty() && argc > 1 && !sub) extras = {argv[1]};
    const std::string hint = flag_hint(sub ? sub : &app, extras);
    if (!hint.empty()) std::fprintf(stderr, "%s\n", hint.c_str());
    return rc;
  }

  try {
    if (run->parsed()) {
      std::vector<std::string> sets;
      run_flags.append_sets(sets);
      std::string text, source;
      if (scene_path.size() > 3 && scene_path.substr(scene_path.size() - 3) == ".h5") {
        // The scene stored in /parameters reproduces the run.
        shaker::io::H5mdReader in(scene_path);
        text = in.read_string("/parameters/scene_toml");
        source = scene_path + ":/parameters";
      } else {
        text = read_scene_file(scene_path);  // refuses a directory, an empty file
        source = scene_path;
      }
      const Scene scene = run_flags.with_frames(parse_scene(text, source, sets), text, source, sets);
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
      const std::string source = is_bulk ? "shaker bulk" : "shaker slit";
      const Scene scene = f.with_frames(parse_scene(base, source, sets), base, source, sets);
      return execute(scene, f);
    }
    return shaker::run_commands(app);
  } catch (const RunStopped& e) {
    // A signal stopped the run at a safe point, after its checkpoint (docs/cluster.md).
    if (root) std::fprintf(stderr, "shaker: %s\n", e.what());
    return stop_signal::stopped_exit_code;
  } catch (const SceneError& e) {
    // Every rank fails alike (same input, or rank 0's outcome shared); rank 0 says why.
    if (root) std::fprintf(stderr, "shaker: error: %s%s\n", e.what(), discarded_note().c_str());
    return 2;
  } catch (const std::exception& e) {
    if (root) std::fprintf(stderr, "shaker: error: %s%s\n", e.what(), discarded_note().c_str());
    return 1;
  }
}
