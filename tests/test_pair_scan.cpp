// The engine's pair scan (core/edmd/pair_scan.hpp) against an obviously-correct reference:
// every other sphere, minimum-image displacement, kept if its cell is in the 3 x 3 block around
// the sphere's cell. And the joint scan of two spheres that just collided must give exactly the
// plans of two separate scans (the engines rely on it for their identical event sequences).
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/pair_scan.hpp"

using namespace shaker::edmd;

namespace {

constexpr double inf = std::numeric_limits<double>::infinity();

struct Box {
  double Lx, Ly;
  bool slit;
  std::vector<Sphere> spheres;
  CellGrid grid;
};

/// Random spheres (`density` per sigma^2, positions in the box, z in the gap), each with its
/// own reference time before t = 1, so the scan must advance both partners. At density 8 the
/// cells hold 8 spheres on average: their rows overflow and the candidate batches fill.
Box random_box(double Lx, double Ly, bool slit, std::uint64_t seed, double density = 0.5) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Box b{Lx, Ly, slit, {}, {}};
  const auto n = static_cast<std::size_t>(density * Lx * Ly);
  b.grid = CellGrid(Lx, Ly, 1.0, !slit, n);
  for (std::size_t i = 0; i < n; ++i) {
    Sphere s{};
    s.x = (slit ? 0.5 + (Lx - 1.0) * u(rng) : Lx * u(rng));
    s.y = Ly * u(rng);
    s.z = -0.5 + u(rng);
    s.vx = 8.0 * (u(rng) - 0.5);
    s.vy = 8.0 * (u(rng) - 0.5);
    s.vz = 8.0 * (u(rng) - 0.5);
    s.t = 1.0 - 0.01 * u(rng);
    s.count = static_cast<std::uint32_t>(rng() % 100);
    s.cell = b.grid.locate(s.x, s.y);
    b.spheres.push_back(s);
    b.grid.insert(s.cell, static_cast<std::uint32_t>(i));
  }
  return b;
}

bool in_block(const Box& b, std::uint32_t a, std::uint32_t c) {
  int dx = b.grid.cx(a) - b.grid.cx(c), dy = b.grid.cy(a) - b.grid.cy(c);
  if (!b.slit) dx = std::abs(dx) == b.grid.nx() - 1 ? 1 : dx;  // periodic neighbours (nx >= 3)
  dy = std::abs(dy) == b.grid.ny() - 1 ? 1 : dy;
  return std::abs(dx) <= 1 && std::abs(dy) <= 1;
}

/// Reference: earliest and runner-up collision times of sphere i at time t.
std::pair<double, double> reference_times(const Box& b, std::uint32_t i, double t, double g) {
  double best = inf, second = inf;
  const FlightAt a = flight_at(b.spheres[i], t, g);
  for (std::uint32_t j = 0; j < b.spheres.size(); ++j) {
    if (j == i || !in_block(b, b.spheres[i].cell, b.spheres[j].cell)) continue;
    const FlightAt c = flight_at(b.spheres[j], t, g);
    double dx = a.x - c.x, dy = a.y - c.y;
    if (!b.slit) dx -= b.Lx * std::nearbyint(dx / b.Lx);
    dy -= b.Ly * std::nearbyint(dy / b.Ly);
    const double s = shaker::kernels::predict_pair_collision(dx, dy, a.z - c.z, a.vx - c.vx,
                                                             a.vy - c.vy, a.vz - c.vz, 1.0);
    const double tc = t + s;
    if (tc < best) {
      second = best;
      best = tc;
    } else if (tc < second) {
      second = tc;
    }
  }
  return {best, second};
}

Plan fresh() {
  Plan p{};
  p.t_pair = p.t_pair2 = inf;
  return p;
}

bool same_bits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

}  // namespace

TEST(PairScan, MatchesTheAllPairsReferenceRestrictedToTheBlock) {
  const double g = 1.0;
  for (const double density : {0.5, 8.0})
    for (bool slit : {false, true}) {
      const Box b = random_box(9.0, 7.0, slit, slit ? 11 : 12, density);
      const PairScanGeometry geo{b.Lx, b.Ly, b.slit, g, 1.0};
      int finite = 0;
      for (std::uint32_t i = 0; i < b.spheres.size(); ++i) {
        Plan p = fresh();
        scan_pairs(b.spheres.data(), b.grid, geo, i, p, 1.0, -1, 1, -1, 1);
        const auto [best, second] = reference_times(b, i, 1.0, g);
        // Same times up to the rounding of the displacement (image shift added before or after).
        if (best == inf)
          EXPECT_EQ(p.t_pair, inf) << "sphere " << i;
        else
          EXPECT_NEAR(p.t_pair, best, 1e-12 * (1.0 + best)) << "sphere " << i;
        if (second == inf)
          EXPECT_EQ(p.t_pair2, inf) << "sphere " << i;
        else
          EXPECT_NEAR(p.t_pair2, second, 1e-12 * (1.0 + second)) << "sphere " << i;
        if (p.t_pair < inf) {
          ++finite;
          EXPECT_EQ(p.partner_count, b.spheres[p.partner].count);
        }
      }
      EXPECT_GT(finite, 5);
    }
}

TEST(PairScan, JointScanOfTwoEqualsTwoSeparateScansBitForBit) {
  const double g = 1.0;
  int checked = 0, seams = 0;
  for (bool slit : {false, true}) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      // The last seed crowds the cells (overflowing rows, batches flushed mid-scan).
      const Box b = random_box(10.0, 8.0, slit, 100 * seed + slit, seed == 4 ? 8.0 : 0.5);
      const PairScanGeometry geo{b.Lx, b.Ly, b.slit, g, 1.0};
      for (std::uint32_t i = 0; i < b.spheres.size(); ++i)
        for (std::uint32_t j = 0; j < b.spheres.size(); ++j) {
          if (i == j || !in_block(b, b.spheres[i].cell, b.spheres[j].cell)) continue;
          Plan a1 = fresh(), a2 = fresh(), b1 = fresh(), b2 = fresh();
          scan_pairs(b.spheres.data(), b.grid, geo, i, a1, 1.0, -1, 1, -1, 1);
          scan_pairs(b.spheres.data(), b.grid, geo, j, b1, 1.0, -1, 1, -1, 1);
          ASSERT_TRUE(scan_pairs_of_two(b.spheres.data(), b.grid, geo, i, a2, j, b2, 1.0));
          for (const auto& [x, y] : {std::pair{&a1, &a2}, std::pair{&b1, &b2}}) {
            ASSERT_TRUE(same_bits(x->t_pair, y->t_pair)) << i << " " << j;
            ASSERT_TRUE(same_bits(x->t_pair2, y->t_pair2)) << i << " " << j;
            ASSERT_EQ(x->partner, y->partner);
            ASSERT_EQ(x->partner_count, y->partner_count);
            if (x->t_pair2 < inf) {
              ASSERT_EQ(x->partner2, y->partner2);
              ASSERT_EQ(x->partner2_count, y->partner2_count);
            }
          }
          ++checked;
          const int dx = std::abs(b.grid.cx(b.spheres[i].cell) - b.grid.cx(b.spheres[j].cell));
          const int dy = std::abs(b.grid.cy(b.spheres[i].cell) - b.grid.cy(b.spheres[j].cell));
          seams += dx > 1 || dy > 1;  // neighbours across a periodic seam
        }
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(seams, 50);
}

TEST(PairScan, JointScanDeclinesGridsTooSmallForItsWalk) {
  const Box b = random_box(3.5, 8.0, false, 5);  // nx = 3
  const PairScanGeometry geo{b.Lx, b.Ly, b.slit, 1.0, 1.0};
  Plan a = fresh(), c = fresh();
  EXPECT_FALSE(scan_pairs_of_two(b.spheres.data(), b.grid, geo, 0, a, 1, c, 1.0));
  EXPECT_EQ(a.t_pair, inf);
}

TEST(PairScan, BlockGatherEqualsTheGeneralScanBitForBit) {
  // scan_pairs takes gather_block for a 3 x 3 block inside the grid without crowded cells; the
  // general path (wraps, walls, overflowing rows) must give the same plans bit for bit, since
  // the serial and parallel engines may take different paths for the same sphere. (The lines
  // a crossing makes adjacent: CrossingScanEqualsTheGeneralLineScanBitForBit.)
  const int blocks[1][4] = {{-1, 1, -1, 1}};
  int gathered = 0, general = 0;
  for (const double density : {0.5, 1.0, 2.0})
    for (bool slit : {false, true}) {
      const Box b = random_box(16.0, 14.0, slit, slit ? 21 : 22, density);
      const PairScanGeometry geo{b.Lx, b.Ly, b.slit, 1.0, 1.0};
      for (std::uint32_t i = 0; i < b.spheres.size(); ++i)
        for (const auto& blk : blocks) {
          Plan fast = fresh(), ref = fresh();
          scan_pairs(b.spheres.data(), b.grid, geo, i, fast, 1.0, blk[0], blk[1], blk[2], blk[3]);
          scan_pairs_general(b.spheres.data(), b.grid, geo, i, ref, 1.0, blk[0], blk[1], blk[2],
                             blk[3]);
          ASSERT_TRUE(same_bits(fast.t_pair, ref.t_pair)) << i;
          ASSERT_TRUE(same_bits(fast.t_pair2, ref.t_pair2)) << i;
          ASSERT_EQ(fast.partner, ref.partner) << i;
          ASSERT_EQ(fast.partner_count, ref.partner_count) << i;
          ASSERT_EQ(fast.partner2, ref.partner2) << i;
          ASSERT_EQ(fast.partner2_count, ref.partner2_count) << i;
          // Which path scan_pairs took: inside the grid and no row overflowing.
          const int cx = b.grid.cx(b.spheres[i].cell), cy = b.grid.cy(b.spheres[i].cell);
          bool inside = cx + blk[0] >= 0 && cx + blk[1] < b.grid.nx() && cy + blk[2] >= 0 &&
                        cy + blk[3] < b.grid.ny();
          for (int oy = blk[2]; inside && oy <= blk[3]; ++oy)
            for (int ox = blk[0]; ox <= blk[1]; ++ox)
              inside = inside && b.grid.count(b.grid.index(cx + ox, cy + oy)) <= 3;
          (inside ? gathered : general) += 1;
        }
    }
  EXPECT_GT(gathered, 300);
  EXPECT_GT(general, 500);
}

TEST(PairScan, CrossingScanEqualsTheGeneralLineScanBitForBit) {
  // After a crossing in direction dir the engines scan the row or column of cells that became
  // adjacent with scan_pairs_after_crossing (tables, a strided gather inside the grid); it
  // must give the plans of the general scan over that line bit for bit, inside the grid, at
  // its edges (wraps, slit walls) and with crowded rows.
  const int lines[4][4] = {{-1, -1, -1, 1}, {1, 1, -1, 1}, {-1, 1, -1, -1}, {-1, 1, 1, 1}};
  int merged = 0;
  for (const double density : {0.5, 2.0})
    for (bool slit : {false, true}) {
      const Box b = random_box(12.0, 10.0, slit, slit ? 31 : 32, density);
      const PairScanGeometry geo{b.Lx, b.Ly, b.slit, 1.0, 1.0};
      for (std::uint32_t i = 0; i < b.spheres.size(); ++i)
        for (std::uint8_t dir = 0; dir < 4; ++dir) {
          Plan fast = fresh(), ref = fresh();
          scan_pairs_after_crossing(b.spheres.data(), b.grid, geo, i, fast, 1.0, dir);
          const int* l = lines[dir];
          scan_pairs_general(b.spheres.data(), b.grid, geo, i, ref, 1.0, l[0], l[1], l[2], l[3]);
          ASSERT_TRUE(same_bits(fast.t_pair, ref.t_pair)) << i << " " << int(dir);
          ASSERT_TRUE(same_bits(fast.t_pair2, ref.t_pair2)) << i << " " << int(dir);
          ASSERT_EQ(fast.partner, ref.partner) << i;
          ASSERT_EQ(fast.partner_count, ref.partner_count) << i;
          ASSERT_EQ(fast.partner2, ref.partner2) << i;
          ASSERT_EQ(fast.partner2_count, ref.partner2_count) << i;
          merged += fast.t_pair < inf;
        }
    }
  EXPECT_GT(merged, 1000);  // the lines held partners: the comparison was not of empty plans
}
