#pragma once
/// \file
/// The soft-sphere contact law: normal-only repulsion with viscous damping, no friction, no
/// rotation. Free functions over plain values, usable from host and device code (CUDA).
///
/// Every contact (sphere-sphere, sphere-plate, sphere-side wall) is one degree of freedom, the
/// overlap delta >= 0 with rate ddelta = d(delta)/dt, obeying
///     m_eff  d2(delta)/dt2 = -f(delta, ddelta),
/// m_eff = m/2 for a pair of equal spheres and m_eff = m against an immovable (or infinitely
/// massive, driven) plate or wall. f is the repulsive normal force.
///
/// Linear spring-dashpot (Cundall & Strack 1979):   f = k delta + gamma ddelta.
///   With beta = gamma/(2 m_eff), w0^2 = k/m_eff, wd = sqrt(w0^2 - beta^2) the overlap of an
///   impact at normal speed v is delta(t) = (v/wd) exp(-beta t) sin(wd t). The contact ends
///   when delta returns to zero (the force is not clipped at zero, so it is briefly attractive
///   at the end: this is the model whose restitution is exact), after
///       t_c = pi / wd,                                                          (1)
///   with restitution e = exp(-beta t_c) = exp(-pi beta / wd). Inverting (1):
///       gamma = 2 sqrt(m_eff k) zeta,  zeta = beta/w0 = -ln e / sqrt(pi^2 + ln^2 e)  (2)
///   (Schaefer, Dippel & Wolf, J. Phys. I France 6, 5 (1996), eq. 6; Poeschel & Schwager,
///   "Computational Granular Dynamics", Springer 2005, sec. 3.1.2). The maximum overlap is at
///   tan(wd t*) = wd/beta:  delta_max = (v/w0) exp(-beta t*)                       (3)
///   (exact for the damped oscillator, not the undamped estimate v sqrt(m_eff/k)).
///
/// Hertzian spring with Tsuji damping (Tsuji, Tanaka & Ishida, Powder Technol. 71, 239
/// (1992)):   f = k delta^{3/2} + alpha sqrt(m_eff k) delta^{1/4} ddelta.
///   Chosen because the restitution then does not depend on the impact speed (in the scaled
///   variables u = delta/delta0, s = t v/delta0 with delta0 = (m_eff v^2/k)^{2/5} the motion is
///   u'' = -u^{3/2} - alpha u^{1/4} u', u(0) = 0, u'(0) = 1, free of v), so the scene's e fixes
///   alpha once; alpha(e) is found by bisection on a numerical solution of that ODE. Contact
///   time and maximum overlap scale as delta0/v and delta0 (they do depend on v).
///
/// Force sign convention: f > 0 pushes the two bodies apart. A potential V(delta) with
/// f_spring = dV/d(delta) = -dV/dr (r = sigma - delta the centre distance) is provided for
/// energy checks.

#include <cmath>

#if defined(__CUDACC__)
#define SHAKER_HD __host__ __device__
#else
#define SHAKER_HD
#endif

namespace shaker::kernels {

inline constexpr double soft_pi = 3.14159265358979323846;

/// Damping ratio zeta = beta/w0 of the linear model that gives restitution e in (0, 1], eq. (2).
inline double linear_damping_ratio(double e) {
  const double l = std::log(e);
  return -l / std::sqrt(soft_pi * soft_pi + l * l);
}
/// Damping coefficient gamma (force per velocity) for restitution e, eq. (2).
inline double linear_damping(double k, double m_eff, double e) {
  return 2.0 * std::sqrt(m_eff * k) * linear_damping_ratio(e);
}
/// Contact duration t_c = pi / sqrt(k/m_eff - gamma^2/(4 m_eff^2)), eq. (1).
inline double linear_contact_time(double k, double m_eff, double gamma) {
  const double beta = gamma / (2.0 * m_eff);
  return soft_pi / std::sqrt(k / m_eff - beta * beta);
}
/// Restitution e = exp(-beta t_c) of the linear model with these parameters.
inline double linear_restitution(double k, double m_eff, double gamma) {
  return std::exp(-gamma / (2.0 * m_eff) * linear_contact_time(k, m_eff, gamma));
}
/// Largest overlap of an impact at normal speed v, eq. (3) (exact damped oscillator).
inline double linear_max_overlap(double v, double k, double m_eff, double gamma) {
  const double w0 = std::sqrt(k / m_eff);
  const double beta = gamma / (2.0 * m_eff);
  const double wd = std::sqrt(w0 * w0 - beta * beta);
  const double t_star = std::atan2(wd, beta) / wd;
  return v / w0 * std::exp(-beta * t_star);
}
/// Stiffness k whose impact at normal speed v with restitution e overlaps at most delta_max,
/// from eq. (3): delta_max = v sqrt(m_eff/k) c(e), c = exp(-zeta/sqrt(1-zeta^2) atan2(sqrt(1-zeta^2), zeta)).
inline double linear_stiffness_for_overlap(double delta_max, double v, double m_eff, double e) {
  const double z = linear_damping_ratio(e);
  const double s = std::sqrt(1.0 - z * z);
  const double c = std::exp(-z / s * std::atan2(s, z));
  const double r = v * c / delta_max;
  return m_eff * r * r;
}

/// Linear spring-dashpot normal force (f > 0 repulsive) at overlap delta > 0, overlap rate ddelta.
SHAKER_HD inline double linear_force(double delta, double ddelta, double k, double gamma) {
  return k * delta + gamma * ddelta;
}
/// Elastic energy V = k delta^2 / 2 (dV/d(delta) = spring part of linear_force).
SHAKER_HD inline double linear_energy(double delta, double k) { return 0.5 * k * delta * delta; }

/// Hertz-Tsuji normal force f = k delta^{3/2} + c_damp delta^{1/4} ddelta, c_damp = alpha sqrt(m_eff k).
SHAKER_HD inline double hertz_force(double delta, double ddelta, double k, double c_damp) {
  const double q = sqrt(sqrt(delta));  // delta^{1/4}
  return q * (k * delta * q + c_damp * ddelta);
}
/// Elastic energy V = (2/5) k delta^{5/2}.
SHAKER_HD inline double hertz_energy(double delta, double k) {
  return 0.4 * k * delta * delta * sqrt(delta);
}

/// One scaled Hertz-Tsuji impact u'' = -u^{3/2} - alpha u^{1/4} u', u(0)=0, u'(0)=1 (RK4).
struct HertzScaledImpact {
  double restitution;   ///< -u'(s_c)
  double contact_time;  ///< s_c, in units delta0 / v
  double max_overlap;   ///< max u, in units delta0 = (m_eff v^2 / k)^{2/5}
};
inline HertzScaledImpact hertz_scaled_impact(double alpha) {
  auto acc = [alpha](double u, double w) {
    const double p = u > 0.0 ? u : 0.0;
    const double q = std::sqrt(std::sqrt(p));
    return -p * q * q - alpha * q * w;
  };
  const double h = 5e-4;
  double u = 0.0, w = 1.0, s = 0.0, umax = 0.0;
  for (int it = 0; it < 1000000; ++it) {
    const double k1u = w, k1w = acc(u, w);
    const double k2u = w + 0.5 * h * k1w, k2w = acc(u + 0.5 * h * k1u, w + 0.5 * h * k1w);
    const double k3u = w + 0.5 * h * k2w, k3w = acc(u + 0.5 * h * k2u, w + 0.5 * h * k2w);
    const double k4u = w + h * k3w, k4w = acc(u + h * k3u, w + h * k3w);
    const double un = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u);
    const double wn = w + h / 6.0 * (k1w + 2 * k2w + 2 * k3w + k4w);
    if (un <= 0.0 && s > 0.0) {
      const double f = u / (u - un);  // linear interpolation of the zero crossing
      return {-(w + f * (wn - w)), s + f * h, umax};
    }
    u = un;
    w = wn;
    s += h;
    if (u > umax) umax = u;
  }
  return {0.0, s, umax};  // overdamped: never leaves (not reached for e > 0)
}
/// Tsuji coefficient alpha whose impacts have restitution e in (0, 1] (bisection, |de| < 1e-10).
inline double hertz_alpha_for_restitution(double e) {
  if (e >= 1.0) return 0.0;
  double lo = 0.0, hi = 1.0;
  while (hertz_scaled_impact(hi).restitution > e && hi < 1e3) hi *= 2.0;
  for (int it = 0; it < 60 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (hertz_scaled_impact(mid).restitution > e ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
/// Overlap scale delta0 = (m_eff v^2 / k)^{2/5} of a Hertz impact at speed v.
inline double hertz_overlap_scale(double v, double k, double m_eff) {
  return std::pow(m_eff * v * v / k, 0.4);
}
/// Hertz stiffness whose impact at speed v overlaps at most delta_max: delta_max = u_max delta0.
inline double hertz_stiffness_for_overlap(double delta_max, double v, double m_eff, double alpha) {
  const double umax = hertz_scaled_impact(alpha).max_overlap;
  return m_eff * v * v * std::pow(umax / delta_max, 2.5);
}

}  // namespace shaker::kernels
