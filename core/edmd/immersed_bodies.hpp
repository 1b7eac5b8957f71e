#pragma once
/// \file
/// The immersed bodies as both event-driven engines' rules read them (docs/immersed.md).
/// A body contact is one sphere's event against a fixed surface, like a side-wall contact,
/// so it rides on the plan's wall slot: t_wall is the earliest of the side walls and the
/// bodies, wall_side says which (0, 1: the side walls; body_code(b, face) for a body). The
/// prediction depends only on the sphere's own horizontal flight, so it stays valid until the
/// sphere's velocity changes. A plate spans y, so the face ahead is found over all of the
/// flight; a cylinder is tried at its periodic image nearest to the sphere, which is the only
/// one it can meet while it flies less than `cylinder_horizon` (min(Lx, Ly)/2 - (R + sigma/2)
/// for the largest R: two images are a box side apart). A flight that meets none by then ends
/// its prediction there: wall_side = body_horizon, no event, and the surfaces are predicted
/// again from that point (the deferred plate search's idea, plan_rules.hpp). In a fluid a
/// sphere collides long before; nothing is checked at cell crossings, which scenes without
/// cylinders would pay for too (even a test there cost them 1-3 %, measured).
///
/// Everything here is out of line: the engines' units gain one test of a null pointer per
/// prediction and per wall event, so scenes without bodies run the code they ran before.

#include <cstdint>

#include "core/edmd/collision_rules.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"

namespace shaker::edmd {

/// The bodies of a scene, flat (copied by value with the event constants).
struct BodySet {
  int plates = 0, cylinders = 0;  ///< body b < plates is a plate, else cylinder b - plates
  double plate_lo[max_immersed_bodies] = {}, plate_hi[max_immersed_bodies] = {};  ///< closed slabs of centres
  double cyl_x[max_immersed_bodies] = {}, cyl_y[max_immersed_bodies] = {};
  double cyl_reach2[max_immersed_bodies] = {};  ///< (R + sigma/2)^2
  double e_plate = 1, e_cylinder = 1;
  double cylinder_horizon = 0;  ///< distance a sphere may fly before its cylinders are re-tried
  double Lx = 0, Ly = 0;
  bool periodic_x = true;
  int count() const { return plates + cylinders; }

  static BodySet of(const Scene& scene);
};

/// wall_side of a contact with face `face` (0: the -x face, 1: the +x face; 0 for a cylinder)
/// of body b; codes 0 and 1 are the side walls.
constexpr std::uint8_t body_code(int b, int face) {
  return static_cast<std::uint8_t>(2 + 2 * b + face);
}
constexpr bool is_body_code(std::uint8_t wall_side) { return wall_side >= 2; }
/// wall_side of a prediction that ends at the cylinder horizon without a contact.
constexpr std::uint8_t body_horizon = 255;
constexpr int body_of_code(std::uint8_t c) { return (c - 2) / 2; }
constexpr int face_of_code(std::uint8_t c) { return (c - 2) % 2; }

/// Merges the earliest body contact of sphere s at or after local time t (its reference time
/// s.t <= t; the horizontal position now is s.x + s.vx (t - s.t)) into p.t_wall / p.wall_side
/// (kept when not later); with cylinders, at most up to the cylinder horizon (body_horizon).
void predict_body_contacts(Plan& p, const Sphere& s, double t, const BodySet& bodies);

/// The contact of sphere s (advanced to its contact time t) with the body its plan predicted:
/// the normal velocity is reversed and scaled by the body's restitution (the TC model as for
/// every collision), and the impulse on the body is tallied (Tally::body_impulse). A sphere
/// found moving away (roundoff) is left unchanged.
void collide_body_at_contact(Sphere& s, Plan& p, double t, const BodySet& bodies,
                             const CollisionRules& r, Tally& tally);

/// Penetration of a centre at (x, y) into any body (sigma), 0 if none: for the validator.
double body_penetration(double x, double y, const BodySet& bodies);

}  // namespace shaker::edmd
