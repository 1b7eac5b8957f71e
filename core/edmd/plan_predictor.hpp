#pragma once
/// \file
/// What a sphere's plan is re-predicted from after each kind of event, shared by the serial
/// engine and the parallel engine's domains. Both must predict bit-identical plans, so both
/// run this one sequence of rules (plan_rules.hpp, pair_scan.hpp). Scheduling the result stays
/// with the engine, because each engine has its own calendars.

#include <cstdint>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/pair_scan.hpp"
#include "core/edmd/plan_rules.hpp"
#include "core/edmd/sphere.hpp"
#include "kernels/plate_contact.hpp"

namespace shaker::edmd {

/// An engine's sphere records, cell grid and constants, as the prediction rules read them.
/// Built by the engine for each event (the drive changes at a quench and a clock rebase).
struct PlanPredictor {
  Sphere* spheres;
  Plan* plans;
  const CellGrid& grid;
  PairScanGeometry pairs;   ///< also the geometry (slit) and gravity of the other rules
  double wall_lo, wall_hi;  ///< side walls (slit)
  kernels::PlateGap gap;
  kernels::PlateDrive drive;
  const BodySet* bodies;    ///< immersed bodies; null when the scene has none

  /// Sphere i's pair predictions from scratch (3 x 3 block).
  void predict_pairs(std::uint32_t i, double t) const {
    edmd::predict_pairs(spheres, grid, pairs, i, plans[i], t);
  }
  /// After any change of i's velocity: wall and cell exits, pairs, then the plate contact up
  /// to those (plan_rules.hpp, deferred plate prediction).
  void predict_all(std::uint32_t i, double t) const {
    predict_flight(plans[i], spheres[i], grid, pairs.slit, wall_lo, wall_hi, bodies);
    predict_vertical(i, t);
  }
  /// After a change of the vertical velocity alone (a plate contact): pairs and plate; the
  /// exits of the unchanged horizontal flight stay valid.
  void predict_vertical(std::uint32_t i, double t) const {
    predict_pairs(i, t);
    predict_plate(plans[i], spheres[i], t, pairs.g, gap, drive);  // last: up to the others
  }
  /// predict_all(i) and predict_all(j) after their collision, the two pair scans in one walk.
  void predict_after_pair_collision(std::uint32_t i, std::uint32_t j, double t) const {
    predict_flight(plans[i], spheres[i], grid, pairs.slit, wall_lo, wall_hi, bodies);
    predict_flight(plans[j], spheres[j], grid, pairs.slit, wall_lo, wall_hi, bodies);
    predict_pairs_of_two(spheres, grid, pairs, i, plans[i], j, plans[j], t);
    predict_plate(plans[i], spheres[i], t, pairs.g, gap, drive);
    predict_plate(plans[j], spheres[j], t, pairs.g, gap, drive);
  }
  /// After i crossed into a new cell in direction dir (0: -x, 1: +x, 2: -y, 3: +y): its next
  /// cell exit, and the pairs in the row or column of cells that just became adjacent (the
  /// only cells that can hold new partners).
  void predict_after_cell_crossing(std::uint32_t i, double t, std::uint8_t dir) const {
    predict_cell_exit(plans[i], spheres[i], grid, pairs.slit);
    scan_pairs_after_crossing(spheres, grid, pairs, i, plans[i], t, dir);
  }
  /// At a cylinder horizon (immersed_bodies.hpp): the contacts with fixed surfaces from there.
  void predict_surfaces_from(std::uint32_t i, double t) const {
    predict_surfaces(plans[i], spheres[i], t, pairs.slit, wall_lo, wall_hi, bodies);
  }
};

}  // namespace shaker::edmd
