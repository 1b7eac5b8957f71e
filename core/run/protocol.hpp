#pragma once
/// \file
/// The pipeline of one run: scene -> engine(s) -> measurements -> HDF5 + JSON summary.
/// Equilibration at A_I for t in [-equilibrate, 0), the quench at t = 0, production on
/// [0, time] in bins of width sample_interval (docs/model.md "Protocols").

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"

namespace shaker {

/// Event calendar of the serial event-driven engine: the production calendar queue, the 4-ary
/// heap it replaced, or the linear-scan reference (all give the identical event sequence).
enum class QueueKind { calendar, heap, reference };

struct RunOptions {
  bool overwrite = false;
  bool progress = false;          ///< progress line on stderr
  QueueKind queue = QueueKind::calendar;
  int domains = 1;                ///< event-driven strips (serial engine: any count, same result)
  double initial_temperature = 1.0;
  bool verbose = false;           ///< say on stderr how the threads are used
  /// Stream of the first realization: realization k of this run uses stream
  /// first_realization + k of scene.seed, so runs with disjoint stream ranges can be merged
  /// into one ensemble (`shaker merge`) that equals a single run over all of them.
  int first_realization = 0;
};

/// How a run uses its threads (issue: parallel engine, "Choosing"): an ensemble runs one
/// realization per thread; a single large system gives all threads to the engine.
struct Parallelism {
  std::string mode = "serial";  ///< "serial", "realizations" or "engine"
  int realization_threads = 1;
  int engine_threads = 1;
  std::string note;             ///< why, when the choice differs from what was asked
  std::string describe() const;
};
Parallelism choose_parallelism(const Scene& scene);

/// The engine the scene asks for, started from `initial` with plate phase `phase`.
std::unique_ptr<Engine> make_engine(const Scene& scene, const ParticleSnapshot& initial,
                                    double phase, const RunOptions& options);

/// Runs all realizations of the scene, writes scene.output (H5MD), returns the summary.
/// Throws SceneError for bad input before anything is written, std::runtime_error when the
/// overlap validator fails (the output is still written, with the failure recorded).
nlohmann::json run_scene(const Scene& scene, const RunOptions& options);

}  // namespace shaker
