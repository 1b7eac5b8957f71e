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

  const Sphere& si = spheres[i];
  const double dti = t - si.t;
  const double xi = si.x + si.vx * dti, yi = si.y + si.vy * dti;
  const double zi = si.z + (si.vz - 0.5 * geo.g * dti) * dti;
  const double vzi = si.vz - geo.g * dti;
  const double half_g = 0.5 * geo.g;

  auto predict_candidates = [&]() {
    for (int k = 0; k < nc; ++k) {
      const std::uint32_t j = cand[k];
      const Sphere& sj = spheres[j];
      const double dtj = t - sj.t;
      const double dx = xi - (sj.x + sj.vx * dtj + shift_x[image[k]]);
      const double dy = yi - (sj.y + sj.vy * dtj + shift_y[image[k]]);
      const double dz = zi - (sj.z + (sj.vz - half_g * dtj) * dtj);
      const double uz = vzi - (sj.vz - geo.g * dtj);
      const double s = kernels::predict_pair_collision(dx, dy, dz, si.vx - sj.vx, si.vy - sj.vy,
                                                       uz, geo.sigma2);
      const double tc = t + s;
      if (tc < p.t_pair) {
        p.t_pair2 = p.t_pair;  // the old best is now the runner-up
        p.partner2 = p.partner;
        p.partner2_count = p.partner_count;
        p.t_pair = tc;
        p.partner = j;
        p.partner_count = sj.count;
      } else if (tc < p.t_pair2) {
        p.t_pair2 = tc;
        p.partner2 = j;
        p.partner2_count = sj.count;
      }
    }
    nc = 0;
  };

  const int cx = grid.cx(si.cell), cy = grid.cy(si.cell);
  const int nx = grid.nx(), ny = grid.ny();
  for (int ddy = dy_first; ddy <= dy_last; ++ddy) {
    int jy = cy + ddy;
    double sy = 0.0;  // periodic image: the neighbour cell's spheres sit at y + sy
    if (jy < 0) {
      jy += ny;
      sy = -geo.Ly;
    } else if (jy >= ny) {
      jy -= ny;
      sy = geo.Ly;
    }
    for (int ddx = dx_first; ddx <= dx_last; ++ddx) {
      int jx = cx + ddx;
      double sx = 0.0;
      if (jx < 0 || jx >= nx) {
        if (geo.slit) continue;  // beyond a side wall: nothing there
        sx = jx < 0 ? -geo.Lx : geo.Lx;
        jx = jx < 0 ? jx + nx : jx - nx;
      }
      const auto img = static_cast<std::uint8_t>(ncell);
      shift_x[ncell] = sx;
      shift_y[ncell] = sy;
      ++ncell;
      for (std::int32_t j = grid.head(grid.index(jx, jy)); j != CellGrid::empty; j = grid.next(j)) {
        if (static_cast<std::uint32_t>(j) == i) continue;
        if (nc == capacity) predict_candidates();  // a crowded block: in batches, same order
        __builtin_prefetch(&spheres[j]);
        cand[nc] = static_cast<std::uint32_t>(j);
        image[nc] = img;
        ++nc;
      }
    }
  }
  predict_candidates();
}

}  // namespace shaker::edmd
