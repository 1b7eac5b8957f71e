// Stability at the extremes (issue: engine): every case runs to its end without stall or
// overlap, with a bounded event rate. The bound is the one stated in docs/physics.md:
// events per sphere per tau0 <= 2 / (e_min tc) + 400 (TC chattering + collisions + cell
// crossings at the most violent driving, A = 0.2 sigma).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "edmd_test_util.hpp"

using namespace shaker;
using namespace shaker::testing;

namespace {

struct Extreme {
  const char* name;
  std::string geometry;
  std::vector<std::string> sets;
};

double event_rate_bound(const Scene& s) {
  const double e = std::min({s.restitution.pair, s.restitution.plate, s.restitution.wall});
  return 2.0 / (e * s.collapse.tc) + 400.0;
}

void run_extreme(const Extreme& x, double t_end) {
  SCOPED_TRACE(x.name);
  Scene s = parse_scene(x.geometry, x.name, x.sets);
  CalendarEngine engine(s, start(s, 0.7, 0.0, 21), 0.7);
  for (double t = 1.0; t <= t_end; t += 1.0) {
    engine.advance_to(t);  // a stall throws; an overlap is caught below
    ASSERT_LE(engine.max_overlap(), 1e-9) << "t = " << t;
  }
  engine.take_tally();
  const Tally& n = engine.totals();
  const double per_sphere = (n.pair + n.plate + n.wall + n.cell) / (s.N * t_end);
  EXPECT_LE(per_sphere, event_rate_bound(s)) << "events per sphere per tau0";
  std::printf("[ rate     ] %-22s %8.1f events per sphere per tau0 (bound %.0f)\n", x.name, per_sphere,
              event_rate_bound(s));
}

}  // namespace

TEST(EdmdStability, RestitutionAndAmplitudeExtremes) {
  for (const char* e : {"0.5", "1.0"})
    for (const char* a : {"0", "0.2"}) {
      const std::string name = std::string("e=") + e + " A=" + a;
      run_extreme({name.c_str(), "[geometry]\nL = 16\n",
                   {std::string("restitution.pair=") + e, std::string("restitution.plate=") + e,
                    std::string("driving.amplitude=") + a, "collapse.tc=1e-3"}},
                  10.0);
    }
}

TEST(EdmdStability, CloseToPackingDensity) {
  run_extreme({"rho=1.0", "[geometry]\nL = 16\n", {"particles.density=1.0", "driving.amplitude=0.05"}}, 5.0);
}

TEST(EdmdStability, NarrowestSlit) {
  run_extreme({"slit Lx=1.5", "[geometry]\nkind = \"slit\"\nLx = 1.5\nLy = 60\n",
               {"driving.amplitude=0.05"}}, 20.0);
  run_extreme({"slit Lx=1.5 A=0.2", "[geometry]\nkind = \"slit\"\nLx = 1.5\nLy = 60\n",
               {"driving.amplitude=0.2", "restitution.wall=0.5"}}, 10.0);
}

TEST(EdmdStability, StaticPlatesBringEverySphereToRestOnTheBottom) {
  // e = 0.5, A = 0: every sphere bounces down into the TC regime, whose residual hop has
  // height g tc^2 / 8 and speed g tc / 2 (docs/physics.md): "at rest" to that accuracy.
  Scene s = parse_scene("[geometry]\nL = 16\n", "rest",
                        {"restitution.pair=0.5", "restitution.plate=0.5", "driving.amplitude=0",
                         "collapse.tc=1e-3", "particles.density=0.3"});
  CalendarEngine engine(s, start(s, 0.0, 0.0, 4), 0.0);
  engine.advance_to(40.0);
  ParticleSnapshot p;
  engine.snapshot(p);
  const double z_lo = -0.5 * s.Lz + 0.5 * s.diameter;
  const double tc = s.collapse.tc;
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_LE(p.z[i] - z_lo, 0.125 * tc * tc * 1.01 + 1e-12) << "sphere " << i;
    ASSERT_LE(std::abs(p.vz[i]), 0.5 * tc * 1.01) << "sphere " << i;
  }
  EXPECT_LE(engine.max_overlap(), 1e-9);
}

TEST(EdmdLongRun, NoOverlapAtA1AndA3BulkAndSlit) {
  for (const char* geom : {"[geometry]\nL = 30\n", "[geometry]\nkind = \"slit\"\nLx = 10\nLy = 40\n"})
    for (const char* a : {"0.002", "0.05"}) {
      SCOPED_TRACE(std::string(geom) + a);
      Scene s = parse_scene(geom, "long", {std::string("driving.amplitude=") + a});
      CalendarEngine engine(s, start(s, 1.3, 0.0, 8), 1.3);
      for (double t = 25.0; t <= 200.0; t += 25.0) {
        engine.advance_to(t);
        ASSERT_LE(engine.max_overlap(), 1e-9) << "t = " << t;
      }
      engine.take_tally();
      EXPECT_GT(engine.totals().pair, 10'000u);
    }
}
