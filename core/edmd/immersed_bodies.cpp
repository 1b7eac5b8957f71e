#include "core/edmd/immersed_bodies.hpp"

#include <algorithm>
#include <cmath>

#include "kernels/body_contact.hpp"

namespace shaker::edmd {

namespace {
double minimum_image(double d, double L) { return d - L * std::nearbyint(d / L); }
}  // namespace

BodySet BodySet::of(const Scene& scene) {
  BodySet b;
  const Bodies& src = scene.bodies;
  const double half = 0.5 * src.plate_thickness + 0.5 * scene.diameter;
  b.plates = static_cast<int>(src.plate_x.size());
  b.cylinders = static_cast<int>(src.cylinders.size());
  for (int k = 0; k < b.plates; ++k) {
    b.plate_lo[k] = src.plate_x[k] - half;
    b.plate_hi[k] = src.plate_x[k] + half;
  }
  for (int k = 0; k < b.cylinders; ++k) {
    const ImmersedCylinder& c = src.cylinders[k];
    b.cyl_x[k] = c.x;
    b.cyl_y[k] = c.y;
    const double reach = c.radius + 0.5 * scene.diameter;
    b.cyl_reach2[k] = reach * reach;
  }
  // The scene keeps 4 (R + sigma/2) + 2 sigma <= min(Lx, Ly), so the horizon is >= R + sigma.
  double reach_max = 0;
  for (int k = 0; k < b.cylinders; ++k) reach_max = std::max(reach_max, std::sqrt(b.cyl_reach2[k]));
  b.cylinder_horizon = 0.5 * std::min(scene.Lx, scene.Ly) - reach_max;
  b.e_plate = src.plate_restitution;
  b.e_cylinder = src.cylinder_restitution;
  b.Lx = scene.Lx;
  b.Ly = scene.Ly;
  b.periodic_x = scene.periodic_x();
  return b;
}

void predict_body_contacts(Plan& p, const Sphere& s, double t, const BodySet& bodies) {
  const double period = bodies.periodic_x ? bodies.Lx : 0.0;
  double best = p.t_wall;
  std::uint8_t code = p.wall_side;
  for (int k = 0; k < bodies.plates; ++k) {
    std::uint8_t face = 0;
    const double dt =
        kernels::predict_slab_entry(s.x, s.vx, bodies.plate_lo[k], bodies.plate_hi[k], period, face);
    if (s.t + dt < best) {
      best = s.t + dt;
      code = body_code(k, face);
    }
  }
  const double speed = std::hypot(s.vx, s.vy);
  if (bodies.cylinders > 0 && speed > 0.0) {
    const double ahead = t - s.t;  // the image is chosen from where the sphere is now
    const double horizon = t + bodies.cylinder_horizon / speed;
    bool met = false;
    for (int k = 0; k < bodies.cylinders; ++k) {
      double dx = s.x + s.vx * ahead - bodies.cyl_x[k];
      double dy = s.y + s.vy * ahead - bodies.cyl_y[k];
      if (bodies.periodic_x) dx = minimum_image(dx, bodies.Lx);
      dy = minimum_image(dy, bodies.Ly);
      // Back to the reference time: the flight is solved from (s.x, s.t) like every other
      // prediction, and a contact found is never before now.
      const double dt = kernels::predict_cylinder_contact(dx - s.vx * ahead, dy - s.vy * ahead,
                                                          s.vx, s.vy, bodies.cyl_reach2[k]);
      const double when = std::max(s.t + dt, t);
      if (dt < kernels::never && when <= horizon) {
        met = true;
        if (when < best) {
          best = when;
          code = body_code(bodies.plates + k, 0);
        }
      }
    }
    if (!met && horizon < best) {  // no cylinder within reach: try again from the horizon
      best = horizon;
      code = body_horizon;
    }
  }
  p.t_wall = best;
  p.wall_side = code;
}

void collide_body_at_contact(Sphere& s, Plan& p, double t, const BodySet& bodies,
                             const CollisionRules& r, Tally& tally) {
  const int b = body_of_code(p.wall_side);
  ++tally.body;
  if (b < bodies.plates) {
    const bool minus_face = face_of_code(p.wall_side) == 0;  // hit from -x, moving +x
    if ((minus_face && s.vx > 0.0) || (!minus_face && s.vx < 0.0)) {
      const double e = restitution_with_tc(bodies.e_plate, p.last_collision, t, r, tally);
      tally.body_impulse[b][minus_face ? 0 : 1] += r.mass * (1.0 + e) * std::abs(s.vx);
      s.vx = -e * s.vx;
      ++s.count;
      p.last_collision = t;
    }
    return;
  }
  const int c = b - bodies.plates;
  double dx = s.x - bodies.cyl_x[c], dy = s.y - bodies.cyl_y[c];
  if (bodies.periodic_x) dx = minimum_image(dx, bodies.Lx);
  dy = minimum_image(dy, bodies.Ly);
  if (dx * s.vx + dy * s.vy >= 0.0) return;  // moving away (roundoff): nothing to reflect
  const double e = restitution_with_tc(bodies.e_cylinder, p.last_collision, t, r, tally);
  const kernels::PlanarImpulse dv = kernels::cylinder_reflection(dx, dy, s.vx, s.vy, e);
  s.vx += dv.dvx;
  s.vy += dv.dvy;
  // The cylinder takes the opposite of the sphere's momentum change.
  tally.body_impulse[b][0] -= r.mass * dv.dvx;
  tally.body_impulse[b][1] -= r.mass * dv.dvy;
  ++s.count;
  p.last_collision = t;
}

double body_penetration(double x, double y, const BodySet& bodies) {
  double worst = 0.0;
  for (int k = 0; k < bodies.plates; ++k) {
    const double mid = 0.5 * (bodies.plate_lo[k] + bodies.plate_hi[k]);
    const double half = 0.5 * (bodies.plate_hi[k] - bodies.plate_lo[k]);
    double dx = x - mid;
    if (bodies.periodic_x) dx = minimum_image(dx, bodies.Lx);
    worst = std::max(worst, half - std::abs(dx));
  }
  for (int k = 0; k < bodies.cylinders; ++k) {
    double dx = x - bodies.cyl_x[k], dy = y - bodies.cyl_y[k];
    if (bodies.periodic_x) dx = minimum_image(dx, bodies.Lx);
    dy = minimum_image(dy, bodies.Ly);
    worst = std::max(worst, std::sqrt(bodies.cyl_reach2[k]) - std::hypot(dx, dy));
  }
  return worst;
}

}  // namespace shaker::edmd
