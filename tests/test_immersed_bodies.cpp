// Immersed bodies (plates normal to x, vertical cylinders): the contact kernels against
// analytic flights, single spheres bouncing off them (times and impulses), the engine's event
// sequence against the brute-force reference with bodies present, the parallel engine's bit
// for bit, an elastic gas whose face pressure obeys momentum balance and whose net force on a
// plate midway in a symmetric box vanishes, and the scene's refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "brute_force_edmd.hpp"
#include "core/edmd/immersed_bodies.hpp"
#include "core/pedmd/parallel_engine.hpp"
#include "edmd_test_util.hpp"
#include "kernels/body_contact.hpp"

using namespace shaker;
using namespace shaker::testing;

namespace {

/// One sphere at (x, y, 0) with horizontal velocity (vx, vy) and no vertical motion, in a
/// scene without gravity or plate motion (its plate contacts never come).
ParticleSnapshot one_sphere(double x, double y, double vx, double vy) {
  ParticleSnapshot p;
  p.resize(1);
  p.x[0] = x;
  p.y[0] = y;
  p.z[0] = 0.0;
  p.vx[0] = vx;
  p.vy[0] = vy;
  p.vz[0] = 0.0;
  p.image_x[0] = p.image_y[0] = 0;
  return p;
}

Scene still_scene(const std::string& geometry, std::vector<std::string> set) {
  set.insert(set.end(), {"particles.N=1", "driving.gravity=0", "driving.amplitude=0",
                         "driving.phase=0", "collapse.tc=1e-9"});
  return parse_scene(geometry, "t", set);
}

}  // namespace

TEST(BodyContact, SlabEntryThroughTheFaceAheadAndItsPeriodicImage) {
  std::uint8_t face = 9;
  // Slab [4, 6]: from x = 1 at +2: reaches 4 after 1.5, through the -x face.
  EXPECT_DOUBLE_EQ(kernels::predict_slab_entry(1.0, 2.0, 4.0, 6.0, 0.0, face), 1.5);
  EXPECT_EQ(face, 0);
  // Moving away without images: never; with period 10, the image [-6, -4] ahead... the face
  // at 6 - 10 = -4 is behind a sphere at 1 moving +x, so the next one ahead is 4 again; moving
  // -x from 1 the +x face of the image at -4 is 5 away.
  EXPECT_EQ(kernels::predict_slab_entry(8.0, 1.0, 4.0, 6.0, 0.0, face), kernels::never);
  EXPECT_DOUBLE_EQ(kernels::predict_slab_entry(8.0, 1.0, 4.0, 6.0, 10.0, face), 6.0);  // 8 -> 14
  EXPECT_DOUBLE_EQ(kernels::predict_slab_entry(1.0, -1.0, 4.0, 6.0, 10.0, face), 5.0);  // 1 -> -4
  EXPECT_EQ(face, 1);
  // Roundoff inside the slab moving in: contact now; just out through the far face: the next
  // image (period 10) or, without images, never; v = 0: never.
  EXPECT_EQ(kernels::predict_slab_entry(4.0 + 1e-15, 1.0, 4.0, 6.0, 10.0, face), 0.0);
  EXPECT_DOUBLE_EQ(kernels::predict_slab_entry(6.0 - 1e-15, 1.0, 4.0, 6.0, 10.0, face), 8.0);
  EXPECT_DOUBLE_EQ(kernels::predict_slab_entry(4.0, -1.0, 4.0, 6.0, 10.0, face), 8.0);
  EXPECT_EQ(kernels::predict_slab_entry(4.0, -1.0, 4.0, 6.0, 0.0, face), kernels::never);
  EXPECT_EQ(kernels::predict_slab_entry(1.0, 0.0, 4.0, 6.0, 10.0, face), kernels::never);
}

TEST(BodyContact, CylinderContactAndReflectionObeyTheGeometry) {
  // Head on: from (5, 0) at -1 towards an axis at the origin, reach 1.5: contact after 3.5.
  EXPECT_DOUBLE_EQ(kernels::predict_cylinder_contact(5.0, 0.0, -1.0, 0.0, 2.25), 3.5);
  // Impact parameter b = 1.2 < reach: contact where x^2 + b^2 = reach^2.
  const double b = 1.2, reach = 1.5;
  EXPECT_NEAR(kernels::predict_cylinder_contact(5.0, b, -1.0, 0.0, reach * reach),
              5.0 - std::sqrt(reach * reach - b * b), 1e-14);
  EXPECT_EQ(kernels::predict_cylinder_contact(5.0, 1.6, -1.0, 0.0, 2.25), kernels::never);
  // The reflection reverses the normal component times e, keeps the tangential one.
  const double e = 0.8, nx = 0.6, ny = 0.8;  // contact point direction
  const double vx = -2.0, vy = 0.5;
  const kernels::PlanarImpulse dv = kernels::cylinder_reflection(nx * reach, ny * reach, vx, vy, e);
  const double vn = vx * nx + vy * ny, vt = -vx * ny + vy * nx;
  const double ux = vx + dv.dvx, uy = vy + dv.dvy;
  EXPECT_NEAR(ux * nx + uy * ny, -e * vn, 1e-14);
  EXPECT_NEAR(-ux * ny + uy * nx, vt, 1e-14);
  const kernels::PlanarImpulse none = kernels::cylinder_reflection(nx, ny, -vx, -vy, e);
  EXPECT_EQ(none.dvx, 0.0);
  EXPECT_EQ(none.dvy, 0.0);
}

TEST(ImmersedBodies, ASphereBouncesBetweenThePlatesFacesAtTheAnalyticTimes) {
  // Box L = 20, one plate at x = 10, thickness 1: centres are kept out of [9, 11]. A sphere at
  // x = 5 moving at +2 (e = 0.5 at the plate): it meets the -x face at t = 2, leaves at -1,
  // crosses the seam, meets the +x face (at 11 - 20) after 18 more at speed 1: t = 20.
  const Scene s = still_scene("[geometry]\nL = 20\n",
                              {"bodies.plate_x=[10]", "bodies.plate_thickness=1",
                               "bodies.plate_restitution=0.5"});
  std::vector<edmd::EventRecord> log;
  edmd::EdmdOptions o;
  o.event_log = &log;
  CalendarEngine engine(s, one_sphere(5.0, 3.0, 2.0, 0.0), 0.0, o);
  engine.advance_to(2.0 - 1e-9);
  Tally before = engine.take_tally();
  EXPECT_EQ(before.body, 0u);
  engine.advance_to(2.0 + 1e-9);
  Tally first = engine.take_tally();
  EXPECT_EQ(first.body, 1u);
  EXPECT_DOUBLE_EQ(first.body_impulse[0][0], (1.0 + 0.5) * 2.0);  // m (1 + e) |v|
  EXPECT_EQ(first.body_impulse[0][1], 0.0);
  engine.advance_to(20.0 - 1e-9);
  EXPECT_EQ(engine.take_tally().body, 0u);
  engine.advance_to(20.0 + 1e-9);
  Tally second = engine.take_tally();
  EXPECT_EQ(second.body, 1u);
  EXPECT_DOUBLE_EQ(second.body_impulse[0][1], (1.0 + 0.5) * 1.0);
  ParticleSnapshot p;
  engine.snapshot(p);
  EXPECT_NEAR(p.vx[0], 0.5, 1e-15);
  EXPECT_NEAR(p.x[0], 11.0, 1e-8);
  EXPECT_EQ(engine.max_overlap(), 0.0);
}

TEST(ImmersedBodies, ASphereGlancesOffACylinderWithTheAnalyticDeflection) {
  // Cylinder R = 2.5 at (20, 20): reach 3. A sphere from (10, 21.8) at (+1, 0), e = 1: contact
  // at x = 20 - sqrt(9 - 1.8^2) = 17.6 (t = 7.6), normal n = (-0.8, 0.6), so the velocity
  // (1, 0) becomes (1, 0) - 2 (n.v) n = (1 - 2 * 0.64, 2 * 0.48) = (-0.28, 0.96).
  const Scene s = still_scene("[geometry]\nL = 40\n",
                              {"bodies.cylinder_x=[20]", "bodies.cylinder_y=[20]",
                               "bodies.cylinder_radius=2.5", "bodies.cylinder_restitution=1"});
  CalendarEngine engine(s, one_sphere(10.0, 21.8, 1.0, 0.0), 0.0, {});
  engine.advance_to(7.6 - 1e-9);
  EXPECT_EQ(engine.take_tally().body, 0u);
  engine.advance_to(7.6 + 1e-9);
  const Tally t = engine.take_tally();
  ASSERT_EQ(t.body, 1u);
  ParticleSnapshot p;
  engine.snapshot(p);
  EXPECT_NEAR(p.vx[0], -0.28, 1e-12);
  EXPECT_NEAR(p.vy[0], 0.96, 1e-12);
  // The cylinder took the opposite of the sphere's momentum change.
  EXPECT_NEAR(t.body_impulse[0][0], 1.28, 1e-12);
  EXPECT_NEAR(t.body_impulse[0][1], -0.96, 1e-12);
  // Flying on, across the periodic seams, it meets the cylinder's images only where they lie on
  // its line; the overlap validator finds nothing over a long flight.
  std::uint64_t later = 0;
  for (double time = 10; time <= 400; time += 10) {
    engine.advance_to(time);
    ASSERT_EQ(engine.max_overlap(), 0.0) << time;
    later += engine.take_tally().body;
  }
  // Its flights of up to 20 - 3 = 17 sigma between predictions (the cylinder horizon) found
  // the images it met: it bounced off them again, with its speed kept (e = 1).
  EXPECT_GE(later, 1u);
  ParticleSnapshot q;
  engine.snapshot(q);
  EXPECT_NEAR(std::hypot(q.vx[0], q.vy[0]), 1.0, 1e-12);
}

namespace {

/// Scenes with bodies for the reference comparisons: a periodic box with two plates and two
/// cylinders, and a slit with a plate and a cylinder, at A3 and A1.
std::vector<std::pair<std::string, Scene>> body_scenes() {
  const std::pair<const char*, std::vector<std::string>> layouts[] = {
      {"[geometry]\nL = 12\n",
       {"bodies.plate_x=[2, 8]", "bodies.plate_thickness=0.5", "bodies.cylinder_x=[5, 5]",
        "bodies.cylinder_y=[3, 9]", "bodies.cylinder_radius=[0.8, 0.6]"}},
      {"[geometry]\nkind = \"slit\"\nLx = 10\nLy = 8\n",
       {"bodies.plate_x=[5]", "bodies.plate_thickness=0.5", "bodies.cylinder_x=[2.5]",
        "bodies.cylinder_y=[4]", "bodies.cylinder_radius=0.6"}}};
  std::vector<std::pair<std::string, Scene>> out;
  for (const auto& [geometry, bodies] : layouts)
    for (const char* a : {"0.05", "0.002"}) {
      std::vector<std::string> set = bodies;
      set.push_back("particles.density=0.4");
      set.push_back(std::string("driving.amplitude=") + a);
      out.emplace_back(std::string(geometry).substr(11, 12) + " A = " + a,
                       parse_scene(geometry, "t", set));
    }
  return out;
}

}  // namespace

TEST(ImmersedBodies, TheEngineExecutesTheBruteForceEventsWithBodies) {
  // As EdmdReference (test_edmd_reference.cpp): 60 collisions per comparison, from the start
  // and from snapshots in the middle of runs, times to 1e-4 tau0.
  constexpr std::size_t kEvents = 60;
  std::size_t body_events = 0;
  for (const auto& [name, s] : body_scenes()) {
    const double phase = 0.9;
    std::vector<edmd::EventRecord> log;
    edmd::EdmdOptions o;
    o.event_log = &log;
    CalendarEngine engine(s, start(s, phase, 0.0, 5), phase, o);
    ASSERT_EQ(engine.max_overlap(), 0.0) << name;
    const double window = s.driving.amplitude > 0.01 ? 0.25 : 2.5;
    compare_from_mid_run(engine, log, s, phase, 40, window, kEvents, true,
                         [&](BruteForceEdmd& ref, const std::vector<edmd::EventRecord>& fast, int w) {
                           const std::string what = name + ", window " + std::to_string(w);
                           expect_brute_force_events(ref, fast, kEvents, 1e-4, what);
                           body_events += ref.tally().body;
                           ASSERT_LE(engine.max_overlap(), 1e-9) << name;
                         });
  }
  EXPECT_GT(body_events, 500u);  // the comparison did cover body contacts
}

class BodiesInDomains : public ::testing::TestWithParam<int> {};

TEST_P(BodiesInDomains, TwoThreadsExecuteExactlyTheSerialEventsWithBodies) {
  // Bulk box of 48 with two plates and two cylinders, on two strips (a plate inside each, the
  // cylinders near the strip boundaries) or 2 x 2 tiles (a cylinder at a corner zone), windows
  // long enough to force rollbacks.
  const Scene s = parse_scene("[geometry]\nL = 48\n", "t",
                              {"bodies.plate_x=[10, 34]", "bodies.cylinder_x=[23, 46]",
                               "bodies.cylinder_y=[24, 30]", "bodies.cylinder_radius=[3, 2]",
                               "driving.amplitude=0.05"});
  const double phase = 0.4;
  std::vector<edmd::EventRecord> serial_log;
  edmd::EdmdOptions so;
  so.event_log = &serial_log;
  CalendarEngine serial(s, start(s, phase, 0.0, 3), phase, so);
  pedmd::ParallelOptions po;
  po.threads = 2;
  po.event_log = true;
  po.halo = 2;
  po.window_events_per_sphere = 6.0;
  po.window_events = 1e9;
  if (GetParam() == 1) po.tiles_x = po.tiles_y = 2;
  pedmd::ParallelEventDrivenEngine par(s, start(s, phase, 0.0, 3), phase, po);
  ASSERT_EQ(par.domains(), GetParam() == 1 ? 4 : 2);
  for (double t = 0.25; t < 2.0 + 1e-9; t += 0.25) {
    serial.advance_to(t);
    par.advance_to(t);
  }
  auto sorted = [](std::vector<edmd::EventRecord> v) {
    for (auto& e : v)
      if (e.kind == edmd::EventKind::pair && e.i > e.j) std::swap(e.i, e.j);
    std::sort(v.begin(), v.end(), [](const edmd::EventRecord& a, const edmd::EventRecord& b) {
      return std::tie(a.time, a.i, a.j, a.kind) < std::tie(b.time, b.i, b.j, b.kind);
    });
    return v;
  };
  const std::vector<edmd::EventRecord> a = sorted(serial_log), b = sorted(par.event_log());
  ASSERT_GT(a.size(), 20000u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) ASSERT_EQ(a[k], b[k]) << "event " << k;
  EXPECT_GT(par.stats().failed_windows, 0u);
  const Tally ts = serial.take_tally(), tp = par.take_tally();
  EXPECT_EQ(ts.body, tp.body);
  EXPECT_GT(ts.body, 500u);
  for (int k = 0; k < 4; ++k)
    for (int c = 0; c < 2; ++c)
      EXPECT_NEAR(ts.body_impulse[k][c], tp.body_impulse[k][c], 1e-9 * (1 + std::abs(ts.body_impulse[k][c])));
  EXPECT_LE(par.max_overlap(), 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Partitions, BodiesInDomains, ::testing::Values(0, 1),
                         [](const ::testing::TestParamInfo<int>& i) {
                           return std::string(i.param == 1 ? "Tiles2x2" : "Strips");
                         });

TEST(ImmersedBodies, ElasticGasPressesBothFacesAlikeByTheVirialLaw) {
  // Elastic everywhere, plates at rest: an equilibrium gas. Two plates at L/4 and 3L/4 of a
  // periodic box leave two regions of equal width, each filled at the same density: by
  // symmetry the net force on a plate vanishes. Each face's pressure obeys the virial law of
  // its region (the x part; the plates span y): P_face (W - sigma) Ly = N T_x + sum dp_x x_ij /
  // dt, W the face-to-face width (centres stop sigma/2 short of each face). The tally holds
  // the pair virial's xy trace; in a dilute gas its x half differs from the trace's half by
  // the anisotropy near the faces, far below the tolerance. Errors from 8 blocks of the run.
  const Scene s = parse_scene("[geometry]\nL = 60\n", "t",
                              {"bodies.plate_x=[15, 45]", "particles.density=0.1",
                               "driving.amplitude=0", "restitution.pair=1", "restitution.plate=1",
                               "bodies.plate_restitution=1", "collapse.tc=1e-9"});
  const std::vector<FluidRegion> regions = fluid_regions(s);
  ASSERT_EQ(regions.size(), 2u);
  EXPECT_EQ(regions[0].N, regions[1].N);
  CalendarEngine engine(s, start(s, 0.0, 0.0, 8), 0.0, {});
  engine.advance_to(20.0);  // melt the lattice start
  (void)engine.take_tally();
  const int blocks = 8;
  const double block = 100.0;
  std::vector<double> face(blocks), law(blocks), net(blocks), ideal(blocks);
  ParticleSnapshot p;
  const double width = regions[0].x_hi - regions[0].x_lo;  // 29
  const double a_centres = 2 * (width - s.diameter) * s.Ly;
  for (int b = 0; b < blocks; ++b) {
    double tx = 0.0;  // m <vx^2>, the x temperature
    Tally t;
    for (int k = 1; k <= 50; ++k) {
      engine.advance_to(20.0 + b * block + k * block / 50);
      engine.snapshot(p);
      double v2 = 0;
      for (std::size_t i = 0; i < p.size(); ++i) v2 += p.vx[i] * p.vx[i];
      tx += s.mass * v2 / p.size() / 50;
      t += engine.take_tally();
    }
    const double per = 1.0 / (s.Ly * block);
    face[b] = 0.25 * per * (t.body_impulse[0][0] + t.body_impulse[0][1] + t.body_impulse[1][0] +
                            t.body_impulse[1][1]);
    law[b] = (s.N * tx + 0.5 * t.virial / block) / a_centres;
    ideal[b] = s.N * tx / a_centres;
    net[b] = 0.5 * per * ((t.body_impulse[0][0] - t.body_impulse[0][1]) +
                          (t.body_impulse[1][1] - t.body_impulse[1][0]));
  }
  auto mean_err = [](const std::vector<double>& v) {
    double m = 0, m2 = 0;
    for (double x : v) m += x / v.size();
    for (double x : v) m2 += (x - m) * (x - m);
    return std::pair{m, std::sqrt(m2 / (v.size() - 1) / v.size())};
  };
  const auto [pf, ef] = mean_err(face);
  const auto [pl, el] = mean_err(law);
  const auto [pi, ei] = mean_err(ideal);
  const auto [pn, en] = mean_err(net);
  std::printf("    face %.5f +- %.5f, virial law %.5f +- %.5f, ideal %.5f, net %.6f +- %.6f\n", pf,
              ef, pl, el, pi, pn, en);
  EXPECT_NEAR(pf, pl, 4 * std::hypot(ef, el) + 0.005 * pl);
  EXPECT_GT(pf, pi * 1.02);  // the collisions' share is resolved: not just the ideal gas
  EXPECT_NEAR(pn, 0.0, 4 * en);
  EXPECT_LT(en, 0.02 * pf);  // and the zero is a measurement, not noise
  EXPECT_EQ(engine.max_overlap(), 0.0);
}

TEST(ImmersedBodies, SceneRefusesBodiesThatDoNotFitAndEstimatorsThatNeedAnOpenBox) {
  auto refused = [](std::vector<std::string> set, const std::string& field) {
    try {
      parse_scene("[geometry]\nL = 40\n", "t", set);
    } catch (const SceneError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted: " << set.front();
  };
  refused({"bodies.plate_x=[10, 10.5]"}, "bodies.plate_x");
  refused({"bodies.plate_x=[45]"}, "bodies.plate_x");
  refused({"bodies.plate_thickness=0", "bodies.plate_x=[10]"}, "bodies.plate_thickness");
  refused({"bodies.cylinder_x=[10]", "bodies.cylinder_y=[10, 20]"}, "bodies.cylinder_y");
  refused({"bodies.cylinder_x=[10]", "bodies.cylinder_y=[10]", "bodies.cylinder_radius=12"},
          "bodies.cylinder_radius");
  refused({"bodies.cylinder_x=[10, 11.5]", "bodies.cylinder_y=[10, 10]"}, "bodies.cylinder_x");
  refused({"bodies.plate_x=[10]", "bodies.cylinder_x=[11]", "bodies.cylinder_y=[5]"}, "bodies.cylinder_x");
  refused({"bodies.plate_x=[10]", "observers.structure_factor=true"}, "observers.structure_factor");
  refused({"bodies.plate_x=[10]", "observers.correlation_times=[1]"}, "observers.correlation_times");
  refused({"bodies.plate_x=[10]", "run.engine=\"soft\""}, "run.engine");
  // A rectangle only with bodies; the density counts the open area: two plates of thickness 2
  // in a box of 40 leave 36 x 40.
  refused({"geometry.Lx=40", "geometry.Ly=20"}, "geometry.L");
  const Scene s = parse_scene("[geometry]\nL = 40\n", "t",
                              {"bodies.plate_x=[10, 30]", "bodies.plate_thickness=2",
                               "particles.density=0.5"});
  EXPECT_EQ(s.N, 720u);
  EXPECT_DOUBLE_EQ(s.area(), 36.0 * 40.0);
  // The canonical TOML carries the bodies.
  const Scene back = parse_scene(scene_to_toml(s), "t", {});
  EXPECT_EQ(back.bodies.plate_x, s.bodies.plate_x);
  EXPECT_EQ(back.bodies.plate_thickness, 2.0);
}
