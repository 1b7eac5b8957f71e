// The relaxation dispersion c(k) of a driven gas, its fit with gamma fixed (recovers c_0 and
// c_inf from noisy synthetic shells with honest errors), and the thermodynamic c_0 from a
// central difference of P(n).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "core/analysis/sound_dispersion.hpp"
#include "core/analysis/steady_sound_speed.hpp"

namespace sa = shaker::analysis;

namespace {

/// |k| of the first `shells` shells of a periodic L x L box.
std::vector<double> shells(double L, std::size_t count) {
  std::vector<int> n2;
  for (int m = 1; n2.size() < count; ++m) {
    bool sum_of_squares = false;
    for (int a = 0; a * a <= m && !sum_of_squares; ++a) {
      const int b2 = m - a * a, b = int(std::lround(std::sqrt(double(b2))));
      sum_of_squares = b * b == b2;
    }
    if (sum_of_squares) n2.push_back(m);
  }
  std::vector<double> k;
  for (int m : n2) k.push_back(2 * std::numbers::pi / L * std::sqrt(double(m)));
  return k;
}

}  // namespace

TEST(SoundDispersion, PhaseVelocitySolvesTheDebyeLawAndHasBothLimits) {
  const double c0 = 10.6, ci = 19.0, gamma = 1.2;
  EXPECT_NEAR(sa::relaxation_phase_velocity(0.0, c0, ci, gamma), c0, 1e-9);
  EXPECT_NEAR(sa::relaxation_phase_velocity(1e-5, c0, ci, gamma), c0, 1e-6);
  EXPECT_NEAR(sa::relaxation_phase_velocity(1e3, c0, ci, gamma), ci, 1e-4);
  double last = 0;
  for (double k : {0.01, 0.03, 0.06, 0.1, 0.2, 0.5}) {
    const double c = sa::relaxation_phase_velocity(k, c0, ci, gamma);
    const double x = c * k / gamma;
    EXPECT_NEAR(c * c, c0 * c0 + (ci * ci - c0 * c0) * x * x / (1 + x * x), 1e-9 * c * c) << k;
    EXPECT_GT(c, last);  // c_inf > c_0: the phase velocity rises with k
    last = c;
  }
  // c_0 = 0: not the trivial root c = 0 but the sound branch c^2 = c_inf^2 - (gamma/k)^2.
  EXPECT_NEAR(sa::relaxation_phase_velocity(0.1, 0.0, ci, gamma), std::sqrt(ci * ci - 144.0), 1e-9);
  EXPECT_NEAR(sa::relaxation_phase_velocity(0.1, 1e-9, ci, gamma), std::sqrt(ci * ci - 144.0), 1e-6);
  // omega tau = 1 at the midpoint of c^2 (x = 1 exactly when c^2 is halfway).
  const double c_mid = std::sqrt(0.5 * (c0 * c0 + ci * ci));
  EXPECT_NEAR(sa::relaxation_phase_velocity(gamma / c_mid, c0, ci, gamma), c_mid, 1e-9);
}

TEST(SoundDispersion, FitRecoversBothLimitsWithHonestErrors) {
  // Shells of an L = 200 box up to k = 0.4 (omega tau from 0.3 to 6), each c(k) with 1.5 %
  // Gaussian noise, 200 seeds: the fitted c_0, c_inf scatter as their errors say.
  const double c0 = 10.6, ci = 19.0, gamma = 1.2;
  std::vector<double> k = shells(200, 200);
  while (k.back() > 0.4) k.pop_back();
  std::mt19937_64 rng(17);
  std::normal_distribution<double> g(0.0, 1.0);
  double pull0 = 0, pull0_2 = 0, pulli = 0, pulli_2 = 0;
  int n = 0;
  for (int seed = 0; seed < 200; ++seed) {
    std::vector<double> c, e;
    for (double kk : k) {
      const double truth = sa::relaxation_phase_velocity(kk, c0, ci, gamma);
      e.push_back(0.015 * truth);
      c.push_back(truth + e.back() * g(rng));
    }
    const sa::SoundDispersionFit f = sa::fit_sound_dispersion(k, c, e, gamma, 0.0);
    ASSERT_TRUE(f.ok) << seed;
    EXPECT_EQ(f.dof, k.size() - 2);
    const double p0 = (f.c_0 - c0) / f.c_0_error, pi = (f.c_inf - ci) / f.c_inf_error;
    pull0 += p0;
    pull0_2 += p0 * p0;
    pulli += pi;
    pulli_2 += pi * pi;
    ++n;
  }
  const double m0 = pull0 / n, s0 = std::sqrt(pull0_2 / n - m0 * m0);
  const double mi = pulli / n, si = std::sqrt(pulli_2 / n - mi * mi);
  std::printf("    pulls: c_0 mean %.3f sd %.3f; c_inf mean %.3f sd %.3f (%zu shells)\n", m0, s0, mi,
              si, k.size());
  EXPECT_LT(std::abs(m0), 0.2);
  EXPECT_LT(std::abs(mi), 0.2);
  // Errors are scaled up by sqrt(chi2/dof) when that exceeds 1, so pulls are a little narrower
  // than 1.
  EXPECT_GT(s0, 0.8);
  EXPECT_LT(s0, 1.1);
  EXPECT_GT(si, 0.8);
  EXPECT_LT(si, 1.1);
}

TEST(SoundDispersion, GammaErrorIsPropagatedAndSmallBoxesConstrainC0Weakly) {
  const double c0 = 10.6, ci = 19.0, gamma = 1.2;
  auto exact = [&](double L, std::size_t count) {
    std::vector<double> k = shells(L, count), c, e;
    for (double kk : k) {
      c.push_back(sa::relaxation_phase_velocity(kk, c0, ci, gamma));
      e.push_back(0.015 * c.back());
    }
    return std::tuple{k, c, e};
  };
  const auto [k40, c40, e40] = exact(40, 6);
  const auto [k200, c200, e200] = exact(200, 30);
  const sa::SoundDispersionFit f40 = sa::fit_sound_dispersion(k40, c40, e40, gamma, 0.1 * gamma);
  const sa::SoundDispersionFit f200 = sa::fit_sound_dispersion(k200, c200, e200, gamma, 0.1 * gamma);
  ASSERT_TRUE(f40.ok && f200.ok);
  // Noise-free data: the limits themselves, to rounding of the fit.
  EXPECT_NEAR(f40.c_0, c0, 1e-2 * c0);
  EXPECT_NEAR(f200.c_0, c0, 1e-4 * c0);
  EXPECT_NEAR(f200.c_inf, ci, 1e-4 * ci);
  // At L = 40 every shell has omega tau > 2: c_0 is barely constrained (c_0^2 within two
  // errors of 0: not determined, its error NaN); at L = 200 it is.
  std::printf("    c_0^2 = %.1f +- %.1f (L = 40), %.2f +- %.2f (L = 200)\n", f40.c_0_squared,
              f40.c_0_squared_error, f200.c_0_squared, f200.c_0_squared_error);
  EXPECT_GT(f40.c_0_squared_error_fit, 10 * f200.c_0_squared_error_fit);
  EXPECT_TRUE(f200.c_0_determined);
  EXPECT_NEAR(f200.c_0_error, f200.c_0_squared_error / (2 * f200.c_0), 1e-12);
  // gamma +- 10 %: c_0^2 moves by about the finite-difference derivative times 10 %.
  const double h = 0.1 * gamma;
  const sa::SoundDispersionFit hi = sa::fit_sound_dispersion(k200, c200, e200, gamma + h, 0.0);
  const sa::SoundDispersionFit lo = sa::fit_sound_dispersion(k200, c200, e200, gamma - h, 0.0);
  EXPECT_NEAR(f200.c_0_squared_error_gamma, 0.5 * std::abs(hi.c_0_squared - lo.c_0_squared),
              1e-4 * f200.c_0_squared_error_gamma);
  EXPECT_GT(f200.c_0_squared_error_gamma, 0.0);
  EXPECT_NEAR(f200.c_0_error, std::hypot(f200.c_0_error_fit, f200.c_0_error_gamma), 1e-12);
  EXPECT_THROW(sa::fit_sound_dispersion(k200, c200, e200, 0.0, 0.0), std::invalid_argument);
  std::vector<double> short_e(e200.begin(), e200.end() - 1);
  EXPECT_THROW(sa::fit_sound_dispersion(k200, c200, short_e, gamma, 0.0), std::invalid_argument);
}

TEST(SteadySoundSpeed, CentralDifferenceOfThePressure) {
  // P(n) = a n + b n^3: the central difference over n +- h is a + b (3 n^2 + h^2) exactly.
  const double a = 40.0, b = 300.0, n = 0.5, h = 0.05, sp = 0.2, sm = 0.15;
  auto P = [&](double x) { return a * x + b * x * x * x; };
  const sa::SteadySoundSpeed s = sa::steady_sound_speed(n - h, P(n - h), sm, n + h, P(n + h), sp);
  ASSERT_TRUE(s.ok);
  EXPECT_NEAR(s.c2, a + b * (3 * n * n + h * h), 1e-9);
  EXPECT_NEAR(s.c, std::sqrt(s.c2), 1e-12);
  EXPECT_NEAR(s.c2_error, std::hypot(sp, sm) / (2 * h), 1e-12);
  EXPECT_NEAR(s.c_error, s.c2_error / (2 * s.c), 1e-12);
  // Mass density: c^2 = dP / d(m n).
  const sa::SteadySoundSpeed m2 =
      sa::steady_sound_speed(n - h, P(n - h), sm, n + h, P(n + h), sp, 2.0);
  EXPECT_NEAR(m2.c2, 0.5 * s.c2, 1e-9);
  // A pressure falling with density has no sound speed; densities in the wrong order neither.
  EXPECT_FALSE(sa::steady_sound_speed(n - h, 10.0, 0.1, n + h, 9.0, 0.1).ok);
  EXPECT_FALSE(sa::steady_sound_speed(n + h, 10.0, 0.1, n - h, 12.0, 0.1).ok);
}

TEST(SoundDispersion, FasterSlowSoundIsNotFitted) {
  // c(k) falling with k (as beyond the hydrodynamic range) cannot come from a relaxation of a
  // stable steady state: the fit stays at c_inf >= c_0 instead of swapping the limits.
  const std::vector<double> k = {0.05, 0.1, 0.2, 0.3, 0.4}, c = {20, 19.5, 19, 18.6, 18.3},
                            e = {0.2, 0.2, 0.2, 0.2, 0.2};
  const sa::SoundDispersionFit f = sa::fit_sound_dispersion(k, c, e, 1.0, 0.0);
  ASSERT_TRUE(f.ok);
  EXPECT_GE(f.c_inf, f.c_0 - 1e-9);
}
