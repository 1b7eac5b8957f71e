#pragma once
/// \file
/// Exact checkpoint and resume of a run (docs/cluster.md "Checkpoints").
///
/// Exact by construction: at every protocol time k * run.checkpoint_every each realization
/// rebuilds its engine from the engine's own state there (restarted_engine.hpp), whether or
/// not a checkpoint is written at that time. A resumed realization rebuilds its engine from the
/// same state at the same time, so it follows the same events, bit for bit, as the
/// uninterrupted run. The checkpoint holds the scene, the options that shape the output, the
/// finished realizations as the OrderedCombiner holds them (combined prefix and waiting
/// results), and for each realization in progress its state at its latest checkpoint time
/// (RealizationProgress). Finished realizations are never run again; a realization in
/// progress without a saved state (before its first checkpoint time, or with an observer
/// that cannot save its sums) starts again from its stream, which gives the same result.
///
/// The file is NAME.h5.ckpt next to the output, written atomically (NAME.h5.ckpt.tmp, fsync,
/// rename), and removed when the run completes. In an MPI job rank 0 writes it: every rank's
/// finished realizations reach rank 0 as they finish; realizations in progress on the other
/// ranks start again on resume.

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/engine/engine.hpp"
#include "core/io/byte_stream.hpp"
#include "core/run/ensemble_tasks.hpp"
#include "core/run/protocol.hpp"
#include "core/run/stop_signal.hpp"
#include "core/scene/scene.hpp"

namespace shaker {

/// One realization at its latest checkpoint time: everything that continues it exactly.
struct RealizationProgress {
  enum Stage : std::int32_t { equilibration = 0, production = 1 };
  Stage stage = equilibration;
  double time = 0.0;         ///< protocol time of the checkpoint
  double amplitude = 0.0;    ///< plate amplitude from that time on
  ParticleSnapshot spheres;  ///< every sphere at `time`, with the plate phase below
  double plate_phase = 0.0;  ///< Engine::plate_phase() at `time`
  std::uint64_t seed = 0, stream = 0;
  double phase = 0.0;        ///< the realization's plate phase phi (observers' RealizationInfo)
  std::vector<std::vector<char>> observers;  ///< Observer::save_progress, in observer order
  std::vector<std::uint64_t> cursors;        ///< snapshot times each observer has been fed
  Tally tally;                               ///< production tally so far
  double wall_seconds = 0.0;                 ///< production wall time so far
  std::uint64_t stops = 0;                   ///< production stops so far (output flushes)
  std::uint64_t frames_written = 0;          ///< stored frames written so far
  std::vector<char> frame_log;               ///< realization 0: those frames (FrameLog)
  std::vector<double> branch;                ///< realizations/branch row {chain, j, t_branch}

  std::vector<char> pack() const;
  static RealizationProgress unpack(std::span<const char> bytes);
};

/// The frames realization 0 has written to the output, to write again into the output of a
/// resumed run (the partial output of a stopped run is not kept).
struct StoredFrame {
  ParticleSnapshot snapshot;
  std::vector<std::pair<std::string, std::pair<std::string, std::vector<double>>>> fields;
};
std::vector<char> pack_frames(const std::vector<StoredFrame>& frames);
std::vector<StoredFrame> unpack_frames(std::span<const char> bytes);

/// The contents of a checkpoint file.
struct RunCheckpoint {
  std::string scene_toml;  ///< the scene, canonical TOML (scene_to_toml)
  int first_realization = 0;
  int domains = 1;
  int tiles_x = 0, tiles_y = 0;  ///< the parallel engine's tile grid (RunOptions)
  std::int32_t queue = 0;  ///< QueueKind
  double initial_temperature = 1.0;
  bool overwrite = false;
  std::vector<char> finished;                        ///< OrderedCombiner::save
  std::vector<char> first_frames;                    ///< realization 0 finished: its FrameLog
  std::map<int, std::vector<char>> in_progress;      ///< realization index -> progress
  std::uint64_t realizations_started = 0;  ///< realizations begun from their stream, every session
  std::uint64_t sessions = 1;              ///< processes that ran this run (1 + resumes)
};

/// Where a run's checkpoint goes: next to its output.
std::string checkpoint_path(const Scene& scene);
/// Writes atomically: PATH.tmp, fsync, rename over PATH, fsync of the directory.
void write_checkpoint(const std::string& path, const RunCheckpoint& c);
/// Throws std::runtime_error naming the path if it is missing or not a shaker checkpoint.
RunCheckpoint read_checkpoint(const std::string& path);

/// Continues the run recorded in the checkpoint at `path` (`shaker resume`): the scene and the
/// output-shaping options come from the checkpoint, the rest (progress line, warnings) from
/// `base`. Returns run_scene's summary.
nlohmann::json resume_run(const std::string& path, RunOptions base);

/// A run's checkpoint keeper, shared by its realization threads: holds the latest progress of
/// each realization in progress and writes the checkpoint when it is due (every checkpoint time,
/// or at most every run.checkpoint_wall seconds), at realization ends, and when stopping.
class Checkpointer {
 public:
  /// `restored`: the checkpoint this run continues (null: a fresh run).
  Checkpointer(const Scene& scene, const RunOptions& options, OrderedCombiner& combiner,
               const RunCheckpoint* restored);
  bool enabled() const { return enabled_; }
  /// Protocol times at which engines are rebuilt (0 = none).
  double every() const { return every_; }
  /// The saved progress of realization k from the checkpoint this run continues, if any;
  /// each is handed out once.
  std::optional<RealizationProgress> take_restored(int k);
  /// A realization begins from its stream (counted, so that tests can tell reruns).
  void started();
  /// Realization k reached a checkpoint time; writes the checkpoint if it is due.
  void progress(int k, const RealizationProgress& p);
  /// Realization k is finished and its result submitted to the combiner; `frames` are
  /// realization 0's frames.
  void finished(int k, std::vector<char> frames = {});
  /// Writes the checkpoint now (a stop, or a failure), if checkpoints are on or a stop.
  void write();
  const std::string& path() const { return path_; }
  std::uint64_t realizations_started() const;
  /// Engine rebuilt at a checkpoint time, taking `seconds` (its cost, for the summary).
  void rebuilt(double seconds);
  /// What checkpoints cost this session: {writes, write_seconds, bytes of the latest,
  /// rebuilds, rebuild_seconds}.
  nlohmann::json costs() const;
  std::uint64_t sessions() const { return sessions_; }

 private:
  void write_locked();
  bool enabled_ = false;
  double every_ = 0.0, wall_ = 0.0;
  std::string path_;
  RunCheckpoint base_;  ///< the scene and options
  OrderedCombiner& combiner_;
  mutable std::mutex mutex_;
  std::map<int, std::vector<char>> progress_;
  std::map<int, std::vector<char>> restored_;
  std::vector<char> first_frames_;
  std::uint64_t started_ = 0, sessions_ = 1;
  long long checkpoint_times_ = 0;  ///< progress() calls in this process
  long long realizations_ended_ = 0;  ///< finished() calls in this process
  std::uint64_t writes_ = 0, bytes_ = 0, rebuilds_ = 0;
  double write_seconds_ = 0.0, rebuild_seconds_ = 0.0;
  double last_write_ = 0.0;
};

}  // namespace shaker
