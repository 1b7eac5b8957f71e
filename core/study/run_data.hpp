#pragma once
/// \file
/// One run's results as the analyses need them, read from its output file (written by
/// run_scene or merge_runs): the scene, the ensemble time series, h(r, t), and the scalar
/// measurements with their errors. Missing observables are empty / nullopt.

#include <cmath>
#include <map>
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

/// The stress profile's box averages and momentum-balance tests (/results/stress_profile).
struct StressProfileSummary {
  Measured xx_mean, yy_mean;  ///< bin averages of the total P_xx(x), P_yy(x)
  Measured pressure_wall;     ///< slit: P_wall over the profile's window
  Measured residual;          ///< slit: <P_xx - P_wall>; bulk: <P_xx - P_yy>
  double uniform_chi2 = 0.0, uniform_dof = 0.0, uniform_p = 0.0;  ///< total P_xx(x) constant
  double balance_chi2 = 0.0, balance_dof = 0.0, balance_p = 0.0;  ///< residual 0 in every bin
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
  Series temperature, temperature_z, pressure_internal, pressure_wall, collision_rate_series,
      contact_distance_series;
  CorrelationData correlation;
  std::optional<Measured> s0, diffusion, collision_rate, contact_distance;
  SoundShells sound;
  /// T(t) of every realization on the bins of `temperature` ([realization][bin]) and the
  /// seed stream of each realization (/ensemble): paired amplitude steps, jackknife errors.
  std::vector<std::vector<double>> temperature_rows;
  std::vector<double> streams;
  std::vector<double> rho_z_z, rho_z;
  std::optional<StressProfileSummary> stress;
  /// Immersed bodies' series by name (plate<k>_pressure_left, plate_net_pressure,
  /// cylinder<k>_force_x, cylinder_attraction, ...; docs/immersed.md), empty without bodies.
  std::map<std::string, Series> bodies;

  bool is_quench() const { return scene.driving.quench_amplitude.has_value(); }
  double final_amplitude() const { return scene.amplitude_at(0.0); }
  /// Peak plate speed A_F omega of the production phase (sigma/tau0).
  double plate_speed() const { return final_amplitude() * scene.driving.omega; }
};

/// Reads a run file; throws std::runtime_error naming the file if it is not a shaker output.
RunData load_run(const std::string& path);

/// Time average of a series over t >= t_min (steady state): mean and error of the
/// ensemble-mean series by Flyvbjerg-Petersen blocking (core/run/statistics.hpp), blocks
/// doubled until they outlast the correlation time (at A1 in a 100-sigma box T stays
/// correlated for ~40 tau0, where 16 fixed blocks of a 200-tau0 run gave half the error).
Measured steady_mean(const Series& s, double t_min = 0.0);

/// A stationarity check of a steady series: the mean of its second half minus that of its
/// first half, with the blocking error of the difference (not stationary: |drift| > 3 error);
/// `converged`: the blocking of the whole series found blocks long against its correlation
/// time (else its error, and the drift's, are lower bounds: the run is short for its
/// correlation time).
struct Stationarity {
  double drift = 0.0, error = 0.0;
  bool converged = false;
  bool stationary() const { return !(std::abs(drift) > 3.0 * error); }
};
Stationarity stationarity(const Series& s);

}  // namespace shaker::study
