// The one registration table of observers, and the ensemble results shared by a run and a merge.
#include <algorithm>
#include <cmath>

#include "core/io/h5md_writer.hpp"
#include "core/observe/collision_observer.hpp"
#include "core/observe/msd_observer.hpp"
#include "core/observe/observer.hpp"
#include "core/observe/pair_correlation_observer.hpp"
#include "core/observe/stress_profile_observer.hpp"
#include "core/observe/structure_factor_observer.hpp"
#include "core/observe/time_series_observer.hpp"
#include "core/observe/voronoi_observer.hpp"

namespace shaker::observe {

std::vector<std::unique_ptr<Observer>> make_observers(const Scene& scene) {
  const Observers& o = scene.observers;
  const bool bins = scene.protocol.sample_interval > 0 && !bin_centres(scene).empty();
  std::vector<std::unique_ptr<Observer>> out;
  if (o.time_series && bins) out.push_back(std::make_unique<TimeSeriesObserver>(scene));
  if (o.density_profile_bins > 0 && bins)
    out.push_back(std::make_unique<DensityProfileObserver>(scene));
  if (o.collisions) out.push_back(std::make_unique<CollisionObserver>(scene));
  if (scene.measures_correlation()) out.push_back(std::make_unique<PairCorrelationObserver>(scene));
  if (o.structure_factor) out.push_back(std::make_unique<StructureFactorObserver>(scene));
  if (o.dynamic_structure_factor)
    out.push_back(std::make_unique<DynamicStructureFactorObserver>(scene));
  if (o.msd) out.push_back(std::make_unique<MsdObserver>(scene));
  if (o.voronoi)
    out.push_back(std::make_unique<VoronoiObserver>(scene));
  if (o.stress_profile_bins > 0) out.push_back(std::make_unique<StressProfileObserver>(scene));
  return out;
}

std::vector<double> stored_frames(const Scene& scene) {
  std::vector<double> t = scene.protocol.snapshots;
  t.push_back(scene.protocol.time);
  std::sort(t.begin(), t.end());
  t.erase(std::unique(t.begin(), t.end()), t.end());
  return t;
}

int realizations_in(const ensemble::EnsembleData& data) {
  return data.has("realizations/stream") ? static_cast<int>(data.at("realizations/stream").rows())
                                         : 0;
}

SampleMean sample_mean(const std::vector<double>& v) {
  SampleMean r;
  r.n = v.size();
  if (v.empty()) return r;
  double s = 0;
  for (double x : v) s += x;
  r.mean = s / v.size();
  if (v.size() < 2) return r;
  double s2 = 0;
  for (double x : v) s2 += (x - r.mean) * (x - r.mean);
  r.error = std::sqrt(s2 / (v.size() - 1) / v.size());
  return r;
}

nlohmann::json json_number(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

nlohmann::json write_ensemble_results(const Scene& scene, const ensemble::EnsembleData& data,
                                      io::H5mdWriter& w) {
  const int K = realizations_in(data);
  if (K < 1) throw std::runtime_error("ensemble record without realizations");
  data.write(w);
  nlohmann::json j;
  for (const auto& obs : make_observers(scene)) obs->write(data, K, w, j);

  // The run record: one row per realization.
  // [K][8], or [K][9] with immersed bodies (their contacts last: other files keep 8 columns)
  const auto& tally = data.at("realizations/tally").data;
  const std::size_t width = scene.bodies.any() ? 9 : 8;
  double pair = 0, plate = 0, wall = 0, cell = 0, collapse = 0, contact = 0, body = 0;
  for (int k = 0; k < K; ++k) {
    const double* t = tally.data() + width * k;
    pair += t[0];
    plate += t[1];
    wall += t[2];
    cell += t[3];
    collapse += t[4];
    contact += t[7];
    if (width == 9) body += t[8];
  }
  double wall_seconds = 0, max_overlap = 0;
  for (double x : data.at("realizations/wall_seconds").data) wall_seconds += x;
  for (double x : data.at("realizations/max_overlap").data) max_overlap = std::max(max_overlap, x);
  const double t_prod = scene.protocol.time, n = static_cast<double>(scene.N);
  for (const char* key : {"temperature", "temperature_z", "pressure_internal", "pressure_wall"})
    if (!j.contains(key)) j[key] = nullptr;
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
  j["wall_seconds"] = wall_seconds;
  const auto u = [](double x) { return static_cast<std::uint64_t>(std::llround(x)); };
  j["events"] = {{"pair", u(pair)},
                 {"plate", u(plate)},
                 {"wall", u(wall)},
                 {"cell", u(cell)},
                 {"total", u(pair + plate + wall + cell + body)}};
  if (width == 9) j["events"]["body"] = u(body);
  j["events_per_second"] = wall_seconds > 0 ? (pair + plate + wall + body) / wall_seconds : 0.0;
  j["collision_rate"] = 2.0 * pair / (n * t_prod * K);
  j["contact_distance"] = pair > 0 ? contact / pair : 0.0;  // s
  j["collapse_rule_fired"] = u(collapse);
  j["max_overlap"] = max_overlap;
  if (K == 1) j["phase"] = data.at("realizations/phase").data.at(0);
  w.set_attribute("/", "realizations", static_cast<double>(K));
  if (data.has("realizations/branch"))
    w.set_attribute("/ensemble/realizations/branch", "columns",
                    "chain (-1: equilibrated on its own), branch index, branch time (tau0)");
  const Protocol& pr = scene.protocol;
  w.set_attribute("/", "initial_states",
                  pr.branch_interval > 0
                      ? "branched: " + std::to_string(std::min(K, pr.branch_chains)) +
                            " chains, each equilibrated for protocol.equilibrate from its own "
                            "random start, hand on a state every protocol.branch_interval "
                            "(+ a uniform fraction of a plate period)"
                      : "independent: every realization equilibrated for protocol.equilibrate "
                        "from its own random start");
  w.set_attribute("/ensemble/realizations/tally", "columns",
                  std::string("pair, plate, wall, cell, collapse, virial, wall_impulse, contact_distance") +
                      (width == 9 ? ", body" : ""));
  return j;
}

}  // namespace shaker::observe
