#pragma once
/// \file
/// Time series in bins of width dt = protocol.sample_interval over [0, protocol.time]
/// (docs/model.md "Measurements"): at each bin centre the instantaneous
///   T   = m <vx^2 + vy^2> / 2   (equipartition temperature of the projected motion, d = 2),
///   T_z = m <vz^2>;
/// over each bin the collision sums
///   P_int  = sum_PP dp_i . r_ij / (d Lx Ly dt),   P_wall = sum_PW dp . n_w / (2 Ly dt) (slit),
///   events/{pair, plate, wall, cell} (counts), collision_rate = 2 n_pair / (N dt),
///   contact_distance s = mean projected distance of the pairs colliding in the bin;
///   with immersed bodies, their face pressures and forces (body_series).
/// Ensemble: /results/<name>/{time, value, error} with the mean over realizations and its
/// standard error (error only for K > 1); /ensemble/<name>/{sum, sum_squares}, and T(t) of
/// every realization in /ensemble/temperature/realizations [K][bins].

#include <map>

#include "core/observe/observer.hpp"

namespace shaker::observe {

/// The immersed bodies' series (docs/immersed.md), empty without bodies: events/body; each
/// plate's face pressures plate<k>_pressure_left / _right (impulse per Ly dt, at its -x and +x
/// faces) and net force per unit length plate<k>_force_x (left - right), plate_net_pressure for two plates (outer minus inner, mean of the two); each
/// cylinder's force cylinder<k>_force_x / _y (impulse per dt), cylinder_attraction for two.
std::vector<std::pair<std::string, std::string>> body_series(const Scene& scene);
/// Appends one bin's values of body_series from its tally.
void add_body_values(const Scene& scene, const Tally& tally, double dt,
                     std::map<std::string, std::vector<double>>& values);

class TimeSeriesObserver final : public Observer {
 public:
  explicit TimeSeriesObserver(const Scene& scene);
  std::string name() const override { return "time_series"; }
  std::vector<double> snapshot_times() const override;
  std::vector<double> tally_times() const override;
  void on_tally(double t_begin, double t_end, const Tally& tally) override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

  /// Series names this scene produces, in output order, with their units.
  static std::vector<std::pair<std::string, std::string>> series(const Scene& scene);

 private:
  const Scene& scene_;
  std::size_t bins_ = 0;
  double dt_ = 0.0;
  std::vector<double> temperature_, temperature_z_;
  std::vector<Tally> tallies_;
  std::size_t next_ = 0;  // next bin centre to be sampled
};

/// rho_z(z) = (Lz / (Lx Ly)) <sum_i delta(z_i - z)>, z the centre height relative to the
/// plates' midplane, in `density_profile_bins` bins over the free band of height Lz - sigma,
/// sampled at the time-series bin centres; (1/Lz) times its integral equals rho.
class DensityProfileObserver final : public Observer {
 public:
  explicit DensityProfileObserver(const Scene& scene);
  std::string name() const override { return "density_profile"; }
  std::vector<double> snapshot_times() const override;
  void begin(const RealizationInfo& info) override { phase_ = info.phase; }
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

 private:
  const Scene& scene_;
  double phase_ = 0.0;
  std::vector<double> counts_;
  double samples_ = 0.0;
  std::vector<int> bins_;  // scratch of on_snapshot
};

/// Bin centres (b + 1/2) dt of the time series, b < floor(time/dt) (empty when dt = 0).
std::vector<double> bin_centres(const Scene& scene);

}  // namespace shaker::observe
