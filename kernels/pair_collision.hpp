#pragma once
/// \file
/// Sphere-sphere collision time and collision rule. Under uniform gravity both spheres fall
/// alike, so their relative motion is a straight line (docs/model.md "The model") and the
/// contact time is the smaller root of |dr + dv s|^2 = sigma^2, a quadratic in s.

#include <cmath>
#include <limits>

namespace shaker::kernels {

inline constexpr double never = std::numeric_limits<double>::infinity();

/// Time s >= 0 until two spheres at relative position (dx,dy,dz) moving with relative velocity
/// (ux,uy,uz) touch (|dr| = sigma), or `never`. Uses the cancellation-free root
/// s = (r^2 - sigma^2) / (-b + sqrt(b^2 - u^2 (r^2 - sigma^2))), b = dr.du < 0 (approaching).
/// A pair already touching or overlapping by roundoff and approaching collides now (s = 0).
inline double predict_pair_collision(double dx, double dy, double dz, double ux, double uy,
                                     double uz, double sigma2) {
  const double b = dx * ux + dy * uy + dz * uz;
  if (b >= 0.0) return never;  // receding or tangential: no future contact
  const double r2 = dx * dx + dy * dy + dz * dz;
  const double c = r2 - sigma2;
  if (c <= 0.0) return 0.0;
  const double u2 = ux * ux + uy * uy + uz * uz;
  const double disc = b * b - u2 * c;
  if (disc < 0.0) return never;  // closest approach beyond sigma
  return c / (-b + std::sqrt(disc));
}

/// predict_pair_collision in two steps, for scans that test many candidates: the quadratic's
/// coefficients and whether the pair can touch at all (no branch: whether a neighbour
/// approaches is a coin flip), then the root, only for pairs that can. The same arithmetic, so
/// the same time to the bit.
struct PairApproach {
  double b, c, disc;  ///< dr.du, r^2 - sigma^2, b^2 - u^2 c
};
inline PairApproach pair_approach(double dx, double dy, double dz, double ux, double uy,
                                  double uz, double sigma2) {
  const double b = dx * ux + dy * uy + dz * uz;
  const double r2 = dx * dx + dy * dy + dz * dz;
  const double c = r2 - sigma2;
  const double u2 = ux * ux + uy * uy + uz * uz;
  return {b, c, b * b - u2 * c};
}
/// False exactly where predict_pair_collision returns `never` (approaching, and a real root;
/// a touching pair, c <= 0, has disc >= b^2 >= 0 in floating point too).
inline bool pair_can_touch(const PairApproach& q) { return (q.b < 0.0) & (q.disc >= 0.0); }
/// predict_pair_collision's time for a pair that can touch.
inline double pair_touch_time(const PairApproach& q) {
  return q.c <= 0.0 ? 0.0 : q.c / (-q.b + std::sqrt(q.disc));
}

/// Velocity change of sphere i (sphere j gets the opposite) in a smooth collision of equal
/// masses with restitution e: the normal relative velocity u_n is replaced by -e u_n, so
/// dv_i = -(1 + e)/2 (u.n) n with n = dr/|dr| (docs/model.md; energy loss (1 - e^2) mu u_n^2 / 2).
struct PairImpulse {
  double dvx, dvy, dvz;
};
inline PairImpulse pair_collision_impulse(double dx, double dy, double dz, double ux, double uy,
                                          double uz, double e) {
  const double r2 = dx * dx + dy * dy + dz * dz;
  const double un_r = (dx * ux + dy * uy + dz * uz) / r2;  // (u.n)/|dr|
  const double f = -0.5 * (1.0 + e) * un_r;
  return {f * dx, f * dy, f * dz};
}

}  // namespace shaker::kernels
