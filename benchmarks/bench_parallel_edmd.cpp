// Events per second of the parallel event-driven engine against the serial one (issues 5, 21,
// "Benchmarks"): bulk boxes L = 100, 200, 400, 800, 1600 at A1 = 0.002 and A3 = 0.05 and the
// strong-cooling quench A3 -> A1, for
//   serial   the serial engine (what threads = 1 gives: the factory returns it),
//   p1d1     the parallel engine on 1 thread with 1 strip: the cost of its window machinery,
//   p1d2     1 thread running 2 strips: all the work of the 2-strip scheme on one core
//            (halo, journal, checks), so p1d2/serial is the work overhead, independent of
//            how busy the machine is,
//   p2d2     2 threads, 2 strips: the real thing,
//   p1t4     1 thread running 2 x 2 tiles: the work of the tile scheme (corners included),
//   p2t4     2 threads, 2 x 2 tiles,
//   pNauto   N threads (4 ... 64), the grid the model chooses (for a machine with the cores),
//   p1autoN  1 thread running the N domains (4, 16, 64) of that grid: their work (halo,
//            zones, failed windows, counted) and memory, on any machine.
// Each case equilibrates (untimed, SHAKER_BENCH_EQUILIBRATE tau0, default 3 at A1 and 1 at A3),
// then times a production of about 3e6 events (SHAKER_BENCH_EVENTS overrides), stopped early
// after SHAKER_BENCH_TIME_LIMIT seconds (events/s then counts what ran).
// memory_per_sphere_bytes is the process's peak resident set over N: run one case per process
// (benchmarks/parallel_scaling.py does) for it to be that case's.
// Counters: events_per_second = (pair + plate + wall) per wall second (the definition),
// all_events_per_second includes cell crossings; halo/zone/rerun fractions of the events a
// thread executed; failed_windows, rebalances; and the seconds (summed over threads) spent
// running, waiting at the barrier after the run (imbalance), checking, re-running, refreshing.
//
//   build-par/benchmarks/bench_parallel_edmd --benchmark_filter='L:400'
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>

#include <sys/resource.h>

#include "core/edmd/edmd_engine.hpp"
#include "core/engine/initial_state.hpp"
#include "core/pedmd/parallel_engine.hpp"
#include "core/scene/scene_toml.hpp"

namespace {

using namespace shaker;

constexpr double kA1 = 0.002, kA3 = 0.05;

/// A variant: threads, and the tile grid (0 x 0: the model's choice for `threads` domains).
struct Variant {
  std::string name;
  int threads, tiles_x, tiles_y;
  int domains = 0;  ///< with tiles 0 x 0: this many domains on the model's grid (0: one per thread)
};

double peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return 1024.0 * static_cast<double>(u.ru_maxrss);
}

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

void run_case(benchmark::State& state, double L, int regime, const Variant& variant) {
  // regime 0: A1 steady, 1: A3 steady, 2: quench A3 -> A1 at t = 0.
  const double amplitude = regime == 0 ? kA1 : kA3;
  std::vector<std::string> set = {"driving.amplitude=" + std::to_string(amplitude)};
  if (regime == 2) set.push_back("driving.quench_to=" + std::to_string(kA1));
  const Scene s = parse_scene("[geometry]\nL = " + std::to_string(L) + "\n", "bench", set);
  const double phase = 1.0;
  // Events per sphere per tau0 in steady state (pair + plate + cell): ~3.3 at A1, ~35 at A3.
  const double per_sphere = regime == 0 ? 3.3 : regime == 1 ? 35.0 : 12.0;
  const double production = env_or("SHAKER_BENCH_EVENTS", 3e6) / (per_sphere * static_cast<double>(s.N));
  const double equilibrate = env_or("SHAKER_BENCH_EQUILIBRATE", regime == 0 ? 3.0 : 1.0);
  const double time_limit = env_or("SHAKER_BENCH_TIME_LIMIT", 1e30);
  for (auto _ : state) {
    state.PauseTiming();
    ParticleSnapshot init =
        initial_state(s, amplitude * std::sin(s.driving.omega * -equilibrate + phase), 1.0, 17);
    init.time = -equilibrate;
    std::unique_ptr<Engine> e;
    pedmd::ParallelEventDrivenEngine* par = nullptr;
    if (variant.threads == 0) {
      e = std::make_unique<edmd::EventDrivenEngine<edmd::CalendarQueue>>(s, init, phase);
    } else {
      pedmd::ParallelOptions o;
      o.threads = variant.threads;
      o.tiles_x = variant.tiles_x;
      o.tiles_y = variant.tiles_y;
      o.domains = variant.domains;
      o.adaptive = false;  // measure the threads as asked, not the shared-cores fallback
      // The window length (events per sphere of a domain, and the cap per domain): the
      // engine's defaults unless asked (the trade of refresh and journal against failures).
      o.window_events_per_sphere = env_or("SHAKER_BENCH_WINDOW_PER_SPHERE", o.window_events_per_sphere);
      o.window_events = env_or("SHAKER_BENCH_WINDOW_EVENTS", o.window_events);
      auto p = std::make_unique<pedmd::ParallelEventDrivenEngine>(s, init, phase, o);
      par = p.get();
      e = std::move(p);
    }
    // The engine holds its own copy: the harness's input is not part of the peak measured.
    init = ParticleSnapshot{};
    e->advance_to(0.0);
    if (regime == 2) e->set_amplitude(kA1);
    e->take_tally();
    const pedmd::ParallelStats before = par ? par->stats() : pedmd::ParallelStats{};
    const int steps = 20;
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    double wall = 0;
    for (int k = 1; k <= steps && wall < time_limit; ++k) {
      e->advance_to(production * k / steps);
      wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    state.PauseTiming();
    const Tally t = e->take_tally();
    const double physical = static_cast<double>(t.pair + t.plate + t.wall);
    state.counters["N"] = static_cast<double>(s.N);
    state.counters["wall_s"] = wall;
    state.counters["events_per_second"] = physical / wall;
    state.counters["all_events_per_second"] = (physical + static_cast<double>(t.cell)) / wall;
    state.counters["threads"] = e->threads();
    state.counters["domains"] = e->domains();
    state.counters["memory_per_sphere_bytes"] = peak_rss_bytes() / static_cast<double>(s.N);
    state.counters["events"] = physical;
    if (par) {
      state.counters["tiles_x"] = par->partition().tiles_x();
      state.counters["tiles_y"] = par->partition().tiles_y();
      const pedmd::ParallelStats& a = par->stats();
      const double ev = std::max(1.0, static_cast<double>(a.work.events - before.work.events));
      state.counters["halo_fraction"] = (a.work.halo_events - before.work.halo_events) / ev;
      state.counters["zone_fraction"] = (a.work.zone_events - before.work.zone_events) / ev;
      state.counters["rerun_fraction"] = (a.work.rerun_events - before.work.rerun_events) / ev;
      state.counters["windows"] = static_cast<double>(a.windows - before.windows);
      // Events the busiest strip executed beyond the mean, per event: the imbalance in events.
      state.counters["excess_fraction"] = (a.excess_events - before.excess_events) * e->domains() / ev;
      state.counters["failed_windows"] = static_cast<double>(a.failed_windows - before.failed_windows);
      state.counters["rebalances"] = static_cast<double>(a.rebalances - before.rebalances);
      state.counters["compactions"] = static_cast<double>(a.work.compactions - before.work.compactions);
      for (const auto& [k, v] : par->extra_stats())
        if (k == "domain_slots_per_sphere") state.counters["slots_per_sphere"] = v;
      state.counters["s_run"] = a.run_s - before.run_s;
      state.counters["s_run_cpu"] = a.run_cpu_s - before.run_cpu_s;
      state.counters["s_wait"] = a.imbalance_wait_s - before.imbalance_wait_s;
      state.counters["s_check"] = a.check_s - before.check_s;
      state.counters["s_rerun"] = a.rerun_s - before.rerun_s;
      state.counters["s_sync"] = a.sync_s - before.sync_s;
      state.counters["s_rebalance"] = a.rebalance_s - before.rebalance_s;
      for (std::size_t k = 0; k < a.thread_run_s.size(); ++k) {
        const double b0 = k < before.thread_run_s.size() ? before.thread_run_s[k] : 0.0;
        const double w0 = k < before.thread_wait_s.size() ? before.thread_wait_s[k] : 0.0;
        state.counters["s_run_thread" + std::to_string(k)] = a.thread_run_s[k] - b0;
        state.counters["s_wait_thread" + std::to_string(k)] = a.thread_wait_s[k] - w0;
      }
    }
    state.ResumeTiming();
  }
}

const int registered = [] {
  const char* regime[] = {"A1", "A3", "quench_A3_A1"};
  std::vector<Variant> variants = {{"serial", 0, 0, 0}, {"p1d1", 1, 1, 1}, {"p1d2", 1, 2, 1},
                                   {"p2d2", 2, 2, 1},   {"p1t4", 1, 2, 2}, {"p2t4", 2, 2, 2}};
  for (int p : {4, 8, 16, 32, 64}) variants.push_back({"p" + std::to_string(p) + "auto", p, 0, 0});
  for (int d : {4, 16, 64}) variants.push_back({"p1auto" + std::to_string(d), 1, 0, 0, d});
  for (double L : {100.0, 200.0, 400.0, 800.0, 1600.0})
    for (int r = 0; r < 3; ++r)
      for (const Variant& v : variants) {
        const std::string name = std::string("parallel_edmd/L:") + std::to_string(static_cast<int>(L)) + "/" +
                                 regime[r] + "/" + v.name;
        benchmark::RegisterBenchmark(name.c_str(), [L, r, v](benchmark::State& st) {
          run_case(st, L, r, v);
        })->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);
      }
  return 0;
}();

}  // namespace

BENCHMARK_MAIN();
