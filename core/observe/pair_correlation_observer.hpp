#pragma once
/// \file
/// Total correlation function h(r, t) of the projected positions at the correlation times of
/// the scene's plan (core/observe/correlation_grid.hpp: an explicit list, or the fronts grid
/// planned from the front speed), averaged over the ensemble and over each time bin's
/// snapshots; for a quench also the baseline h_I(r) of the steady state at A_I, sampled
/// before the quench in the same realizations, and the change Delta h = h(r, t) - h_I(r).
///
/// Estimator (core/analysis/pair_correlation.hpp): exact cell-list pair counting for
/// N <= exact_limit, otherwise exact counts below r_cut = 10 sigma plus FFT grid counts beyond
/// (grid cells of side 0.25 sigma, see options()). One analysis::PairCounter per realization.
/// Counts are made on fine bins of width correlation_dr and summed into wide bins from
/// correlation_wide_from on (width correlation_relative_width x r, core/analysis/radial_bins):
/// a wide bin's count and uniform-pair expectation are sums of fine ones, so the normalisation
/// stays exact.
///
/// Errors. Realization k gives h_k(r, t) (its snapshots pooled) and Delta_k = h_k(r, t) -
/// h_k,I(r). With K >= 4 realizations the errors are the standard errors of the mean over
/// realizations, which contain the correlations of pair counts in a fluid that the binomial
/// error misses; on the wide bins the whole covariance of the mean of Delta between bins is
/// stored, because neighbouring bins share correlated noise (a density fluctuation spans many
/// bins) and an extremum fit over several bins must propagate it. With fewer realizations the
/// binomial count error (a lower bound) is used.
///
/// Finite-size offset. At fixed N, rho times the integral of h over the box is exactly -1, so
/// h carries an O(1/N) offset (the mean of h over the outer bins, `offset`, stored, not
/// subtracted). It is common to h(r, t) and h_I(r) of the same N, so Delta h carries none at
/// t -> 0 and at later times only the difference of the two states' offsets,
/// O((S_F - S_I)/N); `delta_offset` reports Delta h's mean over the outer bins, which a front
/// reaching r_max also moves, so it is a diagnostic, never subtracted.
///
/// Output /results/pair_correlation/: {r [nb], time [nt], value, error, error_binomial
/// [nt][nb], offset, offset_error, snapshots [nt]} on fine bins; baseline/{value, error [nb],
/// time [2]} (the window sampled); wide/{r, r_lower, r_upper [nw], value, error [nt][nw],
/// baseline, baseline_error [nw], delta, delta_error [nt][nw], delta_covariance [nt][nw][nw],
/// delta_offset [nt]}.

#include "core/analysis/pair_correlation.hpp"
#include "core/analysis/radial_bins.hpp"
#include "core/observe/correlation_grid.hpp"
#include "core/observe/observer.hpp"

namespace shaker::observe {

class PairCorrelationObserver final : public Observer {
 public:
  static constexpr std::size_t exact_limit = 4000;
  explicit PairCorrelationObserver(const Scene& scene);
  std::string name() const override { return "pair_correlation"; }
  /// Baseline times (< 0) first, then the production samples, ascending.
  std::vector<double> snapshot_times() const override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

  /// Estimator options of this scene (bins, geometry).
  static analysis::PairCorrelationOptions options(const Scene& scene);
  /// The wide bins of this scene.
  static analysis::WideBins wide_bins(const Scene& scene);

 private:
  const Scene& scene_;
  analysis::PairCorrelationOptions options_;
  CorrelationPlan plan_;
  analysis::WideBins wide_;
  std::vector<std::pair<double, std::size_t>> samples_;  // (time, histogram index)
  std::size_t next_ = 0;
  std::vector<analysis::PairHistogram> hist_;  // one per correlation time, then the baseline
  std::unique_ptr<analysis::PairCounter> counter_;  // made at the first snapshot
  std::vector<double> shifted_x_;  // slit: x - sigma/2, in the band the normalisation assumes
};

}  // namespace shaker::observe
