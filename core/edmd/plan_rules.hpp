#pragma once
/// \file
/// The rules that turn a sphere's predictions into its one pending event, shared by the serial
/// engine (edmd_engine.cpp) and the domains of the parallel engine (pedmd/domain.cpp), which
/// must execute the bit-identical event sequence.
///
/// Deferred plate prediction. After every collision a sphere's plate contact is re-predicted
/// (an iterative root search, kernels/plate_contact.hpp), yet at A3 most of these predictions
/// are thrown away by the sphere's next collision. So the search runs only up to the sphere's
/// earliest other prediction (the horizon): a contact before it is found exactly; otherwise the
/// plan records "no plate contact before t_plate" (plate_side = none, t_plate = horizon) and the
/// search resumes from there if that point ever becomes the sphere's earliest candidate (its
/// pair prediction went stale, or a cell crossing moved t_cell later). A contact before the
/// first horizon is the full search's bit for bit, one after a resumption the same contact to
/// the contact tolerance (tests/test_plate_contact.cpp, Horizon); only searches whose result
/// would have been discarded are skipped.

#include <algorithm>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/immersed_bodies.hpp"
#include "core/edmd/sphere.hpp"
#include "kernels/plate_contact.hpp"
#include "kernels/wall_contact.hpp"

namespace shaker::edmd {

/// The sphere's next crossing of a face of its cell (t_cell, cell_dir). A slit's outermost
/// columns end at the walls, not at a face.
inline void predict_cell_exit(Plan& p, const Sphere& s, const CellGrid& grid, bool slit) {
  constexpr double inf = kernels::detail::kInf;
  const int cx = grid.cx(s.cell), cy = grid.cy(s.cell);
  const double xlo = (slit && cx == 0) ? -inf : cx * grid.wx();
  const double xhi = (slit && cx == grid.nx() - 1) ? inf : (cx + 1) * grid.wx();
  const double ylo = cy * grid.wy(), yhi = (cy + 1) * grid.wy();
  std::uint8_t side_x = 0, side_y = 0;
  const double tx = kernels::predict_interval_exit(s.x, s.vx, xlo, xhi, side_x);
  const double ty = kernels::predict_interval_exit(s.y, s.vy, ylo, yhi, side_y);
  // No branch on which face comes first (a coin flip): the time by min, the direction by a
  // mask (x wins a tie). GCC compiles a plain select of either to a branch here.
  const auto x_first = static_cast<std::uint8_t>(-static_cast<int>(tx <= ty));
  const auto dir_y = static_cast<std::uint8_t>(2 + side_y);
  p.t_cell = s.t + std::min(tx, ty);
  p.cell_dir = static_cast<std::uint8_t>(dir_y ^ ((side_x ^ dir_y) & x_first));
}

/// The sphere's earliest contact with a fixed surface at or after local time t: the side
/// walls (slit only; at x = wall_lo and wall_hi) and the immersed bodies (scenes with bodies
/// only: `bodies` is null elsewhere; immersed_bodies.hpp).
inline void predict_surfaces(Plan& p, const Sphere& s, double t, bool slit, double wall_lo,
                             double wall_hi, const BodySet* bodies) {
  p.t_wall = kernels::detail::kInf;
  if (slit) {
    std::uint8_t side = 0;
    p.t_wall = s.t + kernels::predict_interval_exit(s.x, s.vx, wall_lo, wall_hi, side);
    p.wall_side = side;
  }
  if (bodies) [[unlikely]] predict_body_contacts(p, s, t, *bodies);
}

/// The linear exits of the sphere's own flight (the sphere advanced to now): its contact with
/// a fixed surface and its next cell crossing.
inline void predict_flight(Plan& p, const Sphere& s, const CellGrid& grid, bool slit,
                           double wall_lo, double wall_hi, const BodySet* bodies) {
  predict_surfaces(p, s, s.t, slit, wall_lo, wall_hi, bodies);
  predict_cell_exit(p, s, grid, slit);
}

/// Plate contact of sphere s from t_from, searched up to the plan's earliest other prediction
/// (pair, wall and cell predictions must be current).
inline void predict_plate(Plan& p, const Sphere& s, double t_from, double g,
                          const kernels::PlateGap& gap, const kernels::PlateDrive& drive) {
  const double horizon = std::min(std::min(p.t_pair, p.t_wall), p.t_cell);
  const kernels::PlateContact pc =
      kernels::predict_plate_contact_before(s.t, s.z, s.vz, g, t_from, horizon, gap, drive);
  p.t_plate = pc.time;
  p.plate_side = static_cast<std::uint8_t>(pc.side);
}

/// The pair prediction of plan p went stale: its partner has collided since. Every other pair
/// of the sphere is either one whose partner is unchanged since the last full scan (then it
/// was merged into p, and the runner-up t_pair2 is the earliest of them if second_known) or
/// one whose partner changed since and re-predicted that pair itself. So, without a new scan:
///  - a still-valid runner-up is the next pair event (what lies beyond it is unknown until
///    the next full scan: second_known = false);
///  - no runner-up at all (t_pair2 = inf with second_known) means no pair event is left;
///    the rescan would only find pairs that their partners already predicted.
/// Returns false if neither applies (the runner-up is unknown or stale): re-predict the pairs.
/// Callers that may not see the runner-up's partner (a domain's halo) check that first.
inline bool resolve_stale_pair(Plan& p, const Sphere* spheres) {
  constexpr double inf = kernels::detail::kInf;
  if (!p.second_known) return false;
  if (!(p.t_pair2 < inf)) {
    p.t_pair = inf;  // nothing left to promote, and nothing was left out
    return true;
  }
  if (spheres[p.partner2].count != p.partner2_count) return false;
  p.t_pair = p.t_pair2;
  p.partner = p.partner2;
  p.partner_count = p.partner2_count;
  p.t_pair2 = inf;
  p.second_known = false;
  return true;
}

/// Chooses the sphere's next event (sets p.next) and returns its time. A deferred plate search
/// that has become the earliest candidate is resumed first. Ties go to pair, plate, wall, cell
/// in that order; a plate bound without a contact is never the event.
inline double next_event(Plan& p, const Sphere& s, double g, const kernels::PlateGap& gap,
                         const kernels::PlateDrive& drive) {
  constexpr auto none = static_cast<std::uint8_t>(kernels::PlateSide::none);
  const double t_other = std::min(std::min(p.t_pair, p.t_wall), p.t_cell);
  if (p.plate_side == none && p.t_plate < t_other)
    predict_plate(p, s, p.t_plate, g, gap, drive);  // no contact before t_plate: go on from there
  // A bound without a contact is no event (it lies at or after t_other anyway).
  const double t_plate = p.plate_side == none ? kernels::detail::kInf : p.t_plate;
  double t = p.t_pair;
  p.next = EventKind::pair;
  if (t_plate < t) {
    t = t_plate;
    p.next = EventKind::plate;
  }
  if (p.t_wall < t) {
    t = p.t_wall;
    p.next = EventKind::wall;
  }
  if (p.t_cell < t) {
    t = p.t_cell;
    p.next = EventKind::cell;
  }
  if (t == kernels::detail::kInf) p.next = EventKind::none;
  return t;
}

}  // namespace shaker::edmd
