// Cost per snapshot of the analyses of PHYSICS.md "Measurements" at the reference densities:
// h(r) (fast estimator; reference for the small system) and Voronoi densities, for
// N = 5 000 (L = 100) and N = 80 000 (L = 400), rho = 0.5; S(k) for the large one.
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

void BM_PairCorrelationReference(benchmark::State& state) {
  const Snapshot& s = snapshot(5000);
  const sa::PairCorrelationOptions o{.lx = s.l, .ly = s.l, .dr = 0.1};
  for (auto _ : state) benchmark::DoNotOptimize(sa::pair_correlation_reference(s.x, s.y, o));
  state.counters["N"] = double(s.x.size());
}
BENCHMARK(BM_PairCorrelationReference)->Unit(benchmark::kMillisecond);

void BM_Voronoi(benchmark::State& state) {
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

}  // namespace

BENCHMARK_MAIN();
