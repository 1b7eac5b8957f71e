// The cell grid's membership (core/edmd/cell_grid.hpp) against a plain reference: one sorted
// set of members per cell. Random inserts, moves and removals, with cells crowded far beyond
// the three members a row holds, so the overflow lists fill and drain again.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <vector>

#include "core/edmd/cell_grid.hpp"

using shaker::edmd::CellGrid;

namespace {

/// Every cell's members equal the reference's; every member's position indexes itself.
void expect_same(const CellGrid& grid, const std::vector<std::set<std::uint32_t>>& ref) {
  for (std::uint32_t c = 0; c < ref.size(); ++c) {
    std::vector<std::uint32_t> members;
    grid.for_each(c, [&](std::uint32_t j) { members.push_back(j); });
    ASSERT_EQ(grid.count(c), ref[c].size()) << "cell " << c;
    for (std::uint32_t p = 0; p < members.size(); ++p) {
      ASSERT_EQ(grid.position(members[p]), p) << "cell " << c;
      const std::uint32_t stored = p < CellGrid::inline_slots
                                       ? grid.row(c).member[p]
                                       : grid.overflow(c)[p - CellGrid::inline_slots];
      ASSERT_EQ(stored, members[p]);
    }
    std::sort(members.begin(), members.end());
    ASSERT_TRUE(std::equal(members.begin(), members.end(), ref[c].begin(), ref[c].end()))
        << "cell " << c;
  }
}

}  // namespace

TEST(CellGrid, MembershipMatchesReferenceThroughCrowdingAndDraining) {
  // 3 x 2 cells and 40 spheres: up to a dozen members per cell, most of them in the overflow.
  CellGrid grid(3.0, 2.0, 1.0, true, 40);
  ASSERT_EQ(grid.nx() * grid.ny(), 6);
  std::vector<std::set<std::uint32_t>> ref(6);
  std::vector<int> cell_of(40, -1);  // -1: not in the grid
  std::mt19937_64 rng(7);
  int max_count = 0;
  for (int step = 0; step < 20000; ++step) {
    const auto i = static_cast<std::uint32_t>(rng() % 40);
    // Skewed towards cell 0 in the first half (crowding), uniform in the second (draining).
    const auto target = static_cast<std::uint32_t>(step < 10000 && rng() % 2 ? 0 : rng() % 6);
    if (cell_of[i] < 0) {
      grid.insert(target, i);
      ref[target].insert(i);
      cell_of[i] = static_cast<int>(target);
    } else if (rng() % 3 == 0) {  // removal
      grid.remove(static_cast<std::uint32_t>(cell_of[i]), i);
      ref[cell_of[i]].erase(i);
      cell_of[i] = -1;
    } else {  // a cell crossing: remove, then insert elsewhere
      grid.remove(static_cast<std::uint32_t>(cell_of[i]), i);
      ref[cell_of[i]].erase(i);
      grid.insert(target, i);
      ref[target].insert(i);
      cell_of[i] = static_cast<int>(target);
    }
    for (const auto& r : ref) max_count = std::max(max_count, static_cast<int>(r.size()));
    expect_same(grid, ref);
    if (HasFatalFailure()) return;
  }
  EXPECT_GE(max_count, 12);  // the overflow was exercised well beyond the row
}

TEST(CellGrid, LocateClampsToTheBox) {
  const CellGrid grid(10.0, 7.5, 1.0, false, 1);
  EXPECT_EQ(grid.nx(), 10);
  EXPECT_EQ(grid.ny(), 7);
  EXPECT_EQ(grid.locate(0.0, 0.0), grid.index(0, 0));
  EXPECT_EQ(grid.locate(10.0, 7.5), grid.index(9, 6));  // the far faces belong to the last cells
  EXPECT_EQ(grid.locate(4.99, 1.08), grid.index(4, 1));
}

TEST(CellGrid, RowAndColumnMatchIntegerDivision) {
  // cx, cy use a multiply and a shift instead of % and /: exact for every 32-bit cell index,
  // checked against the division for grid widths from 1 to a million and for the largest
  // indices (which no real grid reaches, but the bound in the proof covers them).
  std::mt19937_64 rng(11);
  for (const double width : {1.0, 2.0, 3.0, 7.0, 100.0, 400.0, 1023.0, 4096.0, 65537.0, 1e6}) {
    const CellGrid grid(width, 1.0, 1.0, true, 1);
    const auto nx = static_cast<std::uint32_t>(grid.nx());
    ASSERT_EQ(nx, static_cast<std::uint32_t>(width));
    auto check = [&](std::uint32_t cell) {
      ASSERT_EQ(grid.cy(cell), static_cast<int>(cell / nx)) << "nx " << nx << " cell " << cell;
      ASSERT_EQ(grid.cx(cell), static_cast<int>(cell % nx)) << "nx " << nx << " cell " << cell;
    };
    for (std::uint32_t c = 0; c < 200000; ++c) check(c);
    for (std::uint32_t k = 0; k < 4096; ++k) check(0xFFFFFFFFu - k);
    for (int k = 0; k < 200000; ++k) check(static_cast<std::uint32_t>(rng()));
    // Around multiples of nx, where a too-small multiplier would round down.
    for (std::uint32_t q = 1; q < 0xFFFFFFFFu / nx && q < (1u << 20); q = q * 3 + 1)
      for (const std::uint32_t c : {q * nx - 1, q * nx, q * nx + 1}) check(c);
  }
}

// cx and cy of every cell index a 32-bit cell can hold, including those beyond INT_MAX (an
// unset sentinel): the column is cell mod nx, computed without signed overflow (UBSan found
// `int(cell) - cy * nx` overflowing there, issue 18).
TEST(CellGrid, RowAndColumnOfLargeIndicesWithoutOverflow) {
  for (double lx : {3.0, 7.0, 400.0}) {
    CellGrid grid(lx, 5.0, 1.0, true, 1);
    const auto nx = static_cast<std::uint32_t>(grid.nx());
    for (std::uint32_t cell : {0u, 1u, nx - 1, nx, 2147483647u, 2147483648u, 4294967294u, 4294967295u}) {
      EXPECT_EQ(static_cast<std::uint32_t>(grid.cy(cell)), cell / nx) << cell;
      EXPECT_EQ(static_cast<std::uint32_t>(grid.cx(cell)), cell % nx) << cell;
    }
  }
}
