#pragma once
/// \file
/// The pipeline of one run: scene -> engine(s) -> measurements -> HDF5 + JSON summary.
/// Equilibration at A_I for t in [-equilibrate, 0), the quench at t = 0, production on
/// [0, time] in bins of width sample_interval (docs/model.md "Protocols").

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"

namespace shaker {

/// Event calendar of the serial event-driven engine: the production calendar queue, the 4-ary
/// heap it replaced, or the linear-scan reference (all give the identical event sequence).
enum class QueueKind { calendar, heap, reference };

/// What decides how many of run.threads a single system's engine gets (docs/parallel.md,
/// "Shared cores"): `limits` caps them at the cores this process may use (affinity mask,
/// cgroup quota); `load` also at the cores other work leaves idle, measured for 0.2 s at the
/// start (the command line's default); `off` takes run.threads as it is (benchmarks).
enum class CoreCheck { off, limits, load };

struct RunCheckpoint;

struct RunOptions {
  bool overwrite = false;
  bool progress = false;          ///< progress line on stderr
  QueueKind queue = QueueKind::calendar;
  int domains = 1;                ///< event-driven strips (serial engine: any count, same result)
  /// The parallel engine's tile grid (`--domains AxB`: A columns x B rows of tiles, results
  /// depend on the grid only); 0 x 0 = the grid the scaling model prefers for the threads.
  int tiles_x = 0, tiles_y = 0;
  double initial_temperature = 1.0;
  bool verbose = false;           ///< say on stderr how the threads are used
  /// Stream of the first realization: realization k of this run uses stream
  /// first_realization + k of scene.seed, so runs with disjoint stream ranges can be merged
  /// into one ensemble (`shaker merge`) that equals a single run over all of them.
  int first_realization = 0;
  CoreCheck core_check = CoreCheck::limits;
  /// Say on stderr when the threads are used otherwise than asked, and when the parallel
  /// efficiency of the run falls below 0.5 (rank 0 only).
  bool warnings = false;
  /// Continue the run this checkpoint records (`shaker resume`, core/run/checkpoint.hpp):
  /// finished realizations are taken from it, realizations in progress continue from their
  /// saved state.
  std::shared_ptr<const RunCheckpoint> resume;
};

/// How a run uses its threads (issue: parallel engine, "Choosing"): an ensemble runs one
/// realization per thread; a single large system gives all threads to the engine.
struct Parallelism {
  std::string mode = "serial";  ///< "serial", "realizations", "engine" or "idle" (an MPI rank
                                ///< without a task)
  int realization_threads = 1;
  int engine_threads = 1;
  std::string note;             ///< why, when the choice differs from what was asked
  std::string describe() const;
};
/// Where the run happens: this process's rank in an MPI job and the cores it may use.
struct ParallelContext {
  int ranks = 1, rank = 0;
  double cores = 0;        ///< cores this process may use (CoreLimit); 0: as many as threads
  std::string limit_text;  ///< what limits them, for the note ("1 core (affinity mask)")
  double idle = -1;        ///< of those, idle ones measured at the start; < 0: not measured
  /// Tasks this rank runs when several runs share its threads (run_scenes); < 0: one run,
  /// its own tasks round robin over the ranks.
  int local_tasks = -1;
};
/// Independent realizations, or the chains of branched ones: the tasks spread over threads
/// and ranks (task t on rank t mod ranks).
int ensemble_tasks(const Scene& scene);
/// Several tasks run one per thread, each on one engine thread, on every rank alike (so the
/// output never depends on the thread or rank count), capped at the cores this process may
/// use; a single system gives the engine its threads unless they exceed those cores or, when
/// measured, the idle ones: then fewer (the serial engine for one), and `note` says why.
Parallelism choose_parallelism(const Scene& scene, const ParallelContext& context = {});

/// The stderr warning of a run whose threads were busy less than half the time
/// (`efficiency` = parallel_efficiency; < 0: not measured), from `summary`'s engine times when
/// it ran the parallel engine; empty when efficiency >= 0.5 or the simulation took less than
/// 10 s (then start-up and the spread of a few tasks' ends dominate).
std::string efficiency_warning(double efficiency, double simulation_seconds, int threads,
                               const nlohmann::json& summary);

/// The engine the scene asks for, started from `initial` with plate phase `phase`.
std::unique_ptr<Engine> make_engine(const Scene& scene, const ParticleSnapshot& initial,
                                    double phase, const RunOptions& options);

/// Runs all realizations of the scene, writes scene.output (H5MD), returns the summary.
/// Throws SceneError for bad input before anything is written, std::runtime_error when the
/// overlap validator fails (the output is still written, with the failure recorded).
nlohmann::json run_scene(const Scene& scene, const RunOptions& options);
/// Runs several scenes together (a study's runs in an MPI job, docs/cluster.md): all their
/// tasks are spread over the ranks at once by estimated cost (task 0 of each on rank 0) and
/// share each rank's threads, one task per thread; each output is the file run_scene writes
/// (bit-identical: realization k uses stream k whatever ran it). Returns the summaries in
/// the scenes' order (rank 0; elsewhere a rank's note each).
std::vector<nlohmann::json> run_scenes(const std::vector<Scene>& scenes, const RunOptions& options);

}  // namespace shaker
