#include "core/pedmd/worker_team.hpp"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <climits>

namespace shaker::pedmd {

namespace {

void futex_wait(std::atomic<std::uint32_t>* word, std::uint32_t expected) {
  // Sleeps only while *word == expected (checked atomically by the kernel): a wake between
  // our last load and this call is not lost. Spurious returns are handled by the caller.
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(word), FUTEX_WAIT_PRIVATE, expected, nullptr,
          nullptr, 0);
}

void futex_wake_all(std::atomic<std::uint32_t>* word) {
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(word), FUTEX_WAKE_PRIVATE, INT_MAX, nullptr,
          nullptr, 0);
}

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield" ::: "memory");
#endif
}

}  // namespace

bool Barrier::arrive_and_wait() {
  const std::uint32_t gen = generation_.load(std::memory_order_acquire);
  if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == threads_) {
    arrived_.store(0, std::memory_order_relaxed);
    // seq_cst store, then seq_cst load of sleepers_: a waiter either sees the new generation
    // or is counted in sleepers_ before we look (its increment precedes its futex check).
    generation_.store(gen + 1, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) > 0) futex_wake_all(&generation_);
    return true;
  }
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + spin_;
  for (unsigned i = 1; spin_.count() > 0; ++i) {
    if (generation_.load(std::memory_order_acquire) != gen) return false;
    cpu_relax();
    if ((i & 31u) == 0 && clock::now() >= deadline) break;
  }
  sleeps_.fetch_add(1, std::memory_order_relaxed);
  sleepers_.fetch_add(1, std::memory_order_seq_cst);
  while (generation_.load(std::memory_order_seq_cst) == gen) futex_wait(&generation_, gen);
  sleepers_.fetch_sub(1, std::memory_order_relaxed);
  return false;
}

WorkerTeam::WorkerTeam(int threads)
    : threads_(threads < 1 ? 1 : threads), start_(threads_), inner_(threads_), end_(threads_) {
  workers_.reserve(threads_ - 1);
  for (int tid = 1; tid < threads_; ++tid) workers_.emplace_back([this, tid] { work(tid); });
}

WorkerTeam::~WorkerTeam() {
  if (workers_.empty()) return;
  stop_ = true;
  start_.arrive_and_wait();
  for (auto& w : workers_) w.join();
}

void WorkerTeam::run(const std::function<void(int, int)>& f) {
  if (threads_ == 1) {
    f(0, 1);
    return;
  }
  job_ = &f;
  start_.arrive_and_wait();
  f(0, threads_);
  end_.arrive_and_wait();
  job_ = nullptr;
}

void WorkerTeam::work(int tid) {
  for (;;) {
    start_.arrive_and_wait();
    if (stop_) return;
    (*job_)(tid, threads_);
    end_.arrive_and_wait();
  }
}

}  // namespace shaker::pedmd
