#pragma once
/// \file
/// The thermodynamic k -> 0 sound speed of a driven gas: c_0^2 = dP/d(m n) along the steady
/// states at fixed driving amplitude (sound_dispersion.hpp: the slow limit, in which the
/// temperature follows the driving), by a central difference between steady runs at
/// densities n_- < n_+ (same amplitude):
///   c_0^2 = (P_+ - P_-) / (m (n_+ - n_-)),    sigma(c_0^2) = sqrt(s_+^2 + s_-^2) / (m (n_+ - n_-)),
///   c_0 = sqrt(c_0^2),                         sigma(c_0) = sigma(c_0^2) / (2 c_0),
/// with P = n T + P_int (T the equipartition temperature of the projected motion, P_int the
/// collisional virial pressure). m = 1 in shaker units, so dP/dn is in (sigma/tau0)^2. The
/// central difference is exact for a quadratic P(n); its truncation error is
/// P'''(n) dn^2 / 6 for the half step dn (0.3 % of c_0^2 at dn/n = 10 % for P ~ n^3).

namespace shaker::analysis {

struct SteadySoundSpeed {
  bool ok = false;  ///< n_+ > n_-, and P_+ > P_- (a mechanically stable state)
  double c2 = 0.0, c2_error = 0.0;  ///< dP/d(m n) ((sigma/tau0)^2)
  double c = 0.0, c_error = 0.0;    ///< its square root (sigma/tau0)
};

/// n in sigma^-2, P and its error in m / tau0^2, mass m > 0.
SteadySoundSpeed steady_sound_speed(double n_minus, double p_minus, double p_minus_error,
                                    double n_plus, double p_plus, double p_plus_error,
                                    double mass = 1.0);

}  // namespace shaker::analysis
