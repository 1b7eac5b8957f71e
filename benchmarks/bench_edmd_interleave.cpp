// How much could a serial engine gain by processing two independent events interleaved?
// (issue 2: the one-core target; docs/benchmarks.md.) An upper bound, without any causality
// guard: two independent boxes (seeds 17 and 18, bulk A3) driven on one core, either
//   sequential   all of box a's calendar entries, then all of box b's, or
//   alternating  one entry of a, one of b, and so on,
// the same entries either way. Alternating lets the out-of-order core start one box's next
// event (its calendar pop, its loads) while the other box's event is still in flight, which a
// single calendar cannot do: there each pop waits for the previous event's re-scheduling. The
// ratio of the two is the most that interleaving events at the event level can give (less the
// cache pressure of a second box, which a real one-box scheme would not have at L = 100).
// Each case equilibrates for 1 tau0 (untimed), then times SHAKER_BENCH_EVENTS entries per box
// (default 1.5e6). For the ratio run the cases interleaved:
//   build/benchmarks/bench_edmd_interleave --benchmark_repetitions=3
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
using Engine = edmd::EventDrivenEngine<edmd::CalendarQueue>;

std::unique_ptr<Engine> equilibrated_box(const Scene& s, std::uint64_t seed) {
  const double phase = 1.0, equilibrate = 1.0;
  ParticleSnapshot init = initial_state(
      s, s.driving.amplitude * std::sin(s.driving.omega * -equilibrate + phase), 1.0, seed);
  init.time = -equilibrate;
  auto e = std::make_unique<Engine>(s, init, phase);
  e->advance_to(0.0);
  e->take_tally();
  return e;
}

void run_case(benchmark::State& state, double L, bool alternating) {
  const Scene s = parse_scene("[geometry]\nL = " + std::to_string(L) + "\n", "bench",
                              {"driving.amplitude=0.05"});
  const char* env = std::getenv("SHAKER_BENCH_EVENTS");
  const long entries = static_cast<long>(env ? std::atof(env) : 1.5e6);
  for (auto _ : state) {
    state.PauseTiming();
    auto a = equilibrated_box(s, 17), b = equilibrated_box(s, 18);
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    if (alternating) {
      for (long k = 0; k < entries; ++k) {
        a->step();
        b->step();
      }
    } else {
      for (long k = 0; k < entries; ++k) a->step();
      for (long k = 0; k < entries; ++k) b->step();
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.PauseTiming();
    const Tally ta = a->take_tally(), tb = b->take_tally();
    const double physical = static_cast<double>(ta.pair + ta.plate + tb.pair + tb.plate);
    state.counters["N"] = static_cast<double>(s.N);
    state.counters["events_per_second"] = physical / wall;
    state.counters["entries_per_second"] = 2.0 * static_cast<double>(entries) / wall;
    state.ResumeTiming();
  }
}

const int registered = [] {
  for (double L : {20.0, 100.0, 400.0})
    for (bool alternating : {false, true}) {
      const std::string name = std::string(alternating ? "alternating" : "sequential") +
                               "/L:" + std::to_string(static_cast<int>(L));
      benchmark::RegisterBenchmark(name.c_str(), [L, alternating](benchmark::State& st) {
        run_case(st, L, alternating);
      })->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
    }
  return 0;
}();

}  // namespace

BENCHMARK_MAIN();
