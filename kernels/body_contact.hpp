#pragma once
/// \file
/// Contacts of a sphere with immersed bodies fixed in the layer (docs/immersed.md): a plate
/// normal to x spanning y and the gap, and a vertical cylinder spanning the gap. Gravity acts
/// along z only and the bodies' surfaces are vertical, so only the horizontal flight matters:
/// uniform motion, hence a linear equation for a plate face and a quadratic for a cylinder.

#include <cmath>
#include <cstdint>

#include "kernels/pair_collision.hpp"

namespace shaker::kernels {

/// Time s >= 0 until a centre at x moving at vx enters the slab [lo, hi] that a plate (of its
/// thickness, widened by sigma/2 on each side) closes to centres, through the face ahead:
/// lo when vx > 0 (face = 0), hi when vx < 0 (face = 1); `never` when vx == 0 or, without
/// periodic images (period <= 0), when the slab lies behind. d, the distance to the face ahead
/// along the motion, is negative only for a centre in the slab: one that roundoff left a
/// little inside the face it moves into touches it now (s = 0); one at (or near) the far face
/// has just left the slab through it, so the face ahead is an image's (d + L), or none. The
/// two cases split at the slab's middle, d = -(hi - lo)/2: a robust margin, hi - lo >= sigma.
/// With a period L, d is wrapped into (-(hi - lo)/2, L - (hi - lo)/2].
inline double predict_slab_entry(double x, double vx, double lo, double hi, double period,
                                 std::uint8_t& face) {
  if (vx == 0.0) return never;
  const double half = 0.5 * (hi - lo);
  face = vx > 0.0 ? 0 : 1;
  double d = vx > 0.0 ? lo - x : x - hi;
  if (period > 0.0) {
    d -= period * (std::ceil((d + half) / period) - 1.0);
  } else if (d <= -half) {
    return never;  // the slab is behind
  }
  return (d > 0.0 ? d : 0.0) / std::abs(vx);
}

/// Time s >= 0 until a centre at (dx, dy) from a cylinder's axis, moving at (vx, vy), comes
/// within `reach` = R + sigma/2 of the axis: the pair-collision quadratic in the plane.
inline double predict_cylinder_contact(double dx, double dy, double vx, double vy, double reach2) {
  return predict_pair_collision(dx, dy, 0.0, vx, vy, 0.0, reach2);
}

/// Reflection off a fixed cylinder with restitution e at the contact point: the velocity's
/// component along the outward normal n = (dx, dy) / |d| becomes -e v_n. Returns the change
/// of v (the sphere's impulse is m dv, the cylinder's -m dv); zero if the sphere moves away.
struct PlanarImpulse {
  double dvx, dvy;
};
inline PlanarImpulse cylinder_reflection(double dx, double dy, double vx, double vy, double e) {
  const double d2 = dx * dx + dy * dy;
  const double vn_d = (dx * vx + dy * vy) / d2;  // v_n / |d|
  if (!(vn_d < 0.0)) return {0.0, 0.0};
  const double f = -(1.0 + e) * vn_d;
  return {f * dx, f * dy};
}

}  // namespace shaker::kernels
