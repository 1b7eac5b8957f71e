// Tests of kernels/plate_contact.hpp: sphere-plate contact times for vibrated plates.
//
// The central check is against an independent brute-force reference (a fine scan of both gap
// functions with std::sin, local-minimum detection and bisection) on >= 1e5 random cases,
// including constructed grazing contacts. The kernel's contract, asserted case by case:
//   * never later than the true earliest contact (reference + 1e-9; at an exact tangency, whose
//     root is defined only to ~1e-9 by the 1e-16 rounding of the gap, later only if the gap stays
//     above -1e-13 in between: no penetration beyond roundoff),
//   * the gap of the reported plate at the reported time is in [-1e-12, 1e-10] (touching),
//   * for transversal contacts the same root (>= reference - 1e-6) on the same side;
//     it may be earlier only at a near-graze, where the gap is <= 1e-10 with ~zero slope.
#include "kernels/plate_contact.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace {

using shaker::kernels::plate_acceleration;
using shaker::kernels::plate_offset;
using shaker::kernels::plate_velocity;
using shaker::kernels::PlateContact;
using shaker::kernels::PlateDrive;
using shaker::kernels::PlateGap;
using shaker::kernels::PlateSide;
using shaker::kernels::predict_plate_contact;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;
constexpr double kOmega = 50.0;
const PlateGap kGap{-0.5, 0.5};  // Lz = 2 sigma

struct Case {
  double t0, z0, vz, g, t_from;
  PlateGap gap;
  PlateDrive drive;
};

PlateContact run(const Case& c) {
  return predict_plate_contact(c.t0, c.z0, c.vz, c.g, c.t_from, c.gap, c.drive);
}

int iterations_of(const Case& c) {
  int it = 0;
  shaker::kernels::detail::predict_plate_contact_impl(c.t0, c.z0, c.vz, c.g, c.t_from, c.gap,
                                                      c.drive, it);
  return it;
}

// ---- The public formulas (absolute time t), as the engine evaluates them -----------------------
double z_at(const Case& c, double t) {
  const double s = t - c.t0;
  return c.z0 + c.vz * s - 0.5 * c.g * s * s;
}
double v_at(const Case& c, double t) { return c.vz - c.g * (t - c.t0); }
double gap_of(const Case& c, PlateSide side, double t) {
  return side == PlateSide::bottom ? z_at(c, t) - c.gap.z_lo - plate_offset(c.drive, t)
                                   : c.gap.z_hi + plate_offset(c.drive, t) - z_at(c, t);
}
double gap_rate_of(const Case& c, PlateSide side, double t) {
  return side == PlateSide::bottom ? v_at(c, t) - plate_velocity(c.drive, t)
                                   : plate_velocity(c.drive, t) - v_at(c, t);
}

// ---- Brute-force reference -----------------------------------------------------------------
// A gap function of tau = t - t0 and its derivative.
struct GapFn {
  std::function<double(double)> f;
  std::function<double(double)> df;
};

GapFn plain_gap(const Case& c, PlateSide side) {
  return {[c, side](double tau) { return gap_of(c, side, c.t0 + tau); },
          [c, side](double tau) { return gap_rate_of(c, side, c.t0 + tau); }};
}

// Right after a contact with `side` at tau = 0: R(tau) = G(tau) - G(0) + max(G(0), 0), with the
// difference of sines written as a product so that R keeps full relative accuracy at tiny tau
// (a sphere leaving at 1e-8 comes back after ~1e-10 with gaps of ~1e-18).
GapFn relative_gap(const Case& c, PlateSide side) {
  const double g0 = gap_of(c, side, c.t0);
  const double shift = std::max(g0, 0.0);
  const double sg = side == PlateSide::bottom ? 1.0 : -1.0;
  const double th0 = c.drive.omega * c.t0 + c.drive.phase;
  const double A = c.drive.amplitude, w = c.drive.omega;
  return {[=](double tau) {
            const double dz = c.vz * tau - 0.5 * c.g * tau * tau;
            const double dsin = 2.0 * std::cos(th0 + 0.5 * w * tau) * std::sin(0.5 * w * tau);
            return sg * (dz - A * dsin) + shift;
          },
          [=](double tau) {
            return sg * (c.vz - c.g * tau - A * w * std::cos(th0 + w * tau));
          }};
}

struct Root {
  double tau = kInf;   // root, tau = t - t0
  double slope = 0.0;  // gap'(root)
};

// Bisection of f on [lo, hi] with f(lo) > 0 >= f(hi); returns hi (first point known to touch).
double bisect_root(const GapFn& G, double lo, double hi) {
  for (int i = 0; i < 200 && hi - lo > 1e-13; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (G.f(mid) > 0.0 ? lo : hi) = mid;
  }
  return hi;
}

// Scans the points x[0] < x[1] < ... (G(x[0]) > 0 assumed) for the first root: a sign change,
// or a local minimum (G' from - to +) at which G <= 0. Returns the root or +inf.
Root scan_points(const GapFn& G, const std::vector<double>& x) {
  double d0 = G.df(x[0]);
  for (std::size_t i = 1; i < x.size(); ++i) {
    const double f1 = G.f(x[i]), d1 = G.df(x[i]);
    double hi = kInf;
    if (f1 <= 0.0) {
      hi = x[i];
    } else if (d0 < 0.0 && d1 > 0.0) {
      double a = x[i - 1], b = x[i];  // minimum of G in (a, b): bisect on G'
      for (int k = 0; k < 200; ++k) {
        const double m = 0.5 * (a + b);
        if (m <= a || m >= b) break;
        (G.df(m) < 0.0 ? a : b) = m;
      }
      if (G.f(a) <= 0.0) hi = a;
    }
    if (hi < kInf) {
      const double r = bisect_root(G, x[i - 1], hi);
      return {r, G.df(r)};
    }
    d0 = d1;
  }
  return {};
}

struct Reference {
  double tau = kInf;
  PlateSide side = PlateSide::none;
  double slope = 0.0;
};

// Earliest root of the two gap functions on [tau_start, tau_cap], scanning with step h only where
// the sphere's height range over a coarse cell reaches a plate's band [z_rest - |A|, z_rest + |A|]
// (elsewhere that gap is positive). `pre` holds optional extra leading scan points per side.
Reference reference(const Case& c, const GapFn& Gb, const GapFn& Gt, double tau_start,
                    double tau_cap, const std::vector<double>& pre_b = {},
                    const std::vector<double>& pre_t = {}) {
  const double a = std::abs(c.drive.amplitude);
  const double margin = 1e-9;
  const double h = 1e-5;  // scan step (local minima are detected too, so no root pair hides in a step)
  Reference best;
  auto consider = [&](const Root& r, PlateSide side) {
    if (r.tau < best.tau) best = {r.tau, side, r.slope};
  };
  if (pre_b.size() > 1) consider(scan_points(Gb, pre_b), PlateSide::bottom);
  if (pre_t.size() > 1) consider(scan_points(Gt, pre_t), PlateSide::top);
  double t = tau_start;
  double cell = 1e-3;
  std::vector<double> pts;
  while (t < tau_cap && t < best.tau) {
    const double t1 = t + cell;
    // Height range of the parabola over [t, t1] (exact: end points and apex).
    auto z = [&](double tau) { return c.z0 + c.vz * tau - 0.5 * c.g * tau * tau; };
    double zmin = std::min(z(t), z(t1)), zmax = std::max(z(t), z(t1));
    if (c.g > 0.0) {
      const double apex = c.vz / c.g;
      if (apex > t && apex < t1) zmax = std::max(zmax, z(apex));
    }
    const bool near_b = zmin <= c.gap.z_lo + a + margin && zmax >= c.gap.z_lo - a - margin;
    const bool near_t = zmax >= c.gap.z_hi - a - margin && zmin <= c.gap.z_hi + a + margin;
    if ((near_b || near_t) && cell > 1e-3) {
      cell *= 0.5;  // refine before scanning
      continue;
    }
    if (near_b || near_t) {
      pts.clear();
      const int n = static_cast<int>(std::ceil((t1 - t) / h));
      for (int i = 0; i <= n; ++i) pts.push_back(i == n ? t1 : t + (t1 - t) * i / n);
      if (near_b) consider(scan_points(Gb, pts), PlateSide::bottom);
      if (near_t) consider(scan_points(Gt, pts), PlateSide::top);
      cell = 1e-3;
    } else {
      cell = std::min(2.0 * cell, 10.0);
    }
    t = t1;
  }
  return best;
}

Reference reference_plain(const Case& c, double tau_cap = 1e5) {
  return reference(c, plain_gap(c, PlateSide::bottom), plain_gap(c, PlateSide::top),
                   c.t_from - c.t0, c.t_from - c.t0 + tau_cap);
}

// ---- Checking one case against its reference ---------------------------------------------------
struct Stats {
  long cases = 0, failures = 0, early_grazes = 0, transversal = 0, roundoff_tangencies = 0;
  double max_late = 0.0;       // max (ours - reference), except roundoff-level tangencies
  double max_early = 0.0;      // max (reference - ours), transversal cases
  double max_gap = -kInf, min_gap = kInf;
  long iterations = 0;
  int max_iterations = 0;
  std::vector<std::string> messages;
  void fail(const std::string& m) {
    ++failures;
    if (messages.size() < 12) messages.push_back(m);
  }
};

std::string describe(const Case& c, const PlateContact& got, const Reference& ref) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "t0=%.17g z0=%.17g vz=%.17g g=%g t_from=%.17g A=%g w=%g phase=%.17g | got t=%.17g "
                "side=%d | ref t=%.17g side=%d slope=%.3g",
                c.t0, c.z0, c.vz, c.g, c.t_from, c.drive.amplitude, c.drive.omega, c.drive.phase,
                got.time, static_cast<int>(got.side), c.t0 + ref.tau, static_cast<int>(ref.side),
                ref.slope);
  return buf;
}

// Lateness is tolerated beyond 1e-9 only where the reference root is a tangency at the roundoff
// level: the gap between the reference root and the returned time never drops below -1e-13
// (an exact graze, constructed with delta = 0, has a root position ill-defined by ~1e-9 when
// the gap itself carries 1e-16 of rounding).
double min_gap_between(const GapFn& G, double tau_a, double tau_b) {
  double m = kInf;
  for (int i = 0; i <= 256; ++i) m = std::min(m, G.f(tau_a + (tau_b - tau_a) * i / 256.0));
  return m;
}

void check(const Case& c, const Reference& ref, Stats& st, const GapFn* Gb = nullptr,
           const GapFn* Gt = nullptr) {
  const PlateContact got = run(c);
  const int it = iterations_of(c);
  ++st.cases;
  st.iterations += it;
  st.max_iterations = std::max(st.max_iterations, it);
  const double ref_t = c.t0 + ref.tau;
  if (!(got.time < kInf)) {
    if (ref.tau < kInf) st.fail("no contact returned, reference has one: " + describe(c, got, ref));
    return;
  }
  if (got.side == PlateSide::none) st.fail("finite time without side: " + describe(c, got, ref));
  if (got.time < c.t_from) st.fail("time before t_from: " + describe(c, got, ref));
  if (ref.tau < kInf) {
    if (got.time > ref_t + 1e-9) {
      const GapFn plain = plain_gap(c, ref.side);
      const GapFn* G = ref.side == PlateSide::bottom ? Gb : Gt;
      const double pen = min_gap_between(G ? *G : plain, ref.tau, got.time - c.t0);
      if (pen < -1e-13) {
        char b[96];
        std::snprintf(b, sizeof b, "later than the reference, penetration %.3g: ", pen);
        st.fail(b + describe(c, got, ref));
      }
      ++st.roundoff_tangencies;
    } else {
      st.max_late = std::max(st.max_late, got.time - ref_t);
    }
  }
  const double gp = gap_of(c, got.side, got.time);
  st.max_gap = std::max(st.max_gap, gp);
  st.min_gap = std::min(st.min_gap, gp);
  if (!(gp >= -1e-12 && gp <= 1e-10)) {
    char b[64];
    std::snprintf(b, sizeof b, "gap %.3g out of [-1e-12, 1e-10]: ", gp);
    st.fail(b + describe(c, got, ref));
  }
  const bool early = !(ref.tau < kInf) || got.time < ref_t - 1e-6;
  if (early) {
    // Only a near-graze may be reported before the reference root: touching (checked above) and
    // with a vanishing relative velocity.
    ++st.early_grazes;
    const double rate = gap_rate_of(c, got.side, got.time);
    if (std::abs(rate) > 1e-3) {
      char b[64];
      std::snprintf(b, sizeof b, "early by %.3g with gap rate %.3g: ", ref_t - got.time, rate);
      st.fail(b + describe(c, got, ref));
    }
  } else if (std::abs(ref.slope) >= 1e-3) {
    ++st.transversal;
    st.max_early = std::max(st.max_early, ref_t - got.time);
    if (got.side != ref.side) st.fail("side differs: " + describe(c, got, ref));
  }
}

void report(const char* name, const Stats& st) {
  std::printf(
      "[%s] cases %ld, transversal %ld, early near-grazes %ld, roundoff-level tangencies %ld, "
      "failures %ld\n    max(ours - ref) %.3g, max(ref - ours) transversal %.3g, gap in [%.3g, %.3g], "
      "iterations mean %.3f max %d\n",
      name, st.cases, st.transversal, st.early_grazes, st.roundoff_tangencies, st.failures, st.max_late, st.max_early,
      st.min_gap, st.max_gap, static_cast<double>(st.iterations) / std::max(1L, st.cases),
      st.max_iterations);
  for (const auto& m : st.messages) std::printf("    FAIL %s\n", m.c_str());
}

// ---- Plate motion helpers -------------------------------------------------------------------
TEST(PlateMotion, VelocityAndAccelerationAreDerivativesOfTheOffset) {
  const PlateDrive d{0.05, kOmega, 0.4};
  for (double t : {0.0, 0.37, 12.9, 1000.01}) {
    const double h = 1e-6;
    EXPECT_NEAR(plate_velocity(d, t),
                (plate_offset(d, t + h) - plate_offset(d, t - h)) / (2 * h), 1e-6);
    EXPECT_NEAR(plate_acceleration(d, t),
                (plate_velocity(d, t + h) - plate_velocity(d, t - h)) / (2 * h), 1e-4);
  }
  EXPECT_NEAR(plate_offset(d, (0.5 * kPi - 0.4) / kOmega), 0.05, 1e-15);  // top of the stroke
}

// ---- Static plates: analytic bouncing-ball times ------------------------------------------------
TEST(PlateContactStatic, DropFromRestHitsBottomAtUnitTime) {
  const PlateDrive still{0.0, kOmega, 0.3};
  const auto c = predict_plate_contact(0.0, 0.0, 0.0, 1.0, 0.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time, 1.0, 1e-15);  // 0.5 = t^2 / 2
}

TEST(PlateContactStatic, ThrowUpHitsTop) {
  const PlateDrive still{0.0, kOmega, 0.0};
  // z = 2 s - s^2/2 = 0.5  ->  s = 2 - sqrt(3)
  const auto c = predict_plate_contact(3.0, 0.0, 2.0, 1.0, 3.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::top);
  EXPECT_NEAR(c.time - 3.0, 2.0 - std::sqrt(3.0), 1e-14);
}

TEST(PlateContactStatic, ThrowUpBelowTopFallsBackToBottom) {
  const PlateDrive still{0.0, kOmega, 0.0};
  // apex 0.125 < 0.5; 0.5 s - s^2/2 = -0.5  ->  s = (1 + sqrt 5) / 2
  const auto c = predict_plate_contact(0.0, 0.0, 0.5, 1.0, 0.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time, 0.5 * (1.0 + std::sqrt(5.0)), 1e-14);
}

TEST(PlateContactStatic, BounceOffBottomReturnsNextBounce) {
  const PlateDrive still{0.0, kOmega, 0.0};
  for (double v : {1e-8, 1e-4, 0.3, 1.0}) {
    const auto c = predict_plate_contact(7.0, -0.5, v, 1.0, 7.0, kGap, still);
    EXPECT_EQ(c.side, PlateSide::bottom);
    EXPECT_NEAR(c.time - 7.0, 2.0 * v, 1e-14) << v;  // flight time 2 v / g
  }
  // Roundoff-sized penetration while leaving still counts as leaving.
  const auto c = predict_plate_contact(0.0, -0.5 - 1e-15, 1e-3, 1.0, 0.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time, 2e-3, 1e-11);
}

TEST(PlateContactStatic, RestingOrApproachingOnThePlateIsContactNow) {
  const PlateDrive still{0.0, kOmega, 0.0};
  for (double v : {0.0, -1e-8, -1.0}) {
    const auto d = predict_plate_contact(1.0, -0.5, v, 1.0, 1.0, kGap, still);
    EXPECT_EQ(d.side, PlateSide::bottom);
    EXPECT_EQ(d.time, 1.0) << v;
  }
}

TEST(PlateContactStatic, TopBounceAndZeroGravity) {
  const PlateDrive still{0.0, kOmega, 0.0};
  // Reflected off the top with vz = -0.3: 0.5 - 0.3 s - s^2/2 = -0.5  ->  s = -0.3 + sqrt(2.09)
  auto c = predict_plate_contact(0.0, 0.5, -0.3, 1.0, 0.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time, -0.3 + std::sqrt(2.09), 1e-14);
  // g = 0: straight lines.
  c = predict_plate_contact(0.0, 0.0, -1.0, 0.0, 0.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time, 0.5, 1e-15);
  c = predict_plate_contact(2.0, 0.1, 0.8, 0.0, 2.5, kGap, still);
  EXPECT_EQ(c.side, PlateSide::top);
  EXPECT_NEAR(c.time, 2.5, 1e-15);  // 0.1 + 0.8 * 0.5 = 0.5
  c = predict_plate_contact(0.0, 0.2, 0.0, 0.0, 0.0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::none);
  EXPECT_EQ(c.time, kInf);
}

TEST(PlateContactStatic, ZeroFrequencyIsAConstantOffset) {
  const PlateDrive frozen{0.05, 0.0, 0.5 * kPi};  // plates shifted up by 0.05
  const auto c = predict_plate_contact(0.0, 0.0, 0.0, 1.0, 0.0, kGap, frozen);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time, std::sqrt(2.0 * 0.45), 1e-14);
}

TEST(PlateContactStatic, LargeAbsoluteTime) {
  const PlateDrive still{0.0, kOmega, 0.0};
  const double t0 = 1e6 + 0.123;
  const auto c = predict_plate_contact(t0, 0.0, 0.0, 1.0, t0, kGap, still);
  EXPECT_EQ(c.side, PlateSide::bottom);
  EXPECT_NEAR(c.time - t0, 1.0, 1e-9);
}

// ---- Random cases against the brute-force reference ---------------------------------------------
TEST(PlateContactRandom, MatchesBruteForceReference) {
  std::mt19937_64 rng(20240607);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double amplitudes[] = {0.0, 0.002, 0.005, 0.05, 0.2};
  const int n_random = 70000, n_graze = 35000;
  Stats random_stats, graze_inside, graze_tangent, graze_outside;

  for (int k = 0; k < n_random;) {
    Case c;
    c.gap = kGap;
    c.drive = {amplitudes[rng() % 5], kOmega, 2.0 * kPi * U(rng)};
    c.g = (rng() % 4 == 0) ? 0.0 : 1.0;
    c.t0 = 10.0 * U(rng);
    const double off = plate_offset(c.drive, c.t0);
    c.z0 = c.gap.z_lo + off + (c.gap.z_hi - c.gap.z_lo) * U(rng);
    c.vz = -5.0 + 10.0 * U(rng);
    c.t_from = (rng() % 4 == 0) ? c.t0 + 0.3 * U(rng) : c.t0;
    // A well-defined start: the sphere is clear of both plates at t_from.
    if (gap_of(c, PlateSide::bottom, c.t_from) < 1e-6 || gap_of(c, PlateSide::top, c.t_from) < 1e-6)
      continue;
    ++k;
    check(c, reference_plain(c), random_stats);
  }

  // Grazing: the parabola is tangent to the plate's sinusoid at t_c (where the gap function is
  // convex, so t_c is a local minimum of the gap), displaced by delta: inside (two close roots),
  // exactly tangent, or outside (no contact there: the kernel must go on to the next root).
  const double deltas[] = {-1e-9, 0.0, 1e-9, -1e-7, 1e-7, 3e-11};
  for (int k = 0; k < n_graze;) {
    Case c;
    c.gap = kGap;
    const double A = amplitudes[1 + rng() % 4];
    c.g = (rng() % 4 == 0) ? 0.0 : 1.0;
    c.t0 = 10.0 * U(rng);
    c.t_from = c.t0;
    const double dt = 0.002 + 0.3 * U(rng);
    const double tc = c.t0 + dt;
    const bool bottom = rng() % 2 == 0;
    const double ratio = c.g / (A * kOmega * kOmega);  // < 1 for all A here
    double th;
    if (bottom) {  // F_b'' = -g + A w^2 sin > 0
      const double lo = std::asin(ratio) + 0.05;
      th = lo + (kPi - 2.0 * lo) * U(rng);
    } else {  // F_t'' = g - A w^2 sin > 0
      th = kPi + 0.05 + (kPi - 0.1) * U(rng);
    }
    c.drive = {A, kOmega, std::remainder(th - kOmega * tc, 2.0 * kPi)};
    const double off = plate_offset(c.drive, tc), wp = plate_velocity(c.drive, tc);
    const double delta = deltas[rng() % 6];
    const double zc = bottom ? c.gap.z_lo + off + delta : c.gap.z_hi + off - delta;
    c.z0 = zc - wp * dt - 0.5 * c.g * dt * dt;
    c.vz = wp + c.g * dt;
    if (gap_of(c, PlateSide::bottom, c.t0) < 1e-6 || gap_of(c, PlateSide::top, c.t0) < 1e-6)
      continue;
    ++k;
    check(c, reference_plain(c),
          delta < 0.0 ? graze_inside : (delta == 0.0 ? graze_tangent : graze_outside));
  }
  report("random", random_stats);
  report("grazing, 1e-9 / 1e-7 inside", graze_inside);
  report("grazing, exactly tangent", graze_tangent);
  report("grazing, 3e-11 / 1e-9 / 1e-7 outside", graze_outside);
  EXPECT_EQ(random_stats.failures, 0);
  EXPECT_EQ(graze_inside.failures, 0);
  EXPECT_EQ(graze_tangent.failures, 0);
  EXPECT_EQ(graze_outside.failures, 0);
  // A miss by more than the contact tolerance (2e-11) must not be reported as a contact: the
  // kernel has to step over the near-graze to the next root.
  EXPECT_EQ(graze_outside.early_grazes, 0);
  EXPECT_GE(random_stats.cases + graze_inside.cases + graze_tangent.cases + graze_outside.cases,
            100000);
  // Random (non-constructed) cases essentially never graze within 1e-10.
  EXPECT_LE(random_stats.early_grazes, 5);
  EXPECT_GT(random_stats.transversal, n_random * 9 / 10);
}

// ---- Right after a plate collision ----------------------------------------------------------
TEST(PlateContactAfterCollision, ReturnsTheNextContactNotTheOneJustProcessed) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double amplitudes[] = {0.002, 0.005, 0.05, 0.2};
  const double offsets[] = {0.0, -1e-15, 1e-15, 1e-11, 9e-11};  // position error on the plate
  Stats st;
  for (int k = 0; k < 6000; ++k) {
    Case c;
    c.gap = kGap;
    c.drive = {amplitudes[k % 4], kOmega, 2.0 * kPi * U(rng)};
    c.g = (k % 5 == 0) ? 0.0 : 1.0;
    c.t0 = 10.0 * U(rng);
    c.t_from = c.t0;
    const double u = std::pow(10.0, -8.0 + 8.0 * U(rng));  // outgoing relative speed 1e-8 .. 1
    const double eps = offsets[rng() % 5];
    const bool bottom = k % 2 == 0;
    const double off = plate_offset(c.drive, c.t0), wp = plate_velocity(c.drive, c.t0);
    c.z0 = bottom ? c.gap.z_lo + off + eps : c.gap.z_hi + off - eps;
    c.vz = bottom ? wp + u : wp - u;
    const PlateSide side = bottom ? PlateSide::bottom : PlateSide::top;
    const PlateContact got = run(c);
    ASSERT_LT(got.time, kInf);
    if (got.time <= c.t_from) {
      st.fail("returned the contact just processed: " + describe(c, got, {}));
      continue;
    }
    // Reference: the contacted plate's gap relative to its value now (see relative_gap), with
    // a geometric pre-scan resolving re-contacts after 1e-15 .. 1e-4.
    std::vector<double> pre;
    for (double x = 1e-15; x < 1e-4; x *= 1.05) pre.push_back(x);
    pre.push_back(1e-4);
    const GapFn Gs = relative_gap(c, side);
    const GapFn Go = plain_gap(c, bottom ? PlateSide::top : PlateSide::bottom);
    const Reference ref = bottom ? reference(c, Gs, Go, 1e-4, 1e5, pre, {})
                                 : reference(c, Go, Gs, 1e-4, 1e5, {}, pre);
    // The sphere's height band check in `reference` still holds for the contacted plate since
    // its relative gap only exceeds the plain gap by roundoff.
    check(c, ref, st, bottom ? &Gs : &Go, bottom ? &Go : &Gs);
    // The next contact is a real one: the relative velocity there points inward or vanishes.
    const double rate = gap_rate_of(c, got.side, got.time);
    if (rate > 1e-3) st.fail("contact with an outgoing relative velocity: " + describe(c, got, ref));
  }
  report("after collision", st);
  EXPECT_EQ(st.failures, 0);
}

/// Case k of a sphere leaving a plate (the bottom one for even k / 4) just touched at t0, at a
/// relative speed from 0.1 to 10 times the plate's top speed (A in {0.002, 0.005, 0.05, 0.2} by
/// k % 4), searched from t0 or (odd k / 8) from a moment later, possibly still in the band.
/// Without gravity for k % 5 == 0 if zero_gravity.
Case departure_case(std::mt19937_64& rng, int k, bool zero_gravity) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double amplitudes[] = {0.002, 0.005, 0.05, 0.2};
  Case c;
  c.gap = kGap;
  const double A = amplitudes[k % 4];
  c.drive = {A, kOmega, 2.0 * kPi * U(rng)};
  c.g = zero_gravity && k % 5 == 0 ? 0.0 : 1.0;
  c.t0 = 10.0 * U(rng);
  const double u = A * kOmega * std::pow(10.0, -1.0 + 2.0 * U(rng));
  const bool bottom = (k / 4) % 2 == 0;
  const double off = plate_offset(c.drive, c.t0), wp = plate_velocity(c.drive, c.t0);
  c.z0 = bottom ? c.gap.z_lo + off : c.gap.z_hi + off;
  c.vz = bottom ? wp + u : wp - u;
  c.t_from = (k / 8) % 2 == 0 ? c.t0 : c.t0 + 0.3 * A / u * U(rng);
  return c;
}

// A sphere that leaves a plate's band of reach faster than the plate can move (|A| w) cannot
// be caught in that band: the kernel skips the search of that window. Departures straddling
// that speed, right after a bounce and from within the band later on, against the reference.
TEST(PlateContactAfterCollision, FastDepartureFromTheBandIsNotCaughtInIt) {
  std::mt19937_64 rng(11);
  Stats st;
  long skippable = 0;
  for (int k = 0; k < 4000; ++k) {
    const Case c = departure_case(rng, k, false);
    const double A = c.drive.amplitude, plate_speed = A * kOmega;
    const bool bottom = (k / 4) % 2 == 0;
    const PlateSide side = bottom ? PlateSide::bottom : PlateSide::top;
    // Is this a window the kernel skips? The speed of the sphere where it leaves the band of
    // reach (bottom), or from t_from on (top), beyond the plate's top speed.
    const double level = bottom ? c.gap.z_lo + A : c.gap.z_hi - A;
    const double v_from = v_at(c, c.t_from), z_from = z_at(c, c.t_from);
    const bool in_band = bottom ? z_from < level : z_from > level;
    const double disc = v_from * v_from - 2.0 * c.g * (level - z_from);
    const GapFn Gs = relative_gap(c, side);
    const GapFn Go = plain_gap(c, bottom ? PlateSide::top : PlateSide::bottom);
    const double tau_from = c.t_from - c.t0;
    std::vector<double> pre;
    for (double x = 1e-15; x < 1e-4; x *= 1.05) pre.push_back(tau_from + x);
    pre.push_back(tau_from + 1e-4);
    if (tau_from > 0.0) {
      // Searching from later on needs a valid state there: the sphere not re-caught by the
      // plate in between (its gap stayed open, and is open at t_from).
      double min_gap = Gs.f(tau_from);
      for (double x = 1e-15; x < tau_from; x *= 1.05) min_gap = std::min(min_gap, Gs.f(x));
      for (int i = 1; i <= 200; ++i) min_gap = std::min(min_gap, Gs.f(tau_from * i / 200.0));
      if (!(min_gap > 0.0)) continue;
    }
    if (in_band && (bottom ? disc > 0.0 && std::sqrt(disc) > plate_speed : -v_from > plate_speed))
      ++skippable;
    const Reference ref = bottom ? reference(c, Gs, Go, tau_from + 1e-4, 1e5, pre, {})
                                 : reference(c, Go, Gs, tau_from + 1e-4, 1e5, {}, pre);
    check(c, ref, st, bottom ? &Gs : &Go, bottom ? &Go : &Gs);
    const PlateContact got = run(c);
    if (tau_from == 0.0 && got.time <= c.t_from)
      st.fail("returned the contact just processed: " + describe(c, got, ref));
  }
  report("fast departure", st);
  EXPECT_EQ(st.failures, 0);
  // The cases straddle the skip: both kinds are well represented.
  EXPECT_GT(st.cases, 3000);
  EXPECT_GT(skippable, st.cases / 4);
  EXPECT_LT(skippable, 3 * st.cases / 4);
}

TEST(PlateContactAfterCollision, ZeroOrInwardRelativeVelocityOnThePlateIsContactNow) {
  const PlateDrive d{0.05, kOmega, 1.0};
  const double t0 = 3.0;
  for (double rel : {0.0, -1e-8, -0.5}) {
    for (double eps : {0.0, 1e-11, -1e-15}) {
      const double zb = kGap.z_lo + plate_offset(d, t0) + eps;
      const auto c = predict_plate_contact(t0, zb, plate_velocity(d, t0) + rel, 1.0, t0, kGap, d);
      EXPECT_EQ(c.side, PlateSide::bottom);
      EXPECT_EQ(c.time, t0);
      const double zt = kGap.z_hi + plate_offset(d, t0) - eps;
      const auto e = predict_plate_contact(t0, zt, plate_velocity(d, t0) - rel, 1.0, t0, kGap, d);
      EXPECT_EQ(e.side, PlateSide::top);
      EXPECT_EQ(e.time, t0);
    }
  }
}

// ---- g = 0 with moving plates ----------------------------------------------------------------
TEST(PlateContactZeroGravity, RestingSphereWithinReachIsHitWithinOnePeriod) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Stats st;
  const double period = 2.0 * kPi / kOmega;
  for (int k = 0; k < 2000; ++k) {
    Case c;
    c.gap = kGap;
    const double A = (k % 2) ? 0.05 : 0.002;
    c.drive = {A, kOmega, 2.0 * kPi * U(rng)};
    c.g = 0.0;
    c.vz = 0.0;
    c.t0 = c.t_from = 10.0 * U(rng);
    const bool bottom = k % 4 < 2;
    const double depth = A * U(rng) + 1e-9;  // within reach by at least 1e-9
    c.z0 = bottom ? c.gap.z_lo + A - depth : c.gap.z_hi - A + depth;
    if (gap_of(c, PlateSide::bottom, c.t0) < 1e-6 || gap_of(c, PlateSide::top, c.t0) < 1e-6)
      continue;
    const Reference ref = reference_plain(c, 1.1 * period);
    ASSERT_LT(ref.tau, 1.01 * period);
    check(c, ref, st);
  }
  report("g=0 at rest", st);
  EXPECT_EQ(st.failures, 0);
}

TEST(PlateContactZeroGravity, RestingSphereOutOfReachIsNeverHit) {
  for (double A : {0.002, 0.05, 0.2}) {
    const PlateDrive d{A, kOmega, 0.7};
    for (double z : {kGap.z_lo + A + 1e-9, 0.0, kGap.z_hi - A - 1e-9}) {
      const auto c = predict_plate_contact(5.0, z, 0.0, 0.0, 5.0, kGap, d);
      EXPECT_EQ(c.side, PlateSide::none) << A << " " << z;
      EXPECT_EQ(c.time, kInf);
    }
  }
}

TEST(PlateContactZeroGravity, SlowDriftIsCaughtAfterEnteringReach) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Stats st;
  const double period = 2.0 * kPi / kOmega;
  for (int k = 0; k < 400; ++k) {
    Case c;
    c.gap = kGap;
    const double A = (k % 2) ? 0.05 : 0.002;
    c.drive = {A, kOmega, 2.0 * kPi * U(rng)};
    c.g = 0.0;
    c.t0 = c.t_from = 10.0 * U(rng);
    const double speed = std::pow(10.0, -7.0 + 5.0 * U(rng));
    const bool down = k % 4 < 2;
    c.z0 = 0.0;
    c.vz = down ? -speed : speed;
    // Out of reach until the height crosses z_lo + A (or z_hi - A): start the scan just before.
    const double enter = ((down ? c.gap.z_lo + A : c.gap.z_hi - A) - c.z0) / c.vz;
    const Reference ref =
        reference(c, plain_gap(c, PlateSide::bottom), plain_gap(c, PlateSide::top),
                  enter - 1e-3, enter + 1.1 * period);
    ASSERT_LT(ref.tau, enter + 1.01 * period);
    check(c, ref, st);
  }
  report("g=0 slow drift", st);
  EXPECT_EQ(st.failures, 0);
}

// ---- Degenerate tangency: the gap function touches zero at an inflection point ----------------
TEST(PlateContactDegenerate, InflectionTangencyTerminatesSafely) {
  // F = F' = F'' = 0 at t_c (the parabola osculates the sinusoid to second order), so F ~ F''' h^3
  // there: the hardest case for the bounds. Assert safety and bounded work.
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Stats st;
  int accepted = 0;
  for (int k = 0; accepted < 400 && k < 100000; ++k) {
    Case c;
    c.gap = kGap;
    const double A = (k % 2) ? 0.05 : 0.002;
    c.g = 1.0;
    c.t0 = c.t_from = 10.0 * U(rng);
    const double dt = 0.01 + 0.2 * U(rng);
    const double tc = c.t0 + dt;
    // Bottom: F'' = -g + A w^2 sin(theta) = 0; both branches of asin (F''' of either sign).
    const double s0 = std::asin(c.g / (A * kOmega * kOmega));
    const double th = (k % 4 < 2) ? s0 : kPi - s0;
    c.drive = {A, kOmega, std::remainder(th - kOmega * tc, 2.0 * kPi)};
    const double off = plate_offset(c.drive, tc), wp = plate_velocity(c.drive, tc);
    const double delta = (k % 3 == 0) ? 0.0 : ((k % 3 == 1) ? 1e-12 : -1e-12);
    const double zc = c.gap.z_lo + off + delta;
    c.z0 = zc - wp * dt - 0.5 * c.g * dt * dt;
    c.vz = wp + c.g * dt;
    if (gap_of(c, PlateSide::bottom, c.t0) < 1e-6 || gap_of(c, PlateSide::top, c.t0) < 1e-6)
      continue;
    ++accepted;
    check(c, reference_plain(c), st);
  }
  report("inflection tangency", st);
  EXPECT_EQ(accepted, 400);
  EXPECT_EQ(st.failures, 0);
  EXPECT_LT(st.max_iterations, 10000);
}

// ---- Sign conventions -------------------------------------------------------------------------
TEST(PlateContactSymmetry, NegativeAmplitudeIsAPhaseShiftByPi) {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int k = 0; k < 2000; ++k) {
    const double A = 0.05, ph = 2.0 * kPi * U(rng), t0 = 10.0 * U(rng);
    const PlateDrive pos{A, kOmega, ph + kPi}, neg{-A, kOmega, ph};
    const double z0 = kGap.z_lo + plate_offset(neg, t0) + 0.02 + 0.96 * U(rng);
    const double vz = -3.0 + 6.0 * U(rng);
    const auto a = predict_plate_contact(t0, z0, vz, 1.0, t0, kGap, pos);
    const auto b = predict_plate_contact(t0, z0, vz, 1.0, t0, kGap, neg);
    EXPECT_EQ(a.side, b.side) << k;
    EXPECT_NEAR(a.time, b.time, 1e-7) << k;
  }
}

// ---- Large absolute times ---------------------------------------------------------------------
TEST(PlateContactLargeTime, SameRelativeTimesAtOneMillion) {
  // The same motion and plate phase expressed at t0 ~ 1 and at t0 ~ 1e6 must give the same
  // contact time relative to t0 (up to the ~1e-8 rad rounding of w t0 at t0 = 1e6).
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int compared = 0;
  for (int k = 0; k < 2000; ++k) {
    const double A = (k % 2) ? 0.05 : 0.002;
    const double t_small = U(rng), t_big = 1e6 + U(rng);
    const double ph_small = 2.0 * kPi * U(rng);
    // phase_big such that w t_big + phase_big = w t_small + ph_small (mod 2 pi), in long double.
    const long double shift = static_cast<long double>(kOmega) * (static_cast<long double>(t_big) -
                                                                   static_cast<long double>(t_small));
    const double ph_big = static_cast<double>(
        std::fmod(static_cast<long double>(ph_small) - shift, 2.0L * 3.14159265358979323846264L));
    const PlateDrive ds{A, kOmega, ph_small}, db{A, kOmega, ph_big};
    const double z0 = kGap.z_lo + plate_offset(ds, t_small) + 0.9 * U(rng) + 0.05;
    const double vz = -3.0 + 6.0 * U(rng);
    Case cs{t_small, z0, vz, 1.0, t_small, kGap, ds};
    if (gap_of(cs, PlateSide::bottom, t_small) < 1e-6 || gap_of(cs, PlateSide::top, t_small) < 1e-6)
      continue;
    const auto a = predict_plate_contact(t_small, z0, vz, 1.0, t_small, kGap, ds);
    const auto b = predict_plate_contact(t_big, z0, vz, 1.0, t_big, kGap, db);
    ASSERT_LT(b.time, kInf);
    ASSERT_GE(b.time, t_big);
    if (std::abs(gap_rate_of(cs, a.side, a.time)) < 1e-2) continue;  // near-grazing: ill-posed
    ++compared;
    EXPECT_EQ(a.side, b.side);
    EXPECT_NEAR(a.time - t_small, b.time - t_big, 1e-6) << k;
  }
  EXPECT_GT(compared, 1500);
}

// ---- Cost bound ---------------------------------------------------------------------------------
TEST(PlateContactCost, IterationsStayBoundedOnTypicalInputs) {
  std::mt19937_64 rng(19);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (double A : {0.002, 0.05}) {
    long total = 0;
    int worst = 0;
    const int n = 100000;
    for (int k = 0; k < n; ++k) {
      Case c;
      c.gap = kGap;
      c.drive = {A, kOmega, 2.0 * kPi * U(rng)};
      c.g = 1.0;
      c.t0 = c.t_from = 10.0 * U(rng);
      c.z0 = c.gap.z_lo + plate_offset(c.drive, c.t0) + 1e-6 + (1.0 - 2e-6) * U(rng);
      c.vz = std::normal_distribution<double>(0.0, 1.0)(rng);
      const int it = iterations_of(c);
      total += it;
      worst = std::max(worst, it);
    }
    std::printf("[cost] A=%g: mean iterations %.3f, max %d\n", A, double(total) / n, worst);
    EXPECT_LT(double(total) / n, 6.0);
    EXPECT_LT(worst, 100);
  }
}

}  // namespace

// ---- Searches up to a horizon (the engine's deferred plate prediction) ---------------------------

TEST(PlateContactHorizon, SameContactBeforeTheHorizonAndResumableAfterIt) {
  // For random flights and horizons: a contact before the horizon is the full search's contact,
  // bit for bit; otherwise {t_limit, none}, and searching again from the horizon (what the
  // engine does when that point becomes the sphere's earliest candidate) finds the full
  // search's contact up to the contact tolerance.
  using shaker::kernels::predict_plate_contact_before;
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double amplitudes[] = {0.0, 0.002, 0.05, 0.2};
  int before = 0, deferred = 0, quick = 0;
  for (int k = 0; k < 40000; ++k) {
    Case c;
    c.gap = kGap;
    c.drive = {amplitudes[rng() % 4], kOmega, 2.0 * kPi * U(rng)};
    c.g = (rng() % 4 == 0) ? 0.0 : 1.0;
    c.t0 = 10.0 * U(rng);
    const double off = plate_offset(c.drive, c.t0);
    c.z0 = c.gap.z_lo + off + (c.gap.z_hi - c.gap.z_lo) * U(rng);
    c.vz = -8.0 + 16.0 * U(rng);
    c.t_from = c.t0;
    if (gap_of(c, PlateSide::bottom, c.t0) < 1e-6 || gap_of(c, PlateSide::top, c.t0) < 1e-6) continue;
    const PlateContact full = run(c);
    const double limit = c.t0 + 0.3 * U(rng) * U(rng);
    const PlateContact h = predict_plate_contact_before(c.t0, c.z0, c.vz, c.g, c.t_from, limit, c.gap, c.drive);
    if (full.time < limit) {
      ++before;
      ASSERT_EQ(h.time, full.time) << "case " << k;
      ASSERT_EQ(h.side, full.side) << "case " << k;
      continue;
    }
    ++deferred;
    if (c.drive.amplitude == 0.0) {  // static plates are solved exactly whatever the horizon
      ASSERT_EQ(h.time, full.time);
      continue;
    }
    ASSERT_EQ(h.time, limit) << "case " << k;
    ASSERT_EQ(h.side, PlateSide::none) << "case " << k;
    // The quick exclusion (no band within reach) and the windowed search must agree.
    const double s = limit - c.t0;
    const double z_min = std::min(z_at(c, c.t0), z_at(c, limit)) - 0.5 * c.g * s * s;
    if (z_min > c.gap.z_lo + std::abs(c.drive.amplitude) + 1e-3) ++quick;
    const PlateContact resumed = predict_plate_contact(c.t0, c.z0, c.vz, c.g, limit, c.gap, c.drive);
    ASSERT_EQ(resumed.side, full.side) << "case " << k;
    ASSERT_NEAR(resumed.time, full.time, 1e-9 * (1.0 + full.time)) << "case " << k;
  }
  EXPECT_GT(before, 2000);
  EXPECT_GT(deferred, 2000);
  EXPECT_GT(quick, 500);
}

TEST(PlateContactHorizon, DeparturesFromAPlateAgreeWithTheFullSearch) {
  // Right after a bounce (and from within the band of reach later on) the quick exclusion
  // settles most searches: the sphere leaves faster than the plate can follow. Against the
  // full search, for departures from 0.1 to 10 times the plate's top speed, with horizons.
  using shaker::kernels::predict_plate_contact_before;
  std::mt19937_64 rng(78);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int before = 0, deferred = 0, in_band_deferred = 0;
  for (int k = 0; k < 40000; ++k) {
    const Case c = departure_case(rng, k, true);
    const double A = c.drive.amplitude;
    const bool bottom = (k / 4) % 2 == 0;
    const PlateContact full = predict_plate_contact(c.t0, c.z0, c.vz, c.g, c.t_from, c.gap, c.drive);
    const double limit = c.t_from + 0.3 * U(rng) * U(rng);
    const PlateContact h =
        predict_plate_contact_before(c.t0, c.z0, c.vz, c.g, c.t_from, limit, c.gap, c.drive);
    if (full.time < limit) {
      ++before;
      ASSERT_EQ(h.time, full.time) << "case " << k;
      ASSERT_EQ(h.side, full.side) << "case " << k;
      continue;
    }
    ++deferred;
    ASSERT_EQ(h.time, limit) << "case " << k;
    ASSERT_EQ(h.side, PlateSide::none) << "case " << k;
    const double z_from = z_at(c, c.t_from);
    if (bottom ? z_from < c.gap.z_lo + A : z_from > c.gap.z_hi - A) ++in_band_deferred;
  }
  EXPECT_GT(before, 2000);
  EXPECT_GT(deferred, 2000);
  EXPECT_GT(in_band_deferred, 2000);
}
