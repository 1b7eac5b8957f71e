// Observer costs (core/observe/) at the sampling rates of the studies (issue: measurements,
// "Benchmarks"; target: observers <= 10% of engine time):
//  - BM_StudyRun/<study>/<run>/<observers on>: one realization of a study scene of the small
//    budget, with its observers (and snapshots) and with every observer off; the difference of
//    the two CPU times is the observers' cost (compare the pairs of rows). The event counts
//    agree (exactly in short runs; rounding at the stops lets long chaotic runs drift apart).
//    One untimed warm-up run per study kind first (see warm_up).
//  - BM_ObserverSnapshot/<observer>/<N>/<first>: cost of one on_snapshot call per observer,
//    uniform random points at rho = 0.5 (h(r): the observer's estimator: exact cells for
//    N <= 4000, cells + FFT above; N = 5 000 and 80 000 as in the issue); first = 0 a later
//    snapshot of the realization, first = 1 the first one (which makes the workspaces).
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

/// Costs a process pays once however many runs it makes (first touch of the code pages of the
/// engine, FFTW, voro++ and HDF5 at ~15 us per page on this virtual machine, FFTW's planner
/// tables, HDF5's initialisation: ~20 ms together) would otherwise all land on the first
/// timed run, which is an "observers on" one. A study pays them once for all its runs, so one
/// untimed run of the tiny budget's scene of the same kind (other sizes: no FFTW plan is
/// reused) with every observer comes first.
void warm_up(study::StudyKind kind, std::size_t index) {
  static bool done[2] = {false, false};
  const auto k = static_cast<std::size_t>(kind);
  if (k >= 2 || done[k]) return;
  done[k] = true;
  const study::StudyPlan plan = study::plan_study(kind, study::Budget::tiny, scratch("plan"), 1);
  Scene s = plan.runs.at(std::min(index, plan.runs.size() - 1)).scene;
  s.protocol.realizations = 1;
  s.threads = 1;
  s.output = scratch("warm_up.h5");
  RunOptions o;
  o.overwrite = true;
  run_scene(s, o);
}

void BM_StudyRun(benchmark::State& state) {
  const auto kind = static_cast<study::StudyKind>(state.range(0));
  const std::size_t index = static_cast<std::size_t>(state.range(1));
  const bool on = state.range(2) != 0;
  const Scene s = study_scene(kind, index, on);
  warm_up(kind, index);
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
  const bool first = state.range(2) != 0;
  const double l = std::sqrt(n / 0.5);
  // 16 samples of every observer (17 MSD frames).
  const Scene s =
      parse_scene("", "bench",
                  {"geometry.L=" + std::to_string(l), "protocol.time=16",
                   "protocol.snapshots=[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]",
                   "observers.correlation_times=[8]", "observers.correlation_window=16",
                   "observers.correlation_samples=16", "observers.structure_factor=true",
                   "observers.structure_factor_interval=1",
                   "observers.dynamic_structure_factor=true", "observers.dynamic_interval=1",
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
  std::unique_ptr<observe::Observer> obs;
  int left = 0;
  for (auto _ : state) {
    if (first || left == 0) {
      state.PauseTiming();  // a fresh observer (each takes 16 samples)
      obs = make();
      name = obs->name();
      if (!first) {
        obs->on_snapshot(snap);  // its workspaces are made at the first snapshot
        left = 15;
      }
      state.ResumeTiming();
    }
    obs->on_snapshot(snap);
    --left;
    if (first) {
      state.PauseTiming();
      obs.reset();
      state.ResumeTiming();
    }
  }
  state.SetLabel(name + (first ? " first snapshot" : ""));
  state.counters["N"] = double(s.N);
}
// Args: {observer, N, first}: first = 0 the cost of a later snapshot (what a run pays per
// sample), 1 a fresh observer's first snapshot (workspaces, FFTW plans, buffers made).
BENCHMARK(BM_ObserverSnapshot)
    ->ArgsProduct({{pair_correlation, structure_factor, density_modes, msd, voronoi},
                   {800, 5000},
                   {0}})
    ->Args({pair_correlation, 800, 1})
    ->Args({structure_factor, 800, 1})
    ->Args({pair_correlation, 80000, 0})
    ->Args({pair_correlation, 80000, 1})
    ->Args({voronoi, 80000, 0})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
