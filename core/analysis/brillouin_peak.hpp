#pragma once
/// \file
/// The sound (Brillouin) frequency omega_B(k) of one |k| shell and its statistical error, from
/// the density-mode series rho_k(t) of the shell's wave vectors in every realization.
///
/// omega_B is the maximum of the longitudinal current spectrum C_L(k, omega) = (omega/k)^2
/// S(k, omega). Multiplying by omega^2 removes the central (Rayleigh) line, which in these
/// driven gases is as high as the sound peaks and hides them in S itself. For a mode with a
/// memory function M (dispersion omega^2 = k^2 c_0^2 - i omega M(omega)) the current spectrum is
/// Re M / |D|^2 with Im D = omega_0^2/omega - omega + Im M, so it peaks where
/// omega^2 = k^2 c_0^2 + omega Im M(omega): exactly at the undamped frequency for a damped
/// oscillator (constant M), to leading order in the damping otherwise. For the relaxation model
/// of sound_dispersion.hpp that is omega^2 = k^2 Re c^2(omega): omega_B / k is the phase
/// velocity that model predicts.
///
/// The peaks are broad (sound is strongly damped here: half-widths 20-40 % of omega_B) and a
/// spectrum of a few series is noisy, so the raw maximum jumps between noise spikes. omega_B is
/// therefore omega_0 of a fit of the damped-oscillator current spectrum
///   C(omega) = A omega^2 / ((omega_0^2 - omega^2)^2 + omega^2 Gamma^2),
/// whose maximum is exactly omega_0, to omega^2 S over the top of the peak: the bins around the
/// smoothed maximum omega_c (current_peak) where the smoothed C_L exceeds half its maximum. A
/// smooth function of the data that uses the whole top of the peak; the window keeps out the
/// tails and the low-frequency shoulder of the heat mode, where the line shape is not an
/// oscillator's (over all omega the shoulder pulls omega_0 down by ~10 % at the smallest k).
/// The window is the same for the leave-out fits below. Unweighted least squares.
///
/// Error: the independent series (realizations x wave vectors of the shell) are dealt into G
/// groups; the fit to the spectrum without group g, for every g, gives the delete-a-group
/// jackknife variance (G - 1)/G sum_g (omega_(g) - mean)^2 of omega_B (each leave-out spectrum
/// keeps most of the data). The jackknife cannot see what all groups share, the frequency grid
/// of spacing d_omega = 2 pi / t_prod (window leakage of a peak a few bins wide), so
/// d_omega / sqrt(12) is added in quadrature. Calibrated on damped-oscillator series with a
/// known frequency (tests/test_brillouin_peak.cpp).

#include <complex>
#include <cstddef>
#include <span>
#include <vector>

namespace shaker::analysis {

/// Frequency of the maximum of omega^2 s(omega) on a uniform grid (omega[0] = 0 allowed), or
/// 0 if there is no interior maximum. Two passes: a running mean over +-max(1, n/100) bins
/// locates the peak coarsely at bin b; a running mean over +-max(1, b/10) bins (a window of
/// +-10 % of omega_B, so a low-k peak a few bins from omega = 0 is not smeared) is searched
/// within the first window around b and refined by a parabola through its three top bins.
double current_peak(std::span<const double> omega, std::span<const double> s);

struct BrillouinPeakOptions {
  double dt = 0.0;              ///< sampling interval of rho_k(t) (tau0)
  double k = 0.0;               ///< |k| of the shell (1/sigma)
  std::size_t n_particles = 0;  ///< N
  std::size_t groups = 8;       ///< jackknife groups (at most the number of series)
};

struct BrillouinPeak {
  /// a fitted peak in the full spectrum and every leave-one-group-out one, at least 4 bins
  /// (4 sound periods in the series) above omega = 0
  bool found = false;
  double omega = 0.0;  ///< omega_B = omega_0 of the fit (1/tau0)
  double width = 0.0;  ///< Gamma of the fit (1/tau0)
  double omega_error = 0.0;       ///< sqrt(jackknife^2 + resolution^2) (1/tau0)
  double jackknife_error = 0.0;   ///< statistical part (1/tau0)
  double resolution_error = 0.0;  ///< d_omega / sqrt(12) (1/tau0)
  double c = 0.0, c_error = 0.0;  ///< phase velocity omega_B / k and its error (sigma/tau0)
  std::size_t series = 0, groups = 0;
  std::vector<double> omega_grid;  ///< omega >= 0 (1/tau0)
  std::vector<double> s;           ///< S(k, omega) of all series (dynamic_structure_factor)
};

/// `rho_k` holds n_series series of n_t samples each, series-major (independent series: other
/// realizations or other wave vectors of the same |k|). Needs n_t >= 8 and >= 2 series for an
/// error (one series: found, jackknife_error = 0). Throws std::invalid_argument on bad sizes.
BrillouinPeak brillouin_peak(std::span<const std::complex<double>> rho_k, std::size_t n_t,
                             const BrillouinPeakOptions& options);

}  // namespace shaker::analysis
