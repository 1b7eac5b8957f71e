#include "core/run/protocol.hpp"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <chrono>
#include <cmath>
#include <map>
#include <vector>
#include <numbers>
#include <random>
#include <stdexcept>

#include "core/edmd/edmd_engine.hpp"
#include "core/engine/initial_state.hpp"
#include "core/ensemble/ensemble_data.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/observe/observer.hpp"
#include "core/run/progress.hpp"
#include "core/run/resources.hpp"
#include "core/run/statistics.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker {

namespace {

constexpr double overlap_tolerance = 1e-9;  // sigma; the validator's bound (issue: engine)

struct RealizationResult {
  ensemble::EnsembleData data;  ///< this realization's observer sums and run-record rows
  int threads = 1, domains = 1;
  std::vector<std::pair<std::string, double>> extra;
};

double plate_offset(const Scene& s, double amplitude, double phase, double t) {
  return amplitude * std::sin(s.driving.omega * t + phase);
}

/// One realization (stream `stream`): equilibrate at A_I, quench at t = 0, then production
/// with stops at the union of every observer's sample and tally times, the snapshot times and
/// the end (PHYSICS.md "Protocols"). Snapshots (and their per-particle fields) are written by
/// the realization that holds `writer`.
RealizationResult run_realization(const Scene& scene, const RunOptions& options,
                                  std::uint64_t stream, io::H5mdWriter* writer, Progress& progress) {
  RealizationResult out;
  std::mt19937_64 rng(stream_seed(scene.seed, stream));
  const double phase = scene.driving.phase
                           ? *scene.driving.phase
                           : std::uniform_real_distribution<double>(0.0, 2 * std::numbers::pi)(rng);
  const double t0 = -scene.protocol.equilibrate;
  ParticleSnapshot init =
      initial_state(scene, plate_offset(scene, scene.driving.amplitude, phase, t0),
                    options.initial_temperature, rng());
  init.time = t0;
  std::unique_ptr<Engine> engine = make_engine(scene, init, phase, options);
  out.threads = engine->threads();
  out.domains = engine->domains();

  // Equilibration, in slices so that the progress line moves.
  std::uint64_t events = 0;
  progress.begin("equilibrate", t0, 0.0);
  for (double t = t0; t < 0.0;) {
    t = std::min(0.0, t + 1.0);
    engine->advance_to(t);
    const Tally d = engine->take_tally();
    events += d.pair + d.plate + d.wall;
    progress.update(t, events);
  }
  progress.finish();
  if (scene.driving.quench_amplitude) engine->set_amplitude(*scene.driving.quench_amplitude);

  // Observers and the stops they need.
  std::vector<std::unique_ptr<observe::Observer>> observers = observe::make_observers(scene);
  const observe::RealizationInfo info{scene.seed, stream, phase};
  const double T = scene.protocol.time;
  std::vector<std::vector<double>> wants(observers.size());
  std::vector<std::size_t> cursor(observers.size(), 0);
  std::vector<double> stops = scene.protocol.snapshots;
  stops.push_back(T);
  for (std::size_t o = 0; o < observers.size(); ++o) {
    observers[o]->begin(info);
    wants[o] = observers[o]->snapshot_times();
    stops.insert(stops.end(), wants[o].begin(), wants[o].end());
    const std::vector<double> tt = observers[o]->tally_times();
    stops.insert(stops.end(), tt.begin(), tt.end());
  }
  // The stress profile's collisional part: the engine deposits every production collision.
  // Attached after equilibration, so only production collisions count.
  for (auto& obs : observers)
    if (CollisionalStressBins* bins = obs->collisional_stress())
      engine->collect_collisional_stress(bins);
  std::sort(stops.begin(), stops.end());
  stops.erase(std::unique(stops.begin(), stops.end()), stops.end());
  stops.erase(std::remove_if(stops.begin(), stops.end(), [&](double t) { return t < 0 || t > T; }),
              stops.end());

  ParticleSnapshot snap;
  std::size_t next_snapshot = 0;
  const auto wall_start = std::chrono::steady_clock::now();
  progress.begin("production", 0.0, T);
  engine->take_tally();
  Tally production;
  events = 0;
  double t_prev = 0.0;
  std::size_t step = 0;
  for (const double t : stops) {
    engine->advance_to(t);
    const Tally d = engine->take_tally();
    if (t > t_prev)
      for (auto& obs : observers) obs->on_tally(t_prev, t, d);
    production += d;
    events += d.pair + d.plate + d.wall;
    bool need = next_snapshot < scene.protocol.snapshots.size() &&
                scene.protocol.snapshots[next_snapshot] == t;
    for (std::size_t o = 0; o < observers.size() && !need; ++o)
      need = cursor[o] < wants[o].size() && wants[o][cursor[o]] == t;
    if (need) {
      engine->snapshot(snap);
      for (std::size_t o = 0; o < observers.size(); ++o)
        while (cursor[o] < wants[o].size() && wants[o][cursor[o]] == t) {
          observers[o]->on_snapshot(snap);
          ++cursor[o];
        }
      while (next_snapshot < scene.protocol.snapshots.size() &&
             scene.protocol.snapshots[next_snapshot] == t) {
        if (writer) {
          std::vector<std::pair<std::string, std::pair<std::string, std::vector<double>>>> fields;
          for (auto& obs : observers)
            for (auto& f : obs->particle_fields(snap)) fields.push_back(std::move(f));
#pragma omp critical(shaker_hdf5)
          {
            const auto step_id = static_cast<std::int64_t>(next_snapshot);
            writer->append_snapshot("all", step_id, snap.time, snap.x, snap.y, snap.z, snap.vx,
                                    snap.vy, snap.vz);
            for (const auto& [name, f] : fields)
              writer->append_particle_scalar("all", name, step_id, snap.time, f.second, f.first);
          }
        }
        ++next_snapshot;
      }
    }
    progress.update(t, events);
    if (writer && ++step % 256 == 0) {
#pragma omp critical(shaker_hdf5)
      writer->flush();
    }
    t_prev = t;
  }
  progress.finish();
  const double wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  engine->collect_collisional_stress(nullptr);  // the observers' deposits go with them
  for (const auto& obs : observers) obs->save(out.data);
  ensemble::EnsembleData& d = out.data;
  d.append_row("realizations/seed", std::vector<double>{static_cast<double>(scene.seed)}, "1");
  d.append_row("realizations/stream", std::vector<double>{static_cast<double>(stream)}, "1");
  d.append_row("realizations/phase", std::vector<double>{phase}, "rad");
  d.append_row("realizations/wall_seconds", std::vector<double>{wall_seconds}, "s");
  d.append_row("realizations/max_overlap", std::vector<double>{engine->max_overlap()}, "sigma");
  const Tally& p = production;
  d.append_row("realizations/tally",
               std::vector<double>{double(p.pair), double(p.plate), double(p.wall), double(p.cell),
                                   double(p.collapse), p.virial, p.wall_impulse, p.contact_distance},
               "1");
  out.extra = engine->extra_stats();
  return out;
}

}  // namespace

Parallelism choose_parallelism(const Scene& scene) {
  Parallelism p;
  const int threads = std::max(1, scene.threads);
  const int K = scene.protocol.realizations;
  if (threads == 1) {
    p.mode = "serial";
  } else if (K > 1) {
    p.mode = "realizations";
    p.realization_threads = std::min(threads, K);
    p.engine_threads = 1;
  } else if (scene.engine == EngineKind::event_driven && scene.N < 4000) {
    // A small event-driven system is faster on one core: the strips' redundant halo work and
    // window barriers outweigh a second core below a few thousand spheres (docs/parallel.md:
    // 1.4x on 2 threads at N = 5000, halo-bound below).
    p.mode = "serial";
    p.note = "single small event-driven system (N < 4000): serial is faster than domains";
  } else {
    p.mode = "engine";
    p.engine_threads = threads;
  }
  return p;
}

std::string Parallelism::describe() const {
  if (mode == "realizations")
    return std::to_string(realization_threads) + " threads, one realization per thread";
  if (mode == "engine") return std::to_string(engine_threads) + " threads inside the engine";
  return note.empty() ? "one thread" : "one thread (" + note + ")";
}

nlohmann::json run_scene(const Scene& scene, const RunOptions& options) {
  // Open (and so check) the output before any work: an existing file is never overwritten
  // without --overwrite, and a failure late in a run must not cost the user their old data.
  if (options.first_realization < 0) throw SceneError("first realization must be >= 0");
  io::H5mdWriter writer(scene.output, options.overwrite, "shaker", "0.1.0");
  writer.write_parameters(scene_to_toml(scene), scene_flatten(scene));
  writer.write_box("all", {scene.Lx, scene.Ly, scene.Lz, scene.periodic_x(), true});

  // Parallelism: many realizations run one per thread (each a serial engine, stream k for
  // realization k whatever the thread count, so results do not depend on it); a single
  // realization gives its threads to the engine.
  const int K = scene.protocol.realizations;
  const Parallelism plan = choose_parallelism(scene);
  if (options.verbose)
    std::fprintf(stderr, "shaker: %d realization%s, %s\n", K, K > 1 ? "s" : "", plan.describe().c_str());
  std::vector<RealizationResult> results(K);
  std::exception_ptr failure;
  Scene engine_scene = scene;
  engine_scene.threads = plan.engine_threads;
#pragma omp parallel for schedule(dynamic, 1) num_threads(plan.realization_threads)
  for (int k = 0; k < K; ++k) {
    try {
      Progress progress(options.progress && k == 0);
      const auto stream = static_cast<std::uint64_t>(options.first_realization + k);
      results[k] = run_realization(engine_scene, options, stream, k == 0 ? &writer : nullptr, progress);
    } catch (...) {
#pragma omp critical(shaker_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);

  // Combine in stream order (thread-count independent), then the ensemble results.
  ensemble::EnsembleData data;
  for (auto& r : results) data.combine(r.data);
  nlohmann::json j = observe::write_ensemble_results(scene, data, writer);
  j["peak_memory_bytes"] = peak_memory_bytes();
  j["threads"] = plan.realization_threads * results.front().threads;
  j["domains"] = results.front().domains;
  j["parallelism"] = plan.mode;
  j["output"] = scene.output;
  j["first_realization"] = options.first_realization;
  for (const auto& [key, value] : results.front().extra) j[key] = value;
  const double max_overlap = j["max_overlap"].get<double>();

  writer.set_attribute("/", "summary_json", j.dump());
  const bool overlap_ok = scene.engine != EngineKind::event_driven || max_overlap <= overlap_tolerance;
  writer.set_attribute("/", "validator", overlap_ok ? "passed" : "FAILED: overlap beyond 1e-9 sigma");
  writer.finalize();
  if (!overlap_ok)
    throw std::runtime_error("overlap validator: pair overlap or plate/wall penetration of " +
                             std::to_string(max_overlap) + " sigma exceeds 1e-9 sigma (output " +
                             scene.output + " kept for inspection)");
  return j;
}

}  // namespace shaker
