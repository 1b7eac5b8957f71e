#include "core/run/ensemble_tasks.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <thread>

#include "core/run/ranks.hpp"
#include "core/run/stop_signal.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker {

namespace {

constexpr int result_tag = 17;

template <class T>
void put(std::vector<char>& out, const T& v) {
  const std::size_t at = out.size();
  out.resize(at + sizeof(T));
  std::memcpy(out.data() + at, &v, sizeof(T));
}

template <class T>
T get(std::span<const char> b, std::size_t& at) {
  if (sizeof(T) > b.size() - at) throw std::invalid_argument("packed realization: truncated");
  T v;
  std::memcpy(&v, b.data() + at, sizeof(T));
  at += sizeof(T);
  return v;
}

/// The message and exit code of a task's exception (2 for bad input, as the driver).
std::pair<std::string, int> describe(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const SceneError& x) {
    return {x.what(), 2};
  } catch (const RunStopped& x) {
    return {x.what(), stop_signal::stopped_exit_code};
  } catch (const std::exception& x) {
    return {x.what(), 1};
  } catch (...) {
    return {"unknown exception", 1};
  }
}

}  // namespace

std::vector<char> pack_result(int k, const RealizationResult& r) {
  std::vector<char> out;
  put<std::int32_t>(out, k);
  put<std::int32_t>(out, r.threads);
  put<std::int32_t>(out, r.domains);
  put<std::uint64_t>(out, r.extra.size());
  for (const auto& [name, value] : r.extra) {
    put<std::uint64_t>(out, name.size());
    out.insert(out.end(), name.begin(), name.end());
    put<double>(out, value);
  }
  const std::vector<char> data = r.data.pack();
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

std::pair<int, RealizationResult> unpack_result(std::span<const char> b) {
  std::size_t at = 0;
  const int k = get<std::int32_t>(b, at);
  RealizationResult r;
  r.threads = get<std::int32_t>(b, at);
  r.domains = get<std::int32_t>(b, at);
  const auto n = get<std::uint64_t>(b, at);
  for (std::uint64_t i = 0; i < n; ++i) {
    const auto len = get<std::uint64_t>(b, at);
    if (len > b.size() - at) throw std::invalid_argument("packed realization: truncated");
    std::string name(b.data() + at, len);
    at += len;
    r.extra.emplace_back(std::move(name), get<double>(b, at));
  }
  r.data = ensemble::EnsembleData::unpack(b.subspan(at));
  return {k, std::move(r)};
}

void OrderedCombiner::submit(int k, RealizationResult&& r) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (k == 0) {
    threads_ = r.threads;
    domains_ = r.domains;
    extra_ = r.extra;
  }
  pending_.emplace(k, std::move(r.data));
  while (!pending_.empty() && pending_.begin()->first == next_) {
    data_.combine(pending_.begin()->second);
    pending_.erase(pending_.begin());
    ++next_;
  }
}

bool OrderedCombiner::has(int k) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return k < next_ || pending_.count(k) > 0;
}

void OrderedCombiner::save(io::ByteSink& out) const {
  std::lock_guard<std::mutex> lock(mutex_);
  out.put<std::int32_t>(next_);
  out.put<std::int32_t>(threads_);
  out.put<std::int32_t>(domains_);
  out.put<std::uint64_t>(extra_.size());
  for (const auto& [name, value] : extra_) {
    out.put_string(name);
    out.put(value);
  }
  out.put_bytes(data_.pack());
  out.put<std::uint64_t>(pending_.size());
  for (const auto& [k, d] : pending_) {
    out.put<std::int32_t>(k);
    out.put_bytes(d.pack());
  }
}

void OrderedCombiner::restore(io::ByteSource& in) {
  std::lock_guard<std::mutex> lock(mutex_);
  next_ = in.get<std::int32_t>();
  threads_ = in.get<std::int32_t>();
  domains_ = in.get<std::int32_t>();
  extra_.clear();
  const auto n = in.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) {
    std::string name = in.get_string();
    extra_.emplace_back(std::move(name), in.get<double>());
  }
  data_ = ensemble::EnsembleData::unpack(in.get_bytes());
  pending_.clear();
  const auto m = in.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < m; ++i) {
    const int k = in.get<std::int32_t>();
    pending_.emplace(k, ensemble::EnsembleData::unpack(in.get_bytes()));
  }
}

int OrderedCombiner::combined() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return next_;
}

std::vector<int> tasks_of_rank(int tasks, int rank, int size) {
  std::vector<int> t;
  for (int k = rank; k < tasks; k += size) t.push_back(k);
  return t;
}

void run_ensemble_tasks(int tasks, int realizations, int threads,
                        const std::function<void(int task, const EmitResult& emit)>& run_task,
                        OrderedCombiner& combiner, const std::function<void()>& at_stop) {
  const int R = ranks::size(), me = ranks::rank();
  const std::vector<int> mine = tasks_of_rank(tasks, me, R);
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto run_mine = [&](const EmitResult& emit) {
    const int n = static_cast<int>(mine.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::max(1, threads))
    for (int i = 0; i < n; ++i) {
      try {
        run_task(mine[i], emit);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  const EmitResult submit = [&](int k, RealizationResult&& r) { combiner.submit(k, std::move(r)); };
  if (R == 1) {
    run_mine(submit);
    if (failure) std::rethrow_exception(failure);
    return;
  }

  // An MPI job: the worker threads run the tasks; this thread (the only one that calls MPI)
  // receives on rank 0, sends elsewhere, and ends the job when a task fails.
  std::mutex outbox_mutex;
  std::vector<std::vector<char>> outbox;
  const EmitResult post = [&](int k, RealizationResult&& r) {
    std::vector<char> bytes = pack_result(k, r);
    std::lock_guard<std::mutex> lock(outbox_mutex);
    outbox.push_back(std::move(bytes));
  };
  std::atomic<bool> done{false};
  std::thread workers([&] {
    run_mine(me == 0 ? submit : post);
    done.store(true, std::memory_order_release);
  });
  auto fail_if_failed = [&] {
    std::exception_ptr f;
    {
      std::lock_guard<std::mutex> lock(failure_mutex);
      f = failure;
    }
    if (f) {
      const auto [message, code] = describe(f);
      ranks::abort_job(message, code);
    }
  };
  if (me == 0) {
    while (combiner.combined() < realizations) {
      if (at_stop && stop_signal::requested()) at_stop();
      fail_if_failed();
      if (auto m = ranks::try_receive(result_tag)) {
        auto [k, r] = unpack_result(m->bytes);
        combiner.submit(k, std::move(r));
        continue;
      }
      ranks::pause();
    }
  } else {
    for (;;) {
      fail_if_failed();
      const bool finished = done.load(std::memory_order_acquire);
      std::vector<std::vector<char>> ready;
      {
        std::lock_guard<std::mutex> lock(outbox_mutex);
        ready.swap(outbox);
      }
      for (auto& b : ready) ranks::start_send(0, result_tag, std::move(b));
      if (ranks::sends_done() && finished && ready.empty()) break;
      ranks::pause();
    }
  }
  workers.join();
  fail_if_failed();
}

}  // namespace shaker
