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
  if (v > 0.0) {
    side = 1;
    const double s = (hi - x) / v;
    return s > 0.0 ? s : 0.0;
  }
  if (v < 0.0) {
    side = 0;
    const double s = (lo - x) / v;
    return s > 0.0 ? s : 0.0;
  }
  side = 0;
  return never;
}

/// Reflection off an immovable wall with restitution e: v_n -> -e v_n.
inline double wall_reflect(double v_normal, double e) { return -e * v_normal; }

}  // namespace shaker::kernels
