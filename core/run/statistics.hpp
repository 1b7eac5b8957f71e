#pragma once
/// \file
/// Mean and standard error of a correlated time series by block averaging (Flyvbjerg &
/// Petersen 1989): the series is cut into `blocks` consecutive blocks whose means are close
/// to independent; the stderr is the standard deviation of the block means over sqrt(blocks).

#include <cmath>
#include <limits>
#include <span>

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

}  // namespace shaker
