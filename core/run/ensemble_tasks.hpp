#pragma once
/// \file
/// The tasks of an ensemble (realizations, or the chains of branched realizations), spread
/// over the threads of this process and over the ranks of an MPI job, and their results
/// combined in stream order (docs/cluster.md).
///
/// Task t runs on rank t mod R (R ranks; task 0, which writes the snapshots, on rank 0), on
/// one of that rank's threads. Every realization's result is combined on rank 0 in index
/// order k = 0, 1, 2, ... whichever rank and thread computed it and whenever it finished, so
/// the sums, and the output file, are bit-identical to a one-process run's. Results stream
/// to rank 0 as they finish (one message each: a realization's h(r, t) sums can be MBs and
/// ensembles have thousands); rank 0 keeps only those that arrive before their predecessors.

#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "core/ensemble/ensemble_data.hpp"
#include "core/io/byte_stream.hpp"

namespace shaker {

/// One realization's contribution and the engine figures of the realization that ran it.
struct RealizationResult {
  ensemble::EnsembleData data;  ///< this realization's observer sums and run-record rows
  int threads = 1, domains = 1;
  std::vector<std::pair<std::string, double>> extra;
  /// Realization 0 of a run with checkpoints: the frames it wrote (core/run/checkpoint.hpp);
  /// stays in this process.
  std::vector<char> stored_frames;
};

/// Bytes of (k, result) for an MPI message, and back (exact).
std::vector<char> pack_result(int k, const RealizationResult& r);
std::pair<int, RealizationResult> unpack_result(std::span<const char> bytes);

/// Combines realizations in index order as they finish (thread-count independent sums)
/// without holding more than the out-of-order ones. Thread-safe.
class OrderedCombiner {
 public:
  void submit(int k, RealizationResult&& r);
  /// Realizations combined so far (all of 0 .. combined() - 1).
  int combined() const;
  ensemble::EnsembleData& data() { return data_; }
  int threads() const { return threads_; }
  int domains() const { return domains_; }
  const std::vector<std::pair<std::string, double>>& extra() const { return extra_; }
  /// Whether realization k has been submitted (combined, or waiting for a predecessor).
  bool has(int k) const;
  /// Checkpoints: the combined prefix, the realizations waiting for a predecessor and the
  /// engine figures, bit for bit; restore() into an empty combiner continues it exactly.
  void save(io::ByteSink& out) const;
  void restore(io::ByteSource& in);

 private:
  mutable std::mutex mutex_;
  std::map<int, ensemble::EnsembleData> pending_;
  ensemble::EnsembleData data_;
  int next_ = 0;
  int threads_ = 1, domains_ = 1;
  std::vector<std::pair<std::string, double>> extra_;
};

/// Hands one realization's result (index k) on.
using EmitResult = std::function<void(int k, RealizationResult&&)>;

/// Which of `tasks` tasks this rank runs (t mod size == rank): assign_tasks for one run of
/// equal tasks.
std::vector<int> tasks_of_rank(int tasks, int rank, int size);

/// One task of one of several runs.
struct TaskRef {
  int run = 0, task = 0;
  bool operator==(const TaskRef&) const = default;
};
/// The ranks of the tasks of several runs run together (a study's runs in an MPI job):
/// `costs[i][t]` is the estimated cost of task t of run i. Task 0 of every run goes to rank 0
/// (it writes the run's frames), every other task in order to the rank with the least cost so
/// far (the lowest such rank), so that one run of equal tasks goes round robin, t mod size.
/// task_ranks gives every task's rank, assign_tasks this rank's tasks in run and task order.
std::vector<std::vector<int>> task_ranks(const std::vector<std::vector<double>>& costs, int size);
std::vector<TaskRef> assign_tasks(const std::vector<std::vector<double>>& costs, int rank, int size);

/// Runs this rank's tasks (run_task(run, t, emit) emits the realizations of task t of run
/// `run`) on `threads` threads; the `realizations[i]` results of run i from all ranks end in
/// `*combiners[i]` on rank 0 (on other ranks they stay empty). A task that throws: in a
/// one-process run the first exception is rethrown once every task has ended; in an MPI job
/// the failing rank prints it and ends the job (ranks::abort_job), since the other ranks
/// cannot finish the ensemble without it. `at_stop` (may be empty): in an MPI job, what rank 0
/// does when a stop signal came (write the checkpoints and end the job: the other ranks go on
/// until then, core/run/checkpoint.hpp).
void run_ensemble_tasks(const std::vector<TaskRef>& mine, const std::vector<int>& realizations,
                        int threads,
                        const std::function<void(int run, int task, const EmitResult& emit)>& run_task,
                        const std::vector<OrderedCombiner*>& combiners,
                        const std::function<void()>& at_stop = {});

}  // namespace shaker
