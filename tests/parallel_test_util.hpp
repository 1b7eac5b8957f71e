#pragma once
// Helpers of the parallel engine's serial-equivalence tests (test_parallel_edmd.cpp for
// strips, test_parallel_tiles.cpp for 2-D tiles): the scenes, and the comparison of a
// parallel run's event log and final state with the serial engine's, bit for bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "core/pedmd/parallel_engine.hpp"
#include "edmd_test_util.hpp"

namespace shaker::testing {

using shaker::pedmd::ParallelEventDrivenEngine;
using shaker::pedmd::ParallelOptions;

struct Case {
  const char* name;
  const char* geometry;
  double amplitude;
  double quench_to;  ///< < 0: no quench
};

inline const Case kCases[] = {
    {"bulk_A1", "[geometry]\nL = 48\n", 0.002, -1},
    {"bulk_A3", "[geometry]\nL = 48\n", 0.05, -1},
    {"slit_A1", "[geometry]\nkind = \"slit\"\nLx = 48\nLy = 48\n", 0.002, -1},
    {"slit_A3", "[geometry]\nkind = \"slit\"\nLx = 48\nLy = 48\n", 0.05, -1},
    {"bulk_quench_A3_A1", "[geometry]\nL = 48\n", 0.05, 0.002},
};

inline Scene scene_of(const Case& c) {
  std::vector<std::string> set = {"driving.amplitude=" + std::to_string(c.amplitude)};
  if (c.quench_to >= 0) set.push_back("driving.quench_to=" + std::to_string(c.quench_to));
  return parse_scene(c.geometry, "t", set);
}

inline ParallelOptions options(int threads, bool log) {
  ParallelOptions o;
  o.threads = threads;
  o.event_log = log;
  return o;
}

/// Two threads with the event log, on options that force the scheme's rare paths: a halo of
/// 2 columns and windows of `events_per_sphere` (long enough to fail and be re-run), the cuts
/// moved every `rebalance_every` checks at any imbalance, the spheres renumbered every
/// `renumber_every` events.
inline ParallelOptions forcing_options(double events_per_sphere, int rebalance_every,
                                       std::uint64_t renumber_every) {
  ParallelOptions o = options(2, true);
  o.halo = 2;
  o.window_events_per_sphere = events_per_sphere;
  o.window_events = 1e9;
  o.rebalance_every = rebalance_every;
  o.rebalance_threshold = 0.0;
  o.renumber_every = renumber_every;
  return o;
}

/// Sorted by (time, sphere, partner, kind), each pair event named by (smaller, larger) sphere: a
/// renumbering may break an exact time tie between the two spheres' plans for the same
/// collision the other way, which changes only which of the two is listed first.
inline void sort_log(std::vector<edmd::EventRecord>& v) {
  for (auto& e : v)
    if (e.kind == edmd::EventKind::pair && e.i > e.j) std::swap(e.i, e.j);
  std::sort(v.begin(), v.end(), [](const edmd::EventRecord& a, const edmd::EventRecord& b) {
    if (a.time != b.time) return a.time < b.time;
    if (a.i != b.i) return a.i < b.i;
    if (a.j != b.j) return a.j < b.j;
    return a.kind < b.kind;
  });
}

/// Runs [t0, t_quench) at A_I, applies the quench (if any) at t_quench, runs to t_end.
inline void run(Engine& e, const Case& c, double t_quench, double t_end) {
  e.advance_to(t_quench);
  if (c.quench_to >= 0) e.set_amplitude(c.quench_to);
  for (double t = t_quench + 0.25; t < t_end + 1e-9; t += 0.25) e.advance_to(t);
}

inline void expect_same_snapshot(const Engine& a, const Engine& b) {
  ParticleSnapshot p, q;
  a.snapshot(p);
  b.snapshot(q);
  ASSERT_EQ(p.size(), q.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_EQ(p.x[i], q.x[i]) << "sphere " << i;
    ASSERT_EQ(p.y[i], q.y[i]) << "sphere " << i;
    ASSERT_EQ(p.z[i], q.z[i]) << "sphere " << i;
    ASSERT_EQ(p.vx[i], q.vx[i]) << "sphere " << i;
    ASSERT_EQ(p.vy[i], q.vy[i]) << "sphere " << i;
    ASSERT_EQ(p.vz[i], q.vz[i]) << "sphere " << i;
    ASSERT_EQ(p.image_x[i], q.image_x[i]) << "sphere " << i;
    ASSERT_EQ(p.image_y[i], q.image_y[i]) << "sphere " << i;
  }
}

/// The serial engine and a parallel one with options `o` from the same start; compares the
/// event logs (sorted by time, sphere) and the final states bit for bit.
inline void expect_serial_events(const Case& c, ParallelOptions o, double t_end, std::uint64_t seed,
                          std::unique_ptr<ParallelEventDrivenEngine>& out) {
  const Scene s = scene_of(c);
  const double phase = 0.3 + 0.1 * static_cast<double>(seed);
  std::vector<edmd::EventRecord> serial_log;
  edmd::EdmdOptions so;
  so.event_log = &serial_log;
  const double t0 = c.quench_to >= 0 ? -1.0 : 0.0;
  CalendarEngine serial(s, start(s, phase, t0, seed), phase, so);
  o.event_log = true;
  out = std::make_unique<ParallelEventDrivenEngine>(s, start(s, phase, t0, seed), phase, o);
  ParallelEventDrivenEngine& par = *out;
  run(serial, c, 0.0, t_end);
  run(par, c, 0.0, t_end);
  std::vector<edmd::EventRecord> a = serial_log, b = par.event_log();
  sort_log(a);
  sort_log(b);
  ASSERT_GT(a.size(), 20000u) << c.name;
  ASSERT_EQ(a.size(), b.size()) << c.name;
  for (std::size_t k = 0; k < a.size(); ++k) ASSERT_EQ(a[k], b[k]) << c.name << ": event " << k;
  expect_same_snapshot(serial, par);
  const Tally ts = serial.take_tally(), tp = par.take_tally();
  EXPECT_EQ(ts.pair, tp.pair);
  EXPECT_EQ(ts.plate, tp.plate);
  EXPECT_EQ(ts.wall, tp.wall);
  EXPECT_EQ(ts.cell, tp.cell);
  EXPECT_EQ(ts.collapse, tp.collapse);
  EXPECT_NEAR(ts.virial, tp.virial, 1e-9 * std::abs(ts.virial));  // summed in another order
  EXPECT_NEAR(ts.wall_impulse, tp.wall_impulse, 1e-9 * std::abs(ts.wall_impulse));
  EXPECT_LE(par.max_overlap(), 1e-9);
}

}  // namespace shaker::testing
