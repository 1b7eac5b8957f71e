#pragma once
/// \file
/// Total correlation function h(r, t) of the projected positions at the production times
/// observers.correlation_times (PHYSICS.md "Measurements"), averaged over the ensemble and,
/// for quenches, over a time bin [t - dt/2, t + dt/2] (observers.correlation_window) sampled
/// by observers.correlation_samples evenly spread snapshots (the bin is shifted to stay inside
/// [0, protocol.time]; the mean sample time is stored).
///
/// Estimator (core/analysis/pair_correlation.hpp): exact cell-list pair counting for
/// N <= exact_limit, otherwise exact counts below r_cut = 10 sigma plus FFT grid counts beyond
/// (grid cells of side 0.25 sigma, see options()). One analysis::PairCounter per realization.
/// Pair counts, their uniform-density expectations and binomial variances are summed over
/// snapshots and realizations (sum arrays), so h = sum n_b / sum E_b - 1 is the pooled ratio.
/// Errors: with K >= 4 realizations the standard error of the mean of the per-realization
/// h_k(r) (which includes the correlations of pair counts in the fluid that the binomial error
/// ignores); with fewer, the binomial count error (a lower bound). Both are stored.
/// r_max = min(Lx, Ly)/2 in the bulk and Ly/2 in the slit.
///
/// Output: /observables/pair_correlation/{r [nb], time [nt], value, error, error_binomial
/// [nt][nb], offset, offset_error [nt], snapshots [nt]} (offset: the O(1/N) mean of h over the
/// outer bins; value is not offset-subtracted).

#include "core/analysis/pair_correlation.hpp"
#include "core/observe/observer.hpp"

namespace shaker::observe {

class PairCorrelationObserver final : public Observer {
 public:
  static constexpr std::size_t exact_limit = 4000;
  explicit PairCorrelationObserver(const Scene& scene);
  std::string name() const override { return "pair_correlation"; }
  std::vector<double> snapshot_times() const override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

  /// Estimator options of this scene (bins, geometry).
  static analysis::PairCorrelationOptions options(const Scene& scene);
  /// Sample times of correlation time `i` (ascending, inside [0, protocol.time]).
  static std::vector<double> window(const Scene& scene, std::size_t i);

 private:
  const Scene& scene_;
  analysis::PairCorrelationOptions options_;
  std::vector<std::pair<double, std::size_t>> samples_;  // (time, correlation-time index)
  std::size_t next_ = 0;
  std::vector<analysis::PairHistogram> hist_;
  std::unique_ptr<analysis::PairCounter> counter_;  // made at the first snapshot
};

}  // namespace shaker::observe
