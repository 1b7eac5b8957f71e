#pragma once
/// \file
/// One run's results as the analyses need them, read from its output file (written by
/// run_scene or merge_runs): the scene, the ensemble time series, h(r, t), and the scalar
/// measurements with their errors. Missing observables are empty / nullopt.

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker::study {

struct Series {
  std::vector<double> t, value, error;  ///< error empty for a single realization
  bool empty() const { return t.empty(); }
};

/// A value and its 1-sigma error.
struct Measured {
  double value = 0.0, error = 0.0;
};

struct CorrelationData {
  std::vector<double> r;                      ///< bin centres (sigma)
  std::vector<double> t;                      ///< mean sample time of each correlation time (tau0)
  std::vector<std::vector<double>> h, error;  ///< [t][r]
  std::vector<double> offset, offset_error;   ///< [t]
  bool empty() const { return t.empty(); }
};

/// Per |k| shell results of the dynamic structure factor observer (sound).
struct SoundShells {
  std::vector<double> k;                   ///< 1/sigma
  std::vector<double> omega, omega_error;  ///< current-peak frequency omega_B (1/tau0)
  std::vector<double> c, c_error;          ///< phase velocity omega_B / k (sigma/tau0)
  std::vector<double> found;               ///< 1 where a peak was found
  std::optional<Measured> c_origin_fit;    ///< omega_B = c k over the 3 lowest shells (labelled)
  bool empty() const { return k.empty(); }
};

struct RunData {
  std::string path;
  Scene scene;
  int realizations = 1;
  nlohmann::json summary;  ///< root attribute summary_json
  Series temperature, temperature_z, pressure_internal, pressure_wall;
  CorrelationData correlation;
  std::optional<Measured> s0, diffusion, collision_rate, contact_distance;
  SoundShells sound;
  /// T(t) of every realization on the bins of `temperature` ([realization][bin]) and the
  /// seed stream of each realization (/ensemble): paired amplitude steps, jackknife errors.
  std::vector<std::vector<double>> temperature_rows;
  std::vector<double> streams;
  std::vector<double> rho_z_z, rho_z;

  bool is_quench() const { return scene.driving.quench_amplitude.has_value(); }
  double final_amplitude() const { return scene.amplitude_at(0.0); }
  /// Peak plate speed A_F omega of the production phase (sigma/tau0).
  double plate_speed() const { return final_amplitude() * scene.driving.omega; }
};

/// Reads a run file; throws std::runtime_error naming the file if it is not a shaker output.
RunData load_run(const std::string& path);

/// Time average of a series over t >= t_min (steady state): mean and block-average error
/// (16 blocks) of the ensemble-mean series.
Measured steady_mean(const Series& s, double t_min = 0.0);

}  // namespace shaker::study
