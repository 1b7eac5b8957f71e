// The temperature relaxation rate gamma from paired amplitude steps, on synthetic T(t) with a
// known rate and noise correlated over 1/gamma (as the k = 0 temperature fluctuation is).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/analysis/step_relaxation.hpp"

namespace sa = shaker::analysis;

namespace {

struct Pairs {
  std::vector<double> t;
  std::vector<std::vector<double>> up, down;
};

// K realization pairs: T = T0 +- jump (1 - exp(-gamma t)) + a fluctuation common to the pair
// at t = 0 that relaxes at gamma (both steps start from the same state) + independent
// Ornstein-Uhlenbeck noise of standard deviation `noise` and rate gamma.
Pairs make_pairs(std::size_t K, double gamma, double jump, double noise, std::mt19937_64& rng) {
  Pairs p;
  const double dt = 0.05, t0 = 58.0;
  for (int b = 0; b < 120; ++b) p.t.push_back((b + 0.5) * dt);
  std::normal_distribution<double> g(0.0, 1.0);
  const double phi = std::exp(-gamma * dt), kick = noise * std::sqrt(1 - phi * phi);
  for (std::size_t r = 0; r < K; ++r) {
    const double common = noise * g(rng);
    double nu = 0, nd = 0;  // the independent parts start at 0: the state is common
    std::vector<double> u, d;
    for (double t : p.t) {
      nu = phi * nu + kick * g(rng);
      nd = phi * nd + kick * g(rng);
      const double shared = common * std::exp(-gamma * t), rise = jump * (1 - std::exp(-gamma * t));
      u.push_back(t0 + rise + shared + nu);
      d.push_back(t0 - rise + shared + nd);
    }
    p.up.push_back(u);
    p.down.push_back(d);
  }
  return p;
}

}  // namespace

TEST(StepRelaxation, RecoversTheRateWithAnHonestError) {
  const double gamma = 1.2, jump = 4.6, noise = 2.0;
  const std::size_t seeds = 120;
  std::mt19937_64 rng(11);
  double sum = 0, sum2 = 0, err2 = 0, fit_err2 = 0, late = 0;
  std::size_t ok = 0;
  for (std::size_t s = 0; s < seeds; ++s) {
    const Pairs p = make_pairs(32, gamma, jump, noise, rng);
    const sa::StepRelaxationFit f = sa::fit_step_relaxation(p.t, p.up, p.down);
    if (!f.ok) continue;
    ++ok;
    EXPECT_EQ(f.groups, 32u);
    EXPECT_EQ(f.realizations, 32u);
    sum += f.rate;
    sum2 += f.rate * f.rate;
    err2 += f.rate_error * f.rate_error;
    fit_err2 += f.rate_error_fit * f.rate_error_fit;
    late += f.rate_late;
  }
  ASSERT_GE(ok, seeds - 2);
  const double mean = sum / ok, sd = std::sqrt((sum2 / ok - mean * mean) * ok / (ok - 1));
  const double rms = std::sqrt(err2 / ok), rms_fit = std::sqrt(fit_err2 / ok);
  std::printf("    gamma: true %.3f, mean %.4f, scatter %.4f, jackknife %.4f, fit (indep. bins) %.4f\n",
              gamma, mean, sd, rms, rms_fit);
  EXPECT_NEAR(mean, gamma, 3 * sd / std::sqrt(double(ok)) + 0.01 * gamma);
  EXPECT_GT(rms / sd, 0.8);
  EXPECT_LT(rms / sd, 1.3);
  // Why the jackknife: bins correlated over 1/gamma = 17 bins make the fit's own error too small.
  EXPECT_LT(rms_fit, 0.7 * sd);
  // A true exponential has no onset: the late fit finds the same rate (it uses 3/4 of the data).
  EXPECT_NEAR(late / ok, gamma, 3 * 1.5 * sd / std::sqrt(double(ok)) + 0.01 * gamma);
}

TEST(StepRelaxation, SingleStepAndBadInput) {
  std::mt19937_64 rng(5);
  const Pairs p = make_pairs(16, 0.5, 3.0, 0.5, rng);
  const sa::StepRelaxationFit f = sa::fit_step_relaxation(p.t, p.up, {});
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.rate, 0.5, 4 * f.rate_error);
  EXPECT_NEAR(f.jump, 61.0, 4 * f.jump_error);  // without a down step D is T itself: T0 + jump
  // Too few pairs for a jackknife: no rate.
  const Pairs few = make_pairs(3, 0.5, 3.0, 0.5, rng);
  EXPECT_FALSE(sa::fit_step_relaxation(few.t, few.up, few.down).ok);
  std::vector<std::vector<double>> bad = p.up;
  bad[0].pop_back();
  EXPECT_THROW(sa::fit_step_relaxation(p.t, bad, {}), std::invalid_argument);
  EXPECT_THROW(sa::fit_step_relaxation(p.t, p.up, few.down), std::invalid_argument);
}
