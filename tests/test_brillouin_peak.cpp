// The per-shell sound frequency omega_B (maximum of the longitudinal current spectrum) and its
// jackknife error, on synthetic density modes with a known spectrum: a damped oscillator
// (sound) plus an Ornstein-Uhlenbeck part (the heat mode's central line).
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>
#include <vector>

#include "core/analysis/brillouin_peak.hpp"

namespace sa = shaker::analysis;

namespace {

// rho_k(t): real and imaginary parts are independent sums of an AR(2) process with poles
// exp((-Gamma/2 +- i omega_d) dt) (a damped oscillator sampled every dt) and an AR(1) process
// with pole exp(-gamma dt) (a relaxing mode).
struct Synthetic {
  double dt = 0.1, omega0 = 3.0, damping = 1.5, heat_rate = 1.0, heat_power = 0.5;
  double a1() const {
    const double wd = std::sqrt(omega0 * omega0 - 0.25 * damping * damping);
    return 2 * std::exp(-0.5 * damping * dt) * std::cos(wd * dt);
  }
  double a2() const { return -std::exp(-damping * dt); }
  double phi() const { return std::exp(-heat_rate * dt); }
  /// omega^2 times the spectrum of one part (constants dropped), heat amplitude relative.
  double current(double w) const {
    const std::complex<double> z = std::exp(std::complex<double>(0, -w * dt));
    const double sound = 1.0 / std::norm(1.0 - a1() * z - a2() * z * z);
    const double heat = heat_power / std::norm(1.0 - phi() * z);
    return w * w * (sound + heat);
  }
  /// Maximum of current() on a fine grid: the true omega_B of this spectrum.
  double true_peak() const {
    double best = 0, w_best = 0;
    for (double w = 0.01; w < 3 * omega0; w += 1e-4)
      if (current(w) > best) {
        best = current(w);
        w_best = w;
      }
    return w_best;
  }
  std::vector<std::complex<double>> series(std::size_t n_series, std::size_t n_t,
                                           std::mt19937_64& rng) const {
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<std::complex<double>> out;
    const double heat_kick = std::sqrt(heat_power);
    for (std::size_t s = 0; s < n_series; ++s) {
      double x[2][2] = {{0, 0}, {0, 0}}, y[2] = {0, 0};
      for (std::size_t j = 0; j < n_t + 2000; ++j) {  // 2000 steps to forget the start
        double v[2];
        for (int part = 0; part < 2; ++part) {
          const double xn = a1() * x[part][0] + a2() * x[part][1] + g(rng);
          x[part][1] = x[part][0];
          x[part][0] = xn;
          y[part] = phi() * y[part] + heat_kick * g(rng);
          v[part] = xn + y[part];
        }
        if (j >= 2000) out.emplace_back(v[0], v[1]);
      }
    }
    return out;
  }
};

}  // namespace

TEST(BrillouinPeak, CurrentPeakIgnoresTheCentralLine) {
  // S(omega) = central Lorentzian (height 3, width 0.05) + sound peaks at +-0.8 (height 1,
  // width 0.1): the central line dominates S, the maximum of omega^2 S sits near 0.8.
  std::vector<double> omega, s;
  for (int j = 0; j <= 400; ++j) {
    const double w = 0.005 * j;
    omega.push_back(w);
    auto lor = [](double x, double g) { return g * g / (x * x + g * g); };
    s.push_back(3 * lor(w, 0.05) + lor(w - 0.8, 0.1) + lor(w + 0.8, 0.1));
  }
  EXPECT_NEAR(sa::current_peak(omega, s), 0.8, 0.03);
  // A peak 10 bins from omega = 0 is not smeared by a window of n/100 bins (here 40).
  std::vector<double> w2, s2;
  for (int j = 0; j < 4000; ++j) {
    w2.push_back(0.01 * j);
    s2.push_back(1.0 / (std::pow(w2.back() * w2.back() - 0.01, 2) + 0.0004 * w2.back() * w2.back()));
  }
  EXPECT_NEAR(sa::current_peak(w2, s2), 0.1, 0.005);
}

TEST(BrillouinPeak, ErrorMatchesTheScatterOverIndependentEnsembles) {
  // 150 independent ensembles of 8 series (as the first shell of 4 realizations has): the
  // reported error must describe the scatter of omega_B, and omega_B the true maximum of the
  // current spectrum (a broad, damped peak over a central line, as in the driven gas).
  const Synthetic syn;
  const double truth = syn.true_peak();
  const std::size_t n_t = 3000, n_series = 8, ensembles = 150;
  std::mt19937_64 rng(2024);
  sa::BrillouinPeakOptions o;
  o.dt = syn.dt;
  o.k = 0.2;
  o.n_particles = 1;
  double sum = 0, sum2 = 0, err2 = 0;
  std::size_t found = 0;
  for (std::size_t e = 0; e < ensembles; ++e) {
    const sa::BrillouinPeak p = sa::brillouin_peak(syn.series(n_series, n_t, rng), n_t, o);
    if (!p.found) continue;
    ++found;
    sum += p.omega;
    sum2 += p.omega * p.omega;
    err2 += p.omega_error * p.omega_error;
    EXPECT_EQ(p.groups, 8u);
    EXPECT_NEAR(p.c, p.omega / o.k, 1e-12);
    EXPECT_NEAR(p.resolution_error, 2 * std::numbers::pi / (n_t * syn.dt) / std::sqrt(12.0), 1e-12);
  }
  ASSERT_GE(found, ensembles - 3);
  const double mean = sum / found, sd = std::sqrt((sum2 / found - mean * mean) * found / (found - 1));
  const double rms_error = std::sqrt(err2 / found);
  std::printf("    omega_B: truth %.4f, mean %.4f, scatter %.4f, rms reported error %.4f\n", truth,
              mean, sd, rms_error);
  // The jackknife of 8 groups has a ~27 % error per ensemble, ~2 % on the rms over 150; the
  // scatter itself is known to ~6 %.
  EXPECT_GT(rms_error / sd, 0.8);
  EXPECT_LT(rms_error / sd, 1.25);
  // Unbiased to well within one ensemble's error (the half-maximum window keeps the central
  // line's shoulder out of the fit).
  EXPECT_NEAR(mean, truth, 0.5 * sd);
}

TEST(BrillouinPeak, OneSeriesHasNoJackknifeAndBadInputIsRefused) {
  const Synthetic syn;
  std::mt19937_64 rng(3);
  sa::BrillouinPeakOptions o;
  o.dt = syn.dt;
  o.k = 0.2;
  o.n_particles = 1;
  const auto one = syn.series(1, 3000, rng);
  const sa::BrillouinPeak p = sa::brillouin_peak(one, 3000, o);
  EXPECT_EQ(p.groups, 1u);
  EXPECT_EQ(p.jackknife_error, 0.0);
  EXPECT_NEAR(p.omega_error, p.resolution_error, 1e-15);
  EXPECT_THROW(sa::brillouin_peak(one, 2999, o), std::invalid_argument);
  // The same oscillator sampled for 1.5 of its periods only: not resolved, not found.
  Synthetic slow = syn;
  slow.omega0 = 0.03;
  slow.damping = 0.01;
  slow.heat_power = 0.0;
  const sa::BrillouinPeak q = sa::brillouin_peak(slow.series(4, 3000, rng), 3000, o);
  EXPECT_FALSE(q.found);
  o.k = 0;
  EXPECT_THROW(sa::brillouin_peak(one, 3000, o), std::invalid_argument);
}
