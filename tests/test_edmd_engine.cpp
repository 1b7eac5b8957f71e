// The event-driven engine against analytic cases, conservation laws and its reference twin.
#include <gtest/gtest.h>

#include <cmath>

#include "edmd_test_util.hpp"

using namespace shaker;
using namespace shaker::testing;

namespace {
ParticleSnapshot one_sphere(double x, double y, double z, double vx, double vy, double vz) {
  ParticleSnapshot p;
  p.resize(1);
  p.x[0] = x; p.y[0] = y; p.z[0] = z;
  p.vx[0] = vx; p.vy[0] = vy; p.vz[0] = vz;
  p.image_x[0] = p.image_y[0] = 0;
  return p;
}
}  // namespace

TEST(EdmdEngine, BouncingBallOnStaticPlateMatchesAnalyticTimes) {
  const double e = 0.8, z_lo = -0.5, h = 0.9;
  Scene s = parse_scene("[geometry]\nL = 5\n", "t",
                        {"particles.N=1", "driving.amplitude=0", "restitution.plate=0.8",
                         "collapse.tc=1e-9"});
  std::vector<edmd::EventRecord> log;
  edmd::EdmdOptions opt;
  opt.event_log = &log;
  CalendarEngine engine(s, one_sphere(2.5, 2.5, z_lo + h, 0, 0, 0), 0.0, opt);
  engine.advance_to(12.0);
  // Drop from rest: first contact at sqrt(2h/g); then bounce k lasts 2 v_k / g, v_k = e^k v_0.
  double t = std::sqrt(2 * h), v = std::sqrt(2 * h);
  int plate_events = 0;
  for (const auto& ev : log) {
    if (ev.kind != edmd::EventKind::plate) continue;
    ASSERT_NEAR(ev.time, t, 1e-10 * (1 + plate_events)) << "bounce " << plate_events;
    v *= e;
    t += 2 * v;
    if (++plate_events == 12) break;
  }
  EXPECT_EQ(plate_events, 12);
}

TEST(EdmdEngine, BallThrownAtTopPlate) {
  // Upward at v0 = 2 from z = 0 reaches the top plate (z_hi = 0.5) at t = 2 - sqrt(4 - 1).
  Scene s = parse_scene("[geometry]\nL = 5\n", "t",
                        {"particles.N=1", "driving.amplitude=0", "restitution.plate=1.0"});
  std::vector<edmd::EventRecord> log;
  edmd::EdmdOptions opt;
  opt.event_log = &log;
  CalendarEngine engine(s, one_sphere(2.5, 2.5, 0.0, 0, 0, 2.0), 0.0, opt);
  engine.advance_to(0.5);
  ASSERT_FALSE(log.empty());
  EXPECT_EQ(log.front().kind, edmd::EventKind::plate);
  EXPECT_NEAR(log.front().time, 2.0 - std::sqrt(3.0), 1e-12);
  ParticleSnapshot p;
  engine.snapshot(p);
  EXPECT_LT(p.vz[0], 0.0);  // reflected
}

TEST(EdmdEngine, TwoSpheresCollideUnderGravity) {
  // Two spheres flying horizontally towards each other, both falling: gravity cancels in the
  // relative motion, so they meet when the gap closes, and momentum is conserved.
  Scene s = parse_scene("[geometry]\nL = 10\n", "t",
                        {"particles.N=2", "driving.amplitude=0", "restitution.pair=0.5"});
  ParticleSnapshot p;
  p.resize(2);
  p.x = {3.0, 6.0}; p.y = {5.0, 5.0}; p.z = {0.4, 0.4};
  p.vx = {2.0, -2.0}; p.vy = {0.0, 0.0}; p.vz = {0.0, 0.0};
  p.image_x = {0, 0}; p.image_y = {0, 0};
  std::vector<edmd::EventRecord> log;
  edmd::EdmdOptions opt;
  opt.event_log = &log;
  CalendarEngine engine(s, p, 0.0, opt);
  engine.advance_to(0.55);
  int pairs = 0;
  for (const auto& ev : log)
    if (ev.kind == edmd::EventKind::pair) {
      EXPECT_NEAR(ev.time, 0.5, 1e-12);  // gap 2 closed at relative speed 4
      ++pairs;
    }
  EXPECT_EQ(pairs, 1);
  ParticleSnapshot q;
  engine.snapshot(q);
  EXPECT_NEAR(q.vx[0] + q.vx[1], 0.0, 1e-14);
  EXPECT_NEAR(q.vx[1] - q.vx[0], 0.5 * 4.0, 1e-12);  // u_n -> -e u_n
  const Tally t = engine.take_tally();
  // Virial of the one collision: dp_i . r_ij = m dv_x dx, dv = -(1+e)/2 u_n, dx = -1.
  EXPECT_NEAR(t.virial, 0.5 * 1.5 * 4.0, 1e-12);
}

TEST(EdmdEngine, ElasticStaticPlatesConserveEnergyOverAMillionEvents) {
  Scene s = parse_scene("[geometry]\nL = 30\n", "t",
                        {"particles.density=0.5", "driving.amplitude=0", "restitution.pair=1",
                         "restitution.plate=1"});
  CalendarEngine engine(s, start(s, 0.0, 0.0, 11), 0.0);
  ParticleSnapshot p;
  engine.snapshot(p);
  const double e0 = total_energy(s, p);
  double t = 0;
  while (engine.totals().pair + engine.totals().plate < 1'000'000) {
    t += 5.0;
    engine.advance_to(t);
    engine.take_tally();
  }
  engine.snapshot(p);
  EXPECT_NEAR(total_energy(s, p) / e0, 1.0, 1e-10);
  EXPECT_LE(engine.max_overlap(), 1e-9);
}

TEST(EdmdEngine, CalendarHeapAndReferenceQueuesGiveTheIdenticalEventSequence) {
  for (const char* geometry : {"[geometry]\nL = 12\n", "[geometry]\nkind = \"slit\"\nLx = 6\nLy = 12\n"}) {
    Scene s = parse_scene(geometry, "t", {"particles.density=0.6", "driving.amplitude=0.05"});
    std::vector<edmd::EventRecord> a, b, c;
    edmd::EdmdOptions oa, ob, oc;
    oa.event_log = &a;
    ob.event_log = &b;
    oc.event_log = &c;
    CalendarEngine calendar(s, start(s, 1.0, 0.0, 3), 1.0, oa);
    HeapEngine heap(s, start(s, 1.0, 0.0, 3), 1.0, ob);
    ReferenceEngine slow(s, start(s, 1.0, 0.0, 3), 1.0, oc);
    // A quench A3 -> A1 at t = 10 (the event rate falls by orders of magnitude, the calendar
    // queue retunes), and past one rebase of the local clock (every 100 tau0), which refills
    // the calendars.
    for (double t : {10.0, 60.0, 105.0}) {
      calendar.advance_to(t);
      heap.advance_to(t);
      slow.advance_to(t);
      if (t == 10.0)
        for (Engine* e : std::initializer_list<Engine*>{&calendar, &heap, &slow}) e->set_amplitude(0.002);
    }
    ASSERT_GT(a.size(), 10000u);
    ASSERT_EQ(a.size(), c.size());
    ASSERT_EQ(b.size(), c.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      ASSERT_EQ(a[k], c[k]) << "calendar queue, event " << k;
      ASSERT_EQ(b[k], c[k]) << "heap, event " << k;
    }
  }
}

TEST(EdmdEngine, DomainStripsDoNotChangeTheSerialEventSequence) {
  Scene s = parse_scene("[geometry]\nL = 24\n", "t", {"driving.amplitude=0.05"});
  std::vector<edmd::EventRecord> a, b;
  edmd::EdmdOptions oa, ob;
  oa.event_log = &a;
  ob.event_log = &b;
  ob.domains = 4;
  CalendarEngine one(s, start(s, 2.0, 0.0, 5), 2.0, oa);
  CalendarEngine four(s, start(s, 2.0, 0.0, 5), 2.0, ob);
  EXPECT_EQ(four.domains(), 4);
  one.advance_to(3.0);
  four.advance_to(3.0);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) ASSERT_EQ(a[k], b[k]) << "event " << k;
}

TEST(EdmdEngine, SteppingEventByEventRunsTheSameEventsAsAdvanceTo) {
  Scene s = parse_scene("[geometry]\nL = 16\n", "t", {"driving.amplitude=0.05"});
  std::vector<edmd::EventRecord> a, b;
  edmd::EdmdOptions oa, ob;
  oa.event_log = &a;
  ob.event_log = &b;
  CalendarEngine whole(s, start(s, 1.0, 0.0, 7), 1.0, oa);
  CalendarEngine stepped(s, start(s, 1.0, 0.0, 7), 1.0, ob);
  whole.advance_to(2.0);
  ASSERT_GT(a.size(), 1000u);
  std::size_t steps = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    // A step that pops a stale pair prediction re-predicts it and logs no event.
    while (b.size() == k && steps < 4 * a.size()) {
      stepped.step();
      ++steps;
    }
    ASSERT_EQ(b.size(), k + 1);
    ASSERT_EQ(b[k], a[k]) << "event " << k;
    ASSERT_EQ(stepped.time(), a[k].time) << "the clock stops at the event, event " << k;
  }
  EXPECT_GT(steps, a.size());  // stale predictions were among the steps
  stepped.advance_to(2.0);      // what is left before t = 2 is stale predictions only
  EXPECT_EQ(b.size(), a.size());
  ParticleSnapshot p, q;
  whole.snapshot(p);
  stepped.snapshot(q);
  EXPECT_EQ(p.x, q.x);
  EXPECT_EQ(p.vz, q.vz);
}

TEST(EdmdEngine, QuenchCarriesTheLayerWithThePlates) {
  // Phase pi/2: the plates jump by A_F - A_I = -0.048 at t = 0; every gap must be unchanged.
  Scene s = parse_scene("[geometry]\nL = 20\n", "t", {"driving.amplitude=0.05", "driving.quench_to=0.002"});
  const double phase = 0.5 * M_PI;
  CalendarEngine engine(s, start(s, phase, -1.0, 9), phase);
  engine.advance_to(0.0);
  ParticleSnapshot before, after;
  engine.snapshot(before);
  const double off_before = engine.drive().amplitude * std::sin(phase);
  engine.set_amplitude(0.002);
  engine.snapshot(after);
  const double off_after = engine.drive().amplitude * std::sin(phase);
  for (std::size_t i = 0; i < before.size(); ++i)
    ASSERT_NEAR(after.z[i] - off_after, before.z[i] - off_before, 1e-12);
  EXPECT_LE(engine.max_overlap(), 1e-9);
  engine.advance_to(2.0);
  EXPECT_LE(engine.max_overlap(), 1e-9);
}

TEST(EdmdEngine, LateTimesAreAsAccurateAsEarlyOnes) {
  // The same run started at t = 0 and at t = 1e5 must execute the same events at the same
  // times relative to the start: the engine's local clock keeps times small however long the
  // run (an absolute clock would resolve only 1.5e-11 at 1e5 and the chaotic dynamics would
  // amplify that). Static plates, so that no phase arithmetic enters the comparison.
  Scene s = parse_scene("[geometry]\nL = 14\n", "t",
                        {"driving.amplitude=0", "restitution.pair=1", "restitution.plate=1"});
  const double t_late = 1e5, phase = 0.4, phase_late = phase;
  std::vector<edmd::EventRecord> a, b;
  edmd::EdmdOptions oa, ob;
  oa.event_log = &a;
  ob.event_log = &b;
  ParticleSnapshot p0 = start(s, phase, 0.0, 13), p1 = p0;
  p1.time = t_late;
  CalendarEngine early(s, p0, phase, oa);
  CalendarEngine late(s, p1, phase_late, ob);
  early.advance_to(250.0);  // across two rebases of the local clock
  late.advance_to(t_late + 250.0);
  ASSERT_GT(a.size(), 2000u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].i, b[k].i) << k;
    ASSERT_EQ(a[k].kind, b[k].kind) << k;
    ASSERT_NEAR(b[k].time - t_late, a[k].time, 3e-11) << k;  // only the log's final addition rounds
  }
}

TEST(EdmdEngine, EnergyConservedAcrossClockRebases) {
  // Elastic, static plates, starting at t = 1e5 and running past several internal rebases.
  Scene s = parse_scene("[geometry]\nL = 12\n", "t",
                        {"driving.amplitude=0", "restitution.pair=1", "restitution.plate=1"});
  ParticleSnapshot p = start(s, 0.0, 1e5, 17);
  CalendarEngine engine(s, p, 0.0);
  ParticleSnapshot q;
  engine.snapshot(q);
  const double e0 = total_energy(s, q);
  for (double t = 1e5 + 50; t <= 1e5 + 450; t += 50) engine.advance_to(t);
  engine.snapshot(q);
  EXPECT_DOUBLE_EQ(q.time, 1e5 + 450);
  EXPECT_NEAR(total_energy(s, q) / e0, 1.0, 1e-10);
  EXPECT_LE(engine.max_overlap(), 1e-9);
}

TEST(EdmdEngine, OneLongStopIsReachedInRebasedSlices) {
  // A caller with no stops in between (no sampling) still gets a small local clock: the
  // engine rebases every rebase_interval within one advance_to.
  Scene s = parse_scene("[geometry]\nL = 12\n", "t",
                        {"driving.amplitude=0", "restitution.pair=1", "restitution.plate=1"});
  CalendarEngine engine(s, start(s, 0.0, 1e5, 17), 0.0);
  ParticleSnapshot q;
  engine.snapshot(q);
  const double e0 = total_energy(s, q);
  engine.advance_to(1e5 + 450);
  EXPECT_GE(engine.origin(), 1e5 + 450 - 2 * CalendarEngine::rebase_interval);
  engine.snapshot(q);
  EXPECT_DOUBLE_EQ(q.time, 1e5 + 450);
  EXPECT_NEAR(total_energy(s, q) / e0, 1.0, 1e-10);
  EXPECT_LE(engine.max_overlap(), 1e-9);
}

TEST(EdmdEngine, RenumberingByCellChangesNothingButMemoryOrder) {
  Scene s = parse_scene("[geometry]\nL = 20\n", "t", {"driving.amplitude=0.05"});
  std::vector<edmd::EventRecord> a, b;
  edmd::EdmdOptions oa, ob;
  oa.event_log = &a;
  ob.event_log = &b;
  ob.renumber_every = 997;
  CalendarEngine plain(s, start(s, 0.9, 0.0, 23), 0.9, oa);
  CalendarEngine sorted(s, start(s, 0.9, 0.0, 23), 0.9, ob);
  plain.advance_to(4.0);
  sorted.advance_to(4.0);
  ASSERT_GT(a.size(), 10000u);
  ASSERT_EQ(a.size(), b.size());
  // A pair predicted by both partners for the same instant is executed from the side with
  // the lower internal index, so the renumbered run may log (j, i) for (i, j): same physics,
  // bit for bit (the impulse is antisymmetric in exact arithmetic and in floating point).
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].time, b[k].time) << "event " << k;
    ASSERT_EQ(a[k].kind, b[k].kind) << "event " << k;
    ASSERT_EQ(std::minmax(a[k].i, a[k].j), std::minmax(b[k].i, b[k].j)) << "event " << k;
  }
  ParticleSnapshot p, q;
  plain.snapshot(p);
  sorted.snapshot(q);
  EXPECT_EQ(p.x, q.x);
  EXPECT_EQ(p.vz, q.vz);
  EXPECT_EQ(p.image_x, q.image_x);
}
