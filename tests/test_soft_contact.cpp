// The soft-sphere contact law (kernels/soft_contact.hpp): the damping / restitution /
// contact-time relations of the linear spring-dashpot, the stiffness from a target overlap,
// F = -dV/dr, and the Hertz-Tsuji scaled impact.

#include <gtest/gtest.h>

#include <cmath>

#include "kernels/soft_contact.hpp"

namespace k = shaker::kernels;

namespace {

/// Fine-step RK4 integration of one linear contact m delta'' = -f(delta, delta'), delta(0)=0,
/// delta'(0)=v: the contact's end time, exit speed and largest overlap.
struct Impact {
  double t_c, v_out, delta_max;
};
template <class F>
Impact integrate_impact(F force, double m, double v, double h) {
  double d = 0, w = v, t = 0, dmax = 0;
  auto acc = [&](double dd, double ww) { return -force(dd, ww) / m; };
  while (true) {
    const double k1d = w, k1w = acc(d, w);
    const double k2d = w + 0.5 * h * k1w, k2w = acc(d + 0.5 * h * k1d, w + 0.5 * h * k1w);
    const double k3d = w + 0.5 * h * k2w, k3w = acc(d + 0.5 * h * k2d, w + 0.5 * h * k2w);
    const double k4d = w + h * k3w, k4w = acc(d + h * k3d, w + h * k3w);
    const double dn = d + h / 6 * (k1d + 2 * k2d + 2 * k3d + k4d);
    const double wn = w + h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w);
    if (dn <= 0 && t > 0) {
      const double f = d / (d - dn);
      return {t + f * h, -(w + f * (wn - w)), dmax};
    }
    d = dn;
    w = wn;
    t += h;
    dmax = std::max(dmax, d);
  }
}

}  // namespace

TEST(SoftContact, LinearDampingGivesRestitution) {
  for (double e : {0.1, 0.5, 0.9, 0.95, 0.999, 1.0})
    for (double m_eff : {0.5, 1.0})
      for (double kk : {1e3, 2.5e5}) {
        const double g = k::linear_damping(kk, m_eff, e);
        EXPECT_NEAR(k::linear_restitution(kk, m_eff, g), e, 1e-12) << e << " " << m_eff;
      }
  EXPECT_EQ(k::linear_damping(1e4, 0.5, 1.0), 0.0);
  // Undamped: t_c = pi sqrt(m_eff / k).
  EXPECT_NEAR(k::linear_contact_time(1e4, 0.5, 0.0), M_PI * std::sqrt(0.5 / 1e4), 1e-15);
}

TEST(SoftContact, LinearImpactMatchesAnalyticOscillator) {
  // The closed forms against a direct integration of m_eff delta'' = -(k delta + gamma delta').
  for (double e : {0.5, 0.95})
    for (double m_eff : {0.5, 1.0}) {
      const double kk = 1e4, v = 1.3;
      const double g = k::linear_damping(kk, m_eff, e);
      const double tc = k::linear_contact_time(kk, m_eff, g);
      const Impact imp = integrate_impact(
          [&](double d, double w) { return k::linear_force(d, w, kk, g); }, m_eff, v, tc * 1e-5);
      EXPECT_NEAR(imp.t_c, tc, 1e-6 * tc);
      EXPECT_NEAR(imp.v_out / v, e, 1e-7);
      EXPECT_NEAR(imp.delta_max, k::linear_max_overlap(v, kk, m_eff, g), 1e-7 * imp.delta_max);
    }
}

TEST(SoftContact, StiffnessFromTargetOverlapIsExact) {
  for (double e : {0.7, 0.95, 1.0})
    for (double m_eff : {0.5, 1.0}) {
      const double kk = k::linear_stiffness_for_overlap(0.01, 12.5, m_eff, e);
      const double g = k::linear_damping(kk, m_eff, e);
      EXPECT_NEAR(k::linear_max_overlap(12.5, kk, m_eff, g), 0.01, 1e-14);
    }
  // e = 1: the undamped delta_max = v sqrt(m_eff/k).
  EXPECT_NEAR(k::linear_stiffness_for_overlap(0.01, 1.0, 1.0, 1.0), 1e4, 1e-8);
}

TEST(SoftContact, ForceIsMinusPotentialGradient) {
  // r = sigma - delta: -dV/dr = dV/d(delta) = spring force. Central differences in r.
  const double kk = 3e4, sigma = 1.0, h = 1e-7;
  for (double delta : {1e-4, 3e-3, 0.02, 0.1}) {
    auto V_lin = [&](double r) { return k::linear_energy(sigma - r, kk); };
    auto V_hz = [&](double r) { return k::hertz_energy(sigma - r, kk); };
    const double r = sigma - delta;
    const double f_lin = -(V_lin(r + h) - V_lin(r - h)) / (2 * h);
    const double f_hz = -(V_hz(r + h) - V_hz(r - h)) / (2 * h);
    EXPECT_NEAR(f_lin, k::linear_force(delta, 0.0, kk, 0.0), 1e-6 * kk * delta);
    EXPECT_NEAR(f_hz, k::hertz_force(delta, 0.0, kk, 0.0), 1e-6 * kk * std::pow(delta, 1.5));
  }
}

TEST(SoftContact, HertzUndampedScaledImpact) {
  // u'' = -u^{3/2}: u_max = (5/4)^{2/5}, s_c = 2 u_max B(2/5, 1/2) / (5/2), e = 1.
  const k::HertzScaledImpact imp = k::hertz_scaled_impact(0.0);
  const double umax = std::pow(1.25, 0.4);
  const double beta = std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  EXPECT_NEAR(imp.max_overlap, umax, 1e-6);
  EXPECT_NEAR(imp.contact_time, 2 * umax * beta / 2.5, 1e-5);
  EXPECT_NEAR(imp.restitution, 1.0, 1e-9);
}

TEST(SoftContact, HertzTsujiRestitutionIndependentOfSpeed) {
  for (double e : {0.5, 0.9, 0.95}) {
    const double alpha = k::hertz_alpha_for_restitution(e);
    EXPECT_NEAR(k::hertz_scaled_impact(alpha).restitution, e, 1e-9);
    // Dimensional impacts at two speeds: same e, t_c and delta_max scale as predicted.
    const double kk = 1e5, m_eff = 0.5;
    for (double v : {0.3, 7.0}) {
      const double c = alpha * std::sqrt(m_eff * kk);
      const double d0 = k::hertz_overlap_scale(v, kk, m_eff);
      const Impact imp = integrate_impact(
          [&](double d, double w) { return d > 0 ? k::hertz_force(d, w, kk, c) : 0.0; }, m_eff,
          v, 1e-5 * d0 / v);
      EXPECT_NEAR(imp.v_out / v, e, 2e-5) << e << " v=" << v;
      EXPECT_NEAR(imp.t_c, k::hertz_scaled_impact(alpha).contact_time * d0 / v, 1e-4 * imp.t_c);
    }
    EXPECT_NEAR(k::hertz_stiffness_for_overlap(0.01, 2.0, 1.0, alpha) *
                    std::pow(0.01 / k::hertz_scaled_impact(alpha).max_overlap, 2.5),
                4.0, 1e-9);
  }
}
