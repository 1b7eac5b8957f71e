#pragma once
/// \file
/// Event calendars keyed by sphere: each sphere holds exactly one pending event (its earliest
/// prediction), and the calendar answers "which sphere's event is next". Ties are broken by
/// sphere index, so every calendar yields the same, deterministic event order.
///
/// - MinHeapQueue: an indexed binary heap, O(log N) per update. The production calendar.
/// - ReferenceQueue: a linear scan for the minimum, O(N) per pop. Obviously correct; the
///   engine is tested to produce the identical event sequence with both.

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
  void reset(std::size_t n) {
    time_.assign(n, std::numeric_limits<double>::infinity());
    heap_.resize(n);
    pos_.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) heap_[i] = pos_[i] = i;
  }
  std::uint32_t top() const { return heap_[0]; }
  double top_time() const { return time_[heap_[0]]; }
  double time(std::uint32_t i) const { return time_[i]; }
  /// Sets sphere i's event time (earlier or later) and restores the heap order.
  void update(std::uint32_t i, double t) {
    const double old = time_[i];
    time_[i] = t;
    if (t < old)
      sift_up(pos_[i]);
    else
      sift_down(pos_[i]);
  }
  std::size_t size() const { return heap_.size(); }

 private:
  bool less(std::uint32_t a, std::uint32_t b) const {
    return event_before(time_[a], a, time_[b], b);
  }
  void place(std::uint32_t slot, std::uint32_t i) {
    heap_[slot] = i;
    pos_[i] = slot;
  }
  void sift_up(std::uint32_t slot) {
    const std::uint32_t i = heap_[slot];
    while (slot > 0) {
      const std::uint32_t parent = (slot - 1) / 2;
      if (!less(i, heap_[parent])) break;
      place(slot, heap_[parent]);
      slot = parent;
    }
    place(slot, i);
  }
  void sift_down(std::uint32_t slot) {
    const std::uint32_t n = static_cast<std::uint32_t>(heap_.size());
    const std::uint32_t i = heap_[slot];
    for (;;) {
      std::uint32_t child = 2 * slot + 1;
      if (child >= n) break;
      if (child + 1 < n && less(heap_[child + 1], heap_[child])) ++child;
      if (!less(heap_[child], i)) break;
      place(slot, heap_[child]);
      slot = child;
    }
    place(slot, i);
  }
  std::vector<double> time_;
  std::vector<std::uint32_t> heap_, pos_;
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
