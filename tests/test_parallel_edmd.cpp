// The parallel event-driven engine against the serial one (issue 5): one thread is the serial
// engine; with two threads the executed events are the serial engine's, bit for bit (rollbacks,
// strip moves and extra strips included); runs repeat exactly; the measured physics agrees
// within statistical error; the overlap validator passes.
#include <gtest/gtest.h>

#include <thread>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/pedmd/load_balancer.hpp"
#include "core/pedmd/parallel_engine.hpp"
#include "core/pedmd/strip_partition.hpp"
#include "core/run/statistics.hpp"
#include "parallel_test_util.hpp"

using namespace shaker;
using namespace shaker::testing;
using shaker::pedmd::ParallelEventDrivenEngine;
using shaker::pedmd::ParallelOptions;

TEST(StripPartition, RolesOfColumnsAroundPeriodicBoundaries) {
  using namespace shaker::pedmd;
  const StripPartition p(40, true, 4, 2);  // strips [0, 20) and [20, 40)
  ASSERT_TRUE(p.valid());
  const std::vector<std::uint8_t> r = p.column_roles(0);
  auto has = [&](int c, std::uint8_t f) { return (r[c] & f) != 0; };
  for (int c = 0; c < 20; ++c) EXPECT_TRUE(has(c, role_owned) && has(c, role_known)) << c;
  for (int c : {20, 21, 22, 23, 36, 37, 38, 39}) EXPECT_TRUE(has(c, role_known) && !has(c, role_owned)) << c;
  for (int c : {24, 30, 35}) EXPECT_FALSE(has(c, role_known)) << c;
  // Zones: the two columns at each boundary; the left boundary wraps to column 39.
  for (int c : {39, 0}) EXPECT_TRUE(has(c, role_zone_left)) << c;
  for (int c : {19, 20}) EXPECT_TRUE(has(c, role_zone_right)) << c;
  for (int c : {1, 18, 21, 38}) EXPECT_FALSE(has(c, role_zone_left | role_zone_right)) << c;
  // Bands: within 4 columns of a boundary on either side.
  for (int c : {36, 39, 0, 3, 16, 19, 20, 23}) EXPECT_TRUE(has(c, role_band)) << c;
  for (int c : {4, 15, 24, 35}) EXPECT_FALSE(has(c, role_band)) << c;
  EXPECT_EQ(p.owner_of_column(19), 0);
  EXPECT_EQ(p.owner_of_column(20), 1);
}

TEST(StripPartition, SlitStripsEndAtTheWalls) {
  using namespace shaker::pedmd;
  const StripPartition p(30, false, 4, 2);
  const std::vector<std::uint8_t> r = p.column_roles(0);
  EXPECT_FALSE(p.has_left(0));
  EXPECT_FALSE(r[29] & role_known);  // no wrap in a slit
  EXPECT_FALSE(r[0] & role_zone_left);
  EXPECT_TRUE(r[14] & role_zone_right);
  EXPECT_TRUE(r[18] & role_known);
  EXPECT_FALSE(r[19] & role_known);
}

TEST(LoadBalancer, SplitsTheEventsEvenlyAndKeepsMinimumWidths) {
  using namespace shaker::pedmd;
  // A dense cluster in columns [60, 80) of 100: both strips get half the events.
  std::vector<double> profile(100, 1.0);
  for (int c = 60; c < 80; ++c) profile[c] = 20.0;
  const std::vector<int> first = balance_strips(profile, 2, 10);
  ASSERT_EQ(first.size(), 2u);
  EXPECT_EQ(first[0], 0);
  double a = 0, b = 0;
  for (int c = 0; c < 100; ++c) (c < first[1] ? a : b) += profile[c];
  EXPECT_LT(std::abs(a - b) / (a + b), 0.05);
  // All the load in three columns: the minimum widths win.
  std::vector<double> spike(40, 0.0);
  spike[5] = spike[6] = spike[7] = 100;
  const std::vector<int> f4 = balance_strips(spike, 4, 10);
  for (std::size_t d = 1; d < f4.size(); ++d) EXPECT_GE(f4[d] - f4[d - 1], 10);
  EXPECT_LE(f4.back(), 30);
  EXPECT_NEAR(imbalance({1.0, 1.0}), 0.0, 1e-15);
  EXPECT_NEAR(imbalance({3.0, 1.0}), 0.5, 1e-15);
}

TEST(ParallelEdmd, OneThreadIsTheSerialEngine) {
  const Case& c = kCases[1];
  const Scene s = scene_of(c);
  std::unique_ptr<Engine> one = pedmd::make_parallel_event_driven_engine(s, start(s, 1.1, 0.0, 4), 1.1, 1);
  CalendarEngine serial(s, start(s, 1.1, 0.0, 4), 1.1);
  EXPECT_EQ(one->name(), "event-driven");
  EXPECT_EQ(one->threads(), 1);
  run(*one, c, 0.0, 3.0);
  run(serial, c, 0.0, 3.0);
  expect_same_snapshot(*one, serial);
  const Tally a = one->take_tally(), b = serial.take_tally();
  EXPECT_EQ(a.pair, b.pair);
  EXPECT_EQ(a.virial, b.virial);
}

TEST(ParallelEdmd, FactoryUsesTwoStripsWhereTheyFit) {
  const Scene wide = scene_of(kCases[0]);
  std::unique_ptr<Engine> e = pedmd::make_parallel_event_driven_engine(wide, start(wide, 0.0, 0.0, 1), 0.0, 2);
  EXPECT_EQ(e->threads(), 2);
  EXPECT_EQ(e->domains(), 2);
  // 10 columns cannot hold two strips of 2 x 4 halo + 2 columns, but 40 rows hold two tiles
  // of 10 x 20 cells (a 1 x 2 grid); 10 x 10 cells hold one domain only: the serial engine.
  const Scene narrow = parse_scene("[geometry]\nkind = \"slit\"\nLx = 10\nLy = 40\n", "t", {});
  std::unique_ptr<Engine> f = pedmd::make_parallel_event_driven_engine(narrow, start(narrow, 0.0, 0.0, 1), 0.0, 2);
  EXPECT_EQ(f->threads(), 2);
  EXPECT_EQ(f->domains(), 2);
  const Scene small = parse_scene("[geometry]\nkind = \"slit\"\nLx = 10\nLy = 10\n", "t", {});
  std::unique_ptr<Engine> g = pedmd::make_parallel_event_driven_engine(small, start(small, 0.0, 0.0, 1), 0.0, 2);
  EXPECT_EQ(g->threads(), 1);
  EXPECT_EQ(g->domains(), 1);
}

class SerialEvents : public ::testing::TestWithParam<int> {};

TEST_P(SerialEvents, TwoThreadsExecuteExactlyTheSerialEvents) {
  const Case& c = kCases[GetParam()];
  std::unique_ptr<ParallelEventDrivenEngine> par;
  expect_serial_events(c, options(2, true), c.amplitude > 0.01 && c.quench_to < 0 ? 3.0 : 8.0, 7, par);
  ASSERT_NE(par, nullptr);
  EXPECT_EQ(par->threads(), 2);
  EXPECT_EQ(par->domains(), 2);
  for (auto& [k, v] : par->extra_stats()) std::printf("    %s = %g\n", k.c_str(), v);
}

INSTANTIATE_TEST_SUITE_P(Scenes, SerialEvents, ::testing::Range(0, 5),
                         [](const ::testing::TestParamInfo<int>& i) { return std::string(kCases[i.param].name); });

TEST(ParallelEdmd, RollbacksStripMovesAndMoreStripsKeepTheSerialEvents) {
  // Windows far too long (many failed checks and re-runs), three strips on two threads, the
  // strips moved at every check, the spheres renumbered every 5000 events: still exactly the
  // serial events.
  ParallelOptions o = forcing_options(6.0, 1, 5000);
  o.domains = 3;
  std::unique_ptr<ParallelEventDrivenEngine> par;
  expect_serial_events(kCases[4], o, 3.0, 3, par);
  ASSERT_NE(par, nullptr);
  EXPECT_EQ(par->domains(), 3);
  EXPECT_GT(par->stats().renumberings, 0u);
  EXPECT_GT(par->stats().failed_windows, 0u);
  EXPECT_GT(par->stats().rebalances, 0u);
  EXPECT_GT(par->stats().work.rerun_events, 0u);
}

TEST(WorkerTeam, BarriersThatSleepLoseNoThreadAndNoWrite) {
  // Spin time 0: every waiter but the last sleeps on the futex, the path a loaded machine
  // takes. Each round every thread adds to its slot, then all read every slot after the
  // barrier: a lost wake-up would hang, a barrier passed early would show a stale slot.
  constexpr int threads = 3, rounds = 3000;
  pedmd::Barrier barrier(threads, std::chrono::nanoseconds(0));
  std::vector<long> slot(threads, 0);
  std::vector<long> bad(threads, 0);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (int r = 1; r <= rounds; ++r) {
        slot[t] = r;
        barrier.arrive_and_wait();
        for (int u = 0; u < threads; ++u) bad[t] += slot[u] != r;
        barrier.arrive_and_wait();
      }
    });
  for (auto& p : pool) p.join();
  for (int t = 0; t < threads; ++t) EXPECT_EQ(bad[t], 0) << "thread " << t;
  EXPECT_GT(barrier.sleeps(), 0u);
  // A team runs jobs on all its threads and returns when all are done.
  pedmd::WorkerTeam team(threads);
  std::vector<int> runs(threads, 0);
  for (int j = 0; j < 200; ++j)
    team.run([&](int tid, int nt) {
      EXPECT_EQ(nt, threads);
      ++runs[tid];
    });
  EXPECT_EQ(runs, std::vector<int>(threads, 200));
}

TEST(ParallelEdmd, OneThreadSpellsKeepTheSerialEvents) {
  // On shared cores the engine runs every strip on one thread for a while (docs/parallel.md,
  // "Shared cores"): the same strips through the same windows, so the serial events still,
  // and the wall-clock breakdown still adds up.
  ParallelOptions o = options(2, true);
  o.start_solo = true;
  std::unique_ptr<ParallelEventDrivenEngine> par;
  expect_serial_events(kCases[4], o, 3.0, 11, par);
  ASSERT_NE(par, nullptr);
  EXPECT_EQ(par->threads(), 2);
  EXPECT_EQ(par->domains(), 2);
  const pedmd::ParallelStats& st = par->stats();
  EXPECT_GT(st.solo_s, 0.0);
  EXPECT_NEAR(st.solo_s, st.wall_s, 0.05 * st.wall_s + 1e-3);
  const double phases = st.run_s + st.imbalance_wait_s + st.check_s + st.rerun_s + st.sync_s +
                        st.rebalance_s + st.renumber_s;
  EXPECT_NEAR(phases / par->threads() + st.other_s, st.wall_s, 1e-9 * st.wall_s + 1e-12);
  EXPECT_LE(st.efficiency(), 0.5 + 1e-9) << "one busy thread of two";
  // Switching between the team and one thread every few windows, inside advance_to calls
  // and across them, keeps the serial events too.
  ParallelOptions alt = options(2, true);
  alt.alternate_every = 7;
  expect_serial_events(kCases[1], alt, 3.0, 12, par);
  ASSERT_NE(par, nullptr);
  EXPECT_GT(par->stats().solo_s, 0.0);
  EXPECT_LT(par->stats().solo_s, par->stats().wall_s);
  EXPECT_GT(par->stats().windows, 28u);
}

TEST(ParallelEdmd, OneLongStopTakesTheSerialEnginesSlicesAndRebases) {
  // One advance_to across two rebases of the local clock: the parallel engine cuts it into
  // the serial engine's slices, so both rebase at the same moments and end bit for bit equal.
  const Case& c = kCases[0];
  const Scene s = scene_of(c);
  CalendarEngine serial(s, start(s, 0.4, 0.0, 5), 0.4);
  ParallelEventDrivenEngine par(s, start(s, 0.4, 0.0, 5), 0.4, options(2, false));
  const double t_end = 2.5 * CalendarEngine::rebase_interval;
  serial.advance_to(t_end);
  par.advance_to(t_end);
  EXPECT_GE(serial.origin(), 2 * CalendarEngine::rebase_interval);
  expect_same_snapshot(serial, par);
  EXPECT_LE(par.max_overlap(), 1e-9);
}

TEST(ParallelEdmd, RunsWithTwoThreadsAreReproducible) {
  const Case& c = kCases[4];
  const Scene s = scene_of(c);
  ParallelEventDrivenEngine a(s, start(s, 2.0, -1.0, 5), 2.0, options(2, false));
  ParallelEventDrivenEngine b(s, start(s, 2.0, -1.0, 5), 2.0, options(2, false));
  run(a, c, 0.0, 4.0);
  run(b, c, 0.0, 4.0);
  expect_same_snapshot(a, b);
  const Tally ta = a.take_tally(), tb = b.take_tally();
  EXPECT_EQ(ta.pair, tb.pair);
  EXPECT_EQ(ta.virial, tb.virial);
  EXPECT_EQ(a.stats().windows, b.stats().windows);
  EXPECT_EQ(a.stats().failed_windows, b.stats().failed_windows);
}

namespace {

/// Time series of one run: T, T_z (bin centres), P_int, P_wall, collision rate (bins), and the
/// density profile rho_z.
struct Measured {
  std::vector<double> T, Tz, Pint, Pwall, rc;
  std::vector<std::vector<double>> rho_z;  ///< per bin of z: fraction of spheres, per sample
};

Measured measure(Engine& e, const Scene& s, double t_from, double t_to, double bin) {
  Measured m;
  const int zb = 8;
  m.rho_z.assign(zb, {});
  ParticleSnapshot p;
  const double n = static_cast<double>(s.N);
  e.advance_to(t_from);
  e.take_tally();
  for (double t = t_from; t + bin <= t_to + 1e-9; t += bin) {
    e.advance_to(t + 0.5 * bin);
    e.snapshot(p);
    double sxy = 0, sz = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      sxy += p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i];
      sz += p.vz[i] * p.vz[i];
    }
    m.T.push_back(s.mass * sxy / (2 * n));
    m.Tz.push_back(s.mass * sz / n);
    const double A = s.amplitude_at(t);
    const double off = A * std::sin(s.driving.omega * (t + 0.5 * bin) + 0.4);
    const double band = s.Lz - s.diameter, z_lo = -0.5 * band;
    std::vector<double> h(zb, 0.0);
    for (std::size_t i = 0; i < p.size(); ++i)
      h[std::clamp(static_cast<int>((p.z[i] - off - z_lo) / band * zb), 0, zb - 1)] += 1.0 / n;
    for (int b = 0; b < zb; ++b) m.rho_z[b].push_back(h[b]);
    e.advance_to(t + bin);
    const Tally tl = e.take_tally();
    m.Pint.push_back(tl.virial / (2 * s.area() * bin));
    m.Pwall.push_back(tl.wall_impulse / (2 * s.Ly * bin));
    m.rc.push_back(2.0 * tl.pair / (n * bin));
  }
  return m;
}

}  // namespace

TEST(ParallelEdmd, PhysicsAgreesWithTheSerialEngineWithinStatisticalError) {
  // Independent realizations (different seeds) for the two engines, so this is a genuine
  // statistical comparison: per realization the block mean and block error of each observable,
  // then the mean over realizations; the two engines must agree within 4 combined standard
  // errors. (With the same seed they agree to roundoff: see TwoThreadsExecuteExactly...)
  const int seeds = 3;
  for (const Case& c : kCases) {
    const Scene s = scene_of(c);
    const bool quench = c.quench_to >= 0;
    const double t0 = quench ? -1.0 : 0.0, t_from = quench ? 0.0 : 1.0, t_to = t_from + 3.0;
    std::vector<Measured> ms, mp;
    for (int k = 0; k < seeds; ++k) {
      const double phase = 0.4;
      CalendarEngine serial(s, start(s, phase, t0, 100 + k), phase);
      ParallelEventDrivenEngine par(s, start(s, phase, t0, 200 + k), phase, options(2, false));
      if (quench) {
        serial.advance_to(0.0);
        serial.set_amplitude(c.quench_to);
        par.advance_to(0.0);
        par.set_amplitude(c.quench_to);
      }
      ms.push_back(measure(serial, s, t_from, t_to, 0.1));
      mp.push_back(measure(par, s, t_from, t_to, 0.1));
      EXPECT_LE(par.max_overlap(), 1e-9) << c.name;
    }
    auto compare = [&](const std::string& what, auto get) {
      double ma = 0, mb = 0, ea = 0, eb = 0;
      for (int k = 0; k < seeds; ++k) {
        const MeanError x = block_average(get(ms[k]), 6), y = block_average(get(mp[k]), 6);
        ma += x.mean / seeds;
        mb += y.mean / seeds;
        ea += x.stderr_ * x.stderr_;
        eb += y.stderr_ * y.stderr_;
      }
      const double err = std::sqrt((ea + eb) / (seeds * seeds));
      if (what == "P_wall" && s.geometry == Geometry::bulk) {
        EXPECT_EQ(ma, 0.0);
        EXPECT_EQ(mb, 0.0);
        return;
      }
      EXPECT_GT(err, 0.0) << c.name << " " << what;
      EXPECT_LE(std::abs(ma - mb), 4.0 * err) << c.name << " " << what;
      if (what.rfind("rho_z", 0) != 0)
        std::printf("    %-18s %-7s serial %.5g  parallel %.5g  +- %.2g\n", c.name, what.c_str(), ma, mb, err);
    };
    compare("T", [](const Measured& m) { return std::span<const double>(m.T); });
    compare("T_z", [](const Measured& m) { return std::span<const double>(m.Tz); });
    compare("P_int", [](const Measured& m) { return std::span<const double>(m.Pint); });
    compare("P_wall", [](const Measured& m) { return std::span<const double>(m.Pwall); });
    compare("r_c", [](const Measured& m) { return std::span<const double>(m.rc); });
    for (int b = 0; b < 8; ++b)
      compare("rho_z[" + std::to_string(b) + "]",
              [b](const Measured& m) { return std::span<const double>(m.rho_z[b]); });
  }
}
