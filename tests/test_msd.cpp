// MSD: the FFT algorithm equals the direct double loop; a Gaussian random walk gives its D.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/analysis/msd.hpp"

namespace sa = shaker::analysis;

namespace {

/// Random walk of n particles over f frames; Gaussian steps of sd `step` per component and
/// frame, starting at random positions (x, y frame-major).
void random_walk(std::size_t n, std::size_t f, double step, unsigned seed, std::vector<double>& x,
                 std::vector<double>& y) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, step);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  x.assign(n * f, 0.0);
  y.assign(n * f, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = u(rng);
    y[i] = u(rng);
  }
  for (std::size_t t = 1; t < f; ++t) {
    for (std::size_t i = 0; i < n; ++i) {
      x[t * n + i] = x[(t - 1) * n + i] + g(rng);
      y[t * n + i] = y[(t - 1) * n + i] + g(rng);
    }
  }
}

}  // namespace

TEST(Msd, FftEqualsDirect) {
  std::vector<double> x, y;
  random_walk(20, 301, 0.3, 1, x, y);
  const sa::MsdOptions o{.dt = 0.2, .max_lag = 250, .fit_t_min = 1.0, .fit_t_max = 30.0};
  const auto a = sa::mean_squared_displacement(x, y, 301, o);
  const auto b = sa::mean_squared_displacement_reference(x, y, 301, o);
  ASSERT_EQ(a.msd.size(), 251u);
  for (std::size_t m = 0; m < a.msd.size(); ++m) {
    EXPECT_NEAR(a.msd[m], b.msd[m], 1e-9 * (b.msd[m] + 1e-3)) << m;
    EXPECT_NEAR(a.msd_error[m], b.msd_error[m], 1e-7 * (b.msd_error[m] + 1e-3)) << m;
  }
  EXPECT_NEAR(a.d, b.d, 1e-9 * b.d);
  EXPECT_NEAR(a.d_error, b.d_error, 1e-7 * b.d_error);
}

TEST(Msd, RandomWalkGivesKnownDiffusionCoefficient) {
  // <dx^2> = step^2 per frame and component: MSD = 2 step^2 m = 4 D m dt, D = step^2/(2 dt).
  const double step = 0.1, dt = 0.5, d_true = step * step / (2.0 * dt);
  std::vector<double> x, y;
  const std::size_t n = 400, f = 1000;
  random_walk(n, f, step, 2, x, y);
  const auto m = sa::mean_squared_displacement(
      x, y, f, {.dt = dt, .max_lag = 200, .fit_t_min = 2.0, .fit_t_max = 50.0});
  EXPECT_EQ(m.fit_points, 97u);
  EXPECT_GT(m.d_error, 0.0);
  EXPECT_NEAR(m.d, d_true, 3.0 * m.d_error);
  EXPECT_LT(m.d_error, 0.05 * d_true);
  EXPECT_NEAR(m.intercept, 0.0, 0.05);
  for (std::size_t k = 1; k <= 200; k += 20) {
    EXPECT_NEAR(m.msd[k], 4.0 * d_true * m.t[k], 4.0 * m.msd_error[k]) << k;
  }
}

TEST(Msd, RejectsBadInput) {
  std::vector<double> x(10), y(10);
  EXPECT_THROW(sa::mean_squared_displacement(x, y, 3, {}), std::invalid_argument);
  EXPECT_THROW(sa::mean_squared_displacement(x, y, 1, {}), std::invalid_argument);
  EXPECT_THROW(sa::mean_squared_displacement(x, y, 5, {.max_lag = 5}), std::invalid_argument);
}
