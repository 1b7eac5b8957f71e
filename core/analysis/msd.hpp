#pragma once
/// \file
/// Mean-squared displacement of the projected (xy) motion and the long-time diffusion
/// coefficient D (docs/model.md "Measurements"), d = 2: MSD(t) -> 4 D t.
///
/// MSD(m dt) = (1/N) sum_i (1/(F-m)) sum_{t0=0}^{F-1-m} |r_i(t0+m) - r_i(t0)|^2, every frame a
/// time origin. Positions must be unwrapped (no periodic jumps). The fast version uses the
/// FFT algorithm of Calandrini et al. (nMoldyn): MSD = S1 - 2 S2 with S2 the positional
/// autocorrelation from one complex FFT of z = x + i y per particle (Re z*(t) z(t+m) = r.r')
/// and one complex-to-real inverse of its even power spectrum, zero-padded to F + max_lag,
/// O(N F log F) instead of O(N F^2); the reference is the direct double loop.
///
/// Errors: particles are treated as independent samples. msd_error is the standard error of
/// the particle average; D is the slope/4 of an unweighted straight-line fit a + 4 D t over the
/// window (the intercept absorbs the ballistic offset), and since the fit is linear in the data,
/// D = mean_i D_i exactly with D_i the same fit to particle i alone: d_error = sd(D_i)/sqrt(N).
/// This accounts for the strong correlation between lags that a weighted fit would ignore.

#include <cstddef>
#include <span>
#include <vector>

namespace shaker::analysis {

struct MsdOptions {
  double dt = 1.0;          ///< time between frames (tau0)
  std::size_t max_lag = 0;  ///< largest lag in frames; 0 -> (frames - 1) / 2
  double fit_t_min = 0.0;   ///< D fit window [fit_t_min, fit_t_max] (tau0); empty window
  double fit_t_max = 0.0;   ///< (fit_t_max <= fit_t_min) -> no fit
};

struct Msd {
  std::vector<double> t;          ///< lag times m dt, m = 0 .. max_lag (tau0)
  std::vector<double> msd;        ///< sigma^2
  std::vector<double> msd_error;  ///< standard error over particles (sigma^2)
  double d = 0.0;                 ///< diffusion coefficient (sigma^2/tau0); 0 without a fit
  double d_error = 0.0;
  double intercept = 0.0;      ///< fitted MSD at t = 0 (sigma^2)
  std::size_t fit_points = 0;  ///< lags in the fit window
};

/// x, y: unwrapped positions, frame-major (x[f * N + i]), n_frames frames of N particles.
Msd mean_squared_displacement(std::span<const double> x, std::span<const double> y,
                              std::size_t n_frames, const MsdOptions& options);
/// Direct O(N F^2) twin of mean_squared_displacement.
Msd mean_squared_displacement_reference(std::span<const double> x, std::span<const double> y,
                                        std::size_t n_frames, const MsdOptions& options);

}  // namespace shaker::analysis
