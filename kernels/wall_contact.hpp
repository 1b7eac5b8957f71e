#pragma once
/// \file
/// Linear-flight events in x and y: side-wall contacts of the slit and cell crossings. Gravity
/// acts along z only, so horizontal motion between events is uniform and these are exact.

#include <cstdint>

#include "kernels/pair_collision.hpp"

namespace shaker::kernels {

/// Time s >= 0 until a coordinate x moving at speed v reaches lo (v < 0) or hi (v > 0);
/// `never` if v == 0. `side` is set to 0 for lo, 1 for hi. Used both for the immovable side
/// walls (lo = sigma/2, hi = Lx - sigma/2) and for the faces of a sphere's cell.
inline double predict_interval_exit(double x, double v, double lo, double hi, std::uint8_t& side) {
  // No branch on the sign of v, a coin flip at every cell crossing: both faces' times are
  // computed, and for x in [lo, hi] (up to roundoff) the face ahead is the one with the larger
  // time (the other's is <= 0), so max picks it exactly. (A select of lo or hi compiles to a
  // branch.) v == 0 gives inf or NaN, replaced below.
  side = v > 0.0 ? 1 : 0;
  const double to_hi = (hi - x) / v, to_lo = (lo - x) / v;
  const double s = to_hi < to_lo ? to_lo : to_hi;
  return v == 0.0 ? never : (s > 0.0 ? s : 0.0);
}

/// Reflection off an immovable wall with restitution e: v_n -> -e v_n.
inline double wall_reflect(double v_normal, double e) { return -e * v_normal; }

}  // namespace shaker::kernels
