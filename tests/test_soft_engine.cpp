// The soft-sphere engine (core/soft/): binary pair / plate / wall collisions against the
// analytic linear spring-dashpot, energy conservation and its dt^2 scaling, neighbour list
// against brute force, bit-identical results for 1 and 2 threads, the quench rule, and every
// stability guard.
//
// Not here yet: convergence of T of a small bulk scene to the event-driven T as stiffness
// grows and dt shrinks (needs the protocol runner with both engines; the lead adds it once
// core/run/ can build a soft engine).

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "core/engine/initial_state.hpp"
#include "core/soft/soft_engine.hpp"
#include "core/soft/soft_reference.hpp"
#include "kernels/soft_contact.hpp"

using namespace shaker;
using shaker::soft::Instability;
using shaker::soft::SoftOptions;
using shaker::soft::SoftSphereEngine;
using shaker::soft::SoftStabilityError;

namespace {

Scene quiet_scene(double L, std::size_t n) {
  Scene s;
  s.geometry = Geometry::bulk;
  s.Lx = s.Ly = L;
  s.Lz = 2.0;
  s.N = n;
  s.driving.gravity = 0.0;
  s.driving.amplitude = 0.0;
  s.engine = EngineKind::soft_sphere;
  s.soft.impact_speed = 1.0;
  s.soft.max_overlap = 0.01;
  return s;
}

ParticleSnapshot blank(std::size_t n) {
  ParticleSnapshot p;
  p.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    p.x[i] = p.y[i] = p.z[i] = p.vx[i] = p.vy[i] = p.vz[i] = 0.0;
    p.image_x[i] = p.image_y[i] = 0;
  }
  return p;
}

/// Steps one at a time until `done`, counting the steps with an overlap (contact duration).
template <class Done>
double contact_duration(SoftSphereEngine& e, Done done, int max_steps = 1000000) {
  int touching = 0;
  for (int s = 0; s < max_steps && !done(); ++s) {
    e.run_steps(1);
    if (e.max_overlap() > 0) ++touching;
  }
  return touching * e.setup().dt;
}

struct Binary {
  double restitution, contact_time, expected_time;
};

Binary pair_collision(SoftSpring spring, double e, double spc, double v = 1.0) {
  Scene s = quiet_scene(20.0, 2);
  s.restitution.pair = e;
  s.soft.spring = spring;
  s.soft.steps_per_contact = spc;
  ParticleSnapshot p = blank(2);
  p.x[0] = 8.0; p.x[1] = 10.0; p.y[0] = p.y[1] = 10.0;
  p.vx[0] = 0.5 * v; p.vx[1] = -0.5 * v;
  SoftSphereEngine eng(s, p, 0.0, 1);
  ParticleSnapshot q;
  const double tc = contact_duration(eng, [&] {
    eng.snapshot(q);
    return q.vx[1] - q.vx[0] > 0 && eng.max_overlap() == 0.0;
  });
  eng.snapshot(q);
  const soft::SoftSetup& su = eng.setup();
  double expected = su.contact_time_pair;
  if (spring == SoftSpring::hertz)  // t_c scales as v^{-1/5}; setup's is at impact_speed
    expected *= std::pow(v / su.impact_speed, -0.2);
  return {(q.vx[1] - q.vx[0]) / v, tc, expected};
}

}  // namespace

TEST(SoftEngine, BinaryPairCollisionLinear) {
  for (double e : {0.95, 0.6}) {
    const Binary b = pair_collision(SoftSpring::linear, e, 200);
    // Contact duration is resolved to one step; restitution to O((dt/t_c)^2).
    EXPECT_NEAR(b.contact_time, b.expected_time, 1.01 * b.expected_time / 200) << e;
    EXPECT_NEAR(b.restitution, e, 2e-3) << e;
  }
  // Restitution error shrinks with the time step.
  const double e = 0.9;
  const double err50 = std::abs(pair_collision(SoftSpring::linear, e, 50).restitution - e);
  const double err400 = std::abs(pair_collision(SoftSpring::linear, e, 400).restitution - e);
  EXPECT_LT(err400, err50);
  EXPECT_LT(err400, 1e-3);
}

TEST(SoftEngine, BinaryPairCollisionHertz) {
  for (double v : {1.0, 3.0}) {
    const Binary b = pair_collision(SoftSpring::hertz, 0.9, 200, v);
    EXPECT_NEAR(b.contact_time, b.expected_time, 0.01 * b.expected_time) << v;
    EXPECT_NEAR(b.restitution, 0.9, 3e-3) << v;
  }
}

TEST(SoftEngine, BinaryCollisionTallies) {
  // One head-on collision: one pair contact begun, virial = int F.r dt ~ sigma x impulse.
  Scene s = quiet_scene(20.0, 2);
  s.restitution.pair = 0.8;
  s.soft.steps_per_contact = 200;
  ParticleSnapshot p = blank(2);
  p.x[0] = 8.0; p.x[1] = 10.0; p.y[0] = p.y[1] = 10.0;
  p.vx[0] = 0.5; p.vx[1] = -0.5;
  SoftSphereEngine eng(s, p, 0.0, 1);
  eng.advance_to(4.0);
  const Tally t = eng.take_tally();
  EXPECT_EQ(t.pair, 1u);
  EXPECT_EQ(t.plate, 0u);
  const double impulse = (1 + 0.8) * 0.5 * 1.0;  // (1+e) mu v_rel, mu = m/2
  EXPECT_NEAR(t.virial, impulse * 1.0, 0.02 * impulse);
  EXPECT_LT(t.virial, impulse);  // r < sigma during the contact
  EXPECT_EQ(eng.take_tally().pair, 0u);
}

TEST(SoftEngine, PlateCollision) {
  // A sphere hits the bottom plate (at rest, no gravity): m_eff = m, restitution e_plate.
  for (double e : {0.95, 0.7}) {
    Scene s = quiet_scene(20.0, 1);
    s.restitution.plate = e;
    s.soft.steps_per_contact = 200;
    ParticleSnapshot p = blank(1);
    p.x[0] = p.y[0] = 10.0;
    p.vz[0] = -1.0;
    SoftSphereEngine eng(s, p, 0.0, 1);
    ParticleSnapshot q;
    const double tc = contact_duration(eng, [&] {
      eng.snapshot(q);
      return q.vz[0] > 0 && eng.max_overlap() == 0.0;
    });
    const soft::SoftSetup& su = eng.setup();
    EXPECT_NEAR(tc, su.contact_time_plate, 1.01 * su.dt) << e;
    EXPECT_NEAR(su.contact_time_plate,
                kernels::linear_contact_time(su.stiffness, 1.0, su.plate.damp), 1e-15);
    eng.snapshot(q);
    EXPECT_NEAR(q.vz[0], e, 2e-3) << e;
    EXPECT_EQ(eng.take_tally().plate, 1u);
  }
}

TEST(SoftEngine, MovingPlateRestitutionIsRelative) {
  // A plate oscillating fast with a tiny amplitude: the sphere leaves with
  // v_out - u = -e (v_in - u) up to the plate's motion during the short contact.
  Scene s = quiet_scene(20.0, 1);
  s.driving.amplitude = 0.0;
  s.restitution.plate = 0.9;
  s.soft.steps_per_contact = 400;
  ParticleSnapshot p = blank(1);
  p.x[0] = p.y[0] = 10.0;
  p.z[0] = -0.45;
  p.vz[0] = -1.0;
  SoftSphereEngine eng(s, p, 0.0, 1);
  eng.advance_to(0.5);
  ParticleSnapshot q;
  eng.snapshot(q);
  EXPECT_NEAR(q.vz[0], 0.9, 2e-3);
  EXPECT_GT(eng.plate_work(), -1e-12);  // a resting plate does no work
  EXPECT_LT(eng.plate_work(), 1e-12);
}

TEST(SoftEngine, SideWallCollisionAndImpulse) {
  Scene s = quiet_scene(20.0, 1);
  s.geometry = Geometry::slit;
  s.Lx = 5.0;
  s.restitution.wall = 0.8;
  s.soft.steps_per_contact = 200;
  ParticleSnapshot p = blank(1);
  p.x[0] = 2.5;
  p.y[0] = 10.0;
  p.vx[0] = -1.0;
  SoftSphereEngine eng(s, p, 0.0, 1);
  eng.advance_to(3.0);
  ParticleSnapshot q;
  eng.snapshot(q);
  EXPECT_NEAR(q.vx[0], 0.8, 2e-3);
  const Tally t = eng.take_tally();
  EXPECT_EQ(t.wall, 1u);
  EXPECT_NEAR(t.wall_impulse, 1.0 + q.vx[0], 1e-9);  // momentum change = time integral of F
}

TEST(SoftEngine, ElasticGasConservesEnergyOver1e5Steps) {
  // e = 1, plates at rest, gravity on: 200 spheres, ~10^4 collisions in 10^5 steps.
  Scene s = quiet_scene(20.0, 200);
  s.driving.gravity = 1.0;
  s.restitution = {1.0, 1.0, 1.0};
  s.soft.impact_speed = 3.0;
  s.soft.steps_per_contact = 50;
  const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 7);
  SoftSphereEngine eng(s, p, 0.0, 1);
  const double e0 = eng.energy();
  double worst = 0.0;
  for (int c = 0; c < 100; ++c) {
    eng.run_steps(1000);
    worst = std::max(worst, std::abs(eng.energy() - e0) / e0);
  }
  EXPECT_EQ(eng.steps(), 100000u);
  EXPECT_GT(eng.take_tally().pair, 3000u);
  RecordProperty("relative_energy_error", std::to_string(worst));
  EXPECT_LT(worst, 1e-3);  // measured 1.9e-4 .. 3.5e-4 over seeds at t_c / 50
}

namespace {

/// Mean |dE|/E of 64 elastic head-on collisions whose contact starts at phases spread
/// uniformly over a time step (a single collision's error depends on that phase; a chaotic
/// gas mixes it into a random walk whose size varies from run to run).
double phase_averaged_collision_error(SoftSpring spring, double spc) {
  const int P = 64;
  Scene s = quiet_scene(80.0, 2 * P);
  s.restitution = {1.0, 1.0, 1.0};
  s.soft.spring = spring;
  s.soft.steps_per_contact = spc;
  ParticleSnapshot p = blank(2 * P);
  for (int k = 0; k < P; ++k) {
    const double gap = 1.0 + 0.5 * (k + 0.5) / P;
    p.x[2 * k] = 10.0;
    p.x[2 * k + 1] = 10.0 + gap;
    p.y[2 * k] = p.y[2 * k + 1] = 1.2 * k;
    p.z[2 * k] = p.z[2 * k + 1] = (k % 2) ? 0.3 : -0.3;
    p.vx[2 * k] = 0.5;
    p.vx[2 * k + 1] = -0.5;
  }
  SoftSphereEngine eng(s, p, 0.0, 1);
  eng.advance_to(2.0);
  EXPECT_EQ(eng.take_tally().pair, static_cast<std::uint64_t>(P));
  ParticleSnapshot q;
  eng.snapshot(q);
  double sum = 0.0;
  for (std::size_t i = 0; i < q.size(); i += 2) {
    const double ke = 0.5 * (q.vx[i] * q.vx[i] + q.vx[i + 1] * q.vx[i + 1]);
    sum += std::abs(ke - 0.25) / 0.25;
  }
  return sum / P;
}

}  // namespace

TEST(SoftEngine, EnergyErrorIsAtLeastSecondOrderInDt) {
  for (SoftSpring spring : {SoftSpring::linear, SoftSpring::hertz}) {
    const double e25 = phase_averaged_collision_error(spring, 25);
    const double e50 = phase_averaged_collision_error(spring, 50);
    const double e100 = phase_averaged_collision_error(spring, 100);
    // Measured: linear 1.3e-4, 1.6e-5, 2.0e-6 (ratio 8, order 3: the force is continuous
    // at contact); Hertz 3.1e-4, 5.3e-5, 9.2e-6 (order 2.5). dt^2 would be ratio 4.
    EXPECT_GT(e25 / e50, 3.5);
    EXPECT_GT(e50 / e100, 3.5);
    EXPECT_LT(e25, 1e-3);
  }
}

namespace {

/// Random positions with centre distances >= dmin (some overlapping: dmin < sigma), random
/// velocities, inside the band (and the slit) with a few spheres pressed into the boundaries.
ParticleSnapshot random_state(const Scene& s, double dmin, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  ParticleSnapshot p = blank(s.N);
  const bool slit = s.geometry == Geometry::slit;
  std::size_t placed = 0;
  while (placed < s.N) {
    const double x = slit ? 0.45 + (s.Lx - 0.9) * u(rng) : s.Lx * u(rng);
    const double y = s.Ly * u(rng);
    const double z = -0.55 + 1.1 * u(rng);
    bool ok = true;
    for (std::size_t j = 0; j < placed && ok; ++j) {
      double dx = x - p.x[j], dy = y - p.y[j];
      if (!slit) dx -= s.Lx * std::nearbyint(dx / s.Lx);
      dy -= s.Ly * std::nearbyint(dy / s.Ly);
      const double dz = z - p.z[j];
      ok = dx * dx + dy * dy + dz * dz >= dmin * dmin;
    }
    if (!ok) continue;
    p.x[placed] = x;
    p.y[placed] = y;
    p.z[placed] = z;
    p.vx[placed] = u(rng) - 0.5;
    p.vy[placed] = u(rng) - 0.5;
    p.vz[placed] = u(rng) - 0.5;
    ++placed;
  }
  return p;
}

void expect_forces_match_reference(SoftSphereEngine& eng, const Scene& s) {
  std::vector<double> ax, ay, az, rx, ry, rz;
  eng.current_forces(ax, ay, az);
  ParticleSnapshot q;
  eng.snapshot(q);
  soft::reference_forces(s, eng.setup(), q, eng.plate_offset(eng.time()),
                         eng.plate_velocity(eng.time()), rx, ry, rz);
  double scale = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i)
    scale = std::max({scale, std::abs(rx[i]), std::abs(ry[i]), std::abs(rz[i])});
  ASSERT_GT(scale, 1.0);  // contacts present
  int touched = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    EXPECT_NEAR(ax[i], rx[i], 1e-9 * scale) << i;
    EXPECT_NEAR(ay[i], ry[i], 1e-9 * scale) << i;
    EXPECT_NEAR(az[i], rz[i], 1e-9 * scale) << i;
    touched += std::abs(rx[i]) + std::abs(ry[i]) > 0;
  }
  EXPECT_GT(touched, 20);
}

}  // namespace

TEST(SoftEngine, NeighbourListForcesEqualBruteForce) {
  for (Geometry g : {Geometry::bulk, Geometry::slit})
    for (SoftSpring spring : {SoftSpring::linear, SoftSpring::hertz}) {
      Scene s = quiet_scene(24.0, 300);
      s.geometry = g;
      if (g == Geometry::slit) s.Lx = 8.0, s.Ly = 40.0;
      s.driving.gravity = 1.0;
      s.driving.amplitude = 0.05;
      s.soft.spring = spring;
      s.soft.impact_speed = 0;  // automatic: 5 A omega = 12.5
      const ParticleSnapshot p = random_state(s, 0.9, 3);
      SoftOptions o;
      o.overlap_bound = 0.5;
      o.energy_check_interval = 0;  // the random overlaps release energy
      o.block = 64;
      SoftSphereEngine eng(s, p, 1.0, 1, o);
      SCOPED_TRACE(std::string(to_string(g)) + (spring == SoftSpring::hertz ? " hertz" : " linear"));
      expect_forces_match_reference(eng, s);
      eng.run_steps(3000);  // spheres move, lists are rebuilt and re-sorted
      EXPECT_GE(eng.rebuilds(), 2u);
      expect_forces_match_reference(eng, s);
    }
}

TEST(SoftEngine, FlatHostPassEqualsPerSphereKernel) {
  // The CPU pass (flat loop over list entries) and the GPU-shaped kernel (one sphere per call)
  // must give bit-identical accelerations: same operations, same summation order.
  for (SoftSpring spring : {SoftSpring::linear, SoftSpring::hertz}) {
    Scene s = quiet_scene(24.0, 300);
    s.geometry = Geometry::slit;
    s.Lx = 8.0;
    s.Ly = 40.0;
    s.driving.gravity = 1.0;
    s.driving.amplitude = 0.05;
    s.soft.spring = spring;
    s.soft.impact_speed = 4.0;
    s.soft.steps_per_contact = 20;
    SoftSphereEngine eng(s, initial_state(s, 0.0, 1.0, 8), 0.2, 1);
    eng.run_steps(2000);
    const soft::State st = eng.state_view();
    const soft::ForceParams p = eng.force_params_at(eng.steps());
    const std::uint32_t n = st.n;
    std::vector<double> f1(3 * n), f2(3 * n), w0(n), w1(n), w2(n), w3(n);
    soft::State a = st, b = st;
    a.ax = f1.data(); a.ay = f1.data() + n; a.az = f1.data() + 2 * n;
    b.ax = f2.data(); b.ay = f2.data() + n; b.az = f2.data() + 2 * n;
    const soft::PairScratch w{w0.data(), w1.data(), w2.data(), w3.data()};
    const bool hz = spring == SoftSpring::hertz;
    const soft::ForceSums flat =
        hz ? soft::force_range<true, true, soft::ForceMode::evaluate>(0, n, p, a, eng.neighbour_view(), w)
           : soft::force_range<false, true, soft::ForceMode::evaluate>(0, n, p, a, eng.neighbour_view(), w);
    soft::ForceSums per;
    for (std::uint32_t i = 0; i < n; ++i) {
      if (hz) soft::particle_force<true, true, soft::ForceMode::evaluate>(i, p, b, eng.neighbour_view(), per);
      else soft::particle_force<false, true, soft::ForceMode::evaluate>(i, p, b, eng.neighbour_view(), per);
    }
    for (std::uint32_t i = 0; i < 3 * n; ++i) ASSERT_EQ(f1[i], f2[i]) << i;
    EXPECT_EQ(flat.virial, per.virial);
    EXPECT_GT(flat.virial, 0.0);
    EXPECT_EQ(flat.wall_force, per.wall_force);
    EXPECT_EQ(flat.max_pair, per.max_pair);
  }
}

TEST(SoftEngine, BitIdenticalForOneAndTwoThreads) {
  for (Geometry g : {Geometry::bulk, Geometry::slit}) {
    Scene s = quiet_scene(30.0, 450);
    s.geometry = g;
    s.driving.gravity = 1.0;
    s.driving.amplitude = 0.05;
    s.soft.impact_speed = 4.0;
    s.soft.steps_per_contact = 20;
    const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 11);
    SoftOptions o;
    o.block = 64;
    SoftSphereEngine a(s, p, 2.0, 1, o), b(s, p, 2.0, 2, o);
    a.advance_to(0.3);
    b.advance_to(0.3);
    a.set_amplitude(0.01);
    b.set_amplitude(0.01);
    a.advance_to(0.6);
    b.advance_to(0.6);
    EXPECT_GT(a.rebuilds(), 3u);
    ParticleSnapshot qa, qb;
    a.snapshot(qa);
    b.snapshot(qb);
    for (std::size_t i = 0; i < qa.size(); ++i) {
      ASSERT_EQ(qa.x[i], qb.x[i]) << i;
      ASSERT_EQ(qa.y[i], qb.y[i]) << i;
      ASSERT_EQ(qa.z[i], qb.z[i]) << i;
      ASSERT_EQ(qa.vx[i], qb.vx[i]) << i;
      ASSERT_EQ(qa.vz[i], qb.vz[i]) << i;
      ASSERT_EQ(qa.image_y[i], qb.image_y[i]) << i;
    }
    const Tally ta = a.take_tally(), tb = b.take_tally();
    EXPECT_GT(ta.pair, 0u);
    EXPECT_GT(ta.virial, 0.0);
    EXPECT_EQ(ta.pair, tb.pair);
    EXPECT_EQ(ta.plate, tb.plate);
    EXPECT_EQ(ta.wall, tb.wall);
    EXPECT_EQ(ta.virial, tb.virial);
    EXPECT_EQ(ta.wall_impulse, tb.wall_impulse);
    EXPECT_EQ(a.max_overlap_seen(), b.max_overlap_seen());
    EXPECT_EQ(a.threads(), 1);
    EXPECT_EQ(b.threads(), 2);
  }
}

TEST(SoftEngine, SnapshotKeepsIdentityThroughSortsAndWraps) {
  // Uniform translation: no relative motion, so no contacts; every sphere must come back in
  // its own slot with x + image L = x0 + v t although storage is re-sorted at each build.
  Scene s = quiet_scene(20.0, 120);
  const ParticleSnapshot p0 = initial_state(s, 0.0, 1.0, 5);
  ParticleSnapshot p = p0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.vx[i] = 3.0;
    p.vy[i] = -1.7;
    p.vz[i] = 0.0;
  }
  SoftSphereEngine eng(s, p, 0.0, 2);
  eng.advance_to(25.0);
  EXPECT_GT(eng.rebuilds(), 50u);
  ParticleSnapshot q;
  eng.snapshot(q);
  const double t = eng.time();
  for (std::size_t i = 0; i < q.size(); ++i) {
    EXPECT_NEAR(q.x[i] + q.image_x[i] * s.Lx, p.x[i] + 3.0 * t, 1e-9) << i;
    EXPECT_NEAR(q.y[i] + q.image_y[i] * s.Ly, p.y[i] - 1.7 * t, 1e-9) << i;
    EXPECT_GE(q.x[i], 0.0);
    EXPECT_LT(q.x[i], s.Lx);
    EXPECT_EQ(q.z[i], p.z[i]);
  }
  EXPECT_EQ(eng.take_tally().pair, 0u);
}

TEST(SoftEngine, QuenchCarriesSpheresWithThePlates) {
  Scene s = quiet_scene(20.0, 150);
  s.driving.gravity = 1.0;
  s.driving.amplitude = 0.05;
  s.soft.impact_speed = 0;
  s.soft.steps_per_contact = 20;
  const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 2);
  SoftSphereEngine eng(s, p, 0.7, 1);
  eng.advance_to(0.25);
  ParticleSnapshot before, after;
  eng.snapshot(before);
  const double ov = eng.max_overlap();
  const double t = eng.time();
  eng.set_amplitude(0.002);
  eng.snapshot(after);
  const double delta = (0.002 - 0.05) * std::sin(50.0 * t + 0.7);
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_DOUBLE_EQ(after.z[i], before.z[i] + delta);
    EXPECT_EQ(after.vz[i], before.vz[i]);
  }
  EXPECT_DOUBLE_EQ(eng.max_overlap(), ov);
  EXPECT_NEAR(eng.plate_offset(t), 0.002 * std::sin(50.0 * t + 0.7), 1e-15);
  eng.advance_to(0.5);  // and runs on
}

TEST(SoftEngine, DrivenGasStaysWithinOverlapDesign) {
  Scene s = quiet_scene(30.0, 450);
  s.driving.gravity = 1.0;
  s.driving.amplitude = 0.05;
  s.soft.impact_speed = 0;
  s.soft.steps_per_contact = 30;
  const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 4);
  SoftSphereEngine eng(s, p, 0.0, 2);
  eng.advance_to(1.0);
  EXPECT_GT(eng.max_overlap_seen(), 0.0);
  // Designed for 0.01 at impacts of 5 A omega; the hot gas's fastest spheres go further.
  EXPECT_LT(eng.max_overlap_seen(), 0.05);
  EXPECT_GT(eng.plate_work(), 0.0);         // the plates heat the gas
  const auto stats = eng.extra_stats();
  bool has_steps = false;
  for (const auto& [name, value] : stats)
    if (name == "steps") has_steps = value > 0;
  EXPECT_TRUE(has_steps);
}

// ---------------------------------------------------------------------------------------------
// Stability guards.

namespace {
template <class F>
Instability which_error(F f) {
  try {
    f();
  } catch (const SoftStabilityError& e) {
    EXPECT_NE(std::string(e.what()).find("soft"), std::string::npos);
    return e.which();
  }
  ADD_FAILURE() << "no SoftStabilityError";
  return Instability::geometry;
}
}  // namespace

TEST(SoftEngineGuards, TimeStepTooLarge) {
  Scene s = quiet_scene(20.0, 2);
  const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 1);
  const soft::SoftSetup su = soft::resolve_soft_setup(s);
  s.soft.dt = su.contact_time / 4;
  EXPECT_EQ(which_error([&] { SoftSphereEngine e(s, p, 0.0, 1); }), Instability::time_step);
  s.soft.dt.reset();
  s.soft.steps_per_contact = 2;
  try {
    SoftSphereEngine e(s, p, 0.0, 1);
    ADD_FAILURE();
  } catch (const SceneError& e) {  // a SceneError, naming the field to change
    EXPECT_NE(std::string(e.what()).find("soft.steps_per_contact"), std::string::npos);
  }
}

TEST(SoftEngineGuards, OverlapBeyondBound) {
  Scene s = quiet_scene(20.0, 2);  // stiffness designed for impacts at speed 1
  ParticleSnapshot p = blank(2);
  p.x[0] = 8.0; p.x[1] = 10.0; p.y[0] = p.y[1] = 10.0;
  p.vx[0] = 30.0; p.vx[1] = -30.0;
  SoftSphereEngine e(s, p, 0.0, 1);
  EXPECT_EQ(which_error([&] { e.advance_to(1.0); }), Instability::overlap);
}

TEST(SoftEngineGuards, NotFinite) {
  Scene s = quiet_scene(20.0, 50);
  ParticleSnapshot p = initial_state(s, 0.0, 1.0, 1);
  p.vx[17] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(which_error([&] { SoftSphereEngine e(s, p, 0.0, 1); }), Instability::not_finite);
  // A NaN that arises during the run (here from a NaN gravity) stops it within a step.
  p.vx[17] = 0.0;
  s.driving.gravity = std::numeric_limits<double>::quiet_NaN();
  SoftSphereEngine e(s, p, 0.0, 2);
  EXPECT_EQ(which_error([&] { e.run_steps(5); }), Instability::not_finite);
}

TEST(SoftEngineGuards, EnergyGrowth) {
  // dt = contact time / 1.8 (time-step guard disabled): velocity Verlet does not resolve the
  // contacts and every collision injects energy.
  Scene s = quiet_scene(20.0, 300);
  s.driving.gravity = 1.0;
  s.restitution = {1.0, 1.0, 1.0};
  s.soft.steps_per_contact = 1.8;
  const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 9);
  SoftOptions o;
  o.min_steps_per_contact = 1.0;
  o.energy_check_interval = 32;
  SoftSphereEngine e(s, p, 0.0, 1, o);
  EXPECT_EQ(which_error([&] { e.run_steps(200000); }), Instability::energy);
}

TEST(SoftEngineGuards, BoxTooSmall) {
  Scene s = quiet_scene(3.0, 2);
  ParticleSnapshot p = blank(2);
  p.x[1] = 1.5;
  EXPECT_EQ(which_error([&] { SoftSphereEngine e(s, p, 0.0, 1); }), Instability::geometry);
}

TEST(SoftEngine, FactoryMakesSoftEngine) {
  Scene s = quiet_scene(20.0, 50);
  const ParticleSnapshot p = initial_state(s, 0.0, 1.0, 1);
  auto e = make_soft_engine(s, p, 0.0, 2);
  EXPECT_EQ(e->name(), "soft");
  EXPECT_EQ(e->size(), 50u);
  EXPECT_EQ(e->threads(), 2);
  e->advance_to(0.1);
  EXPECT_NEAR(e->time(), 0.1, 1e-3);
}
