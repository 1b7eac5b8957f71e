#pragma once
/// \file
/// Mean and standard error of a correlated time series by block averaging (Flyvbjerg &
/// Petersen 1989): the series is cut into `blocks` consecutive blocks whose means are close
/// to independent; the stderr is the standard deviation of the block means over sqrt(blocks).
/// block_average uses a fixed number of blocks; blocking_average doubles the block length
/// until the blocks are long against the correlation time.

#include <cmath>
#include <limits>
#include <span>
#include <vector>

namespace shaker {

struct MeanError {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double stderr_ = std::numeric_limits<double>::quiet_NaN();
};

inline MeanError block_average(std::span<const double> v, std::size_t blocks = 16) {
  MeanError r;
  const std::size_t n = v.size();
  if (n == 0) return r;
  double sum = 0.0;
  for (double x : v) sum += x;
  r.mean = sum / n;
  const std::size_t nb = std::min(blocks, n);
  if (nb < 2) return r;
  const std::size_t len = n / nb;  // trailing samples beyond nb*len only enter the mean
  double s2 = 0.0, bm_sum = 0.0;
  for (std::size_t b = 0; b < nb; ++b) {
    double m = 0.0;
    for (std::size_t k = b * len; k < (b + 1) * len; ++k) m += v[k];
    m /= len;
    bm_sum += m;
    s2 += m * m;
  }
  const double bm = bm_sum / nb;
  const double var = std::max(0.0, (s2 / nb - bm * bm) * nb / (nb - 1));
  r.stderr_ = std::sqrt(var / nb);
  return r;
}

/// Flyvbjerg-Petersen blocking: at level k the series is averaged over blocks of B = 2^k
/// samples (a trailing odd sample dropped at each halving), with error
/// e_k = sd(block means)/sqrt(n_k); levels go on while n_k >= min_blocks. The block length is
/// chosen by the criterion of Lee, Needs & Foulkes (Phys. Rev. E 83, 066706 (2011)): the first
/// level with B^3 > 2 n (e_k/e_0)^4, where (e_k/e_0)^2 estimates 2 tau_int (in samples), i.e.
/// blocks long enough against the correlation time for the n samples at hand. If no level
/// qualifies, the coarsest level's error is returned and `converged` is false: the series is
/// too short for its correlation time and the error is a lower bound.
struct BlockingResult {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double stderr_ = std::numeric_limits<double>::quiet_NaN();
  std::size_t block_length = 0;  ///< samples per block at the chosen level
  bool converged = false;
};

inline BlockingResult blocking_average(std::span<const double> v, std::size_t min_blocks = 8) {
  BlockingResult r;
  if (v.empty()) return r;
  std::vector<double> x(v.begin(), v.end());
  const double n0 = static_cast<double>(x.size());
  double sum = 0.0;
  for (double a : x) sum += a;
  r.mean = sum / n0;
  double e0 = 0.0;
  for (std::size_t k = 0; x.size() >= std::max<std::size_t>(min_blocks, 2); ++k) {
    const double n = static_cast<double>(x.size());
    double m = 0.0, s2 = 0.0;
    for (double a : x) m += a / n;
    for (double a : x) s2 += (a - m) * (a - m);
    const double e = std::sqrt(s2 / (n * (n - 1.0)));
    if (k == 0) e0 = e;
    const double b = std::ldexp(1.0, static_cast<int>(k));
    r.stderr_ = e;
    r.block_length = std::size_t{1} << k;
    const double ratio = e0 > 0 ? e / e0 : 1.0;
    if (b * b * b > 2.0 * n0 * ratio * ratio * ratio * ratio) {
      r.converged = true;
      return r;
    }
    const std::size_t half = x.size() / 2;
    for (std::size_t i = 0; i < half; ++i) x[i] = 0.5 * (x[2 * i] + x[2 * i + 1]);
    x.resize(half);
  }
  return r;
}

}  // namespace shaker
