// Every fit recovers known parameters from noisy synthetic data (fixed seeds) within 3 sigma.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "core/analysis/fits.hpp"

namespace sa = shaker::analysis;

namespace {

struct Series {
  std::vector<double> t, y, sigma;
};

template <class F>
Series sample(F f, double t0, double t1, std::size_t n, double noise, unsigned seed,
              bool relative = false) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Series s;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = t0 + (t1 - t0) * double(i) / double(n - 1);
    const double sd = relative ? noise * std::abs(f(t)) : noise;
    s.t.push_back(t);
    s.y.push_back(f(t) + sd * g(rng));
    s.sigma.push_back(sd);
  }
  return s;
}

}  // namespace

TEST(Fits, WeightedLine) {
  const Series s = sample([](double x) { return 2.0 + 3.0 * x; }, 0.0, 5.0, 50, 0.1, 1);
  const auto f = sa::fit_linear(s.t, s.y, s.sigma);
  EXPECT_NEAR(f.a, 2.0, 3.0 * f.a_error);
  EXPECT_NEAR(f.b, 3.0, 3.0 * f.b_error);
  EXPECT_EQ(f.dof, 48u);
  EXPECT_NEAR(f.chi2_per_dof(), 1.0, 0.6);
  EXPECT_LT(f.cov_ab, 0.0);  // x > 0: intercept and slope anti-correlated
  // Unweighted: errors from the scatter, close to the weighted ones for equal sigmas.
  const auto u = sa::fit_linear(s.t, s.y);
  EXPECT_NEAR(u.b, f.b, 1e-12);
  EXPECT_NEAR(u.b_error, f.b_error, 0.3 * f.b_error);
}

TEST(Fits, FiniteSizeLaw) {
  // Y(Lx) = Y_bulk (1 + a sigma/Lx), 0.5 % errors.
  const double y_bulk = 1.5, a = -2.0;
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> lx{5, 7, 10, 14, 20, 30, 50, 100, 200}, y, sg;
  for (double l : lx) {
    const double v = y_bulk * (1.0 + a / l);
    sg.push_back(0.005 * v);
    y.push_back(v + sg.back() * g(rng));
  }
  const auto f = sa::fit_finite_size(lx, y, sg);
  EXPECT_NEAR(f.y_bulk, y_bulk, 3.0 * f.y_bulk_error);
  EXPECT_NEAR(f.a, a, 3.0 * f.a_error);
  EXPECT_LT(f.y_bulk_error, 0.01);
  EXPECT_EQ(f.dof, 7u);
}

TEST(Fits, ExponentialRelaxationAndClassifier) {
  const double y_inf = 1.0, y_0 = 3.0, tau = 4.0;
  const Series s = sample([&](double t) { return y_inf + (y_0 - y_inf) * std::exp(-t / tau); }, 0.0,
                          25.0, 120, 0.01, 3);
  const auto c = sa::classify_relaxation(s.t, s.y, s.sigma);
  const auto& f = c.exponential;
  ASSERT_TRUE(f.converged);
  EXPECT_NEAR(f.p[0], y_inf, 3.0 * f.p_error[0]);
  EXPECT_NEAR(f.p[1], y_0, 3.0 * f.p_error[1]);
  EXPECT_NEAR(f.p[2], tau, 3.0 * f.p_error[2]);
  EXPECT_NEAR(f.chi2_per_dof(), 1.0, 0.5);
  EXPECT_EQ(c.best, sa::RelaxationModel::exponential);
  EXPECT_GT(c.delta_aic, 10.0);
  EXPECT_NEAR(sa::relaxation_value(f, 2.0), y_inf + 2.0 * std::exp(-0.5), 0.01);
}

TEST(Fits, HaffRelaxationAndClassifier) {
  const double t_inf = 0.2, t0_amp = 2.0, t0 = 1.5;
  const Series s =
      sample([&](double t) { return t_inf + t0_amp / ((1.0 + t / t0) * (1.0 + t / t0)); }, 0.0,
             40.0, 150, 0.01, 4, true);
  const auto c = sa::classify_relaxation(s.t, s.y, s.sigma);
  const auto& f = c.haff;
  ASSERT_TRUE(f.converged);
  EXPECT_NEAR(f.p[0], t_inf, 3.0 * f.p_error[0]);
  EXPECT_NEAR(f.p[1], t0_amp, 3.0 * f.p_error[1]);
  EXPECT_NEAR(f.p[2], t0, 3.0 * f.p_error[2]);
  EXPECT_NEAR(f.chi2_per_dof(), 1.0, 0.5);
  EXPECT_EQ(c.best, sa::RelaxationModel::haff);
  EXPECT_GT(c.delta_aic, 10.0);
}

TEST(Fits, RightmostExtremumOfCorrelationFunction) {
  // Liquid structure below r = 5 (large, must be skipped), a negative bump at r_E, noise.
  const double r_e = 23.7, h_e = -2e-3, w = 6.0, noise = 1e-4;
  const Series s = sample(
      [&](double r) {
        const double liquid =
            r < 5.0 ? 0.5 * std::exp(-r) * std::cos(2.0 * std::numbers::pi * r) : 0.0;
        return liquid + h_e * std::exp(-(r - r_e) * (r - r_e) / (2.0 * w * w));
      },
      0.05, 79.95, 800, noise, 5);
  const auto e = sa::rightmost_extremum(s.t, s.y, s.sigma, 5.0, 3.0);
  ASSERT_TRUE(e.found);
  EXPECT_FALSE(e.is_maximum) << e.r << " " << e.h << " " << e.r_error;
  EXPECT_NEAR(e.r, r_e, 3.0 * e.r_error);
  EXPECT_NEAR(e.h, h_e, 3.0 * e.h_error);
  EXPECT_LT(e.r_error, 1.0);
  // Pure noise beyond the liquid structure: no significant extremum.
  const Series n = sample([](double) { return 0.0; }, 5.05, 80.0, 750, noise, 6);
  EXPECT_FALSE(sa::rightmost_extremum(n.t, n.y, n.sigma, 5.0, 3.0).found);
}

TEST(Fits, BrownianReferenceExtremumAtRd) {
  // h_D(r, t): r_D = sqrt(4 D t) is the extremum of the radial excess r h_D(r) and
  // h_D(r_D) = (S_I - S_F)/(rho sqrt(e) 2 pi r_D^2). Located at several t from noisy samples,
  // r_E(t) then gives the exponent alpha = 1/2 of r_E ~ t^alpha.
  const double d_f = 0.5, s_i = 2.0, s_f = 0.5, rho = 0.5;
  EXPECT_DOUBLE_EQ(sa::brownian_r_d(d_f, 10.0), std::sqrt(20.0));
  std::vector<double> times, r_e, r_e_err;
  unsigned seed = 7;
  for (double t : {4.0, 8.0, 16.0, 32.0, 64.0}) {
    const double r_d = sa::brownian_r_d(d_f, t);
    const double h_rd = sa::brownian_h_at_r_d(t, s_i, s_f, rho, d_f);
    EXPECT_NEAR(sa::brownian_h(r_d, t, s_i, s_f, rho, d_f), h_rd, 1e-14 * h_rd);
    const Series s = sample([&](double r) { return r * sa::brownian_h(r, t, s_i, s_f, rho, d_f); },
                            0.05, 60.0, 1200, 0.01 * h_rd * r_d, seed++);
    const auto e = sa::rightmost_extremum(s.t, s.y, s.sigma, 1.0, 0.3 * r_d);
    ASSERT_TRUE(e.found) << t;
    EXPECT_TRUE(e.is_maximum);
    // r h_D is skewed about r_D (r h = const (1 - u^2 + u^3/3 + ...), u = r/r_D - 1), so the
    // quadratic vertex carries the documented bias -(f'''/f'') w^2/10 = w^2/(10 r_D).
    const double w = 0.3 * r_d, bias = w * w / (10.0 * r_d);
    EXPECT_NEAR(e.r, r_d + bias, 3.0 * e.r_error) << t;
    EXPECT_NEAR(e.h / r_d, h_rd, 3.0 * e.h_error / r_d) << t;
    times.push_back(t);
    r_e.push_back(e.r);
    r_e_err.push_back(e.r_error);
  }
  const auto alpha = sa::fit_power_law(times, r_e, r_e_err, 1.0, 100.0);
  EXPECT_NEAR(alpha.exponent, 0.5, 3.0 * alpha.exponent_error);
  EXPECT_NEAR(alpha.prefactor, std::sqrt(4.0 * d_f), 3.0 * alpha.prefactor_error);
}

TEST(Fits, PowerLaw) {
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> x, y, sg;
  for (int i = 0; i < 40; ++i) {
    const double v = std::pow(10.0, -1.0 + 3.0 * i / 39.0);
    x.push_back(v);
    sg.push_back(0.02 * 2.0 * std::pow(v, 0.7));
    y.push_back(2.0 * std::pow(v, 0.7) + sg.back() * g(rng));
  }
  const auto f = sa::fit_power_law(x, y, sg, 0.5, 200.0);
  EXPECT_NEAR(f.exponent, 0.7, 3.0 * f.exponent_error);
  EXPECT_NEAR(f.prefactor, 2.0, 3.0 * f.prefactor_error);
  EXPECT_LT(f.exponent_error, 0.02);
}

TEST(Fits, ScalingCollapse) {
  // Y(t, L) = s_Y Y(s_t t, inf), so Y(t/s_t, L) = s_Y Y(t, inf).
  const double s_t = 1.3, s_y = 0.9;
  auto y_inf = [](double t) { return 1.0 + 0.8 * std::exp(-t / 2.0) - 0.4 * std::exp(-t / 9.0); };
  // Noise-free: the optimum is exact up to the linear interpolation of the series.
  const Series a = sample(y_inf, 0.0, 40.0, 801, 0.0, 9);
  const Series b = sample([&](double t) { return s_y * y_inf(s_t * t); }, 0.0, 40.0, 801, 0.0, 9);
  const sa::CollapseOptions o{
      .t_final = 20.0, .s_t_min = 0.5, .s_t_max = 2.0, .n_scan = 1001, .n_time = 2001};
  const auto exact = sa::fit_scaling_collapse(b.t, b.y, a.t, a.y, o);
  EXPECT_NEAR(exact.s_t, s_t, 1e-4);
  EXPECT_NEAR(exact.s_y, s_y, 1e-5);
  EXPECT_LT(exact.e_min, 1e-9);
  // With 0.3 % noise on both series.
  const Series an = sample(y_inf, 0.0, 40.0, 401, 0.003, 10, true);
  const Series bn =
      sample([&](double t) { return s_y * y_inf(s_t * t); }, 0.0, 40.0, 401, 0.003, 11, true);
  const auto f = sa::fit_scaling_collapse(bn.t, bn.y, an.t, an.y, o);
  EXPECT_GT(f.s_t_error, 0.0);
  EXPECT_GT(f.s_y_error, 0.0);
  EXPECT_NEAR(f.s_t, s_t, 3.0 * f.s_t_error);
  EXPECT_NEAR(f.s_y, s_y, 3.0 * f.s_y_error);
  EXPECT_NEAR(sa::collapse_error(bn.t, bn.y, an.t, an.y, 20.0, f.s_t, f.s_y, o.n_time), f.e_min,
              1e-3 * f.e_min);
}
