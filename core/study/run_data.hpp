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
  /// Wide bins (pair-weighted mean r of each) and, for a quench with a baseline, the change
  /// Delta h = h(r, t) - h_I(r) with the covariance of its ensemble mean (row-major nw x nw).
  std::vector<double> wide_r, wide_lower, wide_upper;
  std::vector<std::vector<double>> wide_h, wide_error;  ///< [t][nw]
  std::vector<double> baseline_r, baseline, baseline_error;  ///< h_I(r) on the fine bins
  std::vector<std::vector<double>> delta, delta_error, delta_covariance;  ///< [t][nw], [t][nw^2]
  bool empty() const { return t.empty(); }
  bool has_delta() const { return !delta.empty(); }
};

struct RunData {
  std::string path;
  Scene scene;
  int realizations = 1;
  nlohmann::json summary;  ///< root attribute summary_json
  Series temperature, temperature_z, pressure_internal, pressure_wall, collision_rate_series,
      contact_distance_series;
  CorrelationData correlation;
  std::optional<Measured> s0, diffusion, speed_of_sound, collision_rate, contact_distance;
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
