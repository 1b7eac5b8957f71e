#include "core/run/protocol.hpp"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <chrono>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <stdexcept>

#include "core/edmd/edmd_engine.hpp"
#include "core/engine/initial_state.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/run/progress.hpp"
#include "core/run/resources.hpp"
#include "core/run/statistics.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker {

namespace {

constexpr double overlap_tolerance = 1e-9;  // sigma; the validator's bound (issue: engine)

/// One realization's production time series, one entry per bin.
struct Series {
  std::vector<double> time;  ///< bin centres
  std::map<std::string, std::vector<double>> values;
  std::vector<double> rho_z;  ///< density profile summed over samples (bins x 1)
  std::size_t rho_z_samples = 0;
};

struct RealizationResult {
  Series series;
  Tally production;
  double wall_seconds = 0;
  double max_overlap = 0;
  double phase = 0;
  std::vector<std::pair<std::string, double>> extra;
  int threads = 1, domains = 1;
};

const std::map<std::string, std::string>& units() {
  static const std::map<std::string, std::string> u = {
      {"temperature", "m sigma^2 / tau0^2"},   {"temperature_z", "m sigma^2 / tau0^2"},
      {"pressure_internal", "m / tau0^2"},     {"pressure_wall", "m / tau0^2"},
      {"events/pair", "1"},                    {"events/plate", "1"},
      {"events/wall", "1"},                    {"events/cell", "1"},
      {"collision_rate", "1 / tau0"},
  };
  return u;
}

double plate_offset(const Scene& s, double amplitude, double phase, double t) {
  return amplitude * std::sin(s.driving.omega * t + phase);
}

RealizationResult run_realization(const Scene& scene, const RunOptions& options, int k,
                                  io::H5mdWriter* writer, Progress& progress) {
  RealizationResult out;
  std::mt19937_64 rng(stream_seed(scene.seed, static_cast<std::uint64_t>(k)));
  out.phase = scene.driving.phase
                  ? *scene.driving.phase
                  : std::uniform_real_distribution<double>(0.0, 2 * std::numbers::pi)(rng);
  const double t0 = -scene.protocol.equilibrate;
  ParticleSnapshot init =
      initial_state(scene, plate_offset(scene, scene.driving.amplitude, out.phase, t0),
                    options.initial_temperature, rng());
  init.time = t0;
  std::unique_ptr<Engine> engine = make_engine(scene, init, out.phase, options);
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

  // Production: stops at bin centres (instantaneous T, T_z, rho_z), bin ends (collision sums
  // over the bin -> pressures, counts) and snapshot times.
  const double T = scene.protocol.time, dt_bin = scene.protocol.sample_interval;
  const bool series_on = scene.observers.time_series && dt_bin > 0;
  const std::size_t nbins = series_on ? static_cast<std::size_t>(std::floor(T / dt_bin + 1e-9)) : 0;
  const int zbins = scene.observers.density_profile_bins;
  out.series.rho_z.assign(std::max(0, zbins), 0.0);
  const double amp = scene.amplitude_at(0.0);
  const double z_lo = -0.5 * scene.Lz + 0.5 * scene.diameter;
  const double band = scene.Lz - scene.diameter;
  const double n = static_cast<double>(scene.N), area = scene.area();
  auto& v = out.series.values;
  ParticleSnapshot snap;
  std::size_t next_snapshot = 0, step = 0;
  auto take_snapshot_if_due = [&](double t) {
    while (next_snapshot < scene.protocol.snapshots.size() &&
           scene.protocol.snapshots[next_snapshot] <= t) {
      engine->snapshot(snap);
      if (writer) {
#pragma omp critical(shaker_hdf5)
        writer->append_snapshot("all", static_cast<std::int64_t>(next_snapshot), snap.time, snap.x,
                                snap.y, snap.z, snap.vx, snap.vy, snap.vz);
      }
      ++next_snapshot;
    }
  };
  const auto wall_start = std::chrono::steady_clock::now();
  progress.begin("production", 0.0, T);
  engine->take_tally();
  Tally bin;
  events = 0;
  auto advance = [&](double t) {
    // Snapshots due before t are taken at their own times.
    while (next_snapshot < scene.protocol.snapshots.size() &&
           scene.protocol.snapshots[next_snapshot] < t) {
      engine->advance_to(scene.protocol.snapshots[next_snapshot]);
      take_snapshot_if_due(engine->time());
    }
    engine->advance_to(t);
    take_snapshot_if_due(t);
  };
  take_snapshot_if_due(0.0);
  for (std::size_t b = 0; b < nbins; ++b, ++step) {
    const double t_lo = b * dt_bin, t_mid = t_lo + 0.5 * dt_bin, t_hi = t_lo + dt_bin;
    advance(t_mid);
    engine->snapshot(snap);
    double sxy = 0, sz = 0;
    for (std::size_t i = 0; i < snap.size(); ++i) {
      sxy += snap.vx[i] * snap.vx[i] + snap.vy[i] * snap.vy[i];
      sz += snap.vz[i] * snap.vz[i];
    }
    // Equipartition temperature of the projected motion, T = m <v_xy^2> / d with d = 2.
    v["temperature"].push_back(scene.mass * sxy / (2.0 * n));
    v["temperature_z"].push_back(scene.mass * sz / n);
    if (zbins > 0) {
      const double off = plate_offset(scene, amp, out.phase, t_mid);
      for (std::size_t i = 0; i < snap.size(); ++i) {
        const int kz = static_cast<int>((snap.z[i] - off - z_lo) / band * zbins);
        out.series.rho_z[std::clamp(kz, 0, zbins - 1)] += 1.0;
      }
      ++out.series.rho_z_samples;
    }
    advance(t_hi);
    bin = engine->take_tally();
    out.production += bin;
    events += bin.pair + bin.plate + bin.wall;
    out.series.time.push_back(t_mid);
    // P_int = sum dp_i . r_ij / (d A dt); P_wall = sum dp . n_w / (2 Ly dt) (PHYSICS.md).
    v["pressure_internal"].push_back(bin.virial / (2.0 * area * dt_bin));
    if (scene.geometry == Geometry::slit)
      v["pressure_wall"].push_back(bin.wall_impulse / (2.0 * scene.Ly * dt_bin));
    v["events/pair"].push_back(static_cast<double>(bin.pair));
    v["events/plate"].push_back(static_cast<double>(bin.plate));
    if (scene.geometry == Geometry::slit) v["events/wall"].push_back(static_cast<double>(bin.wall));
    v["events/cell"].push_back(static_cast<double>(bin.cell));
    v["collision_rate"].push_back(2.0 * bin.pair / (n * dt_bin));
    progress.update(t_hi, events);
    if (writer && b % 64 == 63) {
#pragma omp critical(shaker_hdf5)
      writer->flush();
    }
  }
  advance(T);
  out.production += engine->take_tally();
  progress.finish();
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  out.max_overlap = engine->max_overlap();
  out.extra = engine->extra_stats();
  return out;
}

nlohmann::json stat(std::span<const double> v) {
  const MeanError m = block_average(v);
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
  return {{"mean", num(m.mean)}, {"stderr", num(m.stderr_)}};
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
  return "one thread";
}

nlohmann::json run_scene(const Scene& scene, const RunOptions& options) {
  // Open (and so check) the output before any work: an existing file is never overwritten
  // without --overwrite, and a failure late in a run must not cost the user their old data.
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
      results[k] = run_realization(engine_scene, options, k, k == 0 ? &writer : nullptr, progress);
    } catch (...) {
#pragma omp critical(shaker_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);

  // Ensemble mean and standard error of every series; per-realization sums for merging.
  const Series& s0 = results.front().series;
  std::map<std::string, std::vector<double>> mean;
  for (const auto& [name, values] : s0.values) {
    const std::size_t nb = values.size();
    std::vector<double> sum(nb, 0.0), sum2(nb, 0.0), m(nb), err;
    for (const auto& r : results)
      for (std::size_t b = 0; b < nb; ++b) {
        const double x = r.series.values.at(name)[b];
        sum[b] += x;
        sum2[b] += x * x;
      }
    if (K > 1) err.resize(nb);
    for (std::size_t b = 0; b < nb; ++b) {
      m[b] = sum[b] / K;
      if (K > 1) err[b] = std::sqrt(std::max(0.0, (sum2[b] / K - m[b] * m[b]) / (K - 1)));
    }
    writer.write_observable_series(name, s0.time, m, err, units().at(name));
    writer.write_array("/ensemble/" + name + "/sum", sum, {nb}, units().at(name));
    writer.write_array("/ensemble/" + name + "/sum_squares", sum2, {nb}, units().at(name));
    mean[name] = std::move(m);
  }
  writer.set_attribute("/", "realizations", static_cast<double>(K));
  if (s0.values.count("temperature"))
    writer.set_attribute("/observables/temperature/value", "definition",
                         "equipartition temperature of the projected motion, T = m <vx^2 + vy^2> / 2");
  if (scene.observers.density_profile_bins > 0) {
    const int zb = scene.observers.density_profile_bins;
    std::vector<double> rho(zb, 0.0), z(zb);
    std::size_t samples = 0;
    for (const auto& r : results) {
      for (int b = 0; b < zb; ++b) rho[b] += r.series.rho_z[b];
      samples += r.series.rho_z_samples;
    }
    const double band = scene.Lz - scene.diameter, dz = band / zb;
    for (int b = 0; b < zb; ++b) {
      z[b] = -0.5 * band + (b + 0.5) * dz;
      // rho_z(z) = (Lz / A) <sum_i delta(z_i - z)>, z the centre height relative to the plates'
      // midplane; (1/Lz) times its integral equals rho (PHYSICS.md).
      rho[b] = samples ? rho[b] / samples / dz * scene.Lz / scene.area() : 0.0;
    }
    writer.write_array("/observables/density_profile/z", z, {z.size()}, "sigma");
    writer.write_array("/observables/density_profile/value", rho, {rho.size()}, "1 / sigma^2");
  }

  Tally total;
  double wall = 0, max_overlap = 0;
  for (const auto& r : results) {
    total += r.production;
    wall += r.wall_seconds;
    max_overlap = std::max(max_overlap, r.max_overlap);
  }
  const double t_prod = scene.protocol.time;
  const double n = static_cast<double>(scene.N);
  nlohmann::json j;
  j["engine"] = to_string(scene.engine);
  j["geometry"] = to_string(scene.geometry);
  j["N"] = scene.N;
  j["Lx"] = scene.Lx;
  j["Ly"] = scene.Ly;
  j["amplitude"] = scene.driving.amplitude;
  if (scene.driving.quench_amplitude) j["quench_to"] = *scene.driving.quench_amplitude;
  j["omega"] = scene.driving.omega;
  j["realizations"] = K;
  j["seed"] = scene.seed;
  j["simulated_time"] = t_prod * K;
  j["wall_seconds"] = wall;
  j["events"] = {{"pair", total.pair}, {"plate", total.plate}, {"wall", total.wall},
                 {"cell", total.cell}, {"total", total.pair + total.plate + total.wall + total.cell}};
  j["events_per_second"] = wall > 0 ? (total.pair + total.plate + total.wall) / wall : 0.0;
  for (const char* key : {"temperature", "temperature_z", "pressure_internal", "pressure_wall"})
    j[key] = mean.count(key) ? stat(mean[key]) : nlohmann::json(nullptr);
  j["collision_rate"] = 2.0 * total.pair / (n * t_prod * K);
  j["contact_distance"] = total.pair ? total.contact_distance / total.pair : 0.0;  // s
  j["collapse_rule_fired"] = total.collapse;
  j["max_overlap"] = max_overlap;
  j["peak_memory_bytes"] = peak_memory_bytes();
  j["threads"] = plan.realization_threads * results.front().threads;
  j["domains"] = results.front().domains;
  j["parallelism"] = plan.mode;
  j["output"] = scene.output;
  for (const auto& [key, value] : results.front().extra) j[key] = value;
  if (K == 1) j["phase"] = results.front().phase;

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
