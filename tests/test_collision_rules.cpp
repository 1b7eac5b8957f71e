// The collision rules both event-driven engines execute (core/edmd/collision_rules.hpp), one
// event at a time: conservation and the energy loss of a pair collision, the TC model's elastic
// collisions, the grazing pair that is left alone, reflection off a moving plate, the impulse
// on a side wall, and the step into the next cell through the periodic seams.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/edmd/collision_rules.hpp"

using namespace shaker;
using namespace shaker::edmd;

namespace {

CollisionRules rules(bool slit = false) {
  return {10.0, 8.0, slit, 2.0, 1e-4, 0.8, 0.7, 0.6};  // Lx, Ly, slit, mass, tc, e's
}
Sphere sphere(double x, double y, double z, double vx, double vy, double vz) {
  return {x, y, z, vx, vy, vz, 0.0, 0, 0};
}
double kinetic(const Sphere& s, double m) { return 0.5 * m * (s.vx * s.vx + s.vy * s.vy + s.vz * s.vz); }

}  // namespace

TEST(CollisionRules, PairConservesMomentumAndLosesTheNormalEnergy) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const CollisionRules r = rules();
  for (int k = 0; k < 1000; ++k) {
    // Contact at unit distance, in a random direction, across the x seam half of the time.
    double nx = n(rng), ny = n(rng), nz = 0.3 * n(rng);
    const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
    nx /= len, ny /= len, nz /= len;
    const double xa = k % 2 ? 0.2 : 5.0;
    Sphere a = sphere(xa, 4.0, 0.0, n(rng), n(rng), n(rng));
    Sphere b = sphere(std::fmod(xa - nx + 10.0, 10.0), 4.0 - ny, -nz, n(rng), n(rng), n(rng));
    const double un = (a.vx - b.vx) * nx + (a.vy - b.vy) * ny + (a.vz - b.vz) * nz;
    Plan pa{}, pb{};
    pa.last_collision = pb.last_collision = -1.0;
    Tally tally;
    const Sphere a0 = a, b0 = b;
    const bool hit = collide_pair_at_contact(a, b, pa, pb, 1.0, r, tally);
    ASSERT_EQ(hit, un < 0.0);
    if (!hit) {  // receding: nothing changes
      EXPECT_EQ(a.vx, a0.vx);
      EXPECT_EQ(b.vz, b0.vz);
      EXPECT_EQ(tally.pair, 0u);
      continue;
    }
    EXPECT_NEAR(a.vx + b.vx, a0.vx + b0.vx, 1e-12);
    EXPECT_NEAR(a.vy + b.vy, a0.vy + b0.vy, 1e-12);
    EXPECT_NEAR(a.vz + b.vz, a0.vz + b0.vz, 1e-12);
    // Energy loss (1 - e^2) mu u_n^2 / 2 with the reduced mass mu = m / 2.
    const double lost = kinetic(a0, r.mass) + kinetic(b0, r.mass) - kinetic(a, r.mass) -
                        kinetic(b, r.mass);
    EXPECT_NEAR(lost, (1.0 - 0.8 * 0.8) * 0.5 * r.mass * 0.5 * un * un, 1e-10);
    // The normal relative velocity is reversed and scaled by e.
    const double un_after = (a.vx - b.vx) * nx + (a.vy - b.vy) * ny + (a.vz - b.vz) * nz;
    EXPECT_NEAR(un_after, -0.8 * un, 1e-12);
    EXPECT_EQ(tally.pair, 1u);
    EXPECT_EQ(a.count, 1u);
    EXPECT_EQ(pb.last_collision, 1.0);
    // Virial dp_a . r_ab of the xy projections; contact distance projected on xy.
    const double dpx = r.mass * (a.vx - a0.vx), dpy = r.mass * (a.vy - a0.vy);
    EXPECT_NEAR(tally.virial, dpx * nx + dpy * ny, 1e-12);
    EXPECT_NEAR(tally.contact_distance, std::hypot(nx, ny), 1e-12);
  }
}

TEST(CollisionRules, TheTcModelMakesACollisionSoonAfterAnotherElastic) {
  const CollisionRules r = rules();
  Sphere a = sphere(5.0, 4.0, 0.0, -1.0, 0.0, 0.0), b = sphere(4.0, 4.0, 0.0, 1.0, 0.0, 0.0);
  Plan pa{}, pb{};
  pa.last_collision = -1.0;
  pb.last_collision = 1.0 - 0.5 * r.tc;  // b collided within tc
  Tally tally;
  ASSERT_TRUE(collide_pair_at_contact(a, b, pa, pb, 1.0, r, tally));
  EXPECT_DOUBLE_EQ(a.vx, 1.0);  // e = 1: the velocities are exchanged
  EXPECT_DOUBLE_EQ(b.vx, -1.0);
  EXPECT_EQ(tally.collapse, 1u);
}

TEST(CollisionRules, PlateReflectsTheVelocityRelativeToTheMovingPlate) {
  const CollisionRules r = rules();
  const kernels::PlateDrive drive{0.05, 50.0, 0.3};
  const double t = 0.7, vp = 0.05 * 50.0 * std::cos(50.0 * t + 0.3);
  Plan p{};
  p.last_collision = -1.0;
  p.plate_side = static_cast<std::uint8_t>(kernels::PlateSide::bottom);
  Sphere s = sphere(1.0, 1.0, -0.5, 0.0, 0.0, vp - 2.0);  // falling onto the bottom plate
  Tally tally;
  collide_plate_at_contact(s, p, t, drive, r, tally);
  EXPECT_NEAR(s.vz - vp, 0.7 * 2.0, 1e-12);
  EXPECT_EQ(s.count, 1u);
  EXPECT_EQ(tally.plate, 1u);
  // Already leaving the plate (roundoff at a graze): counted as a contact, velocity kept.
  Sphere leaving = sphere(1.0, 1.0, -0.5, 0.0, 0.0, vp + 0.1);
  collide_plate_at_contact(leaving, p, t, drive, r, tally);
  EXPECT_EQ(leaving.vz, vp + 0.1);
  EXPECT_EQ(leaving.count, 0u);
  EXPECT_EQ(tally.plate, 2u);
}

TEST(CollisionRules, WallReflectsAndTalliesItsImpulse) {
  const CollisionRules r = rules(true);
  Plan p{};
  p.last_collision = -1.0;
  p.wall_side = 1;  // the wall at x = Lx - sigma/2
  Sphere s = sphere(9.5, 1.0, 0.0, 3.0, 1.0, 0.0);
  Tally tally;
  collide_wall_at_contact(s, p, 2.0, r, tally);
  EXPECT_DOUBLE_EQ(s.vx, -0.6 * 3.0);
  EXPECT_DOUBLE_EQ(s.vy, 1.0);
  EXPECT_DOUBLE_EQ(tally.wall_impulse, r.mass * (1.0 + 0.6) * 3.0);
  EXPECT_EQ(tally.wall, 1u);
}

TEST(CollisionRules, FlightAndTheStepIntoTheNextCell) {
  Sphere s = sphere(0.0, 0.0, 0.2, 1.0, -2.0, 3.0);
  advance_flight(s, 0.5, 1.0);
  EXPECT_DOUBLE_EQ(s.x, 0.5);
  EXPECT_DOUBLE_EQ(s.y, -1.0);
  EXPECT_DOUBLE_EQ(s.z, 0.2 + 3.0 * 0.5 - 0.5 * 0.25);
  EXPECT_DOUBLE_EQ(s.vz, 2.5);
  EXPECT_EQ(s.t, 0.5);

  const CellGrid grid(10.0, 8.0, 1.0, true, 1);
  // Out through each side of the periodic box, and through one inner face: the cell entered,
  // the image steps and the wrapped position.
  struct Crossing {
    int cx, cy;
    double x, y;
    std::uint8_t dir;
    int to_cx, to_cy, image_x, image_y;
    double to_x, to_y;
  };
  const Crossing crossings[] = {
      {0, 3, 0.0, 3.5, 0, 9, 3, -1, 0, 10.0, 3.5},  // out through x = 0
      {4, 7, 4.5, 8.0, 3, 4, 0, 0, 1, 4.5, 0.0},    // out through y = Ly
      {4, 0, 5.0, 0.5, 1, 5, 0, 0, 0, 5.0, 0.5},    // an inner face: no wrap
      {9, 5, 10.0, 5.5, 1, 0, 5, 1, 0, 0.0, 5.5},   // out through x = Lx
      {6, 0, 6.5, 0.0, 2, 6, 7, 0, -1, 6.5, 8.0},   // out through y = 0
  };
  for (const Crossing& k : crossings) {
    Sphere c = sphere(k.x, k.y, 0.0, 0.0, 0.0, 0.0);
    c.cell = grid.index(k.cx, k.cy);
    const CellStep step = step_into_next_cell(c, grid, 10.0, 8.0, k.dir);
    EXPECT_EQ(step.cell, grid.index(k.to_cx, k.to_cy)) << k.cx << " " << k.cy << " " << int(k.dir);
    EXPECT_EQ(step.image_x_step, k.image_x);
    EXPECT_EQ(step.image_y_step, k.image_y);
    EXPECT_DOUBLE_EQ(c.x, k.to_x);
    EXPECT_DOUBLE_EQ(c.y, k.to_y);
  }
  // Every inner face, in every direction: one cell over, no image change, position kept.
  const int dcx[4] = {-1, 1, 0, 0}, dcy[4] = {0, 0, -1, 1};
  for (std::uint8_t dir = 0; dir < 4; ++dir) {
    Sphere d = sphere(4.5, 3.5, 0.0, 0.0, 0.0, 0.0);
    d.cell = grid.index(4, 3);
    const CellStep step = step_into_next_cell(d, grid, 10.0, 8.0, dir);
    EXPECT_EQ(step.cell, grid.index(4 + dcx[dir], 3 + dcy[dir])) << int(dir);
    EXPECT_EQ(step.image_x_step, 0);
    EXPECT_EQ(step.image_y_step, 0);
    EXPECT_EQ(d.x, 4.5);
    EXPECT_EQ(d.y, 3.5);
  }
}
