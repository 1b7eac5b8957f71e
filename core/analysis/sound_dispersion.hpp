#pragma once
/// \file
/// Sound in a driven granular gas: the relaxation (Debye) dispersion c(k) and its fit to the
/// per-shell phase velocities, which gives the k -> 0 limit c_0 (called c_s) and the adiabatic
/// c_inf.
///
/// Model. Linearised hydrodynamics of the projected motion (d = 2; number density n, mass
/// density m n, pressure P(n, T) = n T + P_int) with an energy source per particle Q(n, T) (the
/// plates' input minus the collisional loss, zero in the steady state: Q(n, T_s(n)) = 0),
/// without viscosity and heat conduction:
///   d_t dn + n div u = 0,    m n d_t u = -grad dP,    dP = P_n dn + P_T dT,
///   (d/2) d_t dT = (P/n^2) d_t dn + Q_T dT + Q_n dn.
/// gamma = -(2/d) Q_T is the rate at which T relaxes to the driving at k = 0 (measured from
/// amplitude steps, step_relaxation.hpp), and Q_n = -Q_T T_s'(n). A plane wave exp(i(kx - wt))
/// gives dT/dn = [(2/d)(P/n^2)(-iw) + gamma T_s'] / (gamma - iw) and
///   w^2 / k^2 = c^2(w) = (gamma c_0^2 - iw c_inf^2) / (gamma - iw),
///   m c_0^2   = P_n + P_T T_s'            = dP/dn along the steady states at fixed A,
///   m c_inf^2 = P_n + P_T (2/d) P / n^2   (adiabatic: the compression heats the gas),
/// i.e. Re c^2 = c_0^2 + (c_inf^2 - c_0^2) (w tau)^2 / (1 + (w tau)^2), tau = 1/gamma, and
/// Im c^2 = -(c_inf^2 - c_0^2) w tau / (1 + (w tau)^2). For w >> gamma the temperature has no
/// time to relax (c -> c_inf), for w << gamma it follows the driving's steady state (c -> c_0).
/// The longitudinal-current peak at real k sits where w^2 = k^2 Re c^2(w) (brillouin_peak.hpp),
/// so the measured phase velocity c(k) = w_B / k is the root of
///   c^2 = c_0^2 + (c_inf^2 - c_0^2) x^2 / (1 + x^2),   x = c k / gamma.            (D)
/// Valid while viscosity and conduction are small against the relaxation, k^2 D_T << gamma
/// (k l << 1, l the mean free path), and while the vertical motion relaxes fast enough to be
/// one variable with T.
///
/// Fit. c_0 and c_inf by Levenberg-Marquardt on the shells' c(k) with their errors, gamma held
/// at its measured value. Parameters c_0^2 >= 0 and c_inf^2 - c_0^2 >= 0: c_inf < c_0 would
/// give Im c^2 > 0, a wave that grows, which a stable steady state has not; and c_0^2 is what
/// the thermodynamic dP/d(m n) measures (steady_sound_speed.hpp). Errors: the covariance
/// (J^T W J)^-1, scaled by sqrt(chi2/dof) when that exceeds 1 (the model does not describe
/// the data to within their errors); the error of gamma is propagated by refitting at
/// gamma +- sigma_gamma (half the spread, in quadrature).

#include <cstddef>
#include <span>

namespace shaker::analysis {

/// The phase velocity c(k) of (D) (sigma/tau0) at k (1/sigma), rate gamma (1/tau0) > 0. For
/// c_inf^2 < 5 c_0^2 the root is unique; the bisection between c_0 and c_inf returns a root.
double relaxation_phase_velocity(double k, double c_0, double c_inf, double gamma);

struct SoundDispersionFit {
  bool ok = false;  ///< converged with >= 3 shells, finite errors
  /// c_0^2 (the model's dP/d(m n), (sigma/tau0)^2): the fit parameter, with its total error
  /// and the parts from the fit covariance and from sigma_gamma.
  double c_0_squared = 0.0, c_0_squared_error = 0.0;
  double c_0_squared_error_fit = 0.0, c_0_squared_error_gamma = 0.0;
  /// c_0^2 > 2 sigma(c_0^2): then c_0 = sqrt(c_0^2) with sigma = sigma(c_0^2)/(2 c_0); else the
  /// shells do not reach the dispersive range (omega tau >> 1 everywhere) and c_0's errors
  /// are NaN (c_0^2 and its error still hold).
  bool c_0_determined = false;
  double c_0 = 0.0, c_0_error = 0.0;      ///< k -> 0 limit (sigma/tau0), total error
  double c_inf = 0.0, c_inf_error = 0.0;  ///< adiabatic limit, total error
  double c_0_error_fit = 0.0, c_inf_error_fit = 0.0;      ///< from the fit covariance
  double c_0_error_gamma = 0.0, c_inf_error_gamma = 0.0;  ///< from sigma_gamma
  double covariance = 0.0;  ///< cov(c_0^2, c_inf^2) of the fit ((sigma/tau0)^4)
  double chi2 = 0.0;
  std::size_t dof = 0;
  double gamma = 0.0, gamma_error = 0.0;  ///< the rate used (1/tau0)
  [[nodiscard]] double chi2_per_dof() const { return dof > 0 ? chi2 / double(dof) : 0.0; }
};

/// Fits (D) to the shells (k_i, c_i +- sigma_i), sigma_i > 0. gamma > 0; gamma_error >= 0.
/// Throws std::invalid_argument on mismatched sizes or a bad gamma.
SoundDispersionFit fit_sound_dispersion(std::span<const double> k, std::span<const double> c,
                                        std::span<const double> c_error, double gamma,
                                        double gamma_error);

}  // namespace shaker::analysis
