#include "core/edmd/stress_deposit.hpp"

#include "kernels/pair_collision.hpp"

namespace shaker::edmd {

void deposit_pair_stress(const Sphere& a, const Sphere& b, double vx0, double vy0,
                         const CollisionRules& r, CollisionalStressBins& bins) {
  double dx = a.x - b.x, dy = a.y - b.y;
  if (!r.slit) dx = kernels::minimum_image(dx, r.Lx);
  dy = kernels::minimum_image(dy, r.Ly);
  bins.add_segment(b.x, dx, r.mass * (a.vx - vx0) * dx, r.mass * (a.vy - vy0) * dy);
}

void deposit_wall_stress(const Sphere& s, double vx0, const CollisionRules& r,
                         CollisionalStressBins& bins) {
  const double dp = r.mass * (s.vx - vx0);
  if (dp == 0.0) return;
  const double x_wall = dp > 0.0 ? 0.0 : r.Lx;
  const double rx = s.x - x_wall;
  bins.add_segment(x_wall, rx, dp * rx, 0.0);
}

void collide_wall_depositing(Sphere& s, Plan& p, double t, const CollisionRules& r, Tally& tally,
                             CollisionalStressBins& bins) {
  const double vx0 = s.vx;
  collide_wall_at_contact(s, p, t, r, tally);
  deposit_wall_stress(s, vx0, r, bins);
}

}  // namespace shaker::edmd
