#pragma once
/// \file
/// What an event does to the spheres it involves: free flight to the event, the pair, plate
/// and side-wall collision rules with the TC model, and the step into the next cell. Shared by
/// the serial engine (edmd_engine.cpp) and the domains of the parallel engine (pedmd/domain.cpp),
/// which must execute the bit-identical event sequence; the engines keep only their own
/// bookkeeping (calendars, ownership, the parallel window's undo records).
/// docs/model.md "The model"; docs/physics.md for the collapse rule.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"
#include "kernels/pair_collision.hpp"
#include "kernels/plate_contact.hpp"
#include "kernels/rounding.hpp"
#include "kernels/wall_contact.hpp"

namespace shaker::edmd {

/// The scene's constants that the collision rules read.
struct CollisionRules {
  double Lx, Ly;
  bool slit;    ///< no periodic image in x
  double mass;  ///< of every sphere
  double tc;    ///< TC model: a sphere that collided less than tc ago collides elastically
  double e_pair, e_plate, e_wall;

  static CollisionRules of(const Scene& s) {
    return {s.Lx, s.Ly, s.geometry == Geometry::slit, s.mass, s.collapse.tc,
            s.restitution.pair, s.restitution.plate, s.restitution.wall};
  }
};

/// Moves a sphere along its parabola from its reference time to t (lazy update).
inline void advance_flight(Sphere& s, double t, double g) {
  const double dt = t - s.t;
  s.x += s.vx * dt;
  s.y += s.vy * dt;
  s.z += (s.vz - 0.5 * g * dt) * dt;
  s.vz -= g * dt;
  s.t = t;
}

/// TC model: a sphere still "in contact" (previous collision, at last_collision, less than tc
/// ago) collides elastically, which stops the geometric cascade of inelastic collapse.
inline double restitution_with_tc(double e, double last_collision, double t,
                                  const CollisionRules& r, Tally& tally) {
  if (t - last_collision < r.tc) {
    ++tally.collapse;
    return 1.0;
  }
  return e;
}

/// The pair collision of spheres a and b (plans pa, pb), both advanced to their contact at t:
/// the normal relative velocity is reversed and scaled by e (elastic under the TC model), the
/// collisional virial and contact distance are tallied. Returns false, changing nothing, for a
/// grazing pair already receding at the contact (roundoff): the caller only re-predicts.
inline bool collide_pair_at_contact(Sphere& a, Sphere& b, Plan& pa, Plan& pb, double t,
                                    const CollisionRules& r, Tally& tally) {
  double dx = a.x - b.x, dy = a.y - b.y;
  if (!r.slit) dx = kernels::minimum_image(dx, r.Lx);
  dy = kernels::minimum_image(dy, r.Ly);
  const double dz = a.z - b.z;
  const double ux = a.vx - b.vx, uy = a.vy - b.vy, uz = a.vz - b.vz;
  if (dx * ux + dy * uy + dz * uz >= 0.0) return false;
  // Elastic if either sphere is still "in contact": the later of their previous collisions.
  const double e =
      restitution_with_tc(r.e_pair, std::max(pa.last_collision, pb.last_collision), t, r, tally);
  const kernels::PairImpulse dv = kernels::pair_collision_impulse(dx, dy, dz, ux, uy, uz, e);
  a.vx += dv.dvx;
  a.vy += dv.dvy;
  a.vz += dv.dvz;
  b.vx -= dv.dvx;
  b.vy -= dv.dvy;
  b.vz -= dv.dvz;
  // Collisional virial dp_i . r_ij of the projected motion (docs/model.md, P_int).
  tally.virial += r.mass * (dv.dvx * dx + dv.dvy * dy);
  tally.contact_distance += std::sqrt(dx * dx + dy * dy);  // projected distance at contact, s
  ++tally.pair;
  ++a.count;
  ++b.count;
  pa.last_collision = pb.last_collision = t;
  return true;
}

/// The plate contact of sphere s (advanced to t) on the side its plan predicted: if it moves
/// into that plate, its velocity relative to the plate is reversed and scaled by e.
inline void collide_plate_at_contact(Sphere& s, Plan& p, double t, const kernels::PlateDrive& drive,
                                     const CollisionRules& r, Tally& tally) {
  const double vp = kernels::plate_velocity(drive, t);
  const double u = s.vz - vp;  // velocity relative to the plate
  const bool bottom = p.plate_side == static_cast<std::uint8_t>(kernels::PlateSide::bottom);
  if ((bottom && u < 0.0) || (!bottom && u > 0.0)) {
    const double e = restitution_with_tc(r.e_plate, p.last_collision, t, r, tally);
    s.vz = vp - e * u;
    ++s.count;
    p.last_collision = t;
  }
  ++tally.plate;
}

/// The side-wall contact of sphere s (advanced to t) on the side its plan predicted; the
/// impulse on the wall dp . n_w (n_w the inward normal) is tallied for P_wall.
inline void collide_wall_at_contact(Sphere& s, Plan& p, double t, const CollisionRules& r,
                                    Tally& tally) {
  const bool low = p.wall_side == 0;
  if ((low && s.vx < 0.0) || (!low && s.vx > 0.0)) {
    const double e = restitution_with_tc(r.e_wall, p.last_collision, t, r, tally);
    tally.wall_impulse += r.mass * (1.0 + e) * std::abs(s.vx);
    s.vx = kernels::wall_reflect(s.vx, e);
    ++s.count;
    p.last_collision = t;
  }
  ++tally.wall;
}

/// The cell that sphere s enters through face `dir` of its cell (0: -x, 1: +x, 2: -y, 3: +y).
/// Through a periodic seam its position wraps by one box length, and the caller's count of
/// wraps (image_x or image_y) changes by image_x_step or image_y_step (+-1; 0 elsewhere).
struct CellStep {
  std::uint32_t cell;
  int image_x_step, image_y_step;
};
inline CellStep step_into_next_cell(Sphere& s, const CellGrid& grid, double Lx, double Ly,
                                    std::uint8_t dir) {
  // The step from a table, not a switch: the direction is a four-way coin flip at every
  // crossing. Only a step across the periodic seam (rare) takes a branch.
  static constexpr int step_x[4] = {-1, 1, 0, 0}, step_y[4] = {0, 0, -1, 1};
  int cx = grid.cx(s.cell) + step_x[dir], cy = grid.cy(s.cell) + step_y[dir];
  CellStep step{0, 0, 0};
  // Across the periodic seam: the sphere re-enters on the other side, at coordinate -+ L.
  auto wrap = [](int& c, int n, double& coord, double L, int& image_step) {
    if (static_cast<unsigned>(c) < static_cast<unsigned>(n)) [[likely]] return;
    image_step = c < 0 ? -1 : 1;
    c = c < 0 ? n - 1 : 0;
    coord -= image_step * L;
  };
  wrap(cx, grid.nx(), s.x, Lx, step.image_x_step);
  wrap(cy, grid.ny(), s.y, Ly, step.image_y_step);
  step.cell = grid.index(cx, cy);
  return step;
}

}  // namespace shaker::edmd
