// The extremum detector of h(r, t) against planted fronts: synthetic ensembles of K
// "realizations" whose mean holds a front of known position, speed and magnitude under noise
// that is correlated between neighbouring wide bins (as a fluid's pair counts are), reduced
// to the ensemble mean and the covariance of that mean exactly as the observer does. The
// detector must find the front, put r_E and h_E within their errors, give v_E and beta
// within theirs, and find nothing in pure noise.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/analysis/profile_extremum.hpp"
#include "core/analysis/radial_bins.hpp"
#include "core/study/bulk_analysis.hpp"

namespace sa = shaker::analysis;
namespace ss = shaker::study;

namespace {

/// A planted front: a bump at r_E = r0 + v t of width 0.3 r_E and height
/// h_E = a (r_E / 10)^beta, followed by a dip behind it (at r_E / 2, half as wide).
struct PlantedFront {
  double r0 = 4.0, v = 2.0, a = 4e-4, beta = -1.0;
  double r_e(double t) const { return r0 + v * t; }
  double h_e(double t) const { return a * std::pow(r_e(t) / 10.0, beta); }
  double value(double r, double t) const {
    const double re = r_e(t), w = 0.3 * re, wd = 0.15 * re;
    return h_e(t) * (std::exp(-0.5 * std::pow((r - re) / w, 2)) -
                     0.8 * std::exp(-0.5 * std::pow((r - 0.5 * re) / wd, 2)));
  }
};

/// Wide bins of the observer's default (4 sigma on, 5 % wide, fine bins of 0.1) up to 50.
struct Bins {
  std::vector<double> r, width;
  Bins() {
    const sa::WideBins w = sa::make_wide_bins(0.1, 500, 4.0, 0.05);
    for (std::size_t j = 0; j < w.size(); ++j) {
      r.push_back(0.5 * (w.lower(j) + w.upper(j)));
      width.push_back(w.upper(j) - w.lower(j));
    }
  }
};

/// Mean and covariance of the mean of K noisy realizations of `truth` on `bins`: per-bin noise
/// sigma0 / sqrt(r width) (the pair-count scaling), correlated over neighbouring bins by a
/// running sum of three white-noise values (correlation 2/3 at lag 1, 1/3 at lag 2).
void ensemble(const Bins& bins, const std::vector<double>& truth, int K, double sigma0,
              std::mt19937_64& rng, std::vector<double>& mean, std::vector<double>& cov) {
  const std::size_t n = truth.size();
  std::normal_distribution<double> g;
  std::vector<double> sum(n, 0.0), outer(n * n, 0.0), eps(n + 2), x(n);
  for (int k = 0; k < K; ++k) {
    for (double& e : eps) e = g(rng);
    for (std::size_t j = 0; j < n; ++j) {
      const double s = sigma0 / std::sqrt(bins.r[j] * bins.width[j]);
      x[j] = truth[j] + s * (eps[j] + eps[j + 1] + eps[j + 2]) / std::sqrt(3.0);
      sum[j] += x[j];
    }
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t b = 0; b < n; ++b) outer[a * n + b] += x[a] * x[b];
  }
  mean.resize(n);
  cov.assign(n * n, 0.0);
  for (std::size_t a = 0; a < n; ++a) mean[a] = sum[a] / K;
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = 0; b < n; ++b)
      cov[a * n + b] = (outer[a * n + b] / K - mean[a] * mean[b]) / (K - 1);
}

ss::CorrelationData planted(const PlantedFront& f, const std::vector<double>& times, int K,
                            double sigma0, std::uint64_t seed) {
  const Bins bins;
  std::mt19937_64 rng(seed);
  ss::CorrelationData c;
  c.wide_r = bins.r;
  for (double t : times) {
    std::vector<double> truth, mean, cov;
    for (double r : bins.r) truth.push_back(f.value(r, t));
    ensemble(bins, truth, K, sigma0, rng, mean, cov);
    c.t.push_back(t);
    c.delta.push_back(mean);
    c.delta_covariance.push_back(cov);
    std::vector<double> err;
    for (std::size_t j = 0; j < mean.size(); ++j) err.push_back(std::sqrt(cov[j * mean.size() + j]));
    c.delta_error.push_back(err);
  }
  return c;
}

}  // namespace

/// The true maximum of the planted profile at t (the bump's centre moved slightly outward by
/// the dip's tail), by a fine scan.
std::pair<double, double> true_maximum(const PlantedFront& f, double t) {
  double best = -1e300, at = 0;
  for (double r = 0.7 * f.r_e(t); r < 1.4 * f.r_e(t); r += 1e-3)
    if (f.value(r, t) > best) {
      best = f.value(r, t);
      at = r;
    }
  return {at, best};
}

TEST(ProfileExtremum, RecoversAPlantedFrontWithinItsErrors) {
  // K = 400 realizations of noise 0.003 / sqrt(r dr) per bin: at r_E = 20 the mean carries
  // about 3e-5 per bin against h_E = 2e-4, the regime of a medium-budget quench.
  const PlantedFront f;
  const Bins bins;
  std::vector<double> times;
  for (int i = 0; i < 16; ++i) times.push_back(2.0 + 1.2 * i);  // r_E from 8 to 44
  const ss::CorrelationData c = planted(f, times, 400, 0.003, 7);
  const ss::ExtremumTrack e = ss::track_extremum(c);
  ASSERT_EQ(e.method, "delta_wide");
  ASSERT_GE(e.size(), 13u) << "the front stands above the noise at nearly every time";
  double pull2 = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    EXPECT_TRUE(e.is_maximum[i]) << "the rightmost extremum is the bump, not the dip behind";
    const auto [r_true, h_true] = true_maximum(f, e.t[i]);
    // Statistical error plus the quadratic fit's systematic pull toward the slower side of a
    // skewed peak (2 % here, documented in profile_extremum.hpp).
    EXPECT_NEAR(e.r[i], r_true, 3 * e.r_error[i] + 0.03 * r_true) << "t = " << e.t[i];
    EXPECT_NEAR(e.h[i], h_true, 3 * e.h_error[i] + 0.05 * h_true) << "t = " << e.t[i];
    // The statistical part alone: against the same fit of the noise-free profile.
    const std::size_t k =
        static_cast<std::size_t>(std::find(c.t.begin(), c.t.end(), e.t[i]) - c.t.begin());
    std::vector<double> truth;
    for (double r : bins.r) truth.push_back(f.value(r, e.t[i]));
    const auto target = sa::significant_extrema(bins.r, truth, c.delta_covariance[k]);
    ASSERT_FALSE(target.empty());
    const double p = (e.r[i] - target.front().r) / e.r_error[i];
    pull2 += p * p;
  }
  // The errors are honest: the pulls scatter by about one.
  const double rms = std::sqrt(pull2 / e.size());
  EXPECT_GT(rms, 0.4);
  EXPECT_LT(rms, 2.0);

  const ss::PropagationResult p = ss::analyse_propagation(e);
  ASSERT_TRUE(p.ok);
  EXPECT_NEAR(p.v_e, f.v, 3 * p.v_e_error + 0.03 * f.v) << "v_E = " << p.v_e << " +- " << p.v_e_error;
  ASSERT_FALSE(p.regimes.empty());
  for (const auto& g : p.regimes)
    EXPECT_NEAR(g.beta.exponent, f.beta, 3 * g.beta.exponent_error + 0.1)
        << g.name << ": beta = " << g.beta.exponent << " +- " << g.beta.exponent_error;
}

TEST(ProfileExtremum, FindsNothingInPureNoise) {
  const PlantedFront zero{.a = 0.0};
  std::vector<double> times(200, 5.0);
  const ss::CorrelationData c = planted(zero, times, 100, 0.02, 11);
  const ss::ExtremumTrack e = ss::track_extremum(c);
  // About 30 candidates per profile at P(|z| > 4) = 6e-5 each and the curvature cut: the
  // expected rate is well below 1 %; 4 of 200 would already be implausible.
  EXPECT_LE(e.size(), 3u) << "false extrema in " << e.size() << " of 200 noise profiles";
}

TEST(ProfileExtremum, RightmostSignificantNotRightmostCandidate) {
  // A strong dip at 15 sigma and a weak wiggle at 40 sigma (2 errors): the wiggle is the
  // rightmost candidate but not significant; the dip is the answer.
  const Bins bins;
  const std::size_t n = bins.r.size();
  std::vector<double> y(n), cov(n * n, 0.0);
  for (std::size_t j = 0; j < n; ++j) {
    const double r = bins.r[j];
    cov[j * n + j] = 1e-10;  // error 1e-5 per bin
    y[j] = -3e-4 * std::exp(-0.5 * std::pow((r - 15) / 3, 2)) +
           2e-5 * std::exp(-0.5 * std::pow((r - 40) / 4, 2));
  }
  const auto x = sa::significant_extrema(bins.r, y, cov);
  ASSERT_FALSE(x.empty());
  EXPECT_FALSE(x.front().is_maximum);
  EXPECT_NEAR(x.front().r, 15.0, 0.3);
  EXPECT_NEAR(x.front().h, -3e-4, 2e-5);
}

TEST(ProfileExtremum, CorrelatedNoiseWidensTheErrors) {
  // The same profile with the same per-bin errors: perfectly correlated neighbours (a common
  // shift of the whole window) must give a larger h_E error than independent bins.
  const Bins bins;
  const std::size_t n = bins.r.size();
  std::vector<double> y(n), diag(n * n, 0.0), corr(n * n, 0.0);
  for (std::size_t a = 0; a < n; ++a) {
    y[a] = 5e-4 * std::exp(-0.5 * std::pow((bins.r[a] - 20) / 5, 2));
    diag[a * n + a] = 1e-10;
    for (std::size_t b = 0; b < n; ++b)
      corr[a * n + b] = 1e-10 * std::exp(-std::abs(double(a) - double(b)) / 5.0);
  }
  const auto xd = sa::significant_extrema(bins.r, y, diag);
  const auto xc = sa::significant_extrema(bins.r, y, corr);
  ASSERT_FALSE(xd.empty());
  ASSERT_FALSE(xc.empty());
  EXPECT_NEAR(xd.front().r, xc.front().r, 1e-9);  // same weights, same fit
  EXPECT_GT(xc.front().h_error, 1.5 * xd.front().h_error);
}

TEST(ProfileExtremum, BoxesCombineAcrossTheSmallBoxsRange) {
  // A front planted in a small box (r <= 50, many realizations) and a large one (r <= 200,
  // few): the combined record follows it past the small box's r_max at the speed planted.
  PlantedFront f;
  f.r0 = 4.0;
  f.v = 5.0;
  f.a = 2e-3;
  auto box = [&](double r_max, const std::vector<double>& times, int K, double sigma0,
                 std::uint64_t seed) {
    const sa::WideBins w = sa::make_wide_bins(0.1, static_cast<std::size_t>(r_max / 0.1), 4.0, 0.05);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g;
    ss::CorrelationData c;
    for (std::size_t j = 0; j < w.size(); ++j) {
      c.wide_lower.push_back(w.lower(j));
      c.wide_upper.push_back(w.upper(j));
      c.wide_r.push_back(0.5 * (w.lower(j) + w.upper(j)));
    }
    const std::size_t n = w.size();
    for (double t : times) {
      std::vector<double> mean(n), err(n), cov(n * n, 0.0);
      for (std::size_t j = 0; j < n; ++j) {
        const double s = sigma0 / std::sqrt(c.wide_r[j] * (w.upper(j) - w.lower(j))) / std::sqrt(K);
        mean[j] = f.value(c.wide_r[j], t) + s * g(rng);
        err[j] = s;
        cov[j * n + j] = s * s;
      }
      c.t.push_back(t);
      c.delta.push_back(mean);
      c.delta_error.push_back(err);
      c.delta_covariance.push_back(cov);
    }
    return c;
  };
  std::vector<double> t_small, t_large;
  for (int i = 0; i < 24; ++i) t_large.push_back(1.0 * std::pow(10.0, i / 20.0) * 2.0);  // 2..30
  for (double t : t_large)
    if (f.r_e(t) < 45) t_small.push_back(t);
  const ss::CorrelationData small = box(50, t_small, 2000, 0.003, 3);
  const ss::CorrelationData large = box(200, t_large, 60, 0.003 / 4, 4);  // 16x the pairs per bin
  const ss::CorrelationData c = ss::combine_boxes(small, 50.0, large);
  ASSERT_EQ(c.t, large.t);
  ASSERT_FALSE(c.wide_r.empty());
  // The seam: small-box bins up to a shared edge at most 50, large-box bins from there on.
  double seam = 0;
  for (std::size_t j = 0; j + 1 < c.wide_r.size(); ++j) {
    EXPECT_EQ(c.wide_upper[j], c.wide_lower[j + 1]) << "contiguous bins";
    if (c.wide_upper[j] <= 50.0) seam = c.wide_upper[j];
  }
  EXPECT_GT(seam, 40.0);
  EXPECT_GT(c.wide_upper.back(), 150.0);
  const ss::ExtremumTrack e = ss::track_front(c, {}, true);
  ASSERT_GE(e.size(), 18u);
  EXPECT_GT(e.r.back(), 100.0) << "followed beyond the small box";
  const ss::PropagationResult p = ss::analyse_propagation(e);
  EXPECT_NEAR(p.v_e, f.v, 3 * p.v_e_error + 0.03 * f.v) << p.v_e << " +- " << p.v_e_error;
}
