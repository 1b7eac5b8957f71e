// Event calendars against the linear-scan reference: the same (time, index) minimum after
// every operation, under the usage pattern of the engine (pop the minimum, re-schedule it and a
// few others at or after "now") and its extremes: exact ties, infinite times, times far beyond
// the calendar window, and event rates that change by orders of magnitude (a quench).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/edmd/calendar_queue.hpp"
#include "core/edmd/event_queue.hpp"

using namespace shaker::edmd;

namespace {

constexpr double inf = std::numeric_limits<double>::infinity();

/// Drives a calendar and the reference through the same operations; checks the minimum after
/// each pop. `scale(step)` sets the mean waiting time; `tie_grid` > 0 rounds times to a grid
/// (many exact ties); `p_inf` and `p_far` send updates to infinity or 1e3 waits ahead.
template <class Queue>
void check_against_reference(std::uint32_t n, std::uint64_t pops, double tie_grid, double p_inf,
                             double p_far, double (*scale)(std::uint64_t), std::uint64_t seed) {
  Queue q;
  ReferenceQueue ref;
  q.reset(n);
  ref.reset(n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<std::uint32_t> pick(0, n - 1);
  auto draw = [&](double now, std::uint64_t step) {
    const double r = u(rng);
    if (r < p_inf) return inf;
    const double wait = -std::log(1.0 - u(rng)) * scale(step) * (r < p_inf + p_far ? 1e3 : 1.0);
    double t = now + wait;
    if (tie_grid > 0.0) t = now + std::ceil(wait / tie_grid) * tie_grid;
    return t;
  };
  for (std::uint32_t i = 0; i < n; ++i) {
    const double t = draw(0.0, 0);
    q.update(i, t);
    ref.update(i, t);
  }
  for (std::uint64_t step = 0; step < pops; ++step) {
    const std::uint32_t top = ref.top();
    const double now = ref.top_time();
    ASSERT_EQ(q.top(), top) << "pop " << step;
    ASSERT_EQ(q.top_time(), now) << "pop " << step;
    if (!(now < inf)) {  // everything idle: wake a few spheres
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t i = pick(rng);
        q.update(i, 1.0 + step);
        ref.update(i, 1.0 + step);
      }
      continue;
    }
    // The popped sphere and, as after a pair collision, a random partner are re-scheduled;
    // sometimes a third sphere's event moves earlier (a new, earlier pair prediction), at
    // exactly "now" now and then (a contact due immediately).
    const double t1 = draw(now, step);
    q.update(top, t1);
    ref.update(top, t1);
    const std::uint32_t j = pick(rng);
    if (u(rng) < 0.5) {
      const double t2 = u(rng) < 0.05 ? now : draw(now, step);
      q.update(j, t2);
      ref.update(j, t2);
    }
  }
}

double steady(std::uint64_t) { return 1.0; }
double quench_down(std::uint64_t step) { return step < 20000 ? 1e-3 : 10.0; }   // rates drop 1e4x
double quench_up(std::uint64_t step) { return step < 20000 ? 10.0 : 1e-3; }

}  // namespace

TEST(CalendarQueue, MatchesTheReferenceInSteadyState) {
  check_against_reference<CalendarQueue>(500, 100000, 0.0, 0.0, 0.0, steady, 1);
}

TEST(CalendarQueue, MatchesTheReferenceWithExactTies) {
  check_against_reference<CalendarQueue>(300, 60000, 0.25, 0.0, 0.0, steady, 2);
}

TEST(CalendarQueue, MatchesTheReferenceWithIdleAndFarEvents) {
  check_against_reference<CalendarQueue>(300, 60000, 0.0, 0.05, 0.05, steady, 3);
  check_against_reference<CalendarQueue>(40, 20000, 0.0, 0.6, 0.2, steady, 4);
}

TEST(CalendarQueue, MatchesTheReferenceWhenTheEventRateChangesByOrdersOfMagnitude) {
  check_against_reference<CalendarQueue>(400, 60000, 0.0, 0.0, 0.0, quench_down, 5);
  check_against_reference<CalendarQueue>(400, 60000, 0.0, 0.0, 0.0, quench_up, 6);
}

TEST(CalendarQueue, RetunesItsBucketWidthToTheEventRate) {
  // N spheres with exponential waits of mean tau pop at a rate N / tau; the calendar settles
  // on width = events_per_bucket x tau / N (checked every check_every pops), and follows a
  // 1e4-fold change of the waiting times (a quench).
  CalendarQueue q;
  const std::uint32_t n = 1000;
  q.reset(n);
  std::mt19937_64 rng(7);
  std::exponential_distribution<double> wait(1.0);
  for (std::uint32_t i = 0; i < n; ++i) q.update(i, wait(rng));
  const std::uint64_t pops = 3 * CalendarQueue::check_every;
  for (std::uint64_t k = 0; k < pops; ++k) q.update(q.top(), q.top_time() + wait(rng));
  const double w_steady = CalendarQueue::events_per_bucket / n;
  EXPECT_GT(q.width(), 0.5 * w_steady);
  EXPECT_LT(q.width(), 2.0 * w_steady);
  const std::uint64_t rebuilds = q.rebuilds();
  for (std::uint64_t k = 0; k < pops; ++k) q.update(q.top(), q.top_time() + wait(rng));
  EXPECT_EQ(q.rebuilds(), rebuilds);  // steady rates: no more retuning
  // Every sphere's next event comes 1e4 times sooner.
  const double now = q.top_time();
  for (std::uint32_t i = 0; i < n; ++i) q.update(i, now + 1e-4 * wait(rng));
  for (std::uint64_t k = 0; k < pops; ++k) q.update(q.top(), q.top_time() + 1e-4 * wait(rng));
  EXPECT_GT(q.width(), 0.5e-4 * w_steady);
  EXPECT_LT(q.width(), 2.0e-4 * w_steady);
}

TEST(CalendarQueue, EmptyAndAllIdleCalendarsAnswerLikeTheOthers) {
  CalendarQueue q;
  MinHeapQueue h;
  q.reset(5);
  h.reset(5);
  EXPECT_EQ(q.top(), h.top());
  EXPECT_EQ(q.top_time(), inf);
  q.update(3, 2.0);
  h.update(3, 2.0);
  EXPECT_EQ(q.top(), 3u);
  q.update(3, inf);
  h.update(3, inf);
  EXPECT_EQ(q.top(), h.top());
  EXPECT_EQ(q.top_time(), inf);
}

TEST(MinHeapQueue, MatchesTheReference) {
  check_against_reference<MinHeapQueue>(500, 50000, 0.25, 0.05, 0.05, steady, 8);
}

TEST(CalendarQueue, OneSphereWhoseTimesSpanManyOrdersOfMagnitude) {
  // The bouncing-ball tests: a single entry, first due almost at once, then far later.
  CalendarQueue q;
  q.reset(1);
  q.update(0, 1e-12);
  EXPECT_EQ(q.top(), 0u);
  for (double t : {1e-6, 1.0, 1e3, 1e6, 2e6}) {
    q.update(0, t);
    EXPECT_EQ(q.top(), 0u);
    EXPECT_EQ(q.top_time(), t);
  }
}

TEST(CalendarQueue, KeysBreakTiesInsteadOfIndices) {
  // The parallel engine's domains number spheres locally and break ties by global number:
  // with keys, equal times pop in key order; different times still in time order.
  CalendarQueue q;
  q.reset(4);
  const std::uint32_t keys[4] = {30, 10, 40, 20};
  q.set_keys(keys);
  for (std::uint32_t i = 0; i < 4; ++i) q.update(i, 1.0);
  std::vector<std::uint32_t> order;
  for (int k = 0; k < 4; ++k) {
    order.push_back(q.top());
    q.update(q.top(), inf);
  }
  EXPECT_EQ(order, (std::vector<std::uint32_t>{1, 3, 0, 2}));
  q.update(2, 0.5);
  q.update(1, 0.75);
  EXPECT_EQ(q.top(), 2u);
  q.update(2, 0.75);  // a tie now: key 10 (index 1) before key 40 (index 2)
  EXPECT_EQ(q.top(), 1u);
}
