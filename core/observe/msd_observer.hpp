#pragma once
/// \file
/// Mean-squared displacement of the projected motion and the long-time diffusion coefficient
/// (docs/model.md "Measurements"): frames every observers.msd_interval over [0, protocol.time] of
/// the unwrapped positions of spheres 0 .. M-1 (M = min(N, observers.msd_particles); the
/// initial placement is random, so this is a random subset), every frame a time origin,
/// lags up to half the frames (core/analysis/msd.hpp, FFT algorithm). MSD(t) -> 4 D t:
/// D from a straight-line fit a + 4 D t over lags in [t_max/4, t_max] (t_max the largest lag;
/// the intercept absorbs the ballistic start). Assumes a steady state (time-origin average).
/// Ensemble: mean MSD over realizations, error sqrt(sum_k err_k^2)/K with err_k the particle
/// standard error of realization k; D = mean_k D_k with the same error rule.
/// Output: /results/msd/{time, value, error, d, d_error, fit_t_min, fit_t_max};
/// summary diffusion {mean, stderr}.

#include "core/analysis/fft_support.hpp"
#include "core/observe/observer.hpp"

namespace shaker::observe {

class MsdObserver final : public Observer {
 public:
  explicit MsdObserver(const Scene& scene);
  std::string name() const override { return "msd"; }
  std::vector<double> snapshot_times() const override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

 private:
  const Scene& scene_;
  std::size_t frames_ = 0, particles_ = 0, next_ = 0;
  // x then y of every frame, frame-major, unwrapped; made at the first snapshot
  std::unique_ptr<double, analysis::detail::AlignedFree> frames_buf_;
};

}  // namespace shaker::observe
