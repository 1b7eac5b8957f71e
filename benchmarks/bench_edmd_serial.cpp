// One-core throughput of the serial event-driven engine by event calendar (issue 2,
// "Benchmarks"): bulk boxes L = 100 and 400 at A1 = 0.002 and A3 = 0.05, steady state, with
//   calendar   the production calendar queue (core/edmd/calendar_queue.hpp),
//   heap       the 4-ary indexed heap it replaced.
// Both execute the identical event sequence (tested), so the ratio of their times is the cost
// of the calendar alone. Each case equilibrates (untimed), then times a production window of
// about 3e6 events (SHAKER_BENCH_EVENTS overrides). Counters: events_per_second = (pair +
// plate + wall) per wall second (the definition), all_events_per_second adds cell
// crossings. For A/B ratios run the cases interleaved:
//   build/benchmarks/bench_edmd_serial --benchmark_repetitions=3
//       --benchmark_enable_random_interleaving=true   (one command line)
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>

#include "core/edmd/edmd_engine.hpp"
#include "core/engine/initial_state.hpp"
#include "core/scene/scene_toml.hpp"

namespace {

using namespace shaker;

template <class Queue>
void run_case(benchmark::State& state, double L, double amplitude) {
  const Scene s = parse_scene("[geometry]\nL = " + std::to_string(L) + "\n", "bench",
                              {"driving.amplitude=" + std::to_string(amplitude)});
  const double phase = 1.0;
  const double per_sphere = amplitude < 0.01 ? 3.3 : 35.0;  // events per sphere per tau0
  const char* env = std::getenv("SHAKER_BENCH_EVENTS");
  const double production = (env ? std::atof(env) : 3e6) / (per_sphere * static_cast<double>(s.N));
  const double equilibrate = amplitude < 0.01 ? 3.0 : 1.0;
  for (auto _ : state) {
    state.PauseTiming();
    ParticleSnapshot init =
        initial_state(s, amplitude * std::sin(s.driving.omega * -equilibrate + phase), 1.0, 17);
    init.time = -equilibrate;
    edmd::EdmdOptions options;
    if (const char* r = std::getenv("SHAKER_RENUMBER_EVERY"))  // events between renumberings
      options.renumber_every = std::strtoull(r, nullptr, 10);
    edmd::EventDrivenEngine<Queue> e(s, init, phase, options);
    e.advance_to(0.0);
    e.take_tally();
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    e.advance_to(production);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.PauseTiming();
    const Tally t = e.take_tally();
    const double physical = static_cast<double>(t.pair + t.plate + t.wall);
    state.counters["N"] = static_cast<double>(s.N);
    state.counters["events_per_second"] = physical / wall;
    state.counters["all_events_per_second"] = (physical + static_cast<double>(t.cell)) / wall;
    state.ResumeTiming();
  }
}

const int registered = [] {
  for (double L : {100.0, 400.0})
    for (double A : {0.002, 0.05}) {
      const std::string tag = "L:" + std::to_string(static_cast<int>(L)) + (A < 0.01 ? "/A1" : "/A3");
      benchmark::RegisterBenchmark(("calendar/" + tag).c_str(), [L, A](benchmark::State& st) {
        run_case<edmd::CalendarQueue>(st, L, A);
      })->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
      benchmark::RegisterBenchmark(("heap/" + tag).c_str(), [L, A](benchmark::State& st) {
        run_case<edmd::MinHeapQueue>(st, L, A);
      })->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
    }
  return 0;
}();

}  // namespace

BENCHMARK_MAIN();
