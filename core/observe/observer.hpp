#pragma once
/// \file
/// The measurements of one run (docs/model.md "Measurements"), one observer per file in
/// core/observe/. The protocol runner (core/run/protocol.cpp) drives each observer through one
/// realization, then the ensemble is reduced through EnsembleData:
///
///   snapshot_times(), tally_times()    production times the observer needs (the runner stops
///                                      the engine at the union of all of them)
///   collisional_stress()               a deposit the engine adds every pair and wall collision
///                                      of the production to (null: none; the stress profile)
///   on_tally(t0, t1, tally)            collision sums of (t0, t1]: consecutive stops
///   on_snapshot(snapshot)              particle state at each of its snapshot_times(), in order
///   save(data)                         this realization's sums and per-realization rows
///   write(data, K, writer, summary)    ensemble results from the combined data of K
///                                      realizations (also what `shaker merge` calls)
///
/// An observer instance belongs to one realization and one thread. Everything an observer
/// computes depends only on the scene and the realization's stream, and the runner combines
/// realizations in stream order, so results do not depend on the thread count. FFTW planning
/// is not re-entrant: the estimators in core/analysis serialise their planner calls
/// (detail::fftw_planner_mutex) and run their transforms concurrently. Observers make their
/// workspaces and buffers at the first snapshot: write() constructs observers only to read
/// the ensemble record, and must cost nothing.

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/engine/engine.hpp"
#include "core/ensemble/ensemble_data.hpp"
#include "core/io/byte_stream.hpp"
#include "core/scene/scene.hpp"

namespace shaker::io {
class H5mdWriter;
}

namespace shaker::observe {

/// What an observer knows about its realization.
struct RealizationInfo {
  std::uint64_t seed = 0;    ///< run.seed
  std::uint64_t stream = 0;  ///< realization stream k
  double phase = 0.0;        ///< plate phase phi
};

class Observer {
 public:
  virtual ~Observer() = default;
  virtual std::string name() const = 0;
  /// Ascending production times (tau0, in [0, protocol.time]) of on_snapshot calls.
  virtual std::vector<double> snapshot_times() const { return {}; }
  /// Ascending production times that must be tally boundaries.
  virtual std::vector<double> tally_times() const { return {}; }
  virtual void begin(const RealizationInfo&) {}
  /// The deposit (core/engine/collisional_stress.hpp) the runner attaches to the engine for
  /// the production phase, asked once after begin(); when on_tally runs, it holds the
  /// collisions of that tally interval (on top of what the observer left in it).
  virtual CollisionalStressBins* collisional_stress() { return nullptr; }
  virtual void on_tally(double /*t_begin*/, double /*t_end*/, const Tally&) {}
  virtual void on_snapshot(const ParticleSnapshot&) {}
  /// Per-particle fields (name, unit, values) to store with a written snapshot of
  /// protocol.snapshots (realization 0 only); `snap` was already passed to on_snapshot.
  virtual std::vector<std::pair<std::string, std::pair<std::string, std::vector<double>>>>
  particle_fields(const ParticleSnapshot& /*snap*/) {
    return {};
  }
  virtual void save(ensemble::EnsembleData& out) const = 0;
  /// Checkpoints (core/run/checkpoint.hpp): everything this observer has accumulated of its
  /// realization so far, bit for bit, so that a resumed realization continues its sums
  /// exactly (restore_progress on a fresh observer after begin()). false: this observer
  /// cannot; its realization then restarts from the beginning on resume.
  virtual bool save_progress(io::ByteSink& /*out*/) const { return false; }
  virtual void restore_progress(io::ByteSource& /*in*/) {}
  virtual void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
                     nlohmann::json& summary) const = 0;
};

/// Production times of the frames that realization 0 stores (/particles/all): the scene's
/// protocol.snapshots and always the final time protocol.time, ascending and distinct.
std::vector<double> stored_frames(const Scene& scene);

/// Every observer the scene switches on, in a fixed order (the one registration table).
std::vector<std::unique_ptr<Observer>> make_observers(const Scene& scene);

/// Ensemble results of a run or a merge: writes /ensemble (the raw record), every observer's
/// results and the run record (/ensemble/realizations: seed, stream, phase, tallies) into
/// `writer`; returns the summary keys that depend only on the data (means, errors, events).
nlohmann::json write_ensemble_results(const Scene& scene, const ensemble::EnsembleData& data,
                                      io::H5mdWriter& writer);

/// Number of realizations recorded in `data` (rows of realizations/stream).
int realizations_in(const ensemble::EnsembleData& data);

/// Mean and standard error of independent samples (stderr 0 for one sample).
struct SampleMean {
  double mean = 0.0, error = 0.0;
  std::size_t n = 0;
};
SampleMean sample_mean(const std::vector<double>& v);

/// JSON number, or null when not finite.
nlohmann::json json_number(double x);

}  // namespace shaker::observe
