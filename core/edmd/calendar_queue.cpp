#include "core/edmd/calendar_queue.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace shaker::edmd {

namespace {
constexpr double inf = std::numeric_limits<double>::infinity();
}  // namespace

void CalendarQueue::reset(std::size_t n) {
  n_ = static_cast<std::uint32_t>(n);
  node_.assign(n + 1, Node{inf, empty, empty, 0, 0});  // + the spare link target
  nb_ = 0;
  mask_ = 0;
  head_.assign(2, empty);
  occupied_.assign(1, 0);
  // Everything starts in the "never" list (slot nb_ + 1 = 1), in index order.
  for (std::uint32_t i = n_; i-- > 0;) link(i, never_slot());
  in_buckets_ = 0;
  top_ = 0;
  dirty_ = true;
  tuned_ = false;
  settles_ = 0;
}

void CalendarQueue::set_base(std::int64_t base) {
  base_ = base;
  base_plus_one_ = static_cast<double>(base + 1);
  window_end_ = static_cast<double>(base + static_cast<std::int64_t>(nb_));
}

void CalendarQueue::rebuild(double width) {
  std::vector<double>& times = scratch_;  // kept: a rebuild follows every reset
  times.clear();
  for (std::uint32_t i = 0; i < n_; ++i)
    if (node_[i].time < inf) times.push_back(node_[i].time);
  ++rebuilds_;
  const std::size_t nf = times.size();
  double t_min = 0.0;
  if (nf > 0) t_min = *std::min_element(times.begin(), times.end());
  if (!(width > 0.0) && nf > 1) {
    // First guess from the pending times: the k = nf/20 earliest span about k pops (the pops
    // come faster than that, since re-scheduled events land near now too; the observed pop
    // rate corrects the width at the first check in settle()).
    const std::size_t k = std::max<std::size_t>(1, nf / 20);
    auto kth = times.begin() + static_cast<std::ptrdiff_t>(k);
    std::nth_element(times.begin(), kth, times.end());
    width = events_per_bucket * (*kth - t_min) / static_cast<double>(k);
  }
  // Keep bucket indices far inside int64 (|t / width| < 2^50), and a positive width when
  // every pending time is the same.
  width = std::max(width, std::abs(t_min) * 0x1p-50);
  if (!(width > 0.0) || !std::isfinite(width)) width = 1.0;
  width_ = width;
  inv_width_ = 1.0 / width;
  // Four buckets per pending entry: the window spans about 2 nf pops, so fewer entries wait in
  // the overflow list, whose every-half-window scan walks it link by link (0.975x the time of
  // two buckets per entry at L = 100, A3; 0.983x at L = 400; eight per entry measured the same).
  nb_ = std::bit_ceil(static_cast<std::uint32_t>(std::max<std::size_t>(64, 4 * nf)));
  mask_ = nb_ - 1;
  head_.assign(nb_ + 2, empty);
  occupied_.assign(nb_ / 64, 0);
  in_buckets_ = 0;
  tuned_ = true;
  set_base(floor_to_int(t_min * inv_width_));
  next_pull_ = base_ + nb_ / 2;
  for (std::uint32_t i = n_; i-- > 0;) link(i, slot_for(node_[i].time));
  settles_ = 0;
  check_time_ = t_min;
}

void CalendarQueue::pull_overflow() {
  // Entries beyond the window stay in the overflow until the window reaches them. Scanning at
  // every half window suffices: an entry filed with bucket b >= base + nb is pulled at the
  // first scan with b < base + nb, when it is still at least nb/2 buckets ahead.
  next_pull_ = base_ + nb_ / 2;
  std::int32_t i = head_[overflow_slot()];
  while (i != empty) {
    const std::int32_t next = node_[i].next;
    const std::uint32_t slot = slot_for(node_[i].time);
    if (slot != overflow_slot()) {
      unlink(static_cast<std::uint32_t>(i));
      link(static_cast<std::uint32_t>(i), slot);
    }
    i = next;
  }
}

std::int64_t CalendarQueue::next_occupied(std::uint32_t slot) const {
  // The bits of the words from slot's on, circularly (nb_ is a power of two, >= 64 once tuned).
  const std::uint32_t words = nb_ / 64;
  std::uint32_t w = slot >> 6;
  std::uint64_t bits = occupied_[w] >> (slot & 63);
  if (bits != 0) return std::countr_zero(bits);
  std::int64_t ahead = 64 - (slot & 63);
  for (std::uint32_t k = 0; k < words; ++k, ahead += 64) {
    w = (w + 1) & (words - 1);
    if (occupied_[w] != 0) return ahead + std::countr_zero(occupied_[w]);
  }
  return 1;  // no bit set (cannot be while in_buckets_ > 0): one bucket on, as without bits
}

void CalendarQueue::settle() {
  if (!tuned_) rebuild(0.0);
  for (;;) {
    if (in_buckets_ == 0) {
      // The window is empty: jump to the earliest overflow entry, if any.
      double t_min = inf;
      for (std::int32_t i = head_[overflow_slot()]; i != empty; i = node_[i].next)
        t_min = std::min(t_min, node_[i].time);
      if (t_min == inf) {
        // Nothing is ever due: the top is the lowest index (as in the other calendars).
        std::uint32_t best = n_ ? n_ - 1 : 0;
        for (std::int32_t i = head_[never_slot()]; i != empty; i = node_[i].next)
          best = std::min(best, static_cast<std::uint32_t>(i));
        top_ = best;
        return;  // stays dirty: the next finite update must be found by the next settle
      }
      if (!(std::abs(t_min * inv_width_) < 0x1p52)) {  // far beyond what the width can index
        rebuild(0.0);
        continue;
      }
      set_base(floor_to_int(t_min * inv_width_));
      pull_overflow();
      continue;
    }
    std::int32_t i = head_[current_slot()];
    if (i == empty) {
      // Step to the next occupied bucket by its bit (one exists: in_buckets_ > 0), but not
      // past the next scan of the overflow.
      set_base(std::min(base_ + next_occupied(current_slot()), next_pull_));
      if (base_ >= next_pull_) pull_overflow();
      continue;
    }
    std::uint32_t best = static_cast<std::uint32_t>(i);
    std::int32_t second = empty;  // the bucket's runner-up: most often the next event
    for (i = node_[i].next; i != empty; i = node_[i].next) {
      const double ti = node_[i].time;
      if (before(ti, static_cast<std::uint32_t>(i), node_[best].time, best)) {
        second = static_cast<std::int32_t>(best);
        best = static_cast<std::uint32_t>(i);
      } else if (second == empty || before(ti, static_cast<std::uint32_t>(i),
                                                 node_[second].time,
                                                 static_cast<std::uint32_t>(second))) {
        second = i;
      }
    }
    // Likely the event after this one: another entry of this bucket, else the next bucket's.
    // (The next occupied bucket's, found by the occupancy bits: most buckets are empty.)
    if (second != empty) {
      hint_ = second;
    } else {
      const std::uint32_t after = (current_slot() + 1) & mask_;
      hint_ = head_[(after + static_cast<std::uint32_t>(next_occupied(after))) & mask_];
    }
    top_ = best;
    dirty_ = false;
    if (++settles_ >= check_every) {
      // Retune to the observed pop rate: width = events_per_bucket x (time per pop), when
      // the width is off by more than a factor 2 (rates change by orders of magnitude in a
      // quench; rebuilding costs O(N), checks come every check_every pops).
      const double now = node_[top_].time;
      const double spacing = (now - check_time_) / static_cast<double>(settles_);
      const double target = events_per_bucket * spacing;
      settles_ = 0;
      check_time_ = now;
      if (target > 0.0 && std::isfinite(target) && (width_ > 2.0 * target || width_ < 0.5 * target)) {
        rebuild(target);
        continue;
      }
    }
    return;
  }
}

}  // namespace shaker::edmd
