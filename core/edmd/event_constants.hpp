#pragma once
/// \file
/// What both event-driven engines (the serial engine and the parallel engine's domains) derive
/// from the scene, once, for their event rules: the plate drive on the engine's local clock,
/// the centres' band between the plates, the side walls, gravity, the collision rules. One
/// definition, so the two engines cannot drift apart (they must execute the bit-identical
/// event sequence), and the prediction rules over an engine's records built from it.

#include <cmath>
#include <memory>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/collision_rules.hpp"
#include "core/edmd/immersed_bodies.hpp"
#include "core/edmd/plan_predictor.hpp"
#include "core/edmd/sphere.hpp"
#include "core/scene/scene.hpp"
#include "kernels/plate_contact.hpp"

namespace shaker::edmd {

struct EventConstants {
  kernels::PlateDrive drive;  ///< phase on the local clock (absolute time minus origin)
  kernels::PlateGap gap;      ///< centre heights allowed between plates at rest
  double sigma, sigma2, g;
  bool slit;
  double wall_lo, wall_hi;    ///< centre positions allowed between the side walls (slit)
  CollisionRules rules;
  /// Immersed bodies, null when the scene has none. Behind a pointer: the constants sit
  /// beside the engine's hot members, and 300 bytes of bodies inline among them cost scenes
  /// without bodies 3-5 % (measured).
  std::shared_ptr<const BodySet> bodies;

  /// Local clock: absolute time = origin + local; the plate phase absorbs omega * origin.
  static EventConstants of(const Scene& scene, double phase, double origin) {
    EventConstants k;
    k.drive = {scene.driving.amplitude, scene.driving.omega,
               std::remainder(phase + scene.driving.omega * origin, 2.0 * M_PI)};
    k.sigma = scene.diameter;
    k.sigma2 = k.sigma * k.sigma;
    k.g = scene.driving.gravity;
    k.gap = {-0.5 * scene.Lz + 0.5 * k.sigma, 0.5 * scene.Lz - 0.5 * k.sigma};
    k.slit = scene.geometry == Geometry::slit;
    k.wall_lo = 0.5 * k.sigma;
    k.wall_hi = scene.Lx - 0.5 * k.sigma;
    k.rules = CollisionRules::of(scene);
    if (scene.bodies.any()) k.bodies = std::make_shared<const BodySet>(BodySet::of(scene));
    return k;
  }

  /// The shared prediction rules (plan_predictor.hpp) over an engine's records.
  PlanPredictor predictor(Sphere* spheres, Plan* plans, const CellGrid& grid) const {
    return {spheres, plans, grid, {rules.Lx, rules.Ly, slit, g, sigma2}, wall_lo, wall_hi, gap,
            drive, bodies.get()};
  }
};

}  // namespace shaker::edmd
