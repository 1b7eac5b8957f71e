#pragma once
/// \file
/// Pair predictions of one sphere against the spheres of a block of neighbouring cells, shared
/// by the serial engine and the parallel engine's domains (one code path, so both predict the
/// bit-identical times).
///
/// Two passes: the cells' rows are copied into a batch of candidates first (a fixed-size
/// copy per cell, CellGrid::Row, so no branch depends on how many spheres a cell holds) and
/// every candidate's record is prefetched; then the predictions are computed. The records are
/// scattered over memory and each prediction needs one; gathering them ahead lets those cache
/// misses overlap instead of coming one after another. Candidates are predicted in cell order
/// and, within a cell, in the cell's member order, so ties resolve the same way everywhere.

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/sphere.hpp"
#include "kernels/pair_collision.hpp"

namespace shaker::edmd {

struct PairScanGeometry {
  double Lx, Ly;  ///< box (periodic images in y always, in x unless slit)
  bool slit;      ///< no images in x: cells beyond the side walls are skipped
  double g;       ///< gravity (both spheres fall alike; used to advance them to t)
  double sigma2;  ///< contact distance squared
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

/// Position and velocity of a sphere (flight a at t) relative to sphere sj, whose image sits
/// at (sx, sy), both at t.
struct RelativeFlight {
  double dx, dy, dz, ux, uy, uz;
};
inline RelativeFlight relative_flight(const FlightAt& a, const Sphere& sj, double t, double sx,
                                      double sy, double g) {
  const double dtj = t - sj.t;
  return {a.x - (sj.x + sj.vx * dtj + sx),
          a.y - (sj.y + sj.vy * dtj + sy),
          a.z - (sj.z + (sj.vz - 0.5 * g * dtj) * dtj),
          a.vx - sj.vx,
          a.vy - sj.vy,
          a.vz - (sj.vz - g * dtj)};
}

/// Collision time of a sphere (flight a at t) with sphere sj whose image sits at (sx, sy).
inline double pair_time(const FlightAt& a, const Sphere& sj, double t, double sx, double sy,
                        const PairScanGeometry& geo) {
  const RelativeFlight r = relative_flight(a, sj, t, sx, sy, geo.g);
  return t + kernels::predict_pair_collision(r.dx, r.dy, r.dz, r.ux, r.uy, r.uz, geo.sigma2);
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

/// A batch of pair candidates: sphere indices with the index of their cell's image shift.
/// A cell's members are appended with one 16-byte copy of its row (CellGrid::Row: three
/// member slots and the count), so the buffer has room for four slots beyond the capacity.
struct CandidateBatch {
  static constexpr int capacity = 64;
  static constexpr int row_slots = 4;
  static_assert(sizeof(CellGrid::Row) == row_slots * sizeof(std::uint32_t));
  std::uint32_t sphere[capacity + row_slots];
  std::uint8_t image[capacity + row_slots];
  int n = 0;

  /// Appends the members of `cell` except `self` (if it is one), seen through image `img`,
  /// prefetching their records if Prefetch (a cell already copied into another batch is
  /// not prefetched again). `flush` empties the batch when it is full; the members keep
  /// their cell order.
  template <bool Prefetch, class Flush>
  [[gnu::always_inline]] void add_cell(const Sphere* spheres, const CellGrid& grid,
                                       std::uint32_t cell, std::uint8_t img, std::uint32_t self,
                                       bool holds_self, Flush&& flush) {
    CellGrid::Row r;
    std::memcpy(&r, &grid.row(cell), sizeof r);
    const int count = static_cast<int>(r.count);
    if (count > CellGrid::inline_slots) [[unlikely]] {  // a crowded cell: member by member
      grid.for_each(cell, [&](std::uint32_t j) {
        if (holds_self && j == self) return;
        if (n == capacity) flush();
        if constexpr (Prefetch) __builtin_prefetch(spheres + j);
        sphere[n] = j;
        image[n++] = img;
      });
      return;
    }
    if (n > capacity - row_slots) flush();
    const int m = n;
    // The whole row in one store: the members, then the count in a slot past them (ignored),
    // and the image index four times. Slots beyond the count hold former members (valid
    // indices): prefetching them too is cheaper than a branch on the count.
    std::memcpy(sphere + m, &r, sizeof r);
    const std::uint32_t img4 = img * 0x01010101u;
    std::memcpy(image + m, &img4, sizeof img4);
    if constexpr (Prefetch)
      for (int q = 0; q < CellGrid::inline_slots; ++q) __builtin_prefetch(spheres + r.member[q]);
    if (holds_self)  // drop self: the cell's last member takes its place
      sphere[m + static_cast<int>(grid.position(self))] = r.member[count - 1];
    n = m + count - static_cast<int>(holds_self);
  }
};

/// Offsets (ox, oy) of a block's cells from the scanning sphere's cell and whose block each
/// is in: the walk of scan_pairs_of_two over the union of the 3 x 3 blocks of i and of its
/// neighbour j at offset (djx, djy), row by row, the two corners in neither block left out.
struct UnionWalk {
  struct Step {
    std::int8_t ox, oy;
    bool in_i, in_j;
  };
  Step step[16];
  int n = 0;
};
constexpr UnionWalk union_walk(int djx, int djy) {
  UnionWalk w{};
  for (int oy = std::min(-1, djy - 1); oy <= std::max(1, djy + 1); ++oy)
    for (int ox = std::min(-1, djx - 1); ox <= std::max(1, djx + 1); ++ox) {
      const bool in_i = ox >= -1 && ox <= 1 && oy >= -1 && oy <= 1;
      const bool in_j = ox >= djx - 1 && ox <= djx + 1 && oy >= djy - 1 && oy <= djy + 1;
      if (in_i || in_j)
        w.step[w.n++] = {static_cast<std::int8_t>(ox), static_cast<std::int8_t>(oy), in_i, in_j};
    }
  return w;
}
/// The nine walks, indexed by (djy + 1) * 3 + djx + 1.
inline constexpr UnionWalk union_walks[9] = {
    union_walk(-1, -1), union_walk(0, -1), union_walk(1, -1), union_walk(-1, 0), union_walk(0, 0),
    union_walk(1, 0),   union_walk(-1, 1), union_walk(0, 1),  union_walk(1, 1)};

/// The members of a W x H block of cells inside the grid, its first (lowest) cell `first`,
/// appended to out in cell order and, within a cell, in member order. The block's rows are
/// grid rows; along a row, cells lie `step` apart (1: a W x H block; nx: W cells of a column,
/// so that a line of three cells in either direction is one call, with no branch on which).
/// A block that holds the sphere's own cell (at block position Own, row-major; -1: none)
/// leaves `self` out the way CandidateBatch::add_cell does (the cell's last member takes its place). The candidates and
/// their order are those of add_cell over the same cells, so both paths predict bit-identical
/// plans. Returns false if a cell holds more members than its row (the caller then takes the
/// general path; out is left with garbage, written in bounds).
///
/// Why: this is the common case of every scan (no wrap, no wall, no crowded cell, at most 27
/// candidates), and without the general path's per-cell checks (batch full, crowded cell, own
/// cell, image index) a cell costs a 16-byte copy and an add (docs/benchmarks.md).
template <int W, int H, int Own>
[[gnu::always_inline]] inline bool gather_block(const CellGrid& grid, std::uint32_t first,
                                                std::uint32_t step, std::uint32_t self,
                                                std::uint32_t* out, int& n) {
  static_assert(W * H <= 9 && Own < W * H);
  const CellGrid::Row* rows = grid.rows();
  bool crowded = false;
  int m = n;
#pragma GCC unroll 9
  for (int k = 0; k < W * H; ++k) {
    CellGrid::Row r;
    std::memcpy(&r,
                rows + first + static_cast<std::uint32_t>((k / W) * grid.nx()) +
                    static_cast<std::uint32_t>(k % W) * step,
                sizeof r);
    std::memcpy(out + m, &r, sizeof r);  // the members, then the count in a slot past them
    crowded |= r.count > CellGrid::inline_slots;
    const int count = static_cast<int>(std::min<std::uint32_t>(r.count, CellGrid::inline_slots));
    if (k == Own) {  // count >= 1 (self is a member); position clamped only for a crowded cell
      const int pos = static_cast<int>(std::min<std::uint32_t>(grid.position(self), 2));
      out[m + pos] = out[m + count - 1];
      m += count - 1;
    } else {
      m += count;
    }
  }
  n = m;
  return !crowded;
}

/// Merges into p the collisions of flight a (sphere i at t) with the candidates, no image shift.
/// Two passes: every candidate's quadratic, keeping without a branch those that can touch
/// (about half of the neighbours recede, and half of the rest pass by: coin flips that a
/// branch per candidate mispredicts), then the roots of those alone, merged in candidate order
/// (the pairs left out would have merged `never`, which changes nothing): the plan of
/// merge_pair over pair_time to the bit.
inline void predict_block(const Sphere* spheres, const PairScanGeometry& geo, const FlightAt& a,
                          Plan& p, double t, const std::uint32_t* cand, int n) {
  for (int k = 0; k < n; ++k) __builtin_prefetch(spheres + cand[k]);
  constexpr int cap = 9 * CellGrid::inline_slots + 4;
  kernels::PairApproach touch[cap];
  std::uint32_t who[cap];
  int m = 0;
  for (int k = 0; k < n; ++k) {
    const RelativeFlight r = relative_flight(a, spheres[cand[k]], t, 0.0, 0.0, geo.g);
    touch[m] = kernels::pair_approach(r.dx, r.dy, r.dz, r.ux, r.uy, r.uz, geo.sigma2);
    who[m] = cand[k];
    m += kernels::pair_can_touch(touch[m]);
  }
  for (int q = 0; q < m; ++q)
    merge_pair(p, t + kernels::pair_touch_time(touch[q]), who[q], spheres[who[q]].count);
}

/// The general scan of scan_pairs (any block, wraps, walls, crowded cells).
inline void scan_pairs_general(const Sphere* spheres, const CellGrid& grid,
                               const PairScanGeometry& geo, std::uint32_t i, Plan& p, double t,
                               int dx_first, int dx_last, int dy_first, int dy_last);

/// Merges into p (earliest pair prediction and runner-up, with the partners' collision counts)
/// the collisions of sphere i with every sphere of the cells (cx + dx, cy + dy), dx in
/// [dx_first, dx_last], dy in [dy_first, dy_last], around i's cell, predicted at time t.
/// Candidates are gathered first (their records prefetched), then predicted in that order.
/// The 3 x 3 block around the cell inside the grid takes gather_block, the rest the general
/// path (the line a crossing makes adjacent has its own scan, scan_pairs_after_crossing).
inline void scan_pairs(const Sphere* spheres, const CellGrid& grid, const PairScanGeometry& geo,
                       std::uint32_t i, Plan& p, double t, int dx_first, int dx_last, int dy_first,
                       int dy_last) {
  const std::uint32_t own = spheres[i].cell;
  const int cx = grid.cx(own), cy = grid.cy(own);
  const int w = dx_last - dx_first + 1, h = dy_last - dy_first + 1;
  if (cx + dx_first >= 0 && cx + dx_last < grid.nx() && cy + dy_first >= 0 &&
      cy + dy_last < grid.ny()) {
    const auto first =
        static_cast<std::uint32_t>(static_cast<int>(own) + dy_first * grid.nx() + dx_first);
    std::uint32_t cand[9 * CellGrid::inline_slots + 4];
    int n = 0;
    if (w == 3 && h == 3 && dx_first == -1 && dy_first == -1 &&
        gather_block<3, 3, 4>(grid, first, 1, i, cand, n)) {
      predict_block(spheres, geo, flight_at(spheres[i], t, geo.g), p, t, cand, n);
      return;
    }
  }
  scan_pairs_general(spheres, grid, geo, i, p, t, dx_first, dx_last, dy_first, dy_last);
}

inline void scan_pairs_general(const Sphere* spheres, const CellGrid& grid,
                               const PairScanGeometry& geo, std::uint32_t i, Plan& p, double t,
                               int dx_first, int dx_last, int dy_first, int dy_last) {
  CandidateBatch batch;
  double shift_x[9], shift_y[9];
  int ncell = 0;
  const FlightAt a = flight_at(spheres[i], t, geo.g);
  auto predict_candidates = [&]() {
    for (int k = 0; k < batch.n; ++k) {
      const Sphere& sj = spheres[batch.sphere[k]];
      merge_pair(p, pair_time(a, sj, t, shift_x[batch.image[k]], shift_y[batch.image[k]], geo),
                 batch.sphere[k], sj.count);
    }
    batch.n = 0;
  };
  const std::uint32_t own = spheres[i].cell;
  const int cx = grid.cx(own), cy = grid.cy(own);
  if (cx + dx_first >= 0 && cx + dx_last < grid.nx() && cy + dy_first >= 0 &&
      cy + dy_last < grid.ny()) {
    // The block lies inside the grid (the common case): no wrap, no wall, one image shift 0.
    shift_x[0] = shift_y[0] = 0.0;
    for (int oy = dy_first; oy <= dy_last; ++oy) {
      const auto row = static_cast<std::uint32_t>(static_cast<int>(own) + oy * grid.nx());
      for (int ox = dx_first; ox <= dx_last; ++ox) {
        const auto cell = static_cast<std::uint32_t>(static_cast<int>(row) + ox);
        batch.add_cell<true>(spheres, grid, cell, 0, i, cell == own, predict_candidates);
      }
    }
  } else {
    for (int oy = dy_first; oy <= dy_last; ++oy)
      for (int ox = dx_first; ox <= dx_last; ++ox) {
        std::uint32_t cell;
        if (!neighbour_cell(grid, geo, cx, cy, ox, oy, cell, shift_x[ncell], shift_y[ncell]))
          continue;
        batch.add_cell<true>(spheres, grid, cell, static_cast<std::uint8_t>(ncell++), i,
                             cell == own, predict_candidates);
      }
  }
  predict_candidates();
}

/// The full 3 x 3 pair scans of two spheres that just collided (i then j), in one walk over
/// the union of their blocks: a cell in both blocks is read once for both, and its records
/// are loaded once. Each sphere sees its own candidates in the order of its own scan_pairs,
/// with the same image shifts, so the result is bit-identical to scan_pairs(i) followed by
/// scan_pairs(j). Needs nx, ny >= 4 (the union spans up to 4 cells, one periodic wrap);
/// returns false, doing nothing, otherwise.
inline bool scan_pairs_of_two(const Sphere* spheres, const CellGrid& grid,
                              const PairScanGeometry& geo, std::uint32_t i, Plan& pi,
                              std::uint32_t j, Plan& pj, double t) {
  if (grid.nx() < 4 || grid.ny() < 4) return false;
  const std::uint32_t cell_i = spheres[i].cell, cell_j = spheres[j].cell;
  const int cx = grid.cx(cell_i), cy = grid.cy(cell_i);
  {
    // Both 3 x 3 blocks inside the grid (the common case): two plain block scans.
    const int cxj = grid.cx(cell_j), cyj = grid.cy(cell_j);
    const int nx = grid.nx(), ny = grid.ny();
    if (std::min(cx, cxj) >= 1 && std::max(cx, cxj) < nx - 1 && std::min(cy, cyj) >= 1 &&
        std::max(cy, cyj) < ny - 1) {
      std::uint32_t cand_i[9 * CellGrid::inline_slots + 4], cand_j[9 * CellGrid::inline_slots + 4];
      int ni = 0, nj = 0;
      const auto below_left = static_cast<std::uint32_t>(nx + 1);
      if (gather_block<3, 3, 4>(grid, cell_i - below_left, 1, i, cand_i, ni) &&
          gather_block<3, 3, 4>(grid, cell_j - below_left, 1, j, cand_j, nj)) {
        predict_block(spheres, geo, flight_at(spheres[i], t, geo.g), pi, t, cand_i, ni);
        predict_block(spheres, geo, flight_at(spheres[j], t, geo.g), pj, t, cand_j, nj);
        return true;
      }
    }
  }
  // j's cell as an offset from i's, in -1..1 (neighbours; across the periodic seam too).
  int djx = grid.cx(cell_j) - cx, djy = grid.cy(cell_j) - cy;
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

  // One batch per sphere (no per-candidate test of whose it is); a cell of both blocks is
  // copied into both, its records loaded once.
  CandidateBatch for_i, for_j;
  double shift_x[16], shift_y[16];
  int ncell = 0;
  auto predict_candidates = [&]() {
    for (int k = 0; k < for_i.n; ++k) {
      const Sphere& s = spheres[for_i.sphere[k]];
      merge_pair(pi, pair_time(a, s, t, shift_x[for_i.image[k]], shift_y[for_i.image[k]], geo),
                 for_i.sphere[k], s.count);
    }
    for (int k = 0; k < for_j.n; ++k) {
      const Sphere& s = spheres[for_j.sphere[k]];
      // In j's own frame the image shift is sx - jsx (exact: sums of 0 and +-L).
      const std::uint8_t im = for_j.image[k];
      merge_pair(pj, pair_time(b, s, t, shift_x[im] - jsx, shift_y[im] - jsy, geo), for_j.sphere[k],
                 s.count);
    }
    for_i.n = for_j.n = 0;
  };
  const UnionWalk& walk = union_walks[(djy + 1) * 3 + djx + 1];
  const bool interior = cx + std::min(-1, djx - 1) >= 0 && cx + std::max(1, djx + 1) < grid.nx() &&
                        cy + std::min(-1, djy - 1) >= 0 && cy + std::max(1, djy + 1) < grid.ny();
  if (interior) shift_x[0] = shift_y[0] = 0.0;  // no wrap, no wall: one image, shift 0
  for (int k = 0; k < walk.n; ++k) {
    const UnionWalk::Step& step = walk.step[k];
    std::uint32_t cell;
    std::uint8_t img = 0;
    if (interior) {
      cell = static_cast<std::uint32_t>(static_cast<int>(cell_i) + step.oy * grid.nx() + step.ox);
    } else {
      if (!neighbour_cell(grid, geo, cx, cy, step.ox, step.oy, cell, shift_x[ncell],
                          shift_y[ncell]))
        continue;
      img = static_cast<std::uint8_t>(ncell++);
    }
    if (step.in_i) {
      for_i.add_cell<true>(spheres, grid, cell, img, i, cell == cell_i, predict_candidates);
      if (step.in_j)
        for_j.add_cell<false>(spheres, grid, cell, img, j, cell == cell_j, predict_candidates);
    } else {
      for_j.add_cell<true>(spheres, grid, cell, img, j, cell == cell_j, predict_candidates);
    }
  }
  predict_candidates();
  return true;
}

/// After sphere i crossed into a new cell in direction dir (0: -x, 1: +x, 2: -y, 3: +y): its
/// pairs in the row or column of cells that just became adjacent (the only cells that can hold
/// new partners), merged into p. The same candidates in the same order as scan_pairs over that
/// line; the line inside the grid is found from tables, with no branch on the direction (a
/// four-way coin flip at every crossing).
inline void scan_pairs_after_crossing(const Sphere* spheres, const CellGrid& grid,
                                      const PairScanGeometry& geo, std::uint32_t i, Plan& p,
                                      double t, std::uint8_t dir) {
  // The line's first cell (offsets from i's cell) and its last, per direction.
  static constexpr int first_x[4] = {-1, 1, -1, -1}, first_y[4] = {-1, -1, -1, 1};
  static constexpr int last_x[4] = {-1, 1, 1, 1}, last_y[4] = {1, 1, -1, 1};
  const std::uint32_t own = spheres[i].cell;
  const int cx = grid.cx(own), cy = grid.cy(own);
  const int x0 = cx + first_x[dir], y0 = cy + first_y[dir];
  const int x1 = cx + last_x[dir], y1 = cy + last_y[dir];
  if ((x0 >= 0) & (x1 < grid.nx()) & (y0 >= 0) & (y1 < grid.ny())) {
    const auto nx = static_cast<std::uint32_t>(grid.nx());
    const std::uint32_t stride = 1u + (nx - 1u) * (dir < 2);  // a column (an x step) or a row
    std::uint32_t cand[3 * CellGrid::inline_slots + 4];
    int n = 0;
    if (gather_block<3, 1, -1>(grid,
                               static_cast<std::uint32_t>(y0) * nx + static_cast<std::uint32_t>(x0),
                               stride, i, cand, n)) {
      predict_block(spheres, geo, flight_at(spheres[i], t, geo.g), p, t, cand, n);
      return;
    }
  }
  scan_pairs_general(spheres, grid, geo, i, p, t, first_x[dir], last_x[dir], first_y[dir],
                     last_y[dir]);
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
