#pragma once
/// \file
/// Pair predictions of one sphere against the spheres of a block of neighbouring cells, shared
/// by the serial engine and the parallel engine's domains (one code path, so both predict the
/// bit-identical times).
///
/// Two passes: the cell lists are walked first and every candidate's record is prefetched,
/// then the predictions are computed. The records of the candidates are scattered over memory
/// and each prediction needs one; walking the (small, cache-resident) lists ahead lets those
/// cache misses overlap instead of coming one after another. Candidates are visited in the
/// same order as a plain walk, so ties resolve identically.

#include <cstdint>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/sphere.hpp"
#include "kernels/pair_collision.hpp"

namespace shaker::edmd {

struct PairScanGeometry {
  double Lx, Ly;   ///< box (periodic images in y always, in x unless slit)
  bool slit;       ///< no images in x: cells beyond the side walls are skipped
  double g;        ///< gravity (both spheres fall alike; used to advance them to t)
  double sigma2;   ///< contact distance squared
};

/// Sphere i's flight evaluated at the scan time t (positions and vertical velocity).
struct FlightAt {
  double x, y, z, vx, vy, vz;
};
inline FlightAt flight_at(const Sphere& s, double t, double g) {
  const double dt = t - s.t;
  return {s.x + s.vx * dt, s.y + s.vy * dt, s.z + (s.vz - 0.5 * g * dt) * dt, s.vx, s.vy,
          s.vz - g * dt};
}

/// Collision time of a sphere (flight a at t) with sphere sj whose image sits at (sx, sy).
inline double pair_time(const FlightAt& a, const Sphere& sj, double t, double sx, double sy,
                        const PairScanGeometry& geo) {
  const double dtj = t - sj.t;
  const double dx = a.x - (sj.x + sj.vx * dtj + sx);
  const double dy = a.y - (sj.y + sj.vy * dtj + sy);
  const double dz = a.z - (sj.z + (sj.vz - 0.5 * geo.g * dtj) * dtj);
  const double uz = a.vz - (sj.vz - geo.g * dtj);
  return t + kernels::predict_pair_collision(dx, dy, dz, a.vx - sj.vx, a.vy - sj.vy, uz,
                                             geo.sigma2);
}

/// Keeps the earliest and the runner-up pair predictions (strict <: the first found wins ties).
inline void merge_pair(Plan& p, double tc, std::uint32_t j, std::uint32_t count) {
  if (tc < p.t_pair) {
    p.t_pair2 = p.t_pair;  // the old best is now the runner-up
    p.partner2 = p.partner;
    p.partner2_count = p.partner_count;
    p.t_pair = tc;
    p.partner = j;
    p.partner_count = count;
  } else if (tc < p.t_pair2) {
    p.t_pair2 = tc;
    p.partner2 = j;
    p.partner2_count = count;
  }
}

/// Cell (jx, jy) = (cx + ox, cy + oy) with its periodic image shift; false beyond a slit wall.
/// Offsets up to +-2 need nx, ny >= 2 (one wrap).
inline bool neighbour_cell(const CellGrid& grid, const PairScanGeometry& geo, int cx, int cy,
                           int ox, int oy, std::uint32_t& cell, double& sx, double& sy) {
  int jx = cx + ox, jy = cy + oy;
  sx = sy = 0.0;  // the neighbour cell's spheres sit at x + sx, y + sy
  if (static_cast<unsigned>(jx) < static_cast<unsigned>(grid.nx()) &&
      static_cast<unsigned>(jy) < static_cast<unsigned>(grid.ny())) {  // the common case
    cell = grid.index(jx, jy);
    return true;
  }
  if (jy < 0) {
    jy += grid.ny();
    sy = -geo.Ly;
  } else if (jy >= grid.ny()) {
    jy -= grid.ny();
    sy = geo.Ly;
  }
  if (jx < 0 || jx >= grid.nx()) {
    if (geo.slit) return false;  // beyond a side wall: nothing there
    sx = jx < 0 ? -geo.Lx : geo.Lx;
    jx = jx < 0 ? jx + grid.nx() : jx - grid.nx();
  }
  cell = grid.index(jx, jy);
  return true;
}

/// Merges into p (earliest pair prediction and runner-up, with the partners' collision counts)
/// the collisions of sphere i with every sphere of the cells (cx + dx, cy + dy), dx in
/// [dx_first, dx_last], dy in [dy_first, dy_last], around i's cell, predicted at time t.
inline void scan_pairs(const Sphere* spheres, const CellGrid& grid, const PairScanGeometry& geo,
                       std::uint32_t i, Plan& p, double t, int dx_first, int dx_last,
                       int dy_first, int dy_last) {
  constexpr int capacity = 64;
  std::uint32_t cand[capacity];
  std::uint8_t image[capacity];  // index into the shifts below
  double shift_x[9], shift_y[9];
  int nc = 0, ncell = 0;
  const FlightAt a = flight_at(spheres[i], t, geo.g);
  auto predict_candidates = [&]() {
    for (int k = 0; k < nc; ++k) {
      const Sphere& sj = spheres[cand[k]];
      merge_pair(p, pair_time(a, sj, t, shift_x[image[k]], shift_y[image[k]], geo), cand[k],
                 sj.count);
    }
    nc = 0;
  };
  const int cx = grid.cx(spheres[i].cell), cy = grid.cy(spheres[i].cell);
  for (int oy = dy_first; oy <= dy_last; ++oy)
    for (int ox = dx_first; ox <= dx_last; ++ox) {
      std::uint32_t cell;
      if (!neighbour_cell(grid, geo, cx, cy, ox, oy, cell, shift_x[ncell], shift_y[ncell])) continue;
      const auto img = static_cast<std::uint8_t>(ncell++);
      for (std::int32_t j = grid.head(cell); j != CellGrid::empty; j = grid.next(j)) {
        if (static_cast<std::uint32_t>(j) == i) continue;
        if (nc == capacity) predict_candidates();  // a crowded block: in batches, same order
        __builtin_prefetch(&spheres[j]);
        cand[nc] = static_cast<std::uint32_t>(j);
        image[nc++] = img;
      }
    }
  predict_candidates();
}

/// The full 3 x 3 pair scans of two spheres that just collided (i then j), in one walk over
/// the union of their blocks: each neighbour record is loaded once for both. Each sphere sees
/// its own candidates in the order of its own scan_pairs, with the same image shifts, so the
/// result is bit-identical to scan_pairs(i) followed by scan_pairs(j). Needs nx, ny >= 4 (the
/// union spans up to 4 cells, one periodic wrap); returns false, doing nothing, otherwise.
inline bool scan_pairs_of_two(const Sphere* spheres, const CellGrid& grid,
                              const PairScanGeometry& geo, std::uint32_t i, Plan& pi,
                              std::uint32_t j, Plan& pj, double t) {
  if (grid.nx() < 4 || grid.ny() < 4) return false;
  const int cx = grid.cx(spheres[i].cell), cy = grid.cy(spheres[i].cell);
  // j's cell as an offset from i's, in -1..1 (neighbours; across the periodic seam too).
  int djx = grid.cx(spheres[j].cell) - cx, djy = grid.cy(spheres[j].cell) - cy;
  if (djx > 1) djx -= grid.nx();
  if (djx < -1) djx += grid.nx();
  if (djy > 1) djy -= grid.ny();
  if (djy < -1) djy += grid.ny();
  if (djx < -1 || djx > 1 || djy < -1 || djy > 1) return false;  // not neighbours (cannot be)
  const FlightAt a = flight_at(spheres[i], t, geo.g);
  const FlightAt b = flight_at(spheres[j], t, geo.g);
  // Shift of j's frame in i's: the image of j's 3 x 3 block that i's walk reaches.
  std::uint32_t unused;
  double jsx, jsy;
  neighbour_cell(grid, geo, cx, cy, djx, djy, unused, jsx, jsy);

  constexpr int capacity = 64;
  std::uint32_t cand[capacity];
  std::uint8_t image[capacity], whom[capacity];  // whom: bit 0 for i, bit 1 for j
  double shift_x[16], shift_y[16];
  int nc = 0, ncell = 0;
  auto predict_candidates = [&]() {
    for (int k = 0; k < nc; ++k) {
      const Sphere& s = spheres[cand[k]];
      const double sx = shift_x[image[k]], sy = shift_y[image[k]];
      if (whom[k] & 1) merge_pair(pi, pair_time(a, s, t, sx, sy, geo), cand[k], s.count);
      // In j's own frame the image shift is sx - jsx (exact: sums of 0 and +-L).
      if (whom[k] & 2) merge_pair(pj, pair_time(b, s, t, sx - jsx, sy - jsy, geo), cand[k], s.count);
    }
    nc = 0;
  };
  for (int oy = std::min(-1, djy - 1); oy <= std::max(1, djy + 1); ++oy)
    for (int ox = std::min(-1, djx - 1); ox <= std::max(1, djx + 1); ++ox) {
      std::uint32_t cell;
      if (!neighbour_cell(grid, geo, cx, cy, ox, oy, cell, shift_x[ncell], shift_y[ncell])) continue;
      const bool for_i = ox >= -1 && ox <= 1 && oy >= -1 && oy <= 1;
      const bool for_j = ox >= djx - 1 && ox <= djx + 1 && oy >= djy - 1 && oy <= djy + 1;
      const auto img = static_cast<std::uint8_t>(ncell++);
      for (std::int32_t k = grid.head(cell); k != CellGrid::empty; k = grid.next(k)) {
        const auto mask = static_cast<std::uint8_t>(
            (for_i && static_cast<std::uint32_t>(k) != i) | ((for_j && static_cast<std::uint32_t>(k) != j) << 1));
        if (!mask) continue;
        if (nc == capacity) predict_candidates();
        __builtin_prefetch(&spheres[k]);
        cand[nc] = static_cast<std::uint32_t>(k);
        image[nc] = img;
        whom[nc++] = mask;
      }
    }
  predict_candidates();
  return true;
}

/// Sphere i's full pair prediction (3 x 3 block): earliest and runner-up, from scratch.
inline void predict_pairs(const Sphere* spheres, const CellGrid& grid, const PairScanGeometry& geo,
                          std::uint32_t i, Plan& p, double t) {
  p.t_pair = p.t_pair2 = kernels::never;
  scan_pairs(spheres, grid, geo, i, p, t, -1, 1, -1, 1);
  p.second_known = true;
}

/// The full pair predictions of two spheres that just collided: one walk where the grid allows
/// it, else two scans (the same result either way).
inline void predict_pairs_of_two(const Sphere* spheres, const CellGrid& grid,
                                 const PairScanGeometry& geo, std::uint32_t i, Plan& pi,
                                 std::uint32_t j, Plan& pj, double t) {
  pi.t_pair = pi.t_pair2 = pj.t_pair = pj.t_pair2 = kernels::never;
  if (scan_pairs_of_two(spheres, grid, geo, i, pi, j, pj, t)) {
    pi.second_known = pj.second_known = true;
  } else {
    predict_pairs(spheres, grid, geo, i, pi, t);
    predict_pairs(spheres, grid, geo, j, pj, t);
  }
}

}  // namespace shaker::edmd
