// Errors of correlated time series (core/run/statistics.hpp) on AR(1) processes, whose error of
// the mean is known in closed form, and the stationarity check of steady series
// (core/study/run_data.hpp). Fixed seeds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/run/statistics.hpp"
#include "core/study/run_data.hpp"

using namespace shaker;

namespace {

/// x_t = phi x_{t-1} + sqrt(1 - phi^2) eps_t: unit variance, correlation phi^|t|, so the
/// variance of the mean of n samples is (1/n) (1 + phi)/(1 - phi) (for n >> 1/(1 - phi)).
std::vector<double> ar1(std::size_t n, double phi, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> x(n);
  double v = g(rng);
  for (auto& a : x) {
    v = phi * v + std::sqrt(1 - phi * phi) * g(rng);
    a = v;
  }
  return x;
}

double exact_error(std::size_t n, double phi) { return std::sqrt((1 + phi) / (1 - phi) / n); }

}  // namespace

TEST(Blocking, FindsTheErrorOfACorrelatedMean) {
  std::mt19937_64 rng(3);
  for (const double phi : {0.0, 0.9, 0.98}) {
    const std::size_t n = 1 << 16;
    const BlockingResult r = blocking_average(ar1(n, phi, rng));
    EXPECT_TRUE(r.converged) << phi;
    EXPECT_NEAR(r.stderr_ / exact_error(n, phi), 1.0, 0.25) << phi << " blocks of " << r.block_length;
  }
  // Coverage: the 1.96-sigma interval holds the true mean 0 in about 95 % of 300 series.
  int inside = 0;
  for (int k = 0; k < 300; ++k) {
    const BlockingResult r = blocking_average(ar1(1 << 13, 0.9, rng));
    inside += std::abs(r.mean) < 1.96 * r.stderr_;
  }
  EXPECT_GE(inside, 270);
  EXPECT_LE(inside, 298);
}

TEST(Blocking, FixedBlocksUnderestimateAndAShortSeriesIsFlagged) {
  // 1024 samples with correlation time ~50: 16 fixed blocks of 64 are too short (an error well
  // below the true one); blocking cannot find long enough blocks either, and says so.
  std::mt19937_64 rng(5);
  const double phi = 0.98;
  double fixed = 0, blocked = 0, true_error = exact_error(1024, phi);
  int flagged = 0;
  for (int k = 0; k < 50; ++k) {
    const std::vector<double> x = ar1(1024, phi, rng);
    fixed += block_average(x).stderr_ / 50;
    const BlockingResult b = blocking_average(x);
    blocked += b.stderr_ / 50;
    flagged += !b.converged;
  }
  EXPECT_LT(fixed, 0.75 * true_error);
  EXPECT_GT(blocked, fixed);
  EXPECT_GE(flagged, 45);  // noise lets a few series look converged
}

TEST(Blocking, StationarityCheckFlagsADrift) {
  std::mt19937_64 rng(9);
  study::Series s;
  const std::vector<double> x = ar1(4096, 0.5, rng);
  for (std::size_t i = 0; i < x.size(); ++i) {
    s.t.push_back(0.5 * i);
    s.value.push_back(1.0 + 0.05 * x[i]);
  }
  const study::Stationarity flat = study::stationarity(s);
  EXPECT_TRUE(flat.stationary()) << flat.drift << " +- " << flat.error;
  for (std::size_t i = 0; i < x.size(); ++i) s.value[i] += 0.05 * std::exp(-0.002 * i);  // a decay
  const study::Stationarity decaying = study::stationarity(s);
  EXPECT_FALSE(decaying.stationary()) << decaying.drift << " +- " << decaying.error;
  EXPECT_LT(decaying.drift, 0.0);
}
