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

std::vector<std::vector<int>> task_ranks(const std::vector<std::vector<double>>& costs, int size) {
  std::vector<double> load(static_cast<std::size_t>(std::max(1, size)), 0.0);
  std::vector<std::vector<int>> where(costs.size());
  for (std::size_t i = 0; i < costs.size(); ++i)
    for (std::size_t t = 0; t < costs[i].size(); ++t) {
      const auto to = t == 0 ? load.begin() : std::min_element(load.begin(), load.end());
      *to += costs[i][t];
      where[i].push_back(static_cast<int>(to - load.begin()));
    }
  return where;
}

std::vector<TaskRef> assign_tasks(const std::vector<std::vector<double>>& costs, int rank, int size) {
  const std::vector<std::vector<int>> where = task_ranks(costs, size);
  std::vector<TaskRef> mine;
  for (std::size_t i = 0; i < where.size(); ++i)
    for (std::size_t t = 0; t < where[i].size(); ++t)
      if (where[i][t] == rank) mine.push_back({static_cast<int>(i), static_cast<int>(t)});
  return mine;
}

void run_ensemble_tasks(const std::vector<TaskRef>& mine, const std::vector<int>& realizations,
                        int threads,
                        const std::function<void(int run, int task, const EmitResult& emit)>& run_task,
                        const std::vector<OrderedCombiner*>& combiners,
                        const std::function<void()>& at_stop) {
  const int R = ranks::size(), me = ranks::rank();
  std::exception_ptr failure;
  std::mutex failure_mutex;
  // Where run i's results go on this rank.
  using Sink = std::function<EmitResult(int run)>;
  auto run_mine = [&](const Sink& sink) {
    const int n = static_cast<int>(mine.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::max(1, threads))
    for (int i = 0; i < n; ++i) {
      try {
        run_task(mine[i].run, mine[i].task, sink(mine[i].run));
      } catch (...) {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  const Sink submit = [&](int run) -> EmitResult {
    return [&, run](int k, RealizationResult&& r) { combiners[run]->submit(k, std::move(r)); };
  };
  if (R == 1) {
    run_mine(submit);
    if (failure) std::rethrow_exception(failure);
    return;
  }

  // An MPI job: the worker threads run the tasks; this thread (the only one that calls MPI)
  // receives on rank 0, sends elsewhere, and ends the job when a task fails. A message is
  // the run's index, then the packed result.
  std::mutex outbox_mutex;
  std::vector<std::vector<char>> outbox;
  const Sink post = [&](int run) -> EmitResult {
    return [&, run](int k, RealizationResult&& r) {
      std::vector<char> bytes;
      put<std::int32_t>(bytes, run);
      const std::vector<char> packed = pack_result(k, r);
      bytes.insert(bytes.end(), packed.begin(), packed.end());
      std::lock_guard<std::mutex> lock(outbox_mutex);
      outbox.push_back(std::move(bytes));
    };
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
  auto all_combined = [&] {
    for (std::size_t i = 0; i < combiners.size(); ++i)
      if (combiners[i]->combined() < realizations[i]) return false;
    return true;
  };
  if (me == 0) {
    while (!all_combined()) {
      if (at_stop && stop_signal::requested()) at_stop();
      fail_if_failed();
      if (auto m = ranks::try_receive(result_tag)) {
        const std::span<const char> b(m->bytes);
        std::size_t at = 0;
        const int run = get<std::int32_t>(b, at);
        if (run < 0 || run >= static_cast<int>(combiners.size()))
          ranks::abort_job("a result for run " + std::to_string(run) + " of " +
                               std::to_string(combiners.size()) + " arrived",
                           1);
        auto [k, r] = unpack_result(b.subspan(at));
        combiners[run]->submit(k, std::move(r));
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
