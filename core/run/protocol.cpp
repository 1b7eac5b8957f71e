#include "core/run/protocol.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <optional>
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
#include "core/run/checkpoint.hpp"
#include "core/run/ensemble_tasks.hpp"
#include "core/run/input_checks.hpp"
#include "core/run/progress.hpp"
#include "core/run/ranks.hpp"
#include "core/run/resources.hpp"
#include "core/run/restarted_engine.hpp"
#include "core/run/stop_signal.hpp"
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
  /// Checkpoints: every observer's sums and cursor into p; false if one cannot save its sums.
  bool save(RealizationProgress& p) const {
    p.observers.clear();
    p.cursors.assign(cursor.begin(), cursor.end());
    for (const auto& o : list) {
      io::ByteSink b;
      if (!o->save_progress(b)) return false;
      p.observers.push_back(std::move(b.bytes()));
    }
    return true;
  }
  void restore(const RealizationProgress& p) {
    if (p.observers.size() != list.size() || p.cursors.size() != list.size())
      throw std::runtime_error("checkpoint: the realization's observers differ from the scene's");
    for (std::size_t o = 0; o < list.size(); ++o) {
      cursor[o] = p.cursors[o];
      io::ByteSource in(p.observers[o], "checkpoint: observer " + list[o]->name());
      list[o]->restore_progress(in);
    }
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

/// A realization's part in the run's checkpoints (core/run/checkpoint.hpp): the keeper, the
/// realization's index and, when resumed, its saved state. A default slot (chain parents,
/// runs without checkpoints) has no checkpoint times.
struct CheckpointSlot {
  Checkpointer* keeper = nullptr;
  int k = 0;
  bool grid = true;  ///< false: stops at a signal only (a chain's long run)
  std::optional<RealizationProgress> restored;
  /// Checkpoint times (protocol time) in (from, to], ascending: k * run.checkpoint_every.
  std::vector<double> times(double from, double to) const {
    std::vector<double> t;
    const double dt = keeper && grid ? keeper->every() : 0.0;
    if (dt <= 0) return t;
    for (double j = std::floor(from / dt) + 1; j * dt <= to; j += 1)
      if (j * dt > from) t.push_back(j * dt);
    return t;
  }
};

/// Raised at a safe point when a stop signal came: the realization's latest progress is in
/// the checkpoint keeper (or it has none and starts again on resume).
struct StopAtSafePoint {};

void stop_if_asked() {
  // In an MPI job rank 0 alone acts on the signal (it holds every finished realization and
  // writes the checkpoint); the other ranks go on until it ends the job.
  if (stop_signal::requested() && ranks::root()) throw StopAtSafePoint{};
}

/// Rebuilds `engine` from its own state at its current time (a checkpoint time) and returns
/// that state in p (restarted_engine.hpp): the fresh engine re-predicts every event.
void restart_engine(std::unique_ptr<Engine>& engine, const Scene& scene, const RunOptions& options,
                    double amplitude, RealizationProgress& p, Checkpointer& keeper) {
  const auto t_start = std::chrono::steady_clock::now();
  p.time = engine->time();
  p.plate_phase = engine->plate_phase();
  p.amplitude = amplitude;
  engine->snapshot(p.spheres);
  p.spheres.time = p.time;
  engine.reset();
  ParticleSnapshot start = p.spheres;
  start.time = 0.0;
  Scene at = scene;
  at.driving.amplitude = amplitude;
  engine = std::make_unique<RestartedEngine>(make_engine(at, start, p.plate_phase, options), p.time);
  keeper.rebuilt(std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
}

/// The engine of a resumed realization: rebuilt from its saved state exactly as the
/// uninterrupted run rebuilt it at that time.
std::unique_ptr<Engine> engine_from(const Scene& scene, const RunOptions& options,
                                    const RealizationProgress& p) {
  ParticleSnapshot start = p.spheres;
  start.time = 0.0;
  Scene at = scene;
  at.driving.amplitude = p.amplitude;
  return std::make_unique<RestartedEngine>(make_engine(at, start, p.plate_phase, options), p.time);
}

/// Runs `engine` to engine time `t_end`, stopping at every pre-quench time tau (protocol
/// time, engine time t_quench + tau) on the way for the observers' snapshots (obs null: the
/// same stops, nothing fed: a chain replaying a branch point it does not run).
void run_before_quench(Engine& engine, double t_quench, double t_end, RealizationObservers* obs,
                       const std::vector<double>& pre, ParticleSnapshot& snap) {
  for (double tau : pre) {
    const double t = t_quench + tau;
    if (t > t_end) break;
    if (t < engine.time()) continue;  // validated against: a baseline before the branch's start
    engine.advance_to(t);
    if (!obs) continue;
    engine.snapshot(snap);
    obs->feed(tau, snap);
  }
  engine.advance_to(t_end);
}

/// Equilibration of an engine from protocol time `from` (t0, or a checkpoint time of a
/// resumed realization) to 0 in slices of 1 tau0 (so that the progress line moves) and at the
/// checkpoint times, with the pre-quench snapshots of `obs` (may be null). At each checkpoint
/// time the engine is rebuilt and, if the observers can save theirs, the state handed to the
/// keeper.
void equilibrate(std::unique_ptr<Engine>& engine, const Scene& scene, const RunOptions& options,
                 double from, RealizationObservers* obs, ParticleSnapshot& snap,
                 Progress& progress, CheckpointSlot& slot, RealizationProgress& p) {
  const std::vector<double> pre = obs ? obs->pre_quench() : std::vector<double>{};
  const std::vector<double> checkpoints = slot.times(from, 0.0);
  std::size_t next_checkpoint = 0;
  std::uint64_t events = 0;
  progress.begin("equilibrate", from, 0.0);
  for (double t = from; t < 0.0;) {
    double next = std::min(0.0, t + 1.0);
    const bool at_checkpoint =
        next_checkpoint < checkpoints.size() && checkpoints[next_checkpoint] <= next;
    if (at_checkpoint) next = checkpoints[next_checkpoint++];
    if (obs) {
      std::vector<double> here;
      for (double tau : pre)
        if (tau >= t && tau < next) here.push_back(tau);
      run_before_quench(*engine, 0.0, next, obs, here, snap);
    } else {
      engine->advance_to(next);
    }
    t = next;
    const Tally d = engine->take_tally();
    events += d.pair + d.plate + d.wall;
    progress.update(t, events);
    if (at_checkpoint) {
      p.stage = RealizationProgress::equilibration;
      restart_engine(engine, scene, options, scene.driving.amplitude, p, *slot.keeper);
      if (!obs || obs->save(p)) slot.keeper->progress(slot.k, p);
      stop_if_asked();
    } else if (slot.keeper && (slot.keeper->every() <= 0 || !slot.grid)) {
      stop_if_asked();
    }
  }
  // A checkpoint time at 0 (the end of equilibration) is handled by the loop above: the
  // quench follows from the rebuilt engine.
  progress.finish();
}

/// Writes one stored frame of realization 0 (positions, velocities, per-particle fields, the
/// frame's temperatures).
void write_frame(const Scene& scene, io::H5mdWriter& writer, const StoredFrame& frame) {
  const ParticleSnapshot& snap = frame.snapshot;
#pragma omp critical(shaker_hdf5)
  {
    // z in the box's own frame: measured from the bottom plate's rest position, so
    // that the plates sit at A sin(omega t + phi) and Lz + A sin(omega t + phi) and the
    // box's edges [0, Lx] x [0, Ly] x [0, Lz] hold every sphere.
    std::vector<double> z_box(snap.z.size());
    for (std::size_t i = 0; i < snap.z.size(); ++i) z_box[i] = snap.z[i] + 0.5 * scene.Lz;
    const std::int64_t step_id = io::step_of(snap.time);
    writer.append_snapshot("all", step_id, snap.time, snap.x, snap.y, z_box, snap.vx, snap.vy,
                           snap.vz);
    for (const auto& [name, f] : frame.fields)
      writer.append_particle_scalar("all", name, step_id, snap.time, f.second, f.first);
    // The frame's own temperatures (equipartition, projected motion; z motion).
    double sxy = 0, sz = 0;
    for (std::size_t i = 0; i < snap.size(); ++i) {
      sxy += snap.vx[i] * snap.vx[i] + snap.vy[i] * snap.vy[i];
      sz += snap.vz[i] * snap.vz[i];
    }
    const double n = static_cast<double>(snap.size());
    writer.append_frame_observable("temperature", step_id, snap.time, scene.mass * sxy / (2 * n),
                                   "m sigma^2 / tau0^2");
    writer.append_frame_observable("temperature_z", step_id, snap.time, scene.mass * sz / n,
                                   "m sigma^2 / tau0^2");
  }
}

/// Production of one realization on `engine`, which stands at protocol time 0 at A_I in a
/// steady state: the quench at t = 0, then stops at the union of every observer's sample and
/// tally times, the snapshot times, the checkpoint times and the end (docs/model.md
/// "Protocols"). Snapshots (and their per-particle fields) are written by the realization that
/// holds `writer`. Resumed (slot.restored at production): the engine and observers stand at
/// the saved checkpoint time, past the quench, and production continues from there.
RealizationResult run_production(const Scene& scene, const RunOptions& options,
                                 std::unique_ptr<Engine>& engine, RealizationObservers& obs,
                                 const observe::RealizationInfo& info, io::H5mdWriter* writer,
                                 Progress& progress, CheckpointSlot& slot, RealizationProgress& p) {
  RealizationResult out;
  const bool resumed = slot.restored && slot.restored->stage == RealizationProgress::production;
  const double T = scene.protocol.time;
  const double t_from = resumed ? slot.restored->time : 0.0;
  const double A = scene.driving.quench_amplitude.value_or(scene.driving.amplitude);
  if (!resumed && scene.driving.quench_amplitude) engine->set_amplitude(*scene.driving.quench_amplitude);

  const std::vector<double> frames = observe::stored_frames(scene);
  std::vector<double> stops = frames;
  stops.push_back(T);
  for (std::size_t o = 0; o < obs.list.size(); ++o) {
    obs.list[o]->begin(info);
    stops.insert(stops.end(), obs.wants[o].begin(), obs.wants[o].end());
    const std::vector<double> tt = obs.list[o]->tally_times();
    stops.insert(stops.end(), tt.begin(), tt.end());
  }
  std::vector<double> checkpoints = slot.times(0.0, T);
  if (!checkpoints.empty() && checkpoints.back() >= T) checkpoints.pop_back();  // the end needs none
  stops.insert(stops.end(), checkpoints.begin(), checkpoints.end());
  std::sort(stops.begin(), stops.end());
  stops.erase(std::unique(stops.begin(), stops.end()), stops.end());
  stops.erase(std::remove_if(stops.begin(), stops.end(),
                             [&](double t) { return t <= t_from && !(t == 0 && !resumed); }),
              stops.end());
  stops.erase(std::remove_if(stops.begin(), stops.end(), [&](double t) { return t < 0 || t > T; }),
              stops.end());

  Tally production;
  double wall_before = 0.0;
  std::size_t step = 0, next_snapshot = 0;
  std::vector<StoredFrame> frame_log;  // realization 0 with checkpoints: frames written so far
  // Kept in memory (their size on disk) whenever this process writes: a stop writes them
  // into the checkpoint, since the partial output is not kept.
  const bool keep_frames = writer && slot.keeper;
  if (resumed) {
    const RealizationProgress& r = *slot.restored;
    obs.restore(r);
    production = r.tally;
    wall_before = r.wall_seconds;
    step = r.stops;
    next_snapshot = r.frames_written;
    if (writer) {
      frame_log = unpack_frames(r.frame_log);
      for (const StoredFrame& f : frame_log) write_frame(scene, *writer, f);
    }
  }
  // The stress profile's collisional part: the engine deposits every production collision.
  // Attached after equilibration, so only production collisions count.
  auto attach_deposits = [&] {
    for (auto& o : obs.list)
      if (CollisionalStressBins* bins = o->collisional_stress()) engine->collect_collisional_stress(bins);
  };
  attach_deposits();

  ParticleSnapshot snap;
  std::size_t next_checkpoint = 0;
  while (next_checkpoint < checkpoints.size() && checkpoints[next_checkpoint] <= t_from) ++next_checkpoint;
  const auto wall_start = std::chrono::steady_clock::now();
  auto wall_so_far = [&] {
    return wall_before +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  };
  progress.begin("production", t_from, T);
  engine->take_tally();
  std::uint64_t events = 0;
  double t_prev = t_from;
  for (const double t : stops) {
    engine->advance_to(t);
    const Tally d = engine->take_tally();
    if (t > t_prev)
      for (auto& o : obs.list) o->on_tally(t_prev, t, d);
    production += d;
    events += d.pair + d.plate + d.wall;
    const bool need =
        (next_snapshot < frames.size() && frames[next_snapshot] == t) || obs.wants_snapshot(t);
    if (need) {
      engine->snapshot(snap);
      obs.feed(t, snap);
      while (next_snapshot < frames.size() && frames[next_snapshot] == t) {
        if (writer) {
          StoredFrame frame{snap, {}};
          for (auto& o : obs.list)
            for (auto& f : o->particle_fields(snap)) frame.fields.push_back(std::move(f));
          write_frame(scene, *writer, frame);
          if (keep_frames) frame_log.push_back(std::move(frame));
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
    if (next_checkpoint < checkpoints.size() && checkpoints[next_checkpoint] == t) {
      // A checkpoint time: rebuild the engine from its state here (whether or not the
      // checkpoint is written), and hand the state to the keeper.
      ++next_checkpoint;
      p.stage = RealizationProgress::production;
      engine->collect_collisional_stress(nullptr);
      restart_engine(engine, scene, options, A, p, *slot.keeper);
      attach_deposits();
      p.tally = production;
      p.wall_seconds = wall_so_far();
      p.stops = step;
      p.frames_written = next_snapshot;
      p.frame_log = keep_frames ? pack_frames(frame_log) : std::vector<char>{};
      if (obs.save(p)) slot.keeper->progress(slot.k, p);
      stop_if_asked();
    } else if (slot.keeper && slot.keeper->every() <= 0 && t < T) {
      stop_if_asked();
    }
  }
  progress.finish();
  const double wall_seconds = wall_so_far();

  engine->collect_collisional_stress(nullptr);  // the observers' deposits go with them
  out.threads = engine->threads();
  out.domains = engine->domains();
  for (const auto& o : obs.list) o->save(out.data);
  ensemble::EnsembleData& d = out.data;
  d.append_row("realizations/seed", std::vector<double>{static_cast<double>(info.seed)}, "1");
  d.append_row("realizations/stream", std::vector<double>{static_cast<double>(info.stream)}, "1");
  d.append_row("realizations/phase", std::vector<double>{info.phase}, "rad");
  d.append_row("realizations/wall_seconds", std::vector<double>{wall_seconds}, "s");
  d.append_row("realizations/max_overlap", std::vector<double>{engine->max_overlap()}, "sigma");
  const Tally& pt = production;
  std::vector<double> row{double(pt.pair), double(pt.plate), double(pt.wall), double(pt.cell),
                          double(pt.collapse), pt.virial, pt.wall_impulse, pt.contact_distance};
  if (scene.bodies.any()) row.push_back(double(pt.body));  // only then: old files keep 8 columns
  d.append_row("realizations/tally", row, "1");
  out.extra = engine->extra_stats();
  if (keep_frames) out.stored_frames = pack_frames(frame_log);
  return out;
}

/// The fresh start of a realization or a chain from its random stream `rng`: the plate phase
/// (the scene's, or drawn), a random initial state at protocol time -equilibrate and the
/// engine there (equilibrate() takes it to protocol time 0). `rng` goes on from there (a
/// chain draws its branch points from it).
std::unique_ptr<Engine> fresh_start(const Scene& scene, const RunOptions& options,
                                    std::mt19937_64& rng, double& phase) {
  phase = scene.driving.phase
              ? *scene.driving.phase
              : std::uniform_real_distribution<double>(0.0, 2 * std::numbers::pi)(rng);
  const double t0 = -scene.protocol.equilibrate;
  ParticleSnapshot init =
      initial_state(scene, plate_offset(scene, scene.driving.amplitude, phase, t0),
                    options.initial_temperature, rng());
  init.time = t0;
  return make_engine(scene, init, phase, options);
}

/// One independent realization (stream `stream`): equilibrate at A_I from a random start
/// (with the pre-quench snapshots), then production; a resumed one continues from its saved
/// state.
RealizationResult run_realization(const Scene& scene, const RunOptions& options,
                                  std::uint64_t stream, io::H5mdWriter* writer, Progress& progress,
                                  CheckpointSlot& slot) {
  RealizationObservers obs(scene);
  ParticleSnapshot snap;
  RealizationProgress p;
  p.seed = scene.seed;
  p.stream = stream;
  std::unique_ptr<Engine> engine;
  double from = -scene.protocol.equilibrate;
  if (slot.restored) {
    const RealizationProgress& r = *slot.restored;
    engine = engine_from(scene, options, r);
    p.phase = r.phase;
    if (r.stage == RealizationProgress::equilibration) {
      obs.restore(r);
      from = r.time;
    }
  } else {
    if (slot.keeper) slot.keeper->started();
    std::mt19937_64 rng(stream_seed(scene.seed, stream));
    engine = fresh_start(scene, options, rng, p.phase);
  }
  if (!slot.restored || slot.restored->stage == RealizationProgress::equilibration)
    equilibrate(engine, scene, options, from, &obs, snap, progress, slot, p);
  const observe::RealizationInfo info{scene.seed, stream, p.phase};
  p.branch = {-1.0, 0.0, 0.0};
  RealizationResult r =
      run_production(scene, options, engine, obs, info, writer, progress, slot, p);
  r.data.append_row("realizations/branch", p.branch, "1");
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

/// `slot_of(k)`: realization k's checkpoint slot; `finished(k)`: k is already in the
/// combined results (a resumed run), so only its branch point is replayed.
void run_chain(const Scene& scene, const RunOptions& options, int chain, int first, int K,
               io::H5mdWriter* writer, bool progress_on, const EmitResult& done,
               const std::function<CheckpointSlot(int)>& slot_of,
               const std::function<bool(int)>& finished) {
  const int C = scene.protocol.branch_chains;
  std::mt19937_64 rng(stream_seed(scene.seed, chain_stream_base + static_cast<std::uint64_t>(chain)));
  Scene chain_scene = scene;
  chain_scene.driving.quench_amplitude.reset();  // the chain stays at A_I
  std::unique_ptr<Engine> parent;
  {
    // The chain itself has no checkpoint times (a resumed run replays it; its realizations
    // are not run again), but stops at a signal.
    CheckpointSlot stops_only = slot_of(-1);
    RealizationProgress unused;
    Progress progress(progress_on);
    double phase = 0;
    parent = fresh_start(chain_scene, options, rng, phase);
    ParticleSnapshot init_snap;
    equilibrate(parent, chain_scene, options, -scene.protocol.equilibrate, nullptr, init_snap,
                progress, stops_only, unused);
  }
  ParticleSnapshot snap;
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
    const int k = static_cast<int>(s - first);
    RealizationObservers obs(scene);
    CheckpointSlot slot = slot_of(k);
    if (finished(k) || slot.restored) {
      // The same stops as the run that ran it, nothing fed: the chain goes on unchanged.
      run_before_quench(*parent, t_branch, t_branch, nullptr, obs.pre_quench(), snap);
      if (finished(k)) continue;
    } else {
      if (slot.keeper) slot.keeper->started();
      run_before_quench(*parent, t_branch, t_branch, &obs, obs.pre_quench(), snap);
    }
    stop_if_asked();
    std::unique_ptr<Engine> child;
    RealizationProgress p;
    p.seed = scene.seed;
    p.stream = static_cast<std::uint64_t>(s);
    if (slot.restored) {
      child = engine_from(scene, options, *slot.restored);
      p.phase = slot.restored->phase;
    } else {
      parent->snapshot(snap);
      snap.time = 0.0;
      const double psi = parent->plate_phase();
      child = make_engine(scene, snap, psi, options);
      p.phase = std::remainder(psi, 2 * std::numbers::pi);
    }
    p.branch = {double(chain), double(j), t_branch};
    Progress progress(progress_on && k == 0);
    const observe::RealizationInfo info{scene.seed, p.stream, p.phase};
    RealizationResult r = run_production(scene, options, child, obs, info,
                                         k == 0 ? writer : nullptr, progress, slot, p);
    r.data.append_row("realizations/branch", p.branch, "1");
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
  const bool pooled = ctx.local_tasks >= 0;  // several runs' tasks share the threads
  const int local = pooled ? ctx.local_tasks
                           : static_cast<int>(tasks_of_rank(tasks, ctx.rank, std::max(1, ctx.ranks)).size());
  // Whole cores this process may use (affinity mask, cgroup quota), and of those the ones
  // other work leaves idle when that was measured.
  const int limit = ctx.cores > 0 ? std::max(1, static_cast<int>(std::floor(ctx.cores + 1e-9))) : threads;
  char why[160] = "";
  if (tasks > 1 || pooled) {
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

std::string efficiency_warning(double efficiency, double simulation_seconds, int threads,
                               const nlohmann::json& summary) {
  // Warned about only when measurable: a run of seconds is dominated by the spread of its
  // few tasks' ends and by start-up.
  if (efficiency < 0 || efficiency >= 0.5 || simulation_seconds < 10.0) return {};
  char text[400];
  std::string engine;
  if (summary.contains("seconds_sync"))
    engine = " (engine " + std::to_string(summary["seconds_engine"].get<double>()) + " s: run " +
             std::to_string(summary["seconds_run"].get<double>()) +
             " s, waiting at barriers and syncing the rest)";
  std::snprintf(text, sizeof text,
                "shaker: warning: parallel efficiency %.2f: the %d threads were busy %.0f %% of the "
                "time%s; other work shares these cores, and fewer threads (--threads) would be "
                "faster",
                efficiency, threads, 100 * efficiency, engine.c_str());
  return text;
}

namespace {

/// One run of run_scenes: its output (rank 0), its threads, its results combined.
struct PreparedRun {
  Scene scene, engine_scene;
  std::unique_ptr<io::H5mdWriter> writer;
  Parallelism plan;
  OrderedCombiner combined;
  std::unique_ptr<Checkpointer> keeper;
  int restored = 0;  ///< realizations taken finished from the checkpoint this run continues
  int tasks = 1;
};

/// Opens (and so checks) run's output before any work: an existing file is never overwritten
/// without --overwrite, and a failure late in a run must not cost the user their old data.
/// In an MPI job rank 0 alone writes it; the others only compute.
void open_output(PreparedRun& run, const RunOptions& options) {
  const Scene& scene = run.scene;
  agree([&] {
    // Named before it exists: a second signal removes it whenever it comes (stop_signal.hpp).
    stop_signal::set_partial_output(scene.output + ".tmp");
    run.writer = std::make_unique<io::H5mdWriter>(scene.output, options.overwrite, "shaker", "0.1.0");
    run.writer->write_parameters(scene_to_toml(scene), scene_parameters(scene));
    // What the frames cost on disk: positions and velocities (6 doubles per sphere), per
    // frame, plus the per-particle fields; said up front when it is large.
    const double frames = static_cast<double>(observe::stored_frames(scene).size());
    const double bytes = frames * static_cast<double>(scene.N) * 8.0 *
                         (6.0 + (scene.observers.voronoi ? 1.0 : 0.0));
    if (bytes > 256.0 * 1024 * 1024 && options.verbose)
      std::fprintf(stderr, "shaker: %.0f frames of %zu spheres: about %.2g GB of particle data in %s\n",
                   frames, scene.N, bytes / 1e9, scene.output.c_str());
    run.writer->write_box("all", {scene.Lx, scene.Ly, scene.Lz, scene.periodic_x(), true});
  });
}

/// Estimated cost of each task of a run (sphere-times; the realizations of a chain and its
/// branch intervals counted), for spreading several runs' tasks over ranks.
std::vector<double> task_costs(const Scene& scene, int first) {
  const int tasks = ensemble_tasks(scene);
  const double N = static_cast<double>(scene.N);
  std::vector<double> c(static_cast<std::size_t>(tasks));
  const int K = scene.protocol.realizations;
  for (int t = 0; t < tasks; ++t) {
    double realizations = 1, extra = 0;
    if (scene.protocol.branch_interval > 0) {
      const int C = scene.protocol.branch_chains;
      const int chain = (first + t) % C;
      realizations = 0;
      for (int s = first; s < first + K; ++s) realizations += s % C == chain;
      extra = (first + K) / C * scene.protocol.branch_interval;  // the chain's way to its last branch
    }
    c[t] = N * (scene.protocol.equilibrate + extra + realizations * scene.protocol.time);
  }
  return c;
}

}  // namespace

nlohmann::json run_scene(const Scene& scene, const RunOptions& options) {
  return run_scenes({scene}, options).front();
}

std::vector<nlohmann::json> run_scenes(const std::vector<Scene>& scenes, const RunOptions& options) {
  const double t_start = now_seconds();
  if (scenes.empty()) return {};
  // Stream range, domains, time scales, memory (core/run/input_checks.hpp): before any output.
  for (const Scene& scene : scenes)
    for (const std::string& w :
         check_run_input(scene, options.first_realization, options.domains,
                         std::max(1, std::min(scene.threads, scene.protocol.realizations))))
      if (options.warnings && ranks::root()) std::fprintf(stderr, "shaker: warning: %s\n", w.c_str());
  const bool pooled = scenes.size() > 1;
  std::vector<std::unique_ptr<PreparedRun>> runs;
  for (const Scene& scene : scenes) {
    auto& run = *runs.emplace_back(std::make_unique<PreparedRun>());
    run.scene = scene;
    run.tasks = ensemble_tasks(scene);
    open_output(run, options);
  }

  // Which tasks this rank runs: one run's go round robin (task t on rank t mod R); several
  // runs' are spread by their estimated cost, task 0 of each on rank 0.
  std::vector<std::vector<double>> costs;
  for (const auto& run : runs)
    costs.push_back(pooled ? task_costs(run->scene, options.first_realization)
                           : std::vector<double>(static_cast<std::size_t>(run->tasks), 1.0));
  const std::vector<TaskRef> mine = assign_tasks(costs, ranks::rank(), ranks::size());

  // Parallelism: many realizations run one per thread (each a serial engine, stream k for
  // realization k whatever the thread and rank counts, so results do not depend on them); a
  // single realization gives its threads to the engine, as far as the cores allow. Pooled
  // runs share this rank's threads, one task per thread.
  ParallelContext ctx;
  ctx.ranks = ranks::size();
  ctx.rank = ranks::rank();
  if (pooled) ctx.local_tasks = static_cast<int>(mine.size());
  if (options.core_check != CoreCheck::off) {
    const CoreLimit limit = core_limit();
    ctx.cores = limit.cores();
    ctx.limit_text = limit.describe();
  }
  int pool_threads = 1;
  for (auto& run : runs) {
    const Scene& scene = run->scene;
    run->plan = choose_parallelism(scene, ctx);
    if (run->plan.mode == "engine" && options.core_check == CoreCheck::load) {
      if (ctx.idle < 0) ctx.idle = idle_cores();
      run->plan = choose_parallelism(scene, ctx);
    }
    pool_threads = std::max(pool_threads, run->plan.realization_threads);
    run->engine_scene = scene;
    run->engine_scene.threads = run->plan.engine_threads;
    const int K = scene.protocol.realizations;
    if (ranks::root() && (options.verbose || (options.warnings && !run->plan.note.empty() &&
                                              run->plan.note.find("run.threads") != std::string::npos))) {
      std::string where;
      if (ranks::distributed()) where = " on " + std::to_string(ranks::size()) + " MPI ranks";
      std::fprintf(stderr, "shaker: %s%d realization%s%s, %s%s\n",
                   pooled ? (scene.output + ": ").c_str() : "", K, K > 1 ? "s" : "", where.c_str(),
                   ranks::distributed() ? "rank 0: " : "", run->plan.describe().c_str());
    }
  }
  // Checkpoints (core/run/checkpoint.hpp): a resumed run (it goes alone) starts from the
  // finished realizations and the saved states of the checkpoint it continues.
  if (pooled && options.resume) throw std::logic_error("run_scenes: a resumed run goes alone");
  if (pooled) stop_signal::set_partial_output("");  // several: a stop removes them all
  for (auto& run : runs) {
    run->keeper = std::make_unique<Checkpointer>(run->scene, options, run->combined,
                                                 options.resume.get());
    run->restored = run->combined.combined();
    if (options.resume && ranks::root() && options.verbose)
      std::fprintf(stderr, "shaker: resuming %s: %d of %d realizations finished, %zu in progress\n",
                   run->scene.output.c_str(), run->restored, run->scene.protocol.realizations,
                   options.resume->in_progress.size());
    if (run->writer && options.resume && !options.resume->first_frames.empty())
      for (const StoredFrame& f : unpack_frames(options.resume->first_frames))
        write_frame(run->scene, *run->writer, f);
  }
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
  std::vector<int> realizations;
  std::vector<OrderedCombiner*> combiners;
  for (auto& run : runs) {
    realizations.push_back(run->scene.protocol.realizations);
    combiners.push_back(&run->combined);
  }
  // Realization k's checkpoint slot in `run` (k < 0: a chain's, stops only).
  auto slot_of = [](PreparedRun& run, int k) {
    CheckpointSlot slot;
    slot.keeper = run.keeper.get();
    slot.k = k;
    if (k < 0) slot.grid = false;
    else slot.restored = run.keeper->take_restored(k);
    return slot;
  };
  // A stop: each checkpoint holds what is finished and each realization's latest state; the
  // partial outputs are not needed to resume and go.
  // `close`: the writers are closed first; not in an MPI job's receiving thread (at_stop),
  // where realization 0 may be writing a frame: there the files are only unlinked, and the
  // job's end closes them.
  auto close_stopped = [&](bool close) {
    for (auto& run_ptr : runs) {
      PreparedRun& run = *run_ptr;
      if (ranks::root()) run.keeper->write();
      stop_signal::set_partial_output("");
      if (!run.writer) continue;
      if (close) run.writer.reset();
      std::error_code ec;
      std::filesystem::remove(run.scene.output + ".tmp", ec);
      std::fprintf(stderr,
                   "shaker: stopped: %d of %d realizations finished; checkpoint written, partial "
                   "output %s.tmp removed; continue with: shaker resume %s\n",
                   run.combined.combined(), run.scene.protocol.realizations,
                   run.scene.output.c_str(), run.keeper->path().c_str());
    }
  };
  try {
    run_ensemble_tasks(
        mine, realizations, pool_threads,
        [&](int i, int task, const EmitResult& emit_result) {
          PreparedRun& run = *runs[i];
          const Scene& engine_scene = run.engine_scene;
          // rank 0 only (task 0 and so realization 0 run there)
          io::H5mdWriter* const out = run.writer.get();
          Checkpointer& keeper = *run.keeper;
          const EmitResult emit = [&](int k, RealizationResult&& r) {
            fail_if_asked(options.first_realization + k);
            std::vector<char> frames = std::move(r.stored_frames);
            emit_result(k, std::move(r));
            keeper.finished(k, std::move(frames));
          };
          auto finished = [&](int k) { return run.combined.has(k); };
          const bool progress = options.progress && task == 0 && !pooled;
          if (run.scene.protocol.branch_interval > 0) {
            // The chains holding streams first .. first + K - 1, in order of their first stream.
            const int C = run.scene.protocol.branch_chains;
            const int chain = (options.first_realization + task) % C;
            run_chain(engine_scene, options, chain, options.first_realization,
                      run.scene.protocol.realizations, out, progress, emit,
                      [&](int k) { return slot_of(run, k); }, finished);
          } else {
            const int k = task;
            if (finished(k)) return;  // resumed: taken from the checkpoint
            fail_if_asked(options.first_realization + k);
            stop_if_asked();
            Progress line(progress);
            const auto stream = static_cast<std::uint64_t>(options.first_realization + k);
            CheckpointSlot slot = slot_of(run, k);
            emit(k, run_realization(engine_scene, options, stream, k == 0 ? out : nullptr, line,
                                    slot));
          }
        },
        combiners, [&] {
          close_stopped(false);
          ranks::abort_job(RunStopped(runs.front()->keeper->path()).what(),
                           stop_signal::stopped_exit_code);
        });
  } catch (const StopAtSafePoint&) {
    close_stopped(true);
    throw RunStopped(runs.front()->keeper->path());
  } catch (...) {
    // A failure: what is finished survives in the checkpoints (when checkpoints are on).
    for (auto& run : runs)
      if (run->keeper->enabled()) {
        try {
          run->keeper->write();
        } catch (...) {
        }
      }
    throw;
  }
  const double t_out = now_seconds(), cpu_out = process_cpu_seconds();

  std::vector<nlohmann::json> summaries;
  for (auto& run_ptr : runs) {
    PreparedRun& run = *run_ptr;
    const Scene& scene = run.scene;
    const Parallelism& plan = run.plan;
    OrderedCombiner& combined = run.combined;
    const bool branched = scene.protocol.branch_interval > 0;
    nlohmann::json j;
    agree([&] {
      io::H5mdWriter& writer = *run.writer;
      // Combined in stream order (thread- and rank-count independent), then the ensemble results.
      ensemble::EnsembleData& data = combined.data();
      j = observe::write_ensemble_results(scene, data, writer);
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
      if (scene.checkpoints() || options.resume)
        // Realizations begun from their stream over every session (K when none was run
        // twice), and those taken finished from the checkpoint this session continued.
        j["checkpoint"] = {{"realizations_started", run.keeper->realizations_started()},
                           {"realizations_restored", run.restored},
                           {"sessions", run.keeper->sessions()},
                           {"costs", run.keeper->costs()}};
      // Run together with others (run_scenes): the simulation time and the threads' use are
      // the pool's.
      if (pooled) j["pooled_runs"] = runs.size();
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
      if (options.warnings && &run == runs.front().get()) {
        const int used = plan.mode == "engine" ? combined.threads() : plan.realization_threads;
        const std::string w = efficiency_warning(efficiency, t_out - t_sim, used, j);
        if (!w.empty()) std::fprintf(stderr, "%s\n", w.c_str());
      }
      const double max_overlap = j["max_overlap"].get<double>();
      writer.set_attribute("/", "summary_json", j.dump());
      const bool overlap_ok =
          scene.engine != EngineKind::event_driven || max_overlap <= overlap_tolerance;
      writer.set_attribute("/", "validator",
                            overlap_ok ? "passed" : "FAILED: overlap beyond 1e-9 sigma");
      writer.finalize();
      if (!overlap_ok)
        throw std::runtime_error("overlap validator: pair overlap or plate/wall penetration of " +
                                 std::to_string(max_overlap) + " sigma exceeds 1e-9 sigma (output " +
                                 scene.output + " kept for inspection)");
    });
    if (ranks::root()) {
      // Complete: the checkpoint has done its work.
      std::error_code ec;
      std::filesystem::remove(run.keeper->path(), ec);
    }
    if (!ranks::root()) j = {{"rank", ranks::rank()}, {"mpi_ranks", ranks::size()}, {"parallelism", plan.mode}};
    summaries.push_back(std::move(j));
  }
  stop_signal::set_partial_output("");  // renamed: nothing partial left
  return summaries;
}

}  // namespace shaker
