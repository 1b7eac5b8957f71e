// S(k): FFT estimator agrees with the direct sum; uniform points give S = 1; a lattice gives
// Bragg peaks; S(k, omega) of synthetic sound modes gives the known speed of sound.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "core/analysis/structure_factor.hpp"

namespace sa = shaker::analysis;

namespace {

struct Cloud {
  std::vector<double> x, y;
};

Cloud uniform_cloud(std::size_t n, double lx, double ly, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(0.0, lx), uy(0.0, ly);
  Cloud c;
  for (std::size_t i = 0; i < n; ++i) {
    c.x.push_back(ux(rng));
    c.y.push_back(uy(rng));
  }
  return c;
}

}  // namespace

TEST(StructureFactor, FftAgreesWithDirectSum) {
  const Cloud c = uniform_cloud(2000, 60.0, 50.0, 1);
  const sa::StructureFactorOptions o{.lx = 60.0, .ly = 50.0, .k_max = 5.0};
  const auto d = sa::structure_factor_direct(c.x, c.y, o);
  const auto f = sa::structure_factor(c.x, c.y, o);
  ASSERT_EQ(d.k.size(), f.k.size());
  for (std::size_t b = 0; b < d.k.size(); ++b) {
    EXPECT_EQ(d.modes[b], f.modes[b]);
    EXPECT_DOUBLE_EQ(d.k[b], f.k[b]);
    // Aliasing of the PCS grid at k <= k_Nyquist/4: <~ 4e-4 relative per mode (1e-4 seen).
    EXPECT_NEAR(f.s[b], d.s[b], 5e-4 * d.s[b]) << "k = " << d.k[b];
  }
  EXPECT_NEAR(f.s0, d.s0, 5e-4 * std::abs(d.s0) + 1e-6);
}

TEST(StructureFactor, UniformPointsGiveOne) {
  // S of one mode of uniform points is exponential with mean 1 and variance 1 on the allowed k
  // (E e^{-ik.r} = 0), so the bin mean of m modes has variance 1/m.
  const Cloud c = uniform_cloud(3000, 70.0, 70.0, 2);
  const sa::StructureFactorOptions o{.lx = 70.0, .ly = 70.0, .k_max = 4.0, .s0_bins = 6};
  const auto s = sa::structure_factor(c.x, c.y, o);
  double chi2 = 0.0;
  for (std::size_t b = 0; b < s.k.size(); ++b) {
    const double z = (s.s[b] - 1.0) * std::sqrt(double(s.modes[b]));
    chi2 += z * z;
  }
  const double nu = double(s.k.size());
  EXPECT_NEAR(chi2, nu, 5.0 * std::sqrt(2.0 * nu));
  EXPECT_NEAR(s.s0, 1.0, 4.0 * s.s0_error);
  EXPECT_GT(s.s0_error, 0.0);
}

TEST(StructureFactor, SquareLatticeHasBraggPeaksOnly) {
  const int n = 30;
  Cloud c;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      c.x.push_back(i + 0.5);
      c.y.push_back(j + 0.5);
    }
  }
  const double l = n;
  EXPECT_NEAR(std::norm(sa::density_mode(c.x, c.y, l, l, n, 0)) / (n * n), double(n * n), 1e-6);
  EXPECT_NEAR(std::norm(sa::density_mode(c.x, c.y, l, l, 3, 7)), 0.0, 1e-12);
  // Below the first Bragg peak S vanishes identically for a perfect lattice.
  const auto s = sa::structure_factor_direct(c.x, c.y, {.lx = l, .ly = l, .k_max = 6.0});
  for (double v : s.s) EXPECT_LT(v, 1e-20);
}

TEST(StructureFactor, ReusedWorkspaceEqualsFreshOnes) {
  // The observer keeps one StructureFactorFft for all its snapshots: the grid is cleared and
  // refilled, so each snapshot adds exactly what a fresh one-shot transform adds.
  const sa::StructureFactorOptions o{.lx = 45.0, .ly = 35.0, .k_max = 4.0};
  auto reused = sa::make_structure_factor_sums(o), fresh = sa::make_structure_factor_sums(o);
  sa::StructureFactorFft fft(o);
  for (unsigned seed = 5; seed < 8; ++seed) {
    const Cloud c = uniform_cloud(700, 45.0, 35.0, seed);
    fft.accumulate(c.x, c.y, reused);
    sa::accumulate_structure_factor(c.x, c.y, o, fresh);
  }
  EXPECT_EQ(reused.snapshots, 3u);
  ASSERT_EQ(reused.sum_s.size(), fresh.sum_s.size());
  for (std::size_t b = 0; b < fresh.sum_s.size(); ++b) {
    EXPECT_EQ(reused.sum_s[b], fresh.sum_s[b]) << b;
    EXPECT_EQ(reused.modes[b], fresh.modes[b]) << b;
  }
}

TEST(StructureFactor, SnapshotsAccumulate) {
  const sa::StructureFactorOptions o{.lx = 40.0, .ly = 40.0, .k_max = 3.0};
  auto sums = sa::make_structure_factor_sums(o);
  const Cloud a = uniform_cloud(500, 40.0, 40.0, 3), b = uniform_cloud(500, 40.0, 40.0, 4);
  sa::accumulate_structure_factor_direct(a.x, a.y, o, sums);
  sa::accumulate_structure_factor_direct(b.x, b.y, o, sums);
  const auto both = sa::finish_structure_factor(sums, o);
  const auto sa1 = sa::structure_factor_direct(a.x, a.y, o);
  const auto sb1 = sa::structure_factor_direct(b.x, b.y, o);
  EXPECT_EQ(sums.snapshots, 2u);
  for (std::size_t i = 0; i < both.k.size(); ++i) {
    EXPECT_EQ(both.modes[i], 2 * sa1.modes[i]);
    EXPECT_NEAR(both.s[i], 0.5 * (sa1.s[i] + sb1.s[i]), 1e-12);
  }
}

TEST(DynamicStructureFactor, FindsBrillouinPeak) {
  // rho_k(t) of a sound mode: complex Ornstein-Uhlenbeck process rotating at -omega0 (k) and
  // +omega0 (-k), plus a Rayleigh (non-rotating, slower) part. Its spectrum has Lorentzians at
  // +-omega0 of half-width gamma and one at 0.
  const double k = 0.1, c_s = 1.7, omega0 = c_s * k, gamma = 0.01, gamma_r = 0.02;
  const double dt = 0.5;
  const std::size_t n_t = 1 << 14, n_part = 1000;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<std::complex<double>> series;
  double mean_norm = 0.0;
  for (int s = 0; s < 4; ++s) {
    const double sign = s % 2 == 0 ? -1.0 : 1.0;
    const std::complex<double> rot = std::exp(std::complex<double>(-gamma, sign * omega0) * dt);
    const double kick = std::sqrt(1.0 - std::exp(-2.0 * gamma * dt));
    const double decay_r = std::exp(-gamma_r * dt);
    const double kick_r = std::sqrt(1.0 - decay_r * decay_r);
    std::complex<double> a(0.0, 0.0), r(0.0, 0.0);
    for (std::size_t j = 0; j < n_t; ++j) {
      a = a * rot + kick * std::sqrt(0.5 * n_part) * std::complex<double>(g(rng), g(rng));
      r = r * decay_r + kick_r * std::sqrt(0.25 * n_part) * std::complex<double>(g(rng), g(rng));
      series.push_back(a + r);
      mean_norm += std::norm(a + r);
    }
  }
  mean_norm /= double(series.size()) * double(n_part);  // S(k) of the synthetic mode
  const auto d = sa::dynamic_structure_factor(
      series, n_t,
      {.dt = dt, .k = k, .n_particles = n_part, .segment_length = 2048, .smooth_bins = 3});
  ASSERT_TRUE(d.found);
  EXPECT_NEAR(d.omega_peak, omega0, std::max(d.omega_resolution, 0.03 * omega0));
  EXPECT_NEAR(d.c_s, c_s, 0.05 * c_s);
  // Normalisation: int S(k, omega) domega / 2 pi = S(k) (two-sided, folded spectrum), up to
  // the power at |omega| <~ 2 pi / T that the per-segment mean removal and the window lose
  // (~ 1/(gamma T) ~ 5 % for the slow Rayleigh part).
  double integral = d.s[0];
  for (std::size_t m = 1; m < d.s.size(); ++m) integral += 2.0 * d.s[m];
  integral *= d.omega_resolution / (2.0 * std::numbers::pi);
  EXPECT_NEAR(integral, mean_norm, 0.1 * mean_norm);
}
