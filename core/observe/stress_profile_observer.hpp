#pragma once
/// \file
/// The pressure tensor across the box in bins of x (docs/analysis.md, "Stress profile"), in the
/// projected 2-D convention of P_int (force per length, d = 2): for p = stress_profile_bins
/// bins of width h = Lx/p over [0, Lx] and A_bin = Ly h,
///
///   kinetic      P^k_aa(b) = (1/A_bin) < sum_{i: x_i in b} m v_ia^2 >          a = x, y
///   collisional  P^c_aa(b) = (1/(A_bin dt)) sum_collisions dp_ia r_ija f_b     (Irving-Kirkwood)
///
/// The kinetic part is sampled: snapshots every ~stress_profile_interval (the same number in
/// each of 16 time blocks of the production, evenly spread), not time-integrated; in a steady
/// state the sample mean is the time average. The collisional part is exact: every pair and
/// side-wall collision of the production deposits dp_i r_ij on the segment it acts along
/// (core/engine/collisional_stress.hpp; a wall's impulse from the contact point on its
/// surface to the centre). Momentum balance in a steady state: the total P_xx(x) is the same in
/// every bin, equal to P_wall in a slit (the wall bins x < sigma/2 hold the wall impulses alone)
/// and in the bulk equal to P_yy (isotropy); and the bin average of (P_xx + P_yy)/2 is
/// rho T + P_int (with T, P_int of the same samples and collisions) in the bulk.
///
/// Errors: 16 time blocks per realization, all K x 16 block profiles treated as independent
/// samples (core/analysis/block_profile.hpp for the covariance chi2 of the uniformity and
/// balance tests). Ensemble record: /ensemble/stress_profile/blocks, one row per realization of
/// shape [16][4 + 4p] (per block: duration, kinetic samples, wall impulse, virial, then the
/// sums over samples of m v_x^2 and m v_y^2 per bin and the collisional deposits xx, yy per bin).
/// Output: /results/stress_profile/{x, xx_kinetic, xx_collisional, xx_total, yy_kinetic,
/// yy_collisional, yy_total} with *_error, the bin averages, P_wall and P_int of the same window,
/// the uniformity and balance tests; summary "stress_profile".

#include "core/engine/collisional_stress.hpp"
#include "core/observe/observer.hpp"

namespace shaker::observe {

class StressProfileObserver final : public Observer {
 public:
  static constexpr std::size_t blocks = 16;
  explicit StressProfileObserver(const Scene& scene);
  std::string name() const override { return "stress_profile"; }
  std::vector<double> snapshot_times() const override;
  std::vector<double> tally_times() const override;
  void begin(const RealizationInfo& info) override;
  CollisionalStressBins* collisional_stress() override { return &pending_; }
  void on_tally(double t_begin, double t_end, const Tally& tally) override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

  /// Per-block profiles (pressures, m / tau0^2) from the ensemble rows.
  struct Blocks {
    std::vector<std::vector<double>> xx_kinetic, xx_collisional, yy_kinetic, yy_collisional;
    std::vector<std::vector<double>> xx_total, yy_total;
    std::vector<double> pressure_wall, pressure_internal, rho_temperature;  ///< per block
  };
  static Blocks blocks_of(const Scene& scene, const std::vector<double>& rows);
  /// Kinetic samples per time block (at least 1).
  std::size_t samples_per_block() const;

 private:
  std::size_t block_of(double t) const;
  const Scene& scene_;
  std::size_t bins_ = 0;
  double inv_h_ = 0.0;
  CollisionalStressBins pending_;  ///< the engine's deposit since the last tally
  std::vector<double> rows_;       ///< [blocks][4 + 4 bins], made by begin()
};

}  // namespace shaker::observe
