// The event-driven engine against the brute-force reference (brute_force_edmd.hpp): the same
// collisions, in the same order, at the same times, from the same state. Both compute the
// same events with different roundoff (a plate contact is found within its 2e-11 sigma gap
// tolerance from different starting points), and in a hard-sphere fluid such differences grow
// by orders of magnitude with every few collisions per sphere, most of all at near-grazing
// ones. Measured over these scenes (32 and 24 spheres) from the start: from ~1e-12, the largest
// drift of the event times is 6e-8 after 60 collisions, 2e-6 after 100 and 8e-6 after 200,
// and the sequences part after about 300. So each comparison covers the first kEvents = 60
// collisions from a common state (2-4 per sphere), many times over: from the start (96 runs)
// and from 800 snapshots in the middle of runs (up to t = 500, across clock rebases), where
// the engine's cached predictions (runner-ups, deferred plate searches, stale pairs) have
// matured. In those windows the drift reaches 2e-6 in the cold A1 layers (slow relative
// motion turns a position error into a larger time error); the tolerance is 50 times that.
// Breaking the crossing scans or the resumption of deferred plate searches fails both tests.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "brute_force_edmd.hpp"
#include "edmd_test_util.hpp"

using namespace shaker;
using namespace shaker::testing;

namespace {

constexpr std::size_t kEvents = 60;
constexpr double kTimeTolerance = 1e-4;  // tau0

void expect_same_events(BruteForceEdmd& ref, const std::vector<edmd::EventRecord>& fast,
                        const std::string& what) {
  expect_brute_force_events(ref, fast, kEvents, kTimeTolerance, what);
}

/// The scenes: a bulk box and a slit, at A3 (hot, a collision every 0.04 tau0 per sphere)
/// and A1 (a cold layer near the bottom plate, slow flights, long-lived predictions).
std::vector<std::pair<std::string, Scene>> scenes() {
  const std::pair<const char*, const char*> geometries[] = {
      {"bulk", "[geometry]\nL = 8\n"}, {"slit", "[geometry]\nkind = \"slit\"\nLx = 6\nLy = 8\n"}};
  std::vector<std::pair<std::string, Scene>> out;
  for (const auto& [name, toml] : geometries)
    for (const char* a : {"0.05", "0.002"})
      out.emplace_back(std::string(name) + " A = " + a,
                       parse_scene(toml, "t", {"particles.density=0.5",
                                               std::string("driving.amplitude=") + a}));
  return out;
}

}  // namespace

TEST(EdmdReference, FromTheStartTheEngineExecutesTheBruteForceEvents) {
  for (const auto& [name, s] : scenes()) {
    for (std::uint64_t seed = 1; seed <= 24; ++seed) {
      const double phase = 0.5 * static_cast<double>(seed);
      const ParticleSnapshot p0 = start(s, phase, 0.0, seed);
      std::vector<edmd::EventRecord> log;
      edmd::EdmdOptions o;
      o.event_log = &log;
      CalendarEngine engine(s, p0, phase, o);
      while (collisions(log, 0).size() < kEvents) engine.step();
      BruteForceEdmd ref(s, p0, phase);
      expect_same_events(ref, collisions(log, 0), name + ", seed " + std::to_string(seed));
    }
  }
}

TEST(EdmdReference, InTheMiddleOfARunTheEngineExecutesTheBruteForceEvents) {
  for (const auto& [name, s] : scenes()) {
    const double phase = 1.3;
    std::vector<edmd::EventRecord> log;
    edmd::EdmdOptions o;
    o.event_log = &log;
    CalendarEngine engine(s, start(s, phase, 0.0, 11), phase, o);
    // A3 runs ~30 collisions per sphere per tau0, A1 ~3: windows of ~8 collisions per sphere.
    const double window = s.driving.amplitude > 0.01 ? 0.25 : 2.5;
    compare_from_mid_run(engine, log, s, phase, 200, window, kEvents, false,
                         [&](BruteForceEdmd& ref, const std::vector<edmd::EventRecord>& fast, int w) {
                           expect_same_events(ref, fast, name + ", window " + std::to_string(w + 1));
                         });
  }
}
