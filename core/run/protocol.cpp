#include "core/run/protocol.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <functional>
#include <memory>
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
#include "core/run/ensemble_tasks.hpp"
#include "core/run/input_checks.hpp"
#include "core/run/progress.hpp"
#include "core/run/ranks.hpp"
#include "core/run/resources.hpp"
#include "core/run/statistics.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker {

namespace {

constexpr double overlap_tolerance = 1e-9;  // sigma; the validator's bound (issue: engine)

double plate_offset(const Scene& s, double amplitude, double phase, double t) {
  return amplitude * std::sin(s.driving.omega * t + phase);
}

/// The observers of one realization and the times they need. Times before the quench
/// (t < 0: the baseline of h(r, t)) are snapshots of the steady state at A_I; production
/// times are snapshots and tally boundaries in [0, T].
struct RealizationObservers {
  std::vector<std::unique_ptr<observe::Observer>> list;
  std::vector<std::vector<double>> wants;
  std::vector<std::size_t> cursor;

  explicit RealizationObservers(const Scene& scene) : list(observe::make_observers(scene)) {
    wants.resize(list.size());
    cursor.assign(list.size(), 0);
    for (std::size_t o = 0; o < list.size(); ++o) wants[o] = list[o]->snapshot_times();
  }
  /// Snapshot times before the quench, ascending and distinct.
  std::vector<double> pre_quench() const {
    std::vector<double> t;
    for (const auto& w : wants)
      for (double x : w)
        if (x < 0) t.push_back(x);
    std::sort(t.begin(), t.end());
    t.erase(std::unique(t.begin(), t.end()), t.end());
    return t;
  }
  bool wants_snapshot(double t) const {
    for (std::size_t o = 0; o < list.size(); ++o)
      if (cursor[o] < wants[o].size() && wants[o][cursor[o]] == t) return true;
    return false;
  }
  /// Hands `snap` to every observer that asked for time t (protocol time).
  void feed(double t, const ParticleSnapshot& snap) {
    for (std::size_t o = 0; o < list.size(); ++o)
      while (cursor[o] < wants[o].size() && wants[o][cursor[o]] == t) {
        list[o]->on_snapshot(snap);
        ++cursor[o];
      }
  }
};

/// Runs `engine` to engine time `t_end`, stopping at every pre-quench time tau (protocol
/// time, engine time t_quench + tau) on the way for the observers' snapshots.
void run_before_quench(Engine& engine, double t_quench, double t_end, RealizationObservers& obs,
                       const std::vector<double>& pre, ParticleSnapshot& snap) {
  for (double tau : pre) {
    const double t = t_quench + tau;
    if (t > t_end) break;
    if (t < engine.time()) continue;  // validated against: a baseline before the branch's start
    engine.advance_to(t);
    engine.snapshot(snap);
    obs.feed(tau, snap);
  }
  engine.advance_to(t_end);
}

/// Equilibration of a fresh engine from protocol time t0 to 0 in slices of 1 tau0 (so that
/// the progress line moves), with the pre-quench snapshots of `obs` (may be null).
void equilibrate(Engine& engine, double t0, RealizationObservers* obs, ParticleSnapshot& snap,
                 Progress& progress) {
  const std::vector<double> pre = obs ? obs->pre_quench() : std::vector<double>{};
  std::uint64_t events = 0;
  progress.begin("equilibrate", t0, 0.0);
  for (double t = t0; t < 0.0;) {
    const double next = std::min(0.0, t + 1.0);
    if (obs) {
      std::vector<double> here;
      for (double tau : pre)
        if (tau >= t && tau < next) here.push_back(tau);
      run_before_quench(engine, 0.0, next, *obs, here, snap);
    } else {
      engine.advance_to(next);
    }
    t = next;
    const Tally d = engine.take_tally();
    events += d.pair + d.plate + d.wall;
    progress.update(t, events);
  }
  progress.finish();
}

/// Production of one realization on `engine`, which stands at protocol time 0 at A_I in a
/// steady state: the quench at t = 0, then stops at the union of every observer's sample and
/// tally times, the snapshot times and the end (docs/model.md "Protocols"). Snapshots (and their
/// per-particle fields) are written by the realization that holds `writer`.
RealizationResult run_production(const Scene& scene, Engine& engine, RealizationObservers& obs,
                                 const observe::RealizationInfo& info, io::H5mdWriter* writer,
                                 Progress& progress) {
  RealizationResult out;
  out.threads = engine.threads();
  out.domains = engine.domains();
  if (scene.driving.quench_amplitude) engine.set_amplitude(*scene.driving.quench_amplitude);

  const double T = scene.protocol.time;
  const std::vector<double> frames = observe::stored_frames(scene);
  std::vector<double> stops = frames;
  stops.push_back(T);
  for (std::size_t o = 0; o < obs.list.size(); ++o) {
    obs.list[o]->begin(info);
    stops.insert(stops.end(), obs.wants[o].begin(), obs.wants[o].end());
    const std::vector<double> tt = obs.list[o]->tally_times();
    stops.insert(stops.end(), tt.begin(), tt.end());
  }
  // The stress profile's collisional part: the engine deposits every production collision.
  // Attached after equilibration, so only production collisions count.
  for (auto& o : obs.list)
    if (CollisionalStressBins* bins = o->collisional_stress()) engine.collect_collisional_stress(bins);
  std::sort(stops.begin(), stops.end());
  stops.erase(std::unique(stops.begin(), stops.end()), stops.end());
  stops.erase(std::remove_if(stops.begin(), stops.end(), [&](double t) { return t < 0 || t > T; }),
              stops.end());

  ParticleSnapshot snap;
  std::vector<double> z_box;
  std::size_t next_snapshot = 0;
  const auto wall_start = std::chrono::steady_clock::now();
  progress.begin("production", 0.0, T);
  engine.take_tally();
  Tally production;
  std::uint64_t events = 0;
  double t_prev = 0.0;
  std::size_t step = 0;
  for (const double t : stops) {
    engine.advance_to(t);
    const Tally d = engine.take_tally();
    if (t > t_prev)
      for (auto& o : obs.list) o->on_tally(t_prev, t, d);
    production += d;
    events += d.pair + d.plate + d.wall;
    const bool need =
        (next_snapshot < frames.size() && frames[next_snapshot] == t) || obs.wants_snapshot(t);
    if (need) {
      engine.snapshot(snap);
      obs.feed(t, snap);
      while (next_snapshot < frames.size() && frames[next_snapshot] == t) {
        if (writer) {
          std::vector<std::pair<std::string, std::pair<std::string, std::vector<double>>>> fields;
          for (auto& o : obs.list)
            for (auto& f : o->particle_fields(snap)) fields.push_back(std::move(f));
#pragma omp critical(shaker_hdf5)
          {
            // z in the box's own frame: measured from the bottom plate's rest position, so
            // that the plates sit at A sin(omega t + phi) and Lz + A sin(omega t + phi) and the
            // box's edges [0, Lx] x [0, Ly] x [0, Lz] hold every sphere.
            z_box.resize(snap.z.size());
            for (std::size_t i = 0; i < snap.z.size(); ++i) z_box[i] = snap.z[i] + 0.5 * scene.Lz;
            const std::int64_t step_id = io::step_of(snap.time);
            writer->append_snapshot("all", step_id, snap.time, snap.x, snap.y, z_box, snap.vx,
                                    snap.vy, snap.vz);
            for (const auto& [name, f] : fields)
              writer->append_particle_scalar("all", name, step_id, snap.time, f.second, f.first);
            // The frame's own temperatures (equipartition, projected motion; z motion).
            double sxy = 0, sz = 0;
            for (std::size_t i = 0; i < snap.size(); ++i) {
              sxy += snap.vx[i] * snap.vx[i] + snap.vy[i] * snap.vy[i];
              sz += snap.vz[i] * snap.vz[i];
            }
            const double n = static_cast<double>(snap.size());
            writer->append_frame_observable("temperature", step_id, snap.time,
                                            scene.mass * sxy / (2 * n), "m sigma^2 / tau0^2");
            writer->append_frame_observable("temperature_z", step_id, snap.time,
                                            scene.mass * sz / n, "m sigma^2 / tau0^2");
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

  engine.collect_collisional_stress(nullptr);  // the observers' deposits go with them
  for (const auto& o : obs.list) o->save(out.data);
  ensemble::EnsembleData& d = out.data;
  d.append_row("realizations/seed", std::vector<double>{static_cast<double>(info.seed)}, "1");
  d.append_row("realizations/stream", std::vector<double>{static_cast<double>(info.stream)}, "1");
  d.append_row("realizations/phase", std::vector<double>{info.phase}, "rad");
  d.append_row("realizations/wall_seconds", std::vector<double>{wall_seconds}, "s");
  d.append_row("realizations/max_overlap", std::vector<double>{engine.max_overlap()}, "sigma");
  const Tally& p = production;
  d.append_row("realizations/tally",
               std::vector<double>{double(p.pair), double(p.plate), double(p.wall), double(p.cell),
                                   double(p.collapse), p.virial, p.wall_impulse, p.contact_distance},
               "1");
  out.extra = engine.extra_stats();
  return out;
}

/// One independent realization (stream `stream`): equilibrate at A_I from a random start
/// (with the pre-quench snapshots), then production.
RealizationResult run_realization(const Scene& scene, const RunOptions& options,
                                  std::uint64_t stream, io::H5mdWriter* writer, Progress& progress) {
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
  RealizationObservers obs(scene);
  ParticleSnapshot snap;
  equilibrate(*engine, t0, &obs, snap, progress);
  const observe::RealizationInfo info{scene.seed, stream, phase};
  RealizationResult r = run_production(scene, *engine, obs, info, writer, progress);
  r.data.append_row("realizations/branch", std::vector<double>{-1.0, 0.0, 0.0}, "1");
  return r;
}

/// The chains of a branched ensemble (protocol.branch_interval > 0): realization s is branch
/// j = s / C of chain c = s mod C (C = protocol.branch_chains). Chain c equilibrates once from
/// its own random start (stream 2^40 + c of the seed), then reaches branch point j at
/// t_j = t_{j-1} + branch_interval + u_j / f_plate (t_{-1} = -branch_interval, u_j uniform in
/// [0, 1) from the chain's stream, f_plate the plate frequency), so that quenches fall at
/// uniformly distributed plate phases. At t_j the chain's state starts realization s's own
/// engine at protocol time 0 with the chain's plate phase; its pre-quench snapshots are the
/// chain's at t_j + tau. Every realization of a chain thus depends only on (seed, c, j): a
/// run of streams f .. f + K - 1 replays the branch points before f, and merges stay exact.
constexpr std::uint64_t chain_stream_base = std::uint64_t{1} << 40;

void run_chain(const Scene& scene, const RunOptions& options, int chain, int first, int K,
               io::H5mdWriter* writer, bool progress_on, const EmitResult& done) {
  const int C = scene.protocol.branch_chains;
  std::mt19937_64 rng(stream_seed(scene.seed, chain_stream_base + static_cast<std::uint64_t>(chain)));
  const double phase = scene.driving.phase
                           ? *scene.driving.phase
                           : std::uniform_real_distribution<double>(0.0, 2 * std::numbers::pi)(rng);
  const double t0 = -scene.protocol.equilibrate;
  ParticleSnapshot init =
      initial_state(scene, plate_offset(scene, scene.driving.amplitude, phase, t0),
                    options.initial_temperature, rng());
  init.time = t0;
  Scene chain_scene = scene;
  chain_scene.driving.quench_amplitude.reset();  // the chain stays at A_I
  std::unique_ptr<Engine> parent = make_engine(chain_scene, init, phase, options);
  ParticleSnapshot snap;
  {
    Progress progress(progress_on);
    equilibrate(*parent, t0, nullptr, snap, progress);
  }
  const double period = 2 * std::numbers::pi / scene.driving.omega;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  double t_branch = -scene.protocol.branch_interval;
  for (int j = 0;; ++j) {
    const long long s = static_cast<long long>(j) * C + chain;
    if (s >= static_cast<long long>(first) + K) break;
    t_branch += scene.protocol.branch_interval + unit(rng) * period;
    if (s < first) {
      parent->advance_to(t_branch);
      continue;
    }
    RealizationObservers obs(scene);
    run_before_quench(*parent, t_branch, t_branch, obs, obs.pre_quench(), snap);
    parent->snapshot(snap);
    snap.time = 0.0;
    const double psi = parent->plate_phase();
    std::unique_ptr<Engine> child = make_engine(scene, snap, psi, options);
    const int k = static_cast<int>(s - first);
    Progress progress(progress_on && k == 0);
    const observe::RealizationInfo info{scene.seed, static_cast<std::uint64_t>(s),
                                        std::remainder(psi, 2 * std::numbers::pi)};
    RealizationResult r =
        run_production(scene, *child, obs, info, k == 0 ? writer : nullptr, progress);
    r.data.append_row("realizations/branch",
                      std::vector<double>{double(chain), double(j), t_branch}, "1");
    done(k, std::move(r));
  }
}

}  // namespace

int ensemble_tasks(const Scene& scene) {
  // Branched realizations run one chain per task: the chains are the parallel tasks.
  return scene.protocol.branch_interval > 0
             ? std::min(scene.protocol.realizations, scene.protocol.branch_chains)
             : scene.protocol.realizations;
}

Parallelism choose_parallelism(const Scene& scene, const ParallelContext& ctx) {
  Parallelism p;
  const int threads = std::max(1, scene.threads);
  const int tasks = ensemble_tasks(scene);
  const int local = static_cast<int>(tasks_of_rank(tasks, ctx.rank, std::max(1, ctx.ranks)).size());
  // Whole cores this process may use (affinity mask, cgroup quota), and of those the ones
  // other work leaves idle when that was measured.
  const int limit = ctx.cores > 0 ? std::max(1, static_cast<int>(std::floor(ctx.cores + 1e-9))) : threads;
  char why[160] = "";
  if (tasks > 1) {
    // Several realizations (or chains): one per thread, each on the serial engine, whatever
    // the rank and thread counts, so the output does not depend on them.
    p.mode = local > 1 && threads > 1 ? "realizations" : "serial";
    p.realization_threads = std::max(1, std::min({threads, local, limit}));
    if (local == 0) {
      p.mode = "idle";
      std::snprintf(why, sizeof why, "rank %d of %d: no task (%d task%s for %d ranks)", ctx.rank,
                    ctx.ranks, tasks, tasks == 1 ? "" : "s", ctx.ranks);
    } else if (std::min(threads, local) > limit) {
      std::snprintf(why, sizeof why, "run.threads = %d but this process may use %s", threads,
                    ctx.limit_text.c_str());
    }
    if (p.realization_threads == 1 && p.mode == "realizations") p.mode = "serial";
    p.note = why;
    return p;
  }
  if (local == 0) {
    p.mode = "idle";
    std::snprintf(why, sizeof why, "rank %d of %d: no task (1 realization)", ctx.rank, ctx.ranks);
    p.note = why;
    return p;
  }
  if (threads == 1) {
    p.mode = "serial";
  } else if (scene.engine == EngineKind::event_driven && scene.N < 4000) {
    // A small event-driven system is faster on one core: the strips' redundant halo work and
    // window barriers outweigh a second core below a few thousand spheres (docs/parallel.md:
    // 1.4x on 2 threads at N = 5000, halo-bound below).
    p.mode = "serial";
    p.note = "single small event-driven system (N < 4000): serial is faster than domains";
  } else if (threads > limit) {
    // Threads beyond the cores this process may use share cores: the engine's threads meet
    // at a barrier every window, so each one that waits for a core stalls the others.
    p.mode = limit > 1 ? "engine" : "serial";
    p.engine_threads = limit;
    std::snprintf(why, sizeof why, "run.threads = %d but this process may use %s", threads,
                  ctx.limit_text.c_str());
    p.note = why;
  } else if (ctx.idle >= 0 && threads > ctx.idle + 0.5) {
    const int usable = std::max(1, static_cast<int>(std::floor(ctx.idle + 0.5)));
    p.mode = usable > 1 ? "engine" : "serial";
    p.engine_threads = usable;
    std::snprintf(why, sizeof why,
                  "run.threads = %d but other work keeps %.1f of this process's %d cores busy",
                  threads, std::max(0.0, ctx.cores - ctx.idle), limit);
    p.note = why;
  } else {
    p.mode = "engine";
    p.engine_threads = threads;
  }
  return p;
}

std::string Parallelism::describe() const {
  std::string d;
  if (mode == "realizations")
    d = std::to_string(realization_threads) + " threads, one realization per thread";
  else if (mode == "engine")
    d = std::to_string(engine_threads) + " threads inside the engine";
  else if (mode == "idle")
    d = "nothing to run here";
  else
    d = "one thread";
  return note.empty() ? d : d + " (" + note + ")";
}

namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Rank 0's outcome of a step every rank must agree on ("" = fine, else "<code>:<message>"),
/// on every rank; elsewhere than rank 0 a failure is rethrown with rank 0's message (only rank
/// 0 prints it), so all ranks end alike. Without MPI: rethrows on the spot.
void agree(const std::function<void()>& step_on_root) {
  std::string outcome;
  std::exception_ptr failure;
  if (ranks::root()) {
    try {
      step_on_root();
    } catch (const SceneError& e) {
      failure = std::current_exception();
      outcome = std::string("2:") + e.what();
    } catch (const std::exception& e) {
      failure = std::current_exception();
      outcome = std::string("1:") + e.what();
    }
  }
  if (ranks::distributed()) outcome = ranks::broadcast_from_root(outcome);
  if (failure) std::rethrow_exception(failure);
  if (outcome.empty()) return;
  if (outcome[0] == '2') throw SceneError(outcome.substr(2));
  throw std::runtime_error(outcome.substr(2));
}

}  // namespace

nlohmann::json run_scene(const Scene& scene, const RunOptions& options) {
  const double t_start = now_seconds();
  // Stream range, domains, time scales, memory (core/run/input_checks.hpp): before the output.
  for (const std::string& w :
       check_run_input(scene, options.first_realization, options.domains,
                       std::max(1, std::min(scene.threads, scene.protocol.realizations))))
    if (options.warnings && ranks::root()) std::fprintf(stderr, "shaker: warning: %s\n", w.c_str());
  // Open (and so check) the output before any work: an existing file is never overwritten
  // without --overwrite, and a failure late in a run must not cost the user their old data.
  // In an MPI job rank 0 alone writes it; the others only compute.
  std::unique_ptr<io::H5mdWriter> writer;
  agree([&] {
    writer = std::make_unique<io::H5mdWriter>(scene.output, options.overwrite, "shaker", "0.1.0");
    writer->write_parameters(scene_to_toml(scene), scene_parameters(scene));
    // What the frames cost on disk: positions and velocities (6 doubles per sphere), per
    // frame, plus the per-particle fields; said up front when it is large.
    const double frames = static_cast<double>(observe::stored_frames(scene).size());
    const double bytes = frames * static_cast<double>(scene.N) * 8.0 *
                         (6.0 + (scene.observers.voronoi ? 1.0 : 0.0));
    if (bytes > 256.0 * 1024 * 1024 && options.verbose)
      std::fprintf(stderr, "shaker: %.0f frames of %zu spheres: about %.2g GB of particle data in %s\n",
                   frames, scene.N, bytes / 1e9, scene.output.c_str());
    writer->write_box("all", {scene.Lx, scene.Ly, scene.Lz, scene.periodic_x(), true});
  });

  // Parallelism: many realizations run one per thread (each a serial engine, stream k for
  // realization k whatever the thread and rank counts, so results do not depend on them); a
  // single realization gives its threads to the engine, as far as the cores allow.
  const int K = scene.protocol.realizations;
  ParallelContext ctx;
  ctx.ranks = ranks::size();
  ctx.rank = ranks::rank();
  if (options.core_check != CoreCheck::off) {
    const CoreLimit limit = core_limit();
    ctx.cores = limit.cores();
    ctx.limit_text = limit.describe();
  }
  Parallelism plan = choose_parallelism(scene, ctx);
  if (plan.mode == "engine" && options.core_check == CoreCheck::load) {
    ctx.idle = idle_cores();
    plan = choose_parallelism(scene, ctx);
  }
  if (ranks::root() && (options.verbose || (options.warnings && !plan.note.empty() &&
                                            plan.note.find("run.threads") != std::string::npos))) {
    std::string where;
    if (ranks::distributed()) where = " on " + std::to_string(ranks::size()) + " MPI ranks";
    std::fprintf(stderr, "shaker: %d realization%s%s, %s%s\n", K, K > 1 ? "s" : "", where.c_str(),
                 ranks::distributed() ? "rank 0: " : "", plan.describe().c_str());
  }
  OrderedCombiner combined;
  Scene engine_scene = scene;
  engine_scene.threads = plan.engine_threads;
  const bool branched = scene.protocol.branch_interval > 0;
  const int tasks = ensemble_tasks(scene);
  io::H5mdWriter* const out = writer.get();  // rank 0 only (task 0 and so realization 0 run there)
  const double t_sim = now_seconds(), cpu_sim = process_cpu_seconds();
  // SHAKER_FAIL_STREAM=s makes the realization of stream s fail (tests of the failure path
  // of an MPI job: tests/test_mpi_ensemble.cpp).
  const char* fail_env = std::getenv("SHAKER_FAIL_STREAM");
  const long long fail_stream = fail_env ? std::atoll(fail_env) : -1;
  auto fail_if_asked = [&](long long stream) {
    if (stream == fail_stream)
      throw std::runtime_error("realization of stream " + std::to_string(stream) +
                               " failed on purpose (SHAKER_FAIL_STREAM)");
  };
  run_ensemble_tasks(
      tasks, K, plan.realization_threads,
      [&](int task, const EmitResult& emit_result) {
        const EmitResult emit = [&](int k, RealizationResult&& r) {
          fail_if_asked(options.first_realization + k);
          emit_result(k, std::move(r));
        };
        if (!branched) fail_if_asked(options.first_realization + task);
        if (branched) {
          // The chains holding streams first .. first + K - 1, in order of their first stream.
          const int C = scene.protocol.branch_chains;
          const int chain = (options.first_realization + task) % C;
          run_chain(engine_scene, options, chain, options.first_realization, K, out,
                    options.progress && task == 0, emit);
        } else {
          const int k = task;
          Progress progress(options.progress && k == 0);
          const auto stream = static_cast<std::uint64_t>(options.first_realization + k);
          emit(k, run_realization(engine_scene, options, stream, k == 0 ? out : nullptr, progress));
        }
      },
      combined);
  const double t_out = now_seconds(), cpu_out = process_cpu_seconds();

  nlohmann::json j;
  agree([&] {
    // Combined in stream order (thread- and rank-count independent), then the ensemble results.
    ensemble::EnsembleData& data = combined.data();
    j = observe::write_ensemble_results(scene, data, *writer);
    j["peak_memory_bytes"] = peak_memory_bytes();
    j["threads"] = plan.realization_threads * combined.threads();
    j["domains"] = combined.domains();
    j["parallelism"] = plan.mode;
    if (!plan.note.empty()) j["parallelism_note"] = plan.note;
    j["mpi_ranks"] = ranks::size();
    j["output"] = scene.output;
    j["first_realization"] = options.first_realization;
    for (const auto& [key, value] : combined.extra()) j[key] = value;
    j["initial_states"] = branched ? "branched" : "independent";
    // How well the threads were used: the engine's own measure when it ran in parallel, else
    // the CPU time of this process over the realization threads' wall time.
    double efficiency = -1;
    if (j.contains("parallel_efficiency")) {
      efficiency = j["parallel_efficiency"].get<double>();
    } else if (plan.realization_threads > 1 && t_out > t_sim) {
      efficiency = (cpu_out - cpu_sim) / (plan.realization_threads * (t_out - t_sim));
      j["parallel_efficiency"] = efficiency;
    }
    const double t_end = now_seconds();
    // The run's wall-clock time, in consecutive parts: wall = setup + simulation + output.
    j["timing"] = {{"wall_seconds", t_end - t_start},
                   {"setup_seconds", t_sim - t_start},
                   {"simulation_seconds", t_out - t_sim},
                   {"output_seconds", t_end - t_out}};
    // Warned about only when measurable: a run of seconds is dominated by the spread of its
    // few tasks' ends and by start-up.
    if (options.warnings && efficiency >= 0 && efficiency < 0.5 && t_out - t_sim >= 10.0) {
      const int used = plan.mode == "engine" ? combined.threads() : plan.realization_threads;
      std::fprintf(stderr,
                   "shaker: warning: parallel efficiency %.2f: the %d threads were busy %.0f %% of "
                   "the time%s; other work shares these cores, and fewer threads (--threads) "
                   "would be faster\n",
                   efficiency, used, 100 * efficiency,
                   j.contains("seconds_sync")
                       ? (" (engine " + std::to_string(j["seconds_engine"].get<double>()) +
                          " s: run " + std::to_string(j["seconds_run"].get<double>()) +
                          " s, waiting at barriers and syncing the rest)")
                             .c_str()
                       : "");
    }
    const double max_overlap = j["max_overlap"].get<double>();
    writer->set_attribute("/", "summary_json", j.dump());
    const bool overlap_ok =
        scene.engine != EngineKind::event_driven || max_overlap <= overlap_tolerance;
    writer->set_attribute("/", "validator",
                          overlap_ok ? "passed" : "FAILED: overlap beyond 1e-9 sigma");
    writer->finalize();
    if (!overlap_ok)
      throw std::runtime_error("overlap validator: pair overlap or plate/wall penetration of " +
                               std::to_string(max_overlap) + " sigma exceeds 1e-9 sigma (output " +
                               scene.output + " kept for inspection)");
  });
  if (!ranks::root()) j = {{"rank", ranks::rank()}, {"mpi_ranks", ranks::size()}, {"parallelism", plan.mode}};
  return j;
}

}  // namespace shaker
