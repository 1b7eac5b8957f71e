// Observer costs (core/observe/) at the sampling rates of the studies (issue: measurements,
// "Benchmarks"; target: observers <= 10% of engine time):
//  - BM_StudyRun/<study>/<run>/<observers on>: one realization of a study scene of the small
//    budget, with its observers (and snapshots) and with every observer off; the difference of
//    the two CPU times is the observers' cost (compare the pairs of rows). The event counts
//    agree (exactly in short runs; rounding at the stops lets long chaotic runs drift apart).
//  - BM_ObserverSnapshot/<observer>/<N>: cost of one on_snapshot call per observer, uniform
//    random points at rho = 0.5 (h(r): the observer's estimator: exact cells for N <= 4000,
//    cells + FFT above; N = 5 000 and 80 000 as in the issue).
// Voronoi and the bare h(r) estimators per snapshot are also in bench_analysis.cpp.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "core/observe/msd_observer.hpp"
#include "core/observe/pair_correlation_observer.hpp"
#include "core/observe/structure_factor_observer.hpp"
#include "core/observe/voronoi_observer.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/study/studies.hpp"

using namespace shaker;

namespace {

std::string scratch(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() /
                 ("shaker_bench_observers_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return (d / name).string();
}

/// The study's scene `index` of the small budget with one realization (full length).
Scene study_scene(study::StudyKind kind, std::size_t index, bool observers) {
  const study::StudyPlan plan = study::plan_study(kind, study::Budget::small, scratch("plan"), 1);
  Scene s = plan.runs.at(index).scene;
  s.protocol.realizations = 1;
  s.threads = 1;
  if (!observers) {
    s.observers = Observers{};
    s.observers.collisions = false;
    s.protocol.snapshots.clear();
  }
  s.output = scratch("run.h5");
  return s;
}

void BM_StudyRun(benchmark::State& state) {
  const auto kind = static_cast<study::StudyKind>(state.range(0));
  const std::size_t index = static_cast<std::size_t>(state.range(1));
  const bool on = state.range(2) != 0;
  const Scene s = study_scene(kind, index, on);
  RunOptions o;
  o.overwrite = true;
  double events = 0;
  for (auto _ : state) {
    const nlohmann::json j = run_scene(s, o);
    events = j["events"]["total"].get<double>();
  }
  state.SetLabel(std::string(study::to_string(kind)) + " " + s.name +
                 (on ? " observers on" : " observers off"));
  state.counters["N"] = double(s.N);
  state.counters["events"] = events;
}
// Args: {study kind, run index in the plan, observers on}. bulk-steady runs 0..2 (A1..A3);
// bulk-quench runs 1 (A1->A3) and 4 (A3->A1).
BENCHMARK(BM_StudyRun)
    ->Args({0, 0, 1})
    ->Args({0, 0, 0})
    ->Args({0, 2, 1})
    ->Args({0, 2, 0})
    ->Args({1, 1, 1})
    ->Args({1, 1, 0})
    ->Args({1, 4, 1})
    ->Args({1, 4, 0})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

ParticleSnapshot uniform(std::size_t n, double l) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, l);
  ParticleSnapshot s;
  s.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    s.x[i] = u(rng);
    s.y[i] = u(rng);
    s.image_x[i] = s.image_y[i] = 0;
  }
  return s;
}

enum Which { pair_correlation = 0, structure_factor = 1, density_modes = 2, msd = 3, voronoi = 4 };

void BM_ObserverSnapshot(benchmark::State& state) {
  const auto which = static_cast<Which>(state.range(0));
  const auto n = static_cast<std::size_t>(state.range(1));
  const double l = std::sqrt(n / 0.5);
  const Scene s =
      parse_scene("", "bench",
                  {"geometry.L=" + std::to_string(l), "protocol.time=10",
                   "protocol.snapshots=[1.0]", "observers.correlation_times=[1.0]",
                   "observers.structure_factor=true", "observers.dynamic_structure_factor=true",
                   "observers.msd=true", "observers.msd_interval=1", "observers.voronoi=true"});
  const ParticleSnapshot snap = uniform(s.N, s.Lx);
  auto make = [&]() -> std::unique_ptr<observe::Observer> {
    switch (which) {
      case pair_correlation:
        return std::make_unique<observe::PairCorrelationObserver>(s);
      case structure_factor:
        return std::make_unique<observe::StructureFactorObserver>(s);
      case density_modes:
        return std::make_unique<observe::DynamicStructureFactorObserver>(s);
      case msd:
        return std::make_unique<observe::MsdObserver>(s);
      case voronoi:
        return std::make_unique<observe::VoronoiObserver>(s);
    }
    return nullptr;
  };
  std::string name;
  for (auto _ : state) {
    state.PauseTiming();  // a fresh observer: each takes a limited number of samples
    std::unique_ptr<observe::Observer> obs = make();
    name = obs->name();
    state.ResumeTiming();
    obs->on_snapshot(snap);
    state.PauseTiming();
    obs.reset();
    state.ResumeTiming();
  }
  state.SetLabel(name);
  state.counters["N"] = double(s.N);
}
BENCHMARK(BM_ObserverSnapshot)
    ->ArgsProduct({{pair_correlation, structure_factor, density_modes, msd, voronoi}, {800, 5000}})
    ->Args({pair_correlation, 80000})
    ->Args({voronoi, 80000})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
