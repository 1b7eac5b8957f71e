// h(r) estimators: cells and fast agree with the all-pairs reference (exact counts where the
// method is exact, within the statistical error where it is not); uniform points give h = 0
// within the error bars; an analytic long-range h(r) is recovered.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>
#include <vector>

#include "core/analysis/pair_correlation.hpp"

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

/// iid points with density ~ 1 + eps cos(q x): for a periodic box g(r) = 1 + (eps^2/2) J0(q r)
/// exactly (pairs are independent draws, the angular average of cos(q r cos th) is J0(q r)).
Cloud modulated_cloud(std::size_t n, double l, double eps, double q, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, l), acc(0.0, 1.0 + eps);
  Cloud c;
  while (c.x.size() < n) {
    const double x = u(rng);
    if (acc(rng) < 1.0 + eps * std::cos(q * x)) {
      c.x.push_back(x);
      c.y.push_back(u(rng));
    }
  }
  return c;
}

/// Random sequential addition of unit disks: liquid-like short-range structure (contact peak).
Cloud rsa_cloud(std::size_t n, double l, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, l);
  const auto nc = std::size_t(l);
  std::vector<std::vector<std::size_t>> cells(nc * nc);
  Cloud c;
  while (c.x.size() < n) {
    const double x = u(rng), y = u(rng);
    const auto cx = std::min(nc - 1, std::size_t(x / l * double(nc)));
    const auto cy = std::min(nc - 1, std::size_t(y / l * double(nc)));
    bool ok = true;
    for (long dx = -1; dx <= 1 && ok; ++dx) {
      for (long dy = -1; dy <= 1 && ok; ++dy) {
        const auto k = ((long(cx) + dx + long(nc)) % long(nc)) * long(nc) +
                       (long(cy) + dy + long(nc)) % long(nc);
        for (std::size_t j : cells[std::size_t(k)]) {
          double ddx = std::remainder(c.x[j] - x, l), ddy = std::remainder(c.y[j] - y, l);
          if (ddx * ddx + ddy * ddy < 1.0) ok = false;
        }
      }
    }
    if (!ok) continue;
    cells[cx * nc + cy].push_back(c.x.size());
    c.x.push_back(x);
    c.y.push_back(y);
  }
  return c;
}

double chi2_zero(const sa::PairCorrelation& g, double r_from = 0.0) {
  double chi2 = 0.0;
  for (std::size_t b = 0; b < g.h.size(); ++b) {
    if (g.r[b] >= r_from) chi2 += (g.h[b] / g.h_error[b]) * (g.h[b] / g.h_error[b]);
  }
  return chi2;
}

/// chi2 of nu independent unit normals: mean nu, sd sqrt(2 nu); accept within 5 sd.
void expect_chi2_consistent(double chi2, std::size_t nu) {
  EXPECT_NEAR(chi2, double(nu), 5.0 * std::sqrt(2.0 * double(nu))) << "nu = " << nu;
}

}  // namespace

TEST(PairCorrelation, SlitFractionMatchesQuadrature) {
  // F(r2) - F(r1) against a direct 2-D quadrature of (lx - |dx|)_+ over the annulus.
  const double lx = 7.0, ly = 60.0;
  for (double r1 : {0.5, 3.0, 6.9, 12.0, 25.0}) {
    const double r2 = r1 + 0.37;
    double sum = 0.0;
    const int nr = 100, nt = 40000;
    for (int i = 0; i < nr; ++i) {
      const double r = r1 + (i + 0.5) * (r2 - r1) / nr;
      for (int k = 0; k < nt; ++k) {
        const double th = (k + 0.5) * 2.0 * std::numbers::pi / nt;
        sum += std::max(0.0, lx - std::abs(r * std::cos(th))) * r;
      }
    }
    sum *= (r2 - r1) / nr * 2.0 * std::numbers::pi / nt / (lx * lx * ly);
    EXPECT_NEAR(sa::uniform_pair_fraction(r1, r2, lx, ly, false), sum, 1e-6 * sum) << r1;
  }
}

TEST(PairCorrelation, CellsEqualReferenceExactly) {
  for (bool periodic : {true, false}) {
    const Cloud c = rsa_cloud(1500, 60.0, 11);
    sa::PairCorrelationOptions o{.lx = 60.0, .ly = 60.0, .periodic_x = periodic, .dr = 0.1};
    for (double r_max : {4.0, 30.0}) {
      o.r_max = r_max;
      const auto a = sa::pair_correlation_reference(c.x, c.y, o);
      const auto b = sa::pair_correlation_cells(c.x, c.y, o);
      ASSERT_EQ(a.h.size(), b.h.size());
      for (std::size_t i = 0; i < a.h.size(); ++i) EXPECT_EQ(a.h[i], b.h[i]) << i;
    }
  }
}

TEST(PairCorrelation, CellsEqualReferenceExactlyWithEveryKernel) {
  // The cell-list counter has an SSE2 and an AVX2 kernel (chosen by the CPU; SHAKER_NO_AVX2
  // forces SSE2), both with a single-precision shortcut that must give the double's bins. A
  // lattice puts many pairs exactly on bin edges; random points most pairs anywhere.
  Cloud lattice;
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j) {
      lattice.x.push_back(1.5 * i + 0.25);
      lattice.y.push_back(1.5 * j + 0.25);
    }
  for (const bool sse2 : {false, true}) {
    if (sse2) setenv("SHAKER_NO_AVX2", "1", 1);
    for (const Cloud& c :
         {rsa_cloud(1000, 45.0, 12), uniform_cloud(1500, 45.0, 45.0, 13), lattice}) {
      for (bool periodic : {true, false}) {
        for (double r_max : {3.0, 9.0, 22.5}) {
          const sa::PairCorrelationOptions o{
              .lx = 45.0, .ly = 45.0, .periodic_x = periodic, .dr = 0.05, .r_max = r_max};
          sa::PairHistogram a = sa::make_pair_histogram(o), b = sa::make_pair_histogram(o);
          sa::accumulate_pairs_reference(c.x, c.y, o, a);
          sa::PairCounter counter(o);
          counter.accumulate_cells(c.x, c.y, b);
          counter.accumulate_cells(c.x, c.y, b);  // the workspace is reused: twice the counts
          for (std::size_t i = 0; i < a.pairs.size(); ++i) {
            ASSERT_EQ(2.0 * a.pairs[i], b.pairs[i]) << "bin " << i << " sse2 " << sse2;
          }
        }
      }
    }
    if (sse2) unsetenv("SHAKER_NO_AVX2");
  }
}

TEST(PairCorrelation, FftGridCountsEqualBruteForceCellPairs) {
  // The grid part is exact for its own quantity (pairs of NGP cells at each displacement).
  for (bool periodic : {true, false}) {
    const Cloud c = rsa_cloud(1200, 50.0, 5);
    sa::PairCorrelationOptions o{
        .lx = 50.0, .ly = 50.0, .periodic_x = periodic, .dr = 0.1, .r_cut = 3.0};
    for (double a : {0.0, 0.37}) {
      o.grid_spacing = a;
      sa::PairHistogram f = sa::make_pair_histogram(o), d = sa::make_pair_histogram(o);
      sa::accumulate_pairs(c.x, c.y, o, f);
      sa::accumulate_pairs_grid_reference(c.x, c.y, o, d);
      EXPECT_GT(f.grid_spacing_x, 0.0);
      for (std::size_t b = 0; b < f.pairs.size(); ++b) {
        EXPECT_EQ(f.pairs[b], d.pairs[b]) << b;
        EXPECT_DOUBLE_EQ(f.ideal[b], d.ideal[b]) << b;
      }
    }
  }
}

TEST(PairCorrelation, FastAgreesWithReferenceWithinError) {
  // Liquid-like structure below r_cut (identical there) and a long-range modulation above it.
  for (bool periodic : {true, false}) {
    const double l = 60.0;
    Cloud c = rsa_cloud(1000, l, 3);
    const Cloud m = modulated_cloud(1000, l, 0.6, 2.0 * std::numbers::pi / 20.0, 4);
    c.x.insert(c.x.end(), m.x.begin(), m.x.end());
    c.y.insert(c.y.end(), m.y.begin(), m.y.end());
    const sa::PairCorrelationOptions o{
        .lx = l, .ly = l, .periodic_x = periodic, .dr = 0.2, .r_cut = 5.0};
    const auto ref = sa::pair_correlation_reference(c.x, c.y, o);
    const auto fast = sa::pair_correlation(c.x, c.y, o);
    double chi2 = 0.0;
    std::size_t nu = 0;
    for (std::size_t b = 0; b < ref.h.size(); ++b) {
      const double d = (fast.h[b] - ref.h[b]) / ref.h_error[b];
      if (ref.r[b] < 5.0) {
        EXPECT_EQ(fast.h[b], ref.h[b]);
      } else {
        EXPECT_LT(std::abs(d), 4.0) << "r = " << ref.r[b];
        chi2 += d * d;
        ++nu;
      }
    }
    // The two estimators see the same pairs; they differ only by pairs that the grid moves
    // across a bin edge (a fraction ~ 2 <|delta r|>/dr ~ 0.33 here, a = 0.1, dr = 0.2), so
    // chi2/nu of the difference is ~ 0.33, not 1.
    EXPECT_LT(chi2, 0.5 * double(nu)) << "periodic = " << periodic;
  }
}

TEST(PairCorrelation, UniformPointsGiveZeroWithinErrors) {
  for (bool periodic : {true, false}) {
    const Cloud c = uniform_cloud(2000, 63.0, 63.0, periodic ? 21 : 22);
    const sa::PairCorrelationOptions o{
        .lx = 63.0, .ly = 63.0, .periodic_x = periodic, .dr = 0.25, .r_cut = 8.0};
    const auto ref = sa::pair_correlation_reference(c.x, c.y, o);
    const auto fast = sa::pair_correlation(c.x, c.y, o);
    expect_chi2_consistent(chi2_zero(ref), ref.h.size());
    expect_chi2_consistent(chi2_zero(fast), fast.h.size());
    EXPECT_LT(std::abs(ref.offset), 5.0 * ref.offset_error);
  }
}

TEST(PairCorrelation, NarrowSlitBeyondWallSeparation) {
  // Slit of width 8 and r up to ly/2 = 40 > lx: F(r) for r > lx and the grid's triangular
  // cell-displacement weights (Mx - |mx|) are both exercised; cells equal the reference.
  const Cloud c = uniform_cloud(2000, 8.0, 80.0, 31);
  const sa::PairCorrelationOptions o{
      .lx = 8.0, .ly = 80.0, .periodic_x = false, .dr = 0.25, .r_max = 40.0, .r_cut = 6.0};
  const auto ref = sa::pair_correlation_reference(c.x, c.y, o);
  const auto cells = sa::pair_correlation_cells(c.x, c.y, o);
  const auto fast = sa::pair_correlation(c.x, c.y, o);
  ASSERT_EQ(ref.h.size(), 160u);
  for (std::size_t b = 0; b < ref.h.size(); ++b) EXPECT_EQ(cells.h[b], ref.h[b]);
  expect_chi2_consistent(chi2_zero(ref), ref.h.size());
  expect_chi2_consistent(chi2_zero(fast), fast.h.size());
  EXPECT_THROW(
      sa::pair_correlation(c.x, c.y, {.lx = 8.0, .ly = 80.0, .periodic_x = false, .r_max = 41.0}),
      std::invalid_argument);
}

TEST(PairCorrelation, SnapshotAverageOfUniformPointsIsZero) {
  // Accumulate counts of several snapshots, then normalise: errors shrink as 1/sqrt(snapshots)
  // and h stays 0 within them (the grid normalisation is exact for uniform points).
  const double l = 80.0;
  const sa::PairCorrelationOptions o{.lx = l, .ly = l, .dr = 0.5, .r_cut = 6.0};
  sa::PairHistogram hist = sa::make_pair_histogram(o);
  for (unsigned s = 0; s < 6; ++s) {
    const Cloud c = uniform_cloud(3000, l, l, 100 + s);
    sa::accumulate_pairs(c.x, c.y, o, hist);
  }
  const auto g = sa::normalise_pairs(hist, o);
  EXPECT_EQ(g.snapshots, 6u);
  expect_chi2_consistent(chi2_zero(g), g.h.size());
}

TEST(PairCorrelation, RecoversAnalyticLongRangeCorrelation) {
  // g(r) = 1 + (eps^2/2) J0(q r): checks the normalisation of both estimators on a signal.
  const double l = 64.0, eps = 0.5, q = 2.0 * std::numbers::pi / 16.0;
  const Cloud c = modulated_cloud(2500, l, eps, q, 8);
  const sa::PairCorrelationOptions o{.lx = l, .ly = l, .dr = 0.25, .r_cut = 4.0};
  for (const auto& g :
       {sa::pair_correlation_reference(c.x, c.y, o), sa::pair_correlation(c.x, c.y, o)}) {
    double chi2 = 0.0;
    for (std::size_t b = 0; b < g.h.size(); ++b) {
      // Bin average of J0 over the annulus by a fine midpoint rule.
      const double r1 = g.r[b] - 0.125, r2 = g.r[b] + 0.125;
      double num = 0.0, den = 0.0;
      for (int k = 0; k < 50; ++k) {
        const double r = r1 + (k + 0.5) * (r2 - r1) / 50.0;
        num += r * std::cyl_bessel_j(0.0, q * r);
        den += r;
      }
      const double d = (g.h[b] - 0.5 * eps * eps * num / den) / g.h_error[b];
      chi2 += d * d;
    }
    expect_chi2_consistent(chi2, g.h.size());
  }
}

TEST(PairCorrelation, CoarseGridAgreesWithReferenceOnIsotropicClusters) {
  // The observer's grid above exact_limit: cells of side 0.25 with bins of 0.1. The window
  // moves most pairs by up to a bin, so per bin fast and reference are two partly independent
  // counts of the same pairs (chi2 of the difference up to ~2 nu); on 1-sigma bins only the
  // pairs near the two edges differ. Isotropic clusters (Thomas process: Poisson(10)
  // offspring, Gaussian sd 3 around uniform parents) give a long-range h ~ 0.1 .. 1e-4, and
  // uniform points h = 0 within the binomial error, which is exact for the grid too.
  const double l = 64.0;
  const sa::PairCorrelationOptions o{
      .lx = l, .ly = l, .dr = 0.1, .r_cut = 5.0, .grid_spacing = 0.25};
  double chi2 = 0.0, chi2_coarse = 0.0;
  std::size_t nu = 0, nu_coarse = 0;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, l);
    std::normal_distribution<double> g(0.0, 3.0);
    std::poisson_distribution<int> offspring(10);
    Cloud c;
    while (c.x.size() < 3000) {
      const double px = u(rng), py = u(rng);
      for (int k = offspring(rng); k > 0; --k) {
        c.x.push_back(std::fmod(px + g(rng) + 10.0 * l, l));
        c.y.push_back(std::fmod(py + g(rng) + 10.0 * l, l));
      }
    }
    sa::PairHistogram hf = sa::make_pair_histogram(o), hr = sa::make_pair_histogram(o);
    sa::accumulate_pairs(c.x, c.y, o, hf);
    sa::accumulate_pairs_reference(c.x, c.y, o, hr);
    EXPECT_DOUBLE_EQ(hf.grid_spacing_x, 0.25);
    const auto fast = sa::normalise_pairs(hf, o), ref = sa::normalise_pairs(hr, o);
    for (std::size_t b = 50; b < ref.h.size(); ++b) {
      const double d = (fast.h[b] - ref.h[b]) / ref.h_error[b];
      EXPECT_LT(std::abs(d), 5.0) << "r = " << ref.r[b];
      chi2 += d * d;
      ++nu;
    }
    for (std::size_t b0 = 50; b0 + 10 <= hr.pairs.size(); b0 += 10) {
      double nf = 0.0, ef = 0.0, nr = 0.0, er = 0.0;
      for (std::size_t b = b0; b < b0 + 10; ++b) {
        nf += hf.pairs[b];
        ef += hf.ideal[b];
        nr += hr.pairs[b];
        er += hr.ideal[b];
      }
      const double d = (nf / ef - nr / er) / (std::sqrt(nr) / er);
      chi2_coarse += d * d;
      ++nu_coarse;
    }
  }
  EXPECT_LT(chi2, 2.0 * double(nu));
  EXPECT_LT(chi2_coarse, 0.5 * double(nu_coarse));
  const Cloud flat = uniform_cloud(3000, l, l, 41);
  expect_chi2_consistent(chi2_zero(sa::pair_correlation(flat.x, flat.y, o)), 320);
}

TEST(PairCorrelation, OffsetIsReportedAndSubtracted) {
  const Cloud c = rsa_cloud(1500, 55.0, 9);
  sa::PairCorrelationOptions o{.lx = 55.0, .ly = 55.0, .dr = 0.2, .r_cut = 6.0};
  const auto raw = sa::pair_correlation(c.x, c.y, o);
  o.subtract_offset = true;
  const auto shifted = sa::pair_correlation(c.x, c.y, o);
  EXPECT_FALSE(raw.offset_subtracted);
  EXPECT_TRUE(shifted.offset_subtracted);
  EXPECT_EQ(raw.offset, shifted.offset);
  EXPECT_GT(raw.offset_error, 0.0);
  for (std::size_t b = 0; b < raw.h.size(); ++b) {
    EXPECT_NEAR(shifted.h[b], raw.h[b] - raw.offset, 1e-15);
  }
}

TEST(PairCorrelation, RejectsBadOptions) {
  const Cloud c = uniform_cloud(10, 10.0, 10.0, 1);
  EXPECT_THROW(sa::pair_correlation(c.x, c.y, {.lx = 10.0, .ly = 10.0, .dr = 0.1, .r_max = 6.0}),
               std::invalid_argument);
  std::vector<double> bad_x = c.x;
  bad_x[0] = 11.0;
  EXPECT_THROW(sa::pair_correlation(bad_x, c.y, {.lx = 10.0, .ly = 10.0, .periodic_x = false}),
               std::invalid_argument);
}
