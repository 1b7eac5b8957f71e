// The parallel event-driven engine on 2-D tiles (issue 21): the roles of cells to a tile
// (halo frame with corners, zones with all eight neighbours, each shared by exactly the two
// domains that compare it), the model's choice of grid, and the serial engine's events bit for
// bit with 2 x 2 tiles on two threads, through forced rollbacks and moving cuts.
#include <gtest/gtest.h>

#include <cstdio>
#include <set>

#include "core/pedmd/tile_partition.hpp"
#include "parallel_test_util.hpp"

using namespace shaker;
using namespace shaker::testing;
using namespace shaker::pedmd;

namespace {

/// Cells (cx, cy) of domain d's zone k.
std::set<std::pair<int, int>> zone_cells(const TilePartition& p, int d, int k) {
  const AxisRoles r = p.roles(d);
  std::set<std::pair<int, int>> out;
  for (int cy = 0; cy < p.ny(); ++cy)
    for (int cx = 0; cx < p.nx(); ++cx)
      if (cell_role_of(r, cx, cy) & (1u << (zone_shift + k))) out.insert({cx, cy});
  return out;
}

}  // namespace

TEST(TilePartition, TwoByTwoTilesKnowAFrameWithCorners) {
  const TilePartition p(40, 40, true, 4, 2, 2);  // tiles of 20 x 20 cells
  ASSERT_TRUE(p.valid());
  ASSERT_EQ(p.domains(), 4);
  const AxisRoles r = p.roles(0);  // columns [0, 20) x rows [0, 20)
  auto role = [&](int cx, int cy) { return cell_role_of(r, cx, cy); };
  EXPECT_TRUE(role(0, 0) & cell_owned);
  EXPECT_TRUE(role(19, 19) & cell_owned);
  EXPECT_FALSE(role(20, 19) & cell_owned);
  // The halo: four cells around the tile, the corners too (wrapping), nothing further.
  for (auto [cx, cy] : {std::pair{23, 10}, {10, 23}, {23, 23}, {36, 36}, {39, 22}, {22, 39}})
    EXPECT_TRUE((role(cx, cy) & cell_known) && !(role(cx, cy) & cell_owned)) << cx << "," << cy;
  for (auto [cx, cy] : {std::pair{24, 10}, {10, 24}, {24, 23}, {30, 30}, {35, 0}})
    EXPECT_FALSE(role(cx, cy) & cell_known) << cx << "," << cy;
  // Bands: within 4 cells of a cut, either axis; the tile's middle is not.
  EXPECT_TRUE(role(3, 10) & cell_band);
  EXPECT_TRUE(role(10, 16) & cell_band);
  EXPECT_FALSE(role(10, 10) & cell_band);
  // Zones: the east one is the two columns at the cut over the tile's rows; the north-east
  // one the 2 x 2 cells at the corner, which also lie in the east and north zones.
  const int east = 3 * 2 + 1, north = 3 * 1 + 2, north_east = 3 * 2 + 2;
  const auto ze = zone_cells(p, 0, east);
  EXPECT_EQ(ze.size(), 40u);
  EXPECT_TRUE(ze.count({19, 0}) && ze.count({20, 19}));
  EXPECT_FALSE(ze.count({20, 20}));
  const auto zc = zone_cells(p, 0, north_east);
  EXPECT_EQ(zc, (std::set<std::pair<int, int>>{{19, 19}, {20, 19}, {19, 20}, {20, 20}}));
  const std::uint32_t corner = role(19, 19) >> zone_shift;
  EXPECT_TRUE((corner >> east) & 1 && (corner >> north) & 1 && (corner >> north_east) & 1);
  // Periodic 2 x 2: one domain is the neighbour in all four diagonal directions, at four
  // different corners; three distinct neighbours.
  EXPECT_EQ(p.neighbours(0).size(), 3u);
  for (int k : {0, 2, 6, 8}) EXPECT_EQ(p.neighbour(0, k), 3);
}

TEST(TilePartition, EveryZoneIsSharedByExactlyTheTwoDomainsThatCompareIt) {
  // The check compares domain d's zone k with its neighbour's zone opposite(k): for the proof
  // (docs/parallel.md, "Tiles") both must be the same cells, for every pair, corners included,
  // and every cell of d's owned tile next to another domain's cell must lie in their zone.
  for (const bool periodic : {true, false})
    for (auto [a, b] : {std::pair{2, 2}, {3, 2}, {3, 3}, {4, 1}, {1, 3}}) {
      const TilePartition p(36, 30, periodic, 3, a, b);
      ASSERT_TRUE(p.valid());
      for (int d = 0; d < p.domains(); ++d) {
        std::vector<std::set<std::pair<int, int>>> zones(direction_count);
        for (int k = 0; k < direction_count; ++k) {
          if (k == self_direction) continue;
          zones[k] = zone_cells(p, d, k);
          const int e = p.neighbour(d, k);
          if (e < 0) {
            EXPECT_TRUE(zones[k].empty()) << a << "x" << b << " d " << d << " k " << k;
            continue;
          }
          EXPECT_EQ(p.neighbour(e, opposite(k)), d);
          EXPECT_EQ(zones[k], zone_cells(p, e, opposite(k))) << a << "x" << b << " d " << d << " k " << k;
        }
        // Adjacent cells of different owners: in the zone of the direction between them.
        for (int cy = 0; cy < p.ny(); ++cy)
          for (int cx = 0; cx < p.nx(); ++cx) {
            if (p.owner_of_cell(cx, cy) != d) continue;
            for (int dy = -1; dy <= 1; ++dy)
              for (int dx = -1; dx <= 1; ++dx) {
                int nx = cx + dx, ny = (cy + dy + p.ny()) % p.ny();
                if (nx < 0 || nx >= p.nx()) {
                  if (!periodic) continue;
                  nx = (nx + p.nx()) % p.nx();
                }
                const int e = p.owner_of_cell(nx, ny);
                if (e == d) continue;
                bool found = false;
                for (int k = 0; k < direction_count; ++k)
                  if (k != self_direction && p.neighbour(d, k) == e && zones[k].count({cx, cy}) &&
                      zones[k].count({nx, ny}))
                    found = true;
                EXPECT_TRUE(found) << a << "x" << b << " cell " << cx << "," << cy << " next to " << nx << "," << ny;
              }
          }
      }
    }
}

TEST(TilePartition, TheModelChoosesStripsForFewDomainsAndTilesForMany) {
  EXPECT_EQ(choose_tile_grid(400, 400, 4, 2), (std::array<int, 2>{2, 1}));
  EXPECT_EQ(choose_tile_grid(400, 400, 4, 4), (std::array<int, 2>{4, 1}));  // equal halo, no corners
  EXPECT_EQ(choose_tile_grid(400, 400, 4, 16), (std::array<int, 2>{4, 4}));
  EXPECT_EQ(choose_tile_grid(1600, 1600, 4, 64), (std::array<int, 2>{8, 8}));
  EXPECT_EQ(choose_tile_grid(10, 40, 4, 2), (std::array<int, 2>{1, 2}));  // too narrow for strips
  EXPECT_EQ(choose_tile_grid(10, 10, 4, 2), (std::array<int, 2>{1, 1}));
  EXPECT_EQ(choose_tile_grid(30, 30, 4, 9), (std::array<int, 2>{3, 3}));
  EXPECT_EQ(choose_tile_grid(30, 30, 4, 16), (std::array<int, 2>{3, 3}));  // the most that fit
}

class TileSerialEvents : public ::testing::TestWithParam<int> {};

TEST_P(TileSerialEvents, TwoByTwoTilesOnTwoThreadsExecuteExactlyTheSerialEvents) {
  const Case& c = kCases[GetParam()];
  ParallelOptions o = options(2, true);
  o.tiles_x = 2;
  o.tiles_y = 2;
  std::unique_ptr<ParallelEventDrivenEngine> par;
  expect_serial_events(c, o, c.amplitude > 0.01 && c.quench_to < 0 ? 3.0 : 8.0, 7, par);
  ASSERT_NE(par, nullptr);
  EXPECT_EQ(par->threads(), 2);
  EXPECT_EQ(par->domains(), 4);
  EXPECT_EQ(par->partition().tiles_x(), 2);
  EXPECT_EQ(par->partition().tiles_y(), 2);
  for (auto& [k, v] : par->extra_stats()) std::printf("    %s = %g\n", k.c_str(), v);
}

INSTANTIATE_TEST_SUITE_P(Scenes, TileSerialEvents, ::testing::Range(0, 5),
                         [](const ::testing::TestParamInfo<int>& i) { return std::string(kCases[i.param].name); });

TEST(ParallelTiles, RollbacksAndMovingCutsKeepTheSerialEvents) {
  // Windows far too long (many failed checks and re-runs, errors arriving through corners as
  // well as sides), the cuts moved at every check along both axes, renumbering every 5000
  // events: still exactly the serial events, for 2 x 2 tiles and for 3 x 2 in a slit.
  for (auto [a, b, scene] : {std::tuple{2, 2, 4}, {3, 2, 3}}) {
    ParallelOptions o = forcing_options(6.0, 1, 5000);
    o.tiles_x = a;
    o.tiles_y = b;
    std::unique_ptr<ParallelEventDrivenEngine> par;
    expect_serial_events(kCases[scene], o, 3.0, 3, par);
    ASSERT_NE(par, nullptr);
    EXPECT_EQ(par->domains(), a * b);
    EXPECT_GT(par->stats().renumberings, 0u);
    EXPECT_GT(par->stats().failed_windows, 0u);
    EXPECT_GT(par->stats().rebalances, 0u);
    EXPECT_GT(par->stats().work.rerun_events, 0u);
    // The cuts did move along both axes.
    const TilePartition even(par->partition().nx(), par->partition().ny(), scene != 3, 2, a, b);
    EXPECT_NE(par->partition().x().firsts(), even.x().firsts());
    EXPECT_NE(par->partition().y().firsts(), even.y().firsts());
  }
}

TEST(ParallelTiles, RunsRepeatExactlyAndTheFactoryTakesAGrid) {
  const Case& c = kCases[4];
  const Scene s = scene_of(c);
  ParallelOptions o = options(2, false);
  o.tiles_x = 2;
  o.tiles_y = 2;
  ParallelEventDrivenEngine a(s, start(s, 2.0, -1.0, 5), 2.0, o);
  ParallelEventDrivenEngine b(s, start(s, 2.0, -1.0, 5), 2.0, o);
  run(a, c, 0.0, 3.0);
  run(b, c, 0.0, 3.0);
  expect_same_snapshot(a, b);
  EXPECT_EQ(a.take_tally().virial, b.take_tally().virial);
  EXPECT_EQ(a.stats().windows, b.stats().windows);
  std::unique_ptr<Engine> f = pedmd::make_parallel_event_driven_engine(s, start(s, 0.0, 0.0, 1), 0.0, 2, 2, 2);
  EXPECT_EQ(f->threads(), 2);
  EXPECT_EQ(f->domains(), 4);
  // Memory per sphere is reported (peak RSS of the process over N).
  bool reported = false;
  for (auto& [k, v] : f->extra_stats())
    if (k == "memory_per_sphere_bytes") reported = v > 0;
  EXPECT_TRUE(reported);
}

TEST(ParallelTiles, EachDomainHoldsOnlyItsTileAndHaloAndStillRunsTheSerialEvents) {
  // Compact storage: 4 x 4 tiles of 12 cells (halo 2) on two threads, windows long enough to
  // fail, cuts moved and spheres renumbered often: the serial events bit for bit, while the
  // domains together hold about (12 + 4)^2 / 12^2 = 1.8 slots per sphere (known spheres and
  // the unknown partners their plans name), not the 16 of arrays sized for every sphere.
  ParallelOptions o = forcing_options(2.0, 4, 20000);
  o.window_events = ParallelOptions{}.window_events;  // windows of at most 16 000 events
  o.tiles_x = 4;
  o.tiles_y = 4;
  std::unique_ptr<ParallelEventDrivenEngine> par;
  expect_serial_events(kCases[1], o, 3.0, 11, par);
  ASSERT_NE(par, nullptr);
  EXPECT_EQ(par->domains(), 16);
  EXPECT_GT(par->stats().renumberings, 0u);
  double slots = -1;
  for (auto& [k, v] : par->extra_stats())
    if (k == "domain_slots_per_sphere") slots = v;
  EXPECT_GT(slots, 1.0);
  EXPECT_LT(slots, 3.0);
}
