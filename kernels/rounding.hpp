#pragma once
/// \file
/// Rounding to the nearest integer without a libm call. Baseline x86-64 (no SSE4.1) has no
/// rounding instruction, so std::nearbyint is a call into glibc, which also saves and restores
/// the floating-point environment; the engines round at every pair collision (minimum image)
/// and every plate-phase reduction.

namespace shaker::kernels {

/// x rounded to the nearest integer, ties to even (the default rounding mode): the value
/// std::nearbyint gives, for |x| < 2^51. Adding and subtracting 1.5 * 2^52 leaves no bits
/// below the units.
inline double round_nearest(double x) {
  constexpr double kShifter = 6755399441055744.0;  // 1.5 * 2^52
  return (x + kShifter) - kShifter;
}

/// The minimum image of a separation d along a periodic length L: d - L round(d / L).
inline double minimum_image(double d, double L) { return d - L * round_nearest(d / L); }

}  // namespace shaker::kernels
