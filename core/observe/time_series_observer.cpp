#include "core/observe/time_series_observer.hpp"

#include <algorithm>
#include <cmath>

#include "core/io/h5md_writer.hpp"
#include "core/run/statistics.hpp"

namespace shaker::observe {

std::vector<double> bin_centres(const Scene& scene) {
  const double dt = scene.protocol.sample_interval;
  std::vector<double> t;
  if (!(dt > 0)) return t;
  const auto n = static_cast<std::size_t>(std::floor(scene.protocol.time / dt + 1e-9));
  for (std::size_t b = 0; b < n; ++b) t.push_back(b * dt + 0.5 * dt);
  return t;
}

TimeSeriesObserver::TimeSeriesObserver(const Scene& scene)
    : scene_(scene), bins_(bin_centres(scene).size()), dt_(scene.protocol.sample_interval) {
  temperature_.assign(bins_, 0.0);
  temperature_z_.assign(bins_, 0.0);
  tallies_.assign(bins_, Tally{});
}

std::vector<std::pair<std::string, std::string>> TimeSeriesObserver::series(const Scene& s) {
  const bool slit = s.geometry == Geometry::slit;
  std::vector<std::pair<std::string, std::string>> out = {{"collision_rate", "1 / tau0"},
                                                          {"contact_distance", "sigma"},
                                                          {"events/cell", "1"},
                                                          {"events/pair", "1"},
                                                          {"events/plate", "1"}};
  if (slit) out.emplace_back("events/wall", "1");
  out.emplace_back("pressure_internal", "m / tau0^2");
  if (slit) out.emplace_back("pressure_wall", "m / tau0^2");
  out.emplace_back("temperature", "m sigma^2 / tau0^2");
  out.emplace_back("temperature_z", "m sigma^2 / tau0^2");
  for (const auto& name : body_series(s)) out.emplace_back(name.first, name.second);
  return out;
}

std::vector<std::pair<std::string, std::string>> body_series(const Scene& s) {
  std::vector<std::pair<std::string, std::string>> out;
  const Bodies& b = s.bodies;
  if (!b.any()) return out;
  out.emplace_back("events/body", "1");
  for (std::size_t k = 0; k < b.plate_x.size(); ++k) {
    out.emplace_back("plate" + std::to_string(k) + "_pressure_left", "m / tau0^2");
    out.emplace_back("plate" + std::to_string(k) + "_pressure_right", "m / tau0^2");
    out.emplace_back("plate" + std::to_string(k) + "_force_x", "m / tau0^2");
  }
  if (b.plate_x.size() == 2) out.emplace_back("plate_net_pressure", "m / tau0^2");
  for (std::size_t k = 0; k < b.cylinders.size(); ++k) {
    out.emplace_back("cylinder" + std::to_string(k) + "_force_x", "m sigma / tau0^2");
    out.emplace_back("cylinder" + std::to_string(k) + "_force_y", "m sigma / tau0^2");
  }
  if (b.cylinders.size() == 2) out.emplace_back("cylinder_attraction", "m sigma / tau0^2");
  return out;
}

void add_body_values(const Scene& s, const Tally& t, double dt,
                     std::map<std::string, std::vector<double>>& v) {
  const Bodies& b = s.bodies;
  if (!b.any()) return;
  v["events/body"].push_back(static_cast<double>(t.body));
  // A face's pressure is its impulse per unit length and time, like P_wall (docs/immersed.md).
  const double per_length = 1.0 / (s.Ly * dt);
  const std::size_t np = b.plate_x.size();
  for (std::size_t k = 0; k < np; ++k) {
    v["plate" + std::to_string(k) + "_pressure_left"].push_back(t.body_impulse[k][0] * per_length);
    v["plate" + std::to_string(k) + "_pressure_right"].push_back(t.body_impulse[k][1] * per_length);
    // The net force on the plate per unit length along +x: its -x face is pushed towards +x.
    v["plate" + std::to_string(k) + "_force_x"].push_back(
        (t.body_impulse[k][0] - t.body_impulse[k][1]) * per_length);
  }
  if (np == 2) {
    // Outer minus inner face, the inside being the fluid between plate 0 and plate 1: > 0
    // when the plates are pushed towards each other.
    const double net0 = t.body_impulse[0][0] - t.body_impulse[0][1];
    const double net1 = t.body_impulse[1][1] - t.body_impulse[1][0];
    v["plate_net_pressure"].push_back(0.5 * (net0 + net1) * per_length);
  }
  for (std::size_t k = 0; k < b.cylinders.size(); ++k) {
    v["cylinder" + std::to_string(k) + "_force_x"].push_back(t.body_impulse[np + k][0] / dt);
    v["cylinder" + std::to_string(k) + "_force_y"].push_back(t.body_impulse[np + k][1] / dt);
  }
  if (b.cylinders.size() == 2) {
    // Half the difference of the two forces along the line from cylinder 0 to cylinder 1
    // (minimum image): > 0 when they are pushed towards each other.
    const ImmersedCylinder &c0 = b.cylinders[0], &c1 = b.cylinders[1];
    double ux = c1.x - c0.x, uy = c1.y - c0.y;
    if (s.periodic_x()) ux -= s.Lx * std::nearbyint(ux / s.Lx);
    uy -= s.Ly * std::nearbyint(uy / s.Ly);
    const double norm = std::hypot(ux, uy);
    const double fx = t.body_impulse[np][0] - t.body_impulse[np + 1][0];
    const double fy = t.body_impulse[np][1] - t.body_impulse[np + 1][1];
    v["cylinder_attraction"].push_back(0.5 * (fx * ux + fy * uy) / norm / dt);
  }
}

std::vector<double> TimeSeriesObserver::snapshot_times() const {
  return bin_centres(scene_);
}

std::vector<double> TimeSeriesObserver::tally_times() const {
  std::vector<double> t;
  for (std::size_t b = 0; b < bins_; ++b) t.push_back(b * dt_ + dt_);
  return t;
}

void TimeSeriesObserver::on_tally(double t_begin, double t_end, const Tally& tally) {
  // Stops include every bin end, so (t_begin, t_end] lies inside one bin; the tail after the
  // last bin is not part of the series.
  const double mid = 0.5 * (t_begin + t_end);
  const auto b = static_cast<std::size_t>(std::floor(mid / dt_));
  if (b < bins_) tallies_[b] += tally;
}

void TimeSeriesObserver::on_snapshot(const ParticleSnapshot& snap) {
  if (next_ >= bins_) return;
  double sxy = 0, sz = 0;
  for (std::size_t i = 0; i < snap.size(); ++i) {
    sxy += snap.vx[i] * snap.vx[i] + snap.vy[i] * snap.vy[i];
    sz += snap.vz[i] * snap.vz[i];
  }
  const double n = static_cast<double>(scene_.N);
  // Equipartition temperature of the projected motion, T = m <v_xy^2> / d with d = 2.
  temperature_[next_] = scene_.mass * sxy / (2.0 * n);
  temperature_z_[next_] = scene_.mass * sz / n;
  ++next_;
}

bool TimeSeriesObserver::save_progress(io::ByteSink& out) const {
  out.put_vector(temperature_);
  out.put_vector(temperature_z_);
  out.put_vector(tallies_);
  out.put<std::uint64_t>(next_);
  return true;
}

void TimeSeriesObserver::restore_progress(io::ByteSource& in) {
  in.get_vector(temperature_);
  in.get_vector(temperature_z_);
  in.get_vector(tallies_);
  next_ = in.get<std::uint64_t>();
}

void TimeSeriesObserver::save(ensemble::EnsembleData& out) const {
  const double n = static_cast<double>(scene_.N), area = scene_.area();
  const bool slit = scene_.geometry == Geometry::slit;
  std::map<std::string, std::vector<double>> v;
  for (std::size_t b = 0; b < bins_; ++b) {
    const Tally& t = tallies_[b];
    v["temperature"].push_back(temperature_[b]);
    v["temperature_z"].push_back(temperature_z_[b]);
    // P_int = sum dp_i . r_ij / (d A dt); P_wall = sum dp . n_w / (2 Ly dt) (docs/model.md).
    v["pressure_internal"].push_back(t.virial / (2.0 * area * dt_));
    if (slit) v["pressure_wall"].push_back(t.wall_impulse / (2.0 * scene_.Ly * dt_));
    v["events/pair"].push_back(static_cast<double>(t.pair));
    v["events/plate"].push_back(static_cast<double>(t.plate));
    if (slit) v["events/wall"].push_back(static_cast<double>(t.wall));
    v["events/cell"].push_back(static_cast<double>(t.cell));
    v["collision_rate"].push_back(2.0 * t.pair / (n * dt_));
    // s: mean projected distance of the spheres colliding in the bin (0 if none collided).
    v["contact_distance"].push_back(t.pair > 0 ? t.contact_distance / double(t.pair) : 0.0);
    add_body_values(scene_, t, dt_, v);
  }
  for (const auto& [name, unit] : series(scene_)) {
    std::vector<double>& x = v[name];
    std::vector<double> x2(x.size());
    for (std::size_t b = 0; b < x.size(); ++b) x2[b] = x[b] * x[b];
    out.add_sum(name + "/sum", x, unit);
    out.add_sum(name + "/sum_squares", x2, unit + " squared");
  }
  // T(t) of each realization as well: the relaxation rate after a small amplitude step is
  // fitted to the difference of paired up and down steps and its error is a jackknife over
  // realizations (core/analysis/step_relaxation.hpp); the bins of one realization are
  // correlated over the relaxation time, so the per-bin errors alone would understate it.
  if (bins_ > 0) out.append_row("temperature/realizations", temperature_, "m sigma^2 / tau0^2");
}

void TimeSeriesObserver::write(const ensemble::EnsembleData& data, int K, io::H5mdWriter& w,
                               nlohmann::json& summary) const {
  const std::vector<double> time = bin_centres(scene_);
  // The event counts as one vector-valued element, /results/events value [bins][kinds]
  // (a nested group of elements is H5MD, but readers such as MDAnalysis take every child of
  // /results for an element).
  std::vector<std::string> kinds;
  std::vector<std::vector<double>> counts, count_errors;
  for (const auto& [name, unit] : series(scene_)) {
    const auto& sum = data.at(name + "/sum").data;
    const auto& sum2 = data.at(name + "/sum_squares").data;
    const std::size_t nb = sum.size();
    std::vector<double> m(nb), err;
    if (K > 1) err.resize(nb);
    for (std::size_t b = 0; b < nb; ++b) {
      m[b] = sum[b] / K;
      if (K > 1) err[b] = std::sqrt(std::max(0.0, (sum2[b] / K - m[b] * m[b]) / (K - 1)));
    }
    if (name.rfind("events/", 0) == 0) {
      kinds.push_back(name.substr(7));
      counts.push_back(m);
      count_errors.push_back(err);
      continue;
    }
    w.write_observable_series(name, time, m, err, unit);
    if (name == "temperature" || name == "temperature_z" || name == "pressure_internal" ||
        name == "pressure_wall" || name.rfind("plate", 0) == 0 || name.rfind("cylinder", 0) == 0) {
      const MeanError me = block_average(m);
      summary[name] = {{"mean", json_number(me.mean)}, {"stderr", json_number(me.stderr_)}};
    }
  }
  if (!kinds.empty()) {
    const std::size_t nb = time.size(), nk = kinds.size();
    std::vector<double> v(nb * nk), e(K > 1 ? nb * nk : 0);
    std::string columns;
    for (std::size_t k = 0; k < nk; ++k) {
      columns += (k ? ", " : "") + kinds[k];
      for (std::size_t b = 0; b < nb; ++b) {
        v[b * nk + k] = counts[k][b];
        if (K > 1) e[b * nk + k] = count_errors[k][b];
      }
    }
    w.write_observable_series("events", time, v, e, "1", nk);
    w.set_attribute("/results/events/value", "columns", columns);
    w.set_attribute("/results/events/value", "definition",
                    "events of each kind in the time bin (cell: crossings of cell faces; body: "
                    "contacts with immersed bodies)");
  }
  w.set_attribute("/results/temperature/value", "definition",
                  "equipartition temperature of the projected motion, T = m <vx^2 + vy^2> / 2");
  w.set_attribute("/results/temperature_z/value", "definition",
                  "T_z = m <vz^2> (z components)");
  if (scene_.bodies.plate_x.size() == 2)
    w.set_attribute("/results/plate_net_pressure/value", "definition",
                    "mean over the two plates of (outer face's pressure - inner face's), the "
                    "inside being the fluid between plate 0 and plate 1: > 0 pushes them together");
  if (scene_.bodies.cylinders.size() == 2)
    w.set_attribute("/results/cylinder_attraction/value", "definition",
                    "(F_0 - F_1) . u / 2, u the unit vector from cylinder 0 to cylinder 1: > 0 "
                    "pushes them together");
}

DensityProfileObserver::DensityProfileObserver(const Scene& scene)
    : scene_(scene), counts_(static_cast<std::size_t>(scene.observers.density_profile_bins), 0.0) {}

std::vector<double> DensityProfileObserver::snapshot_times() const {
  return bin_centres(scene_);
}

void DensityProfileObserver::on_snapshot(const ParticleSnapshot& snap) {
  const int zbins = scene_.observers.density_profile_bins;
  const double z_lo = -0.5 * scene_.Lz + 0.5 * scene_.diameter;
  const double band = scene_.Lz - scene_.diameter;
  const double off =
      scene_.amplitude_at(snap.time) * std::sin(scene_.driving.omega * snap.time + phase_);
  // Bins first (a loop the compiler vectorises, divisions included), then the counts.
  const std::size_t n = snap.size();
  bins_.resize(n);
  int* bins = bins_.data();
  const double* z = snap.z.data();
  for (std::size_t i = 0; i < n; ++i) {
    const int kz = static_cast<int>((z[i] - off - z_lo) / band * zbins);
    bins[i] = std::min(std::max(kz, 0), zbins - 1);
  }
  for (std::size_t i = 0; i < n; ++i) counts_[static_cast<std::size_t>(bins[i])] += 1.0;
  samples_ += 1.0;
}

bool DensityProfileObserver::save_progress(io::ByteSink& out) const {
  out.put_vector(counts_);
  out.put(samples_);
  return true;
}

void DensityProfileObserver::restore_progress(io::ByteSource& in) {
  in.get_vector(counts_);
  samples_ = in.get<double>();
}

void DensityProfileObserver::save(ensemble::EnsembleData& out) const {
  out.add_sum("density_profile/counts", counts_, "1");
  out.add_sum("density_profile/samples", std::vector<double>{samples_}, "1");
}

void DensityProfileObserver::write(const ensemble::EnsembleData& data, int, io::H5mdWriter& w,
                                   nlohmann::json&) const {
  const auto& counts = data.at("density_profile/counts").data;
  const double samples = data.at("density_profile/samples").data.at(0);
  const std::size_t zb = counts.size();
  const double band = scene_.Lz - scene_.diameter, dz = band / static_cast<double>(zb);
  std::vector<double> z(zb), rho(zb);
  for (std::size_t b = 0; b < zb; ++b) {
    z[b] = 0.5 * scene_.diameter + (b + 0.5) * dz;  // box frame: above the bottom plate
    rho[b] = samples > 0 ? counts[b] / samples / dz * scene_.Lz / scene_.area() : 0.0;
  }
  w.write_array("/results/density_profile/z", z, {zb}, "sigma");
  w.write_array("/results/density_profile/value", rho, {zb}, "1 / sigma^2");
}

}  // namespace shaker::observe
