#pragma once
// The obviously-correct event-driven reference the engine is tested against: no cells, no
// calendar, no cached predictions. Before every event it advances every sphere to the common
// time, predicts every pair (all periodic images), every plate contact (full search, no
// horizon), every side-wall contact and every immersed body's contact afresh (all images),
// and executes the earliest. O(N^2) per event,
// so only for a few dozen spheres. It shares the engines' kernels and collision rules (tested
// on their own against analytic cases and brute-force scans); what it checks is the engines'
// bookkeeping: cells and crossings, the calendar, the runner-up and stale-prediction rules,
// the deferred plate searches, the joint scans after a pair collision.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/edmd/collision_rules.hpp"
#include "core/edmd/event_constants.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/engine.hpp"
#include "kernels/pair_collision.hpp"
#include "kernels/plate_contact.hpp"
#include "kernels/wall_contact.hpp"
#include "tests/edmd_test_util.hpp"

namespace shaker::testing {

class BruteForceEdmd {
 public:
  BruteForceEdmd(const Scene& scene, const ParticleSnapshot& initial, double phase)
      : k_(edmd::EventConstants::of(scene, phase, 0.0)), t_(initial.time) {
    for (std::size_t i = 0; i < initial.size(); ++i) {
      spheres_.push_back({initial.x[i], initial.y[i], initial.z[i], initial.vx[i], initial.vy[i],
                          initial.vz[i], t_, 0, 0});
      edmd::Plan p{};
      p.last_collision = -kernels::never;
      plans_.push_back(p);
    }
  }

  /// Executes the earliest event of the whole system and returns it (kind none: nothing left).
  edmd::EventRecord step() {
    const std::uint32_t n = static_cast<std::uint32_t>(spheres_.size());
    double best = kernels::never;
    edmd::EventRecord ev{best, 0, 0, edmd::EventKind::none};
    std::uint8_t side = 0;
    const int images_x = k_.slit ? 0 : 1;
    for (std::uint32_t i = 0; i < n; ++i) {
      const edmd::Sphere& a = spheres_[i];
      for (std::uint32_t j = i + 1; j < n; ++j) {
        const edmd::Sphere& b = spheres_[j];
        for (int ix = -images_x; ix <= images_x; ++ix)
          for (int iy = -1; iy <= 1; ++iy) {
            const double s = kernels::predict_pair_collision(
                a.x - b.x - ix * k_.rules.Lx, a.y - b.y - iy * k_.rules.Ly, a.z - b.z,
                a.vx - b.vx, a.vy - b.vy, a.vz - b.vz, k_.sigma2);
            if (t_ + s < best) {
              best = t_ + s;
              ev = {best, i, j, edmd::EventKind::pair};
            }
          }
      }
      const kernels::PlateContact pc =
          kernels::predict_plate_contact(t_, a.z, a.vz, k_.g, t_, k_.gap, k_.drive);
      if (pc.time < best) {
        best = pc.time;
        ev = {best, i, i, edmd::EventKind::plate};
        side = static_cast<std::uint8_t>(pc.side);
      }
      if (k_.slit) {
        std::uint8_t w = 0;
        const double s = kernels::predict_interval_exit(a.x, a.vx, k_.wall_lo, k_.wall_hi, w);
        if (t_ + s < best) {
          best = t_ + s;
          ev = {best, i, i, edmd::EventKind::wall};
          side = w;
        }
      }
      body_contacts(a, i, best, ev, side);
    }
    if (ev.kind == edmd::EventKind::none) return ev;
    t_ = best;
    for (edmd::Sphere& s : spheres_) edmd::advance_flight(s, t_, k_.g);
    edmd::Sphere& a = spheres_[ev.i];
    edmd::Plan& p = plans_[ev.i];
    switch (ev.kind) {
      case edmd::EventKind::pair:
        edmd::collide_pair_at_contact(a, spheres_[ev.j], p, plans_[ev.j], t_, k_.rules, tally_);
        break;
      case edmd::EventKind::plate:
        p.plate_side = side;
        edmd::collide_plate_at_contact(a, p, t_, k_.drive, k_.rules, tally_);
        break;
      default:
        p.wall_side = side;
        if (edmd::is_body_code(side))
          edmd::collide_body_at_contact(a, p, t_, *k_.bodies, k_.rules, tally_);
        else
          edmd::collide_wall_at_contact(a, p, t_, k_.rules, tally_);
        break;
    }
    return ev;
  }

  const Tally& tally() const { return tally_; }

  /// The time of sphere i's previous collision, for the TC model of a reference started from
  /// a snapshot in the middle of a run (the snapshot does not carry it).
  void set_last_collision(std::uint32_t i, double t) { plans_[i].last_collision = t; }

 private:
  /// Immersed bodies, without the engine's shortcuts: the position wrapped into the box and
  /// every periodic image of every face and cylinder within one box length tried.
  void body_contacts(const edmd::Sphere& a, std::uint32_t i, double& best, edmd::EventRecord& ev,
                     std::uint8_t& side) const {
    if (!k_.bodies) return;
    const edmd::BodySet& b = *k_.bodies;
    const double xw = k_.slit ? a.x : a.x - b.Lx * std::floor(a.x / b.Lx);
    const double yw = a.y - b.Ly * std::floor(a.y / b.Ly);
    const int images_x = k_.slit ? 0 : 1;
    auto take = [&](double s, std::uint8_t code) {
      if (t_ + s < best) {
        best = t_ + s;
        ev = {best, i, i, edmd::EventKind::wall};
        side = code;
      }
    };
    for (int k = 0; k < b.plates; ++k)
      for (int ix = -images_x; ix <= images_x; ++ix) {
        const double lo = b.plate_lo[k] + ix * b.Lx, hi = b.plate_hi[k] + ix * b.Lx;
        if (a.vx > 0 && xw <= lo) take((lo - xw) / a.vx, edmd::body_code(k, 0));
        if (a.vx < 0 && xw >= hi) take((xw - hi) / -a.vx, edmd::body_code(k, 1));
      }
    for (int k = 0; k < b.cylinders; ++k)
      for (int ix = -images_x; ix <= images_x; ++ix)
        for (int iy = -1; iy <= 1; ++iy)
          take(kernels::predict_pair_collision(xw - b.cyl_x[k] - ix * b.Lx, yw - b.cyl_y[k] - iy * b.Ly,
                                               0.0, a.vx, a.vy, 0.0, b.cyl_reach2[k]),
               edmd::body_code(b.plates + k, 0));
  }

  edmd::EventConstants k_;
  double t_;
  std::vector<edmd::Sphere> spheres_;
  std::vector<edmd::Plan> plans_;
  Tally tally_;
};

/// Runs the reference and asserts that its first `events` events are `fast`'s first ones:
/// the same kind, the same spheres (a pair in either order), times within `tolerance`.
inline void expect_brute_force_events(BruteForceEdmd& ref, const std::vector<edmd::EventRecord>& fast,
                                      std::size_t events, double tolerance, const std::string& what) {
  ASSERT_GE(fast.size(), events) << what;
  for (std::size_t k = 0; k < events; ++k) {
    const edmd::EventRecord r = ref.step();
    ASSERT_EQ(static_cast<int>(fast[k].kind), static_cast<int>(r.kind)) << what << ", event " << k;
    ASSERT_EQ(std::minmax(fast[k].i, fast[k].j), std::minmax(r.i, r.j)) << what << ", event " << k;
    ASSERT_NEAR(fast[k].time, r.time, tolerance) << what << ", event " << k;
  }
}

/// The engine against the reference from the middle of a run, `windows` times: the engine runs
/// `window` tau0 further (before every comparison, or from the second on if `first_at_start`),
/// the reference starts from its snapshot with each sphere's last collision time (the TC model
/// needs it), the engine executes `events` more collisions, and `compare(ref, collisions, w)`
/// judges them. `log` is the engine's event log.
template <class Compare>
void compare_from_mid_run(CalendarEngine& engine, const std::vector<edmd::EventRecord>& log, const Scene& s,
                          double phase, int windows, double window, std::size_t events, bool first_at_start,
                          Compare&& compare) {
  std::vector<double> last_collision(s.N, -kernels::never);
  std::size_t seen = 0;
  for (int w = 0; w < windows; ++w) {
    if (w > 0 || !first_at_start) engine.advance_to((log.empty() ? 0.0 : log.back().time) + window);
    for (; seen < log.size(); ++seen) {
      const edmd::EventRecord& e = log[seen];
      if (e.kind != edmd::EventKind::cell) last_collision[e.i] = last_collision[e.j] = e.time;
    }
    ParticleSnapshot p;
    engine.snapshot(p);
    BruteForceEdmd ref(s, p, phase);
    for (std::uint32_t i = 0; i < s.N; ++i) ref.set_last_collision(i, last_collision[i]);
    const std::size_t from = log.size();
    while (collisions(log, from).size() < events) engine.step();
    compare(ref, collisions(log, from), w);
  }
}

}  // namespace shaker::testing
