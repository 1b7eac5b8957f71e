// Cost per snapshot of the analyses of docs/model.md "Measurements" at the reference densities:
// h(r) (fast estimator, one-shot and with a reused PairCounter; reference for the small
// system), Voronoi densities (voro++), for N = 5 000 (L = 100) and
// N = 80 000 (L = 400), rho = 0.5; S(k) one-shot for the large one and with a reused
// workspace for both.
// Points are uniform random (the cost depends on N and rho only), fixed seed.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "core/analysis/pair_correlation.hpp"
#include "core/analysis/structure_factor.hpp"
#include "core/analysis/voronoi_density.hpp"

namespace sa = shaker::analysis;

namespace {

struct Snapshot {
  double l;
  std::vector<double> x, y;
};

/// n uniform random points in an l x l box (fixed seed); rho = n / l^2 = 0.5 for both sizes.
Snapshot make_snapshot(std::size_t n, double l) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, l);
  Snapshot s{l, {}, {}};
  for (std::size_t i = 0; i < n; ++i) {
    s.x.push_back(u(rng));
    s.y.push_back(u(rng));
  }
  return s;
}

const Snapshot& snapshot(std::int64_t n) {
  static const Snapshot small = make_snapshot(5000, 100.0);
  static const Snapshot large = make_snapshot(80000, 400.0);
  if (n > 80000) {  // L = 1600: made only when asked for (1.28 million points)
    static const Snapshot huge = make_snapshot(1280000, 1600.0);
    return huge;
  }
  return n <= 5000 ? small : large;
}

void BM_PairCorrelationFast(benchmark::State& state) {
  const Snapshot& s = snapshot(state.range(0));
  const sa::PairCorrelationOptions o{.lx = s.l, .ly = s.l, .dr = double(state.range(1)) / 10.0};
  for (auto _ : state) benchmark::DoNotOptimize(sa::pair_correlation(s.x, s.y, o));
  state.counters["N"] = double(s.x.size());
  state.counters["dr"] = o.dr;
}
// Args: {N, 10 dr}.
BENCHMARK(BM_PairCorrelationFast)
    ->Args({5000, 1})
    ->Args({5000, 5})
    ->Args({80000, 1})
    ->Args({80000, 2})
    ->Args({80000, 5})
    ->Unit(benchmark::kMillisecond);

/// One PairCounter reused over snapshots (what the observer does): no per-snapshot setup.
void BM_PairCounter(benchmark::State& state) {
  const Snapshot& s = snapshot(state.range(0));
  const sa::PairCorrelationOptions o{.lx = s.l,
                                     .ly = s.l,
                                     .dr = double(state.range(1)) / 10.0,
                                     .grid_spacing = double(state.range(2)) / 100.0};
  sa::PairCounter counter(o);
  sa::PairHistogram h = sa::make_pair_histogram(o);
  counter.accumulate(s.x, s.y, h);  // the workspace is made at the first snapshot
  for (auto _ : state) counter.accumulate(s.x, s.y, h);
  state.counters["N"] = double(s.x.size());
  state.counters["dr"] = o.dr;
  state.counters["a"] = o.grid_spacing;
}
// Args: {N, 10 dr, 100 a}; a = 0.25 is the observer's grid above N = 4000.
BENCHMARK(BM_PairCounter)
    ->Args({5000, 1, 25})
    ->Args({80000, 1, 10})
    ->Args({80000, 1, 25})
    ->Args({1280000, 1, 25})  // L = 1600 (h(r) up to L/2 within 1 s per snapshot)
    ->Args({1280000, 1, 50})  // the observer's grid at L = 1600: a = L / 3200
    ->Unit(benchmark::kMillisecond);

void BM_PairCorrelationReference(benchmark::State& state) {
  const Snapshot& s = snapshot(5000);
  const sa::PairCorrelationOptions o{.lx = s.l, .ly = s.l, .dr = 0.1};
  for (auto _ : state) benchmark::DoNotOptimize(sa::pair_correlation_reference(s.x, s.y, o));
  state.counters["N"] = double(s.x.size());
}
BENCHMARK(BM_PairCorrelationReference)->Unit(benchmark::kMillisecond);

void BM_Voronoi(benchmark::State& state) {  // voro++ (the issue asks for a library)
  const Snapshot& s = snapshot(state.range(0));
  const sa::VoronoiOptions o{.lx = s.l, .ly = s.l};
  for (auto _ : state) benchmark::DoNotOptimize(sa::voronoi_density(s.x, s.y, o));
  state.counters["N"] = double(s.x.size());
}
BENCHMARK(BM_Voronoi)->Arg(5000)->Arg(80000)->Unit(benchmark::kMillisecond);

void BM_StructureFactorFft(benchmark::State& state) {
  const Snapshot& s = snapshot(80000);
  const sa::StructureFactorOptions o{.lx = s.l, .ly = s.l, .k_max = 2.0 * std::numbers::pi};
  for (auto _ : state) benchmark::DoNotOptimize(sa::structure_factor(s.x, s.y, o));
  state.counters["N"] = double(s.x.size());
}
BENCHMARK(BM_StructureFactorFft)->Unit(benchmark::kMillisecond);

/// One StructureFactorFft reused over snapshots (what the observer does).
void BM_StructureFactorWorkspace(benchmark::State& state) {
  const Snapshot& s = snapshot(state.range(0));
  const sa::StructureFactorOptions o{.lx = s.l, .ly = s.l, .k_max = 2.0 * std::numbers::pi};
  sa::StructureFactorFft fft(o);
  sa::StructureFactorSums sums = sa::make_structure_factor_sums(o);
  fft.accumulate(s.x, s.y, sums);
  for (auto _ : state) fft.accumulate(s.x, s.y, sums);
  state.counters["N"] = double(s.x.size());
}
BENCHMARK(BM_StructureFactorWorkspace)->Arg(5000)->Arg(80000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
