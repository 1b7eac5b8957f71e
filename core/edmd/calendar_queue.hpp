#pragma once
/// \file
/// CalendarQueue: an O(1) event calendar (Brown 1988, "Calendar queues"; the bucket scheme that
/// Paul (2007, J. Comput. Phys. 221, 615) measured as the fastest for EDMD). The time axis is cut
/// into buckets of width `width`; a window of `buckets` consecutive buckets (a power of two,
/// used circularly) holds the near future, one intrusive doubly linked list per bucket, and
/// everything beyond the window waits in an overflow list. An update is an unlink and a push
/// (O(1)); the next event is the exact (time, index) minimum of the current bucket, a short
/// list, so the event order is identical to MinHeapQueue's and ReferenceQueue's (tested).
///
/// Why it beats the 4-ary heap: an event re-schedules one or two spheres, and a heap update
/// touches ~log4 N cache lines plus the position array; here it touches the sphere's node, its
/// two list neighbours, one bucket head and the bucket's occupancy bit. A pop that finds its
/// bucket empty jumps to the next occupied one by those bits (a count of trailing zeros).
///
/// The bucket width tunes itself: it is chosen from the pending times (about half an event per
/// bucket near "now") when the calendar is first read after reset(), and chosen again when the
/// average pop has to look at too many entries or step over too many empty buckets (the event
/// rate changes by orders of magnitude in a quench). Same interface as MinHeapQueue; `top` and
/// `top_time` settle the calendar lazily and so are not const.
///
/// Times may only be set at or after the current minimum's bucket (the engine schedules at
/// t >= now); earlier times are kept exact but filed in the current bucket. Callers that shift
/// all times backwards (the engine's rebase) call reset() and schedule everything again.

#include <cstdint>
#include <limits>
#include <vector>

#include "core/edmd/event_queue.hpp"
#include "core/memory/huge_pages.hpp"
#include "kernels/opaque.hpp"

namespace shaker::edmd {

class CalendarQueue {
 public:
  void reset(std::size_t n);
  std::uint32_t top() {
    if (dirty_) settle();
    return top_;
  }
  double top_time() {
    if (dirty_) settle();
    return n_ ? node_[top_].time : std::numeric_limits<double>::infinity();
  }
  double time(std::uint32_t i) const { return node_[i].time; }
  /// A sphere whose event probably comes right after top()'s (or -1): for prefetching its
  /// records while top()'s event is processed. Valid after top(); no promise of order.
  std::int32_t likely_next() const { return hint_; }
  /// Sets sphere i's event time (earlier or later).
  void update(std::uint32_t i, double t) {
    unlink(i);
    dirty_ |= i == top_;  // the minimum itself moved: find the next one lazily
    node_[i].time = t;
    const std::uint32_t slot = slot_for(t);
    link(i, slot);
    if (!dirty_ && slot == current_slot() && before(t, i, node_[top_].time, top_)) top_ = i;
  }
  std::size_t size() const { return n_; }
  /// Ties in time are broken by keys[i] instead of i (null: by i, the default). The parallel
  /// engine's domains number their spheres locally and break ties by the global number, as
  /// the serial engine does. The array must outlive its use (set again after it moves).
  void set_keys(const std::uint32_t* keys) { key_ = keys; }
  /// Files every entry afresh from the current minimum (O(N)), keeping the width: after many
  /// times were set before the current bucket (a rolled-back window of the parallel engine),
  /// which would otherwise all wait in the current bucket.
  void refile() {
    if (tuned_) rebuild(width_);
    dirty_ = true;
  }

  /// Target pops per bucket width, and pops between checks of the width against the observed
  /// pop rate. Fine buckets keep the walk at each pop short (mostly one entry); the empty
  /// buckets between them are stepped over by the occupancy bits, not one by one. 0.5 measures
  /// best (with the bits: 0.96x the time of 1.0 at L = 100, A3, 0.97x at A1, 1.00x at
  /// L = 400; 0.3, 0.2 and 0.7 are slower, and so is 0.35 with twice the buckets).
  static constexpr double events_per_bucket = 0.5;
  static constexpr std::uint64_t check_every = 1u << 16;

  /// Diagnostics (tests): current bucket width and how often the calendar was rebuilt.
  double width() const { return width_; }
  std::uint64_t rebuilds() const { return rebuilds_; }

 private:
  static constexpr std::int32_t empty = -1;
  const std::uint32_t* key_ = nullptr;
  std::uint32_t key(std::uint32_t i) const { return key_ ? key_[i] : i; }
  /// (time, key) order; the key is read only on a tie in time.
  bool before(double ta, std::uint32_t a, double tb, std::uint32_t b) const {
    return ta < tb || (ta == tb && key(a) < key(b));
  }
  struct Node {
    double time;
    std::int32_t next, prev;
    std::uint32_t slot;  ///< bucket slot, overflow_slot() or never_slot()
    std::uint32_t pad;
  };
  static_assert(sizeof(Node) == 24);

  std::uint32_t overflow_slot() const { return nb_; }
  std::uint32_t never_slot() const { return nb_ + 1; }
  std::uint32_t current_slot() const { return static_cast<std::uint32_t>(base_) & mask_; }

  /// floor(q) for |q| < 2^62 without a libm call (truncation, corrected for negatives): exact,
  /// hence monotone in q, which keeps the bucket order consistent with the time order.
  static std::int64_t floor_to_int(double q) {
    const auto k = static_cast<std::int64_t>(q);
    return static_cast<double>(k) > q ? k - 1 : k;
  }

  std::uint32_t slot_for(double t) const {
    if (!(t < std::numeric_limits<double>::infinity())) return never_slot();  // inf (or NaN)
    if (!tuned_) return overflow_slot();
    const double q = t * inv_width_;
    if (q < base_plus_one_) return current_slot();  // bucket <= base_: the current one
    if (q >= window_end_) return overflow_slot();
    return static_cast<std::uint32_t>(floor_to_int(q)) & mask_;
  }
  /// All ones if a is `empty`, else zero; opaque to the optimiser, which otherwise turns the
  /// selects below back into branches.
  static std::uintptr_t mask_if_empty(std::int32_t a) {
    return kernels::opaque(std::uintptr_t{0} - static_cast<std::uintptr_t>(a == empty));
  }
  /// a, or the spare node n_ if a is `empty`, without a branch.
  std::uint32_t node_or_spare(std::int32_t a) const {
    const auto m = static_cast<std::uint32_t>(mask_if_empty(a));
    return (static_cast<std::uint32_t>(a) & ~m) | (n_ & m);
  }
  // link and unlink take no branch on whether a list neighbour exists (a coin flip with a
  // short list per bucket; 0.977x the time at L = 100, A3): the write a missing neighbour
  // would get goes to the spare node n_, which is never in a list. The choice of node (and
  // of the previous link or the bucket head) is made by masks: GCC compiled the plain selects
  // to branches, which cachegrind's branch simulation showed mispredicted on a quarter to a
  // third of the updates (masks: 0.984x the time at L = 100, A3; 1.00x at L = 400).
  void link(std::uint32_t i, std::uint32_t slot) {
    Node& nd = node_[i];
    const std::int32_t h = head_[slot];
    nd.slot = slot;
    nd.prev = empty;
    nd.next = h;
    node_[node_or_spare(h)].prev = static_cast<std::int32_t>(i);
    head_[slot] = static_cast<std::int32_t>(i);
    in_buckets_ += slot < nb_;
    if (slot < nb_) occupied_[slot >> 6] |= std::uint64_t{1} << (slot & 63);
  }
  void unlink(std::uint32_t i) {
    const Node& nd = node_[i];
    const std::int32_t p = nd.prev, x = nd.next;
    // The previous node's link, or the bucket head if i is first: both addresses, then a mask.
    const std::uintptr_t m = mask_if_empty(p);
    const auto via_prev = reinterpret_cast<std::uintptr_t>(&node_[node_or_spare(p)].next);
    const auto via_head = reinterpret_cast<std::uintptr_t>(&head_[nd.slot]);
    *reinterpret_cast<std::int32_t*>((via_prev & ~m) | (via_head & m)) = x;
    node_[node_or_spare(x)].prev = p;
    in_buckets_ -= nd.slot < nb_;
    // The bucket is empty now if i was its only entry (no bit for the overflow and never lists).
    const std::uint32_t b = nd.slot & mask_;
    const auto emptied = static_cast<std::uint64_t>((p == empty) & (x == empty) & (nd.slot < nb_));
    occupied_[b >> 6] &= ~(emptied << (b & 63));
  }

  void settle();
  /// Refiles everything with bucket width `width` (<= 0: a first guess from the pending times).
  void rebuild(double width);
  void set_base(std::int64_t base);
  /// Files every overflow entry that now falls inside the window into its bucket.
  void pull_overflow();

  memory::huge_vector<Node> node_;  ///< one per sphere, and the spare node n_ (link, unlink)
  memory::huge_vector<std::int32_t> head_;
  std::vector<std::uint64_t> occupied_;  ///< one bit per window bucket: it holds an entry
  /// Buckets from `slot` to the next occupied one (0 if slot is), circularly.
  std::int64_t next_occupied(std::uint32_t slot) const;
  std::vector<double> scratch_;  ///< pending times, for rebuild()
  std::uint32_t n_ = 0, nb_ = 0, mask_ = 0;
  std::uint32_t top_ = 0;
  std::int32_t hint_ = empty;
  bool dirty_ = true, tuned_ = false;
  double width_ = 1.0, inv_width_ = 1.0;
  std::int64_t base_ = 0;              ///< absolute index of the current bucket
  double base_plus_one_ = 1.0;         ///< base_ + 1 (as a double, for slot_for)
  double window_end_ = 0.0;            ///< base_ + nb_: first bucket beyond the window
  std::int64_t next_pull_ = 0;         ///< base_ at which the overflow is next scanned
  std::uint64_t in_buckets_ = 0;       ///< entries filed in window buckets
  std::uint64_t settles_ = 0;                  ///< pops since the last width check
  double check_time_ = 0.0;                    ///< time of the minimum at the last check
  std::uint64_t rebuilds_ = 0;
};

}  // namespace shaker::edmd
