#pragma once
/// \file
/// Event calendars keyed by sphere: each sphere holds exactly one pending event (its earliest
/// prediction), and the calendar answers "which sphere's event is next". Ties are broken by
/// sphere index, so every calendar yields the same, deterministic event order.
///
/// - MinHeapQueue: an indexed 4-ary heap, O(log N) per update. The production calendar.
/// - ReferenceQueue: a linear scan for the minimum, O(N) per pop. Obviously correct; the
///   engine is tested to produce the identical event sequence with both.

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

namespace shaker::edmd {

/// (time, index) lexicographic order: the one ordering every calendar implements.
inline bool event_before(double ta, std::uint32_t a, double tb, std::uint32_t b) {
  return ta < tb || (ta == tb && a < b);
}

class MinHeapQueue {
 public:
  MinHeapQueue() = default;
  MinHeapQueue(MinHeapQueue&&) = default;  // moving keeps the buffer, so heap_ stays valid
  MinHeapQueue& operator=(MinHeapQueue&&) = default;
  MinHeapQueue(const MinHeapQueue&) = delete;
  MinHeapQueue& operator=(const MinHeapQueue&) = delete;

  void reset(std::size_t n) {
    n_ = static_cast<std::uint32_t>(n);
    storage_.assign(n + 8, Entry{});
    // Align so that the children 4k+1 .. 4k+4 of every node fill exactly one cache line.
    auto addr = reinterpret_cast<std::uintptr_t>(storage_.data() + 1);
    const std::size_t skip = ((64 - addr % 64) % 64) / sizeof(Entry);
    heap_ = storage_.data() + skip;
    pos_.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) {
      heap_[i] = {std::numeric_limits<double>::infinity(), i};
      pos_[i] = i;
    }
  }
  std::uint32_t top() const { return heap_[0].id; }
  double top_time() const { return heap_[0].time; }
  double time(std::uint32_t i) const { return heap_[pos_[i]].time; }
  /// Sets sphere i's event time (earlier or later) and restores the heap order.
  void update(std::uint32_t i, double t) {
    const std::uint32_t slot = pos_[i];
    const Entry e{t, i};
    if (t < heap_[slot].time)
      sift_up(slot, e);
    else
      sift_down(slot, e);
  }
  std::size_t size() const { return n_; }

 private:
  /// A 4-ary heap: half the levels of a binary one, and the four children of a node share one
  /// (aligned) cache line, so a sift touches about half as many lines.
  static constexpr std::uint32_t arity = 4;
  // Keys live in the heap array itself, so a sift compares neighbouring memory instead of
  // chasing sphere indices into a separate time array.
  struct Entry {
    double time;
    std::uint32_t id;
  };
  static_assert(sizeof(Entry) == 16);
  static bool less(const Entry& a, const Entry& b) { return event_before(a.time, a.id, b.time, b.id); }
  std::uint32_t earlier(std::uint32_t x, std::uint32_t y) const {
    const Entry& a = heap_[x];
    const Entry& b = heap_[y];
    const bool first = (a.time < b.time) | ((a.time == b.time) & (a.id < b.id));
    const std::uint32_t mask = 0u - static_cast<std::uint32_t>(first);  // all ones if x wins
    return y ^ ((x ^ y) & mask);
  }
  void place(std::uint32_t slot, const Entry& e) {
    heap_[slot] = e;
    pos_[e.id] = slot;
  }
  void sift_up(std::uint32_t slot, const Entry& e) {
    while (slot > 0) {
      const std::uint32_t parent = (slot - 1) / arity;
      if (!less(e, heap_[parent])) break;
      place(slot, heap_[parent]);
      slot = parent;
    }
    place(slot, e);
  }
  void sift_down(std::uint32_t slot, const Entry& e) {
    const std::uint32_t n = n_;
    for (;;) {
      const std::uint32_t first = arity * slot + 1;
      if (first >= n) break;
      std::uint32_t child;
      if (first + arity <= n) {
        // Tournament of the four children without branches (selects compile to cmov): the
        // winner is unpredictable, and mispredicted branches dominated the sift.
        const std::uint32_t a = earlier(first, first + 1), b = earlier(first + 2, first + 3);
        child = earlier(a, b);
      } else {
        child = first;
        for (std::uint32_t c = first + 1; c < n; ++c)
          if (less(heap_[c], heap_[child])) child = c;
      }
      if (!less(heap_[child], e)) break;
      place(slot, heap_[child]);
      slot = child;
    }
    place(slot, e);
  }
  std::vector<Entry> storage_;
  Entry* heap_ = nullptr;
  std::uint32_t n_ = 0;
  std::vector<std::uint32_t> pos_;
};

class ReferenceQueue {
 public:
  void reset(std::size_t n) { time_.assign(n, std::numeric_limits<double>::infinity()); }
  std::uint32_t top() const {
    std::uint32_t best = 0;
    for (std::uint32_t i = 1; i < time_.size(); ++i)
      if (event_before(time_[i], i, time_[best], best)) best = i;
    return best;
  }
  double top_time() const { return time_[top()]; }
  double time(std::uint32_t i) const { return time_[i]; }
  void update(std::uint32_t i, double t) { time_[i] = t; }
  std::size_t size() const { return time_.size(); }

 private:
  std::vector<double> time_;
};

}  // namespace shaker::edmd
