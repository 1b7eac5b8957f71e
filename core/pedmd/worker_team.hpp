#pragma once
/// \file
/// The parallel engine's own threads and barriers: spin briefly, then block.
///
/// A barrier that only spins (as OpenMP runtimes do for up to milliseconds, GOMP_SPINCOUNT)
/// turns a thread that lost its core into a stall of every other thread: the spinner keeps
/// the core that the descheduled thread needs. Measured on 2 cores with other work on them:
/// a two-thread run at 0.18x the serial engine's events/s, 52.7 s of 67 s in the halo
/// exchange (docs/parallel.md, "Shared cores"). Here a waiting thread spins for at most
/// `spin` (default 50 us, well above the few microseconds a barrier costs when both threads
/// run, well below a scheduler time slice) and then sleeps on a futex until the last thread
/// arrives, so a loaded machine gets its core back. The team's workers wait for the next job
/// the same way, so the threads cost nothing between the engine's advance_to calls.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <thread>
#include <vector>

namespace shaker::pedmd {

/// Spin-then-block barrier for a fixed number of threads (reusable, generation counted).
class Barrier {
 public:
  explicit Barrier(int threads, std::chrono::nanoseconds spin = default_spin)
      : threads_(threads), spin_(spin) {}
  Barrier(const Barrier&) = delete;
  Barrier& operator=(const Barrier&) = delete;

  static constexpr std::chrono::nanoseconds default_spin = std::chrono::microseconds(50);

  /// Returns when all `threads` threads have called it (memory of every thread before its
  /// call is visible to every thread after). Returns true in exactly one thread (the last).
  bool arrive_and_wait();
  /// Times a waiter gave up spinning and slept (the contention of the cores; statistics).
  std::uint64_t sleeps() const { return sleeps_.load(std::memory_order_relaxed); }

 private:
  const int threads_;
  const std::chrono::nanoseconds spin_;
  alignas(64) std::atomic<std::uint32_t> generation_{0};
  alignas(64) std::atomic<int> arrived_{0};
  std::atomic<int> sleepers_{0};
  std::atomic<std::uint64_t> sleeps_{0};
};

/// `threads - 1` persistent worker threads plus the caller: run(f) calls f(tid, threads) on
/// every thread (the caller is tid 0) and returns when all have returned. Jobs hand over and
/// complete through spin-then-block barriers. f must not throw (catch inside).
class WorkerTeam {
 public:
  explicit WorkerTeam(int threads);
  ~WorkerTeam();
  WorkerTeam(const WorkerTeam&) = delete;
  WorkerTeam& operator=(const WorkerTeam&) = delete;

  int size() const { return threads_; }
  void run(const std::function<void(int tid, int threads)>& f);
  /// The barrier of the team, for use inside a job (all threads must call it equally often).
  Barrier& barrier() { return inner_; }
  /// Sleeps at the team's barriers so far (start, inner and end of jobs).
  std::uint64_t sleeps() const { return start_.sleeps() + inner_.sleeps() + end_.sleeps(); }

 private:
  void work(int tid);
  const int threads_;
  Barrier start_, inner_, end_;
  const std::function<void(int, int)>* job_ = nullptr;
  bool stop_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace shaker::pedmd
