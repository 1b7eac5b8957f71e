#pragma once
// Sphere-plate contact prediction for two plates vibrated together, z_plate(t) = z_rest + A sin(w t + phi).
//
// This is the event-driven engine's hottest transcendental kernel: it runs after every event that
// changes a sphere's vertical motion. The contact time is the earliest root of a parabola minus a
// sinusoid; a missed root lets a sphere tunnel through a plate, so the search is built on rigorous
// lower bounds of the gap function and never steps over a root (see predict_plate_contact).
//
// Units: sigma = m = g = 1 (see docs/model.md, "The model").
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "kernels/opaque.hpp"
#include "kernels/rounding.hpp"

namespace shaker::kernels {

/// Common vertical offset of both plates: offset(t) = amplitude * sin(omega * t + phase).
struct PlateDrive {
  double amplitude;
  double omega;
  double phase;
};

/// Band of allowed sphere-centre heights for plates at rest: z_lo = -Lz/2 + sigma/2,
/// z_hi = +Lz/2 - sigma/2. At time t the centre must lie in [z_lo + offset(t), z_hi + offset(t)].
struct PlateGap {
  double z_lo;
  double z_hi;
};

enum class PlateSide : std::uint8_t { bottom = 0, top = 1, none = 2 };

/// time = +infinity and side = none when there is no contact ever.
struct PlateContact {
  double time;
  PlateSide side;
};

namespace detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// A contact is declared where the gap function is <= kGapTol. The contract is a gap in
/// [0, 1e-10] sigma at the returned time; the margin absorbs the rounding of t = t0 + s.
inline constexpr double kGapTol = 2e-11;

/// The reachable bands [z_lo - |A|, z_lo + |A|] and [z_hi - |A|, z_hi + |A|] are widened by this
/// much, so that the rounding of the analytic band-crossing times can never start a search late.
inline constexpr double kBandSlack = 1e-12;

/// Relative inflation of the derivative bounds: covers the roundoff of the bound arithmetic, so
/// the steps stay on the safe side of the exact bounds.
inline constexpr double kBoundInflation = 1.0 + 1e-12;

/// The plates' top speed |A w|, inflated far above roundoff: a sphere that leaves a plate's band
/// of reach faster than this cannot be caught in it (the gap only grows there).
inline double max_plate_speed(const PlateDrive& d) {
  return std::abs(d.amplitude * d.omega) * (1.0 + 1e-9) + 1e-12;
}

/// Iteration budget per call. Reaching it takes a degenerate grazing configuration (e.g. a
/// tangency at an inflection point of the gap function); the current iterate is then returned,
/// which is still safe: no contact happens before it.
inline constexpr int kMaxIterations = 10000;

/// x reduced to [-pi, pi] (Cody-Waite, two-term 2 pi).
inline double reduce_angle(double x) {
  constexpr double kTwoPiHi = 6.28318530717958623200e+00;
  constexpr double kTwoPiLo = 2.44929359829470635445e-16;
  constexpr double kInvTwoPi = 0.15915494309189533577;
  const double k = round_nearest(x * kInvTwoPi);
  return (x - k * kTwoPiHi) - k * kTwoPiLo;
}

struct SinCos {
  double s, c;
};

/// sin and cos of one argument, inlined: glibc's sincos is a call of ~25 ns on the reference
/// machine and it dominated the kernel. Reduction by pi/2 (Cody-Waite, fdlibm's 33+53-bit split of
/// pi/2, exact products for |k| < 2^20) and fdlibm's __kernel_sin / __kernel_cos minimax
/// polynomials on [-pi/4, pi/4] (error < 2^-58 each). Absolute error ~1e-16, as libm (tested).
/// Falls back to libm beyond |x| = 1e5, where the two-term reduction would lose accuracy.
inline SinCos sincos_fast(double x) {
  if (!(std::abs(x) < 1e5)) return {std::sin(x), std::cos(x)};
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2Hi = 1.57079632673412561417e+00;  // first 33 bits of pi/2
  constexpr double kPio2Lo = 6.07710050650619224932e-11;  // pi/2 - kPio2Hi
  const double k = round_nearest(x * kTwoOverPi);
  const double y = (x - k * kPio2Hi) - k * kPio2Lo;
  const double z = y * y;
  // Estrin's scheme (z, z^2, z^4 in parallel): shorter dependency chain than Horner.
  const double z2 = z * z;
  const double z4 = z2 * z2;
  const double sp = (-1.66666666666666324348e-01 + z * 8.33333333332248946124e-03) +
                    z2 * (-1.98412698298579493134e-04 + z * 2.75573137070700676789e-06) +
                    z4 * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10);
  const double cp = (4.16666666666666019037e-02 + z * -1.38888888888741095749e-03) +
                    z2 * (2.48015872894767294178e-05 + z * -2.75573143513906633035e-07) +
                    z4 * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11);
  const double sy = y + y * z * sp;
  const double hz = 0.5 * z;
  const double w = 1.0 - hz;
  const double cy = w + (((1.0 - w) - hz) + z2 * cp);
  // Quadrant q = k mod 4: (sin, cos)(x) = (sy, cy), (cy, -sy), (-sy, -cy), (-cy, sy).
  // The quadrant is a coin flip, and GCC compiles selects on it to three branches (an earlier
  // mask version measured no faster). So the swap and the signs are applied by bit masks kept
  // opaque to the optimiser, and the compiled kernel has no branch on the quadrant: 0.974x the
  // time at L = 100, A1 (plate contacts dominate there), 0.99-1.00x at A3.
  const auto q = static_cast<std::uint64_t>(static_cast<long long>(k));
  const std::uint64_t swap = opaque(std::uint64_t{0} - (q & 1));
  const std::uint64_t sb = std::bit_cast<std::uint64_t>(sy), cb = std::bit_cast<std::uint64_t>(cy);
  const std::uint64_t s1 = sb ^ ((sb ^ cb) & swap), c1 = cb ^ ((sb ^ cb) & swap);
  const std::uint64_t sign_s = (q & 2) << 62, sign_c = ((q + 1) & 2) << 62;
  return {std::bit_cast<double>(s1 ^ sign_s), std::bit_cast<double>(c1 ^ sign_c)};
}

}  // namespace detail

inline double plate_offset(const PlateDrive& d, double t) {
  return d.amplitude * detail::sincos_fast(d.omega * t + d.phase).s;
}
/// A omega cos(omega t + phase): the plate speed, evaluated at every plate contact.
inline double plate_velocity(const PlateDrive& d, double t) {
  return d.amplitude * d.omega * detail::sincos_fast(d.omega * t + d.phase).c;
}
/// -A omega^2 sin(omega t + phase).
inline double plate_acceleration(const PlateDrive& d, double t) {
  return -d.amplitude * d.omega * d.omega * detail::sincos_fast(d.omega * t + d.phase).s;
}

namespace detail {

/// Smallest h > 0 with f + f1 h + (m/2) h^2 = 0 for f >= 0, or +inf if the quadratic stays
/// positive. Written without cancellation in every branch.
inline double first_positive_root(double f, double f1, double m) {
  if (f1 < 0.0) {
    const double disc = f1 * f1 - 2.0 * m * f;
    if (disc < 0.0) return kInf;  // only for m > 0: the bound turns up before reaching zero
    return 2.0 * f / (std::sqrt(disc) - f1);
  }
  if (m >= 0.0) return kInf;  // f >= 0, f1 >= 0 and a convex bound: never zero again
  return (f1 + std::sqrt(f1 * f1 - 2.0 * m * f)) / (-m);
}

/// Values of a gap function F and of its first two derivatives at one point.
struct Jet {
  double f, f1, f2;
};

/// Global derivative bounds of a gap function: kmin <= F'', |F''| <= kabs, |F'''| <= jerk.
struct DerivativeBounds {
  double kmin, kabs, jerk;
};

/// A step h such that the gap function F provably has no root in [s, s + h), given its jet at s
/// (with f = F(s) >= 0) and global derivative bounds. Both bounds are rigorous on their own;
/// a poor guess of the cap H only shortens the step, it never makes it unsafe:
///  (i)  global curvature bound (conservative advancement):
///         F(s + h) >= f + f1 h + kmin h^2 / 2                               for all h >= 0;
///  (ii) Taylor with the third-derivative remainder, capped at H (h^3 <= H h^2):
///         F(s + h) >= f + f1 h + f2 h^2/2 - jerk h^3/6
///                  >= f + f1 h + max(f2 - jerk H/3, kmin) h^2/2             for 0 <= h <= H,
///      with H the root of the local model f + f1 h + f2 h^2/2 (the best H would be the root of
///      the cubic itself).
/// The step is the first root of the better quadratic bound. (i) alone converges quadratically
/// at transversal roots, but only linearly near grazing minima and right after a contact with a
/// tiny outgoing speed; (ii) converges cubically at transversal roots and steps over near-grazing
/// minima in a few iterations.
/// `upper` returns an upper bound of F(s + h) (Taylor: F(s+h) <= f + f1 h + f2 h^2/2 + jerk h^3/6):
/// a step that provably lands within the contact tolerance needs no further evaluation.
inline double safe_step(const Jet& v, const DerivativeBounds& b, double& upper) {
  const double f = v.f, f1 = v.f1, f2 = v.f2;
  const double f1sq = f1 * f1;
  double h;
  if (f1 < 0.0 && b.kabs * f <= 0.25 * f1sq) {
    // Approaching, near the root: every quadratic bound used has |x| = |2 m f| / f1^2 <= 1/2.
    // Its first root r = 2 f / (|f1| (1 + sqrt(1 + x))) is taken from below without a square
    // root: sqrt(1 + x) <= 1 + x/2 gives r >= 2 f |f1| / (2 f1^2 - m f), relative error <= x^2/16.
    // With N = 2 f |f1| and D = 2 f1^2 - f2 f, H = N / D and m = f2 - jerk H / 3, so bound (ii)
    // gives h = N / (D + jerk f N / (3 D)) = N D / (D^2 + jerk f N / 3): one division on the
    // critical path (the kernel is bound by the latency of its dependency chain).
    const double N = -2.0 * f * f1;
    const double D = 2.0 * f1sq - f2 * f;  // >= 1.5 f1^2 > 0
    const double jn = b.jerk * (1.0 / 3.0) * N;
    const bool local_better = jn < (f2 - b.kmin) * D;  // m > kmin
    h = local_better ? N * D / (D * D + jn * f) : N / (2.0 * f1sq - b.kmin * f);
  } else if (f1 < 0.0) {
    // Approaching, far from the root: exact roots.
    const double h_global = first_positive_root(f, f1, b.kmin);
    double H = first_positive_root(f, f1, f2);  // root of the local quadratic model
    if (!(H < kInf)) H = std::max(3.0 * f2 / b.jerk, -2.0 * f1 / f2);  // near miss: f2 > 0
    const double m = f2 - b.jerk * H * (1.0 / 3.0);
    if (m <= b.kmin) {
      h = h_global;  // the local bound is no better than the global one
    } else {
      h = first_positive_root(f, f1, m);  // >= the global step, since m > kmin
      if (h > H) h = std::max(H, h_global);
    }
  } else {
    // Moving apart (or leaving a contact): the bounds decide how soon the gap can close again.
    const double h_global = first_positive_root(f, f1, b.kmin);
    double H = first_positive_root(f, f1, f2);  // root of the local quadratic model
    if (!(H < kInf)) {
      if (!(f2 > 0.0)) {  // f2 = 0: no local information
        upper = kInf;
        return h_global;
      }
      H = 3.0 * f2 / b.jerk;  // where the quadratic and cubic terms of bound (ii) cancel
    }
    const double m = f2 - b.jerk * H * (1.0 / 3.0);
    h = m <= b.kmin ? h_global : std::max(std::min(H, first_positive_root(f, f1, m)), h_global);
  }
  upper = f + h * (f1 + h * (0.5 * f2 + h * (b.jerk * (1.0 / 6.0))));
  return h;
}

/// Gap function of one plate, in s = t - t0:
///   F(s) = sign * (z0 - z_ref + vz s - g s^2 / 2 - A sin(theta0 + w s)),
/// sign = +1 for the bottom plate (z_ref = z_lo), sign = -1 for the top plate (z_ref = z_hi).
/// The sign is folded into the coefficients.
struct GapFunction {
  double dz, vz, g;            // sign (z0 - z_ref), sign vz, sign g
  double amp, amp_w, amp_w2;   // sign A, sign A w, sign A w^2
  double w;                    // omega
  double theta0;  // w t0 + phi reduced to [-pi, pi]: keeps theta0 + w s accurate at large t0

  static GapFunction make(double sign, double dz, double vz, double g, double A, double w,
                          double theta0) {
    return {sign * dz, sign * vz, sign * g, sign * A, sign * A * w, sign * A * w * w, w, theta0};
  }
  Jet operator()(double s) const {
    const SinCos sc = sincos_fast(theta0 + w * s);
    const double p = dz + s * (vz - 0.5 * g * s);
    const double p1 = vz - g * s;
    return {p - amp * sc.s, p1 - amp_w * sc.c, amp_w2 * sc.s - g};
  }
};

/// Interval [lo, hi] of s outside of which a plate cannot be touched (its gap is positive there).
struct Window {
  double lo, hi;
};

/// Roots s1 <= s2 of z0 + vz s - g s^2 / 2 = level (g > 0), with dz = z0 - level. False if none.
/// `speed` is the sphere's speed |vz - g s| at either root, sqrt(vz^2 + 2 g dz).
inline bool parabola_level(double dz, double vz, double g, double& s1, double& s2, double& speed) {
  const double disc = vz * vz + 2.0 * g * dz;
  if (disc < 0.0) return false;
  const double sq = std::sqrt(disc);
  speed = sq;
  if (vz >= 0.0) {
    const double q = vz + sq;
    s2 = q / g;
    s1 = q == 0.0 ? 0.0 : -2.0 * dz / q;  // product of the roots is -2 dz / g
  } else {
    const double q = vz - sq;
    s1 = q / g;
    s2 = -2.0 * dz / q;
  }
  return true;
}
inline bool parabola_level(double dz, double vz, double g, double& s1, double& s2) {
  double speed;
  return parabola_level(dz, vz, g, s1, s2, speed);
}

/// Searches one window for the first root of F by safe steps. at_start: the window begins at
/// s_from, where the sphere may just have been reflected by this plate. Returns the contact s,
/// or +inf if there is none in the window before `limit`.
inline double search_window(const GapFunction& F, const Window& win, bool at_start, double limit,
                            const DerivativeBounds& bounds, int& iterations) {
  double s = win.lo;
  const double end = std::min(win.hi, limit);
  // "Leaving": the sphere sits on the plate (F <= tol, possibly a roundoff-sized negative F) with
  // its relative velocity pointing away: this is the contact just processed, not a new one. It
  // stays leaving until the gap opens beyond tol; if the relative velocity turns inward while the
  // gap is still <= tol, that is the next contact (a chattering sphere is caught again at once).
  bool leaving = false;
  for (bool first = true;; first = false) {
    Jet v = F(s);
    if (v.f <= kGapTol) {
      if (first && at_start && v.f1 > 0.0) {
        leaving = true;
      } else if (!leaving || v.f1 <= 0.0) {
        return s;  // transversal or (near-)grazing contact: the gap is in [0, tol]
      }
    } else {
      leaving = false;
    }
    if (++iterations > kMaxIterations) return s;  // degenerate grazing: s is safe (earlier)
    // While leaving F may be a roundoff-sized negative: the bound is applied to F - F(s) instead
    // (f clamped to 0), which proves that the gap does not close below its current value.
    double upper;
    v.f = std::max(v.f, 0.0);
    const double h = safe_step(v, bounds, upper);
    const double next = s + h;
    if (!(next > s)) return s;      // no relative motion on the plate: a contact now
    if (next > end) return kInf;    // no root in this window (or none before `limit`)
    if (!leaving && upper <= kGapTol) return next;  // lands provably within [0, tol]
    s = next;
  }
}

/// Static plates (A = 0 or w = 0): the gap function is a parabola; exact quadratic roots.
inline double static_side(double dz, double vz, double g, double s_from, double sign) {
  const double f = sign * (dz + s_from * (vz - 0.5 * g * s_from));
  const double f1 = sign * (vz - g * s_from);
  if (f <= kGapTol && f1 <= 0.0) return s_from;  // touching and not leaving: contact now
  if (sign > 0.0) {
    // Bottom: the next downward crossing of z = z_ref is the larger root.
    if (g > 0.0) {
      const double disc = std::max(vz * vz + 2.0 * g * dz, 0.0);  // >= 0 up to roundoff
      const double sq = std::sqrt(disc);
      const double s2 = vz >= 0.0 ? (vz + sq) / g : -2.0 * dz / (vz - sq);
      return std::max(s2, s_from);
    }
    return vz < 0.0 ? std::max(-dz / vz, s_from) : kInf;
  }
  // Top: only an upward crossing (the smaller root) that still lies ahead.
  if (f1 >= 0.0) return kInf;  // falling, or leaving: with g >= 0 it never rises again
  if (g > 0.0) {
    double s1 = 0.0, s2 = 0.0;
    if (!parabola_level(dz, vz, g, s1, s2)) return kInf;
    return s1 >= s_from ? s1 : kInf;
  }
  return std::max(-dz / vz, s_from);
}

inline PlateContact predict_plate_contact_impl(double t0, double z0, double vz, double g,
                                               double t_from, const PlateGap& gap,
                                               const PlateDrive& drive, int& iterations,
                                               double t_limit = kInf) {
  const double s_from = std::max(t_from - t0, 0.0);
  auto result = [&](double s, PlateSide side) -> PlateContact {
    if (!(s < kInf)) return {kInf, PlateSide::none};
    return {s <= s_from ? t_from : std::max(t_from, t0 + s), side};
  };
  const double A = drive.amplitude;
  const double w = drive.omega;

  if (A == 0.0 || w == 0.0) {
    const double off = w == 0.0 ? A * std::sin(drive.phase) : 0.0;
    const double sb = static_side(z0 - gap.z_lo - off, vz, g, s_from, +1.0);
    const double st = static_side(z0 - gap.z_hi - off, vz, g, s_from, -1.0);
    return st < sb ? result(st, PlateSide::top) : result(sb, PlateSide::bottom);
  }

  const double a = std::abs(A);
  const double w2 = w * w;
  const double theta0 = reduce_angle(w * t0 + drive.phase);
  const GapFunction Fb = GapFunction::make(+1.0, z0 - gap.z_lo, vz, g, A, w, theta0);
  const GapFunction Ft = GapFunction::make(-1.0, z0 - gap.z_hi, vz, g, A, w, theta0);
  // Derivative bounds of the gap functions (|sin|, |cos| <= 1), slightly inflated for roundoff:
  //   F_b'' = -g + A w^2 sin >= -g - |A| w^2,   F_t'' = g - A w^2 sin >= g - |A| w^2,
  //   |F''| <= g + |A| w^2,                      |F'''| = |A w^3 cos| <= |A| w^3.
  const double jerk = a * w2 * std::abs(w) * kBoundInflation;
  const double kabs = (g + a * w2) * kBoundInflation;
  const DerivativeBounds bounds_b{-kabs, kabs, jerk};
  const DerivativeBounds bounds_t{g - a * w2 * kBoundInflation, kabs, jerk};

  // Windows. The bottom plate can only be touched while z(s) <= z_lo + |A| (elsewhere F_b > 0),
  // the top plate only while z(s) >= z_hi - |A|; the crossings of these levels are quadratic
  // (linear for g = 0) roots. With g > 0 the parabola always ends below z_lo - |A|, where F_b < 0,
  // so the last bottom window always holds a root and the search stops there.
  const double up_b = gap.z_lo + a + kBandSlack;   // bottom reachable below this level
  const double low_t = gap.z_hi - a - kBandSlack;  // top reachable above this level
  Window wb[2];
  int nb = 0;
  Window wt{0.0, 0.0};
  bool has_t = false;
  if (g > 0.0) {
    // A window that the sphere leaves faster than a plate can move holds no root: there the
    // gap only grows from its value at s_from (>= 0 up to roundoff), so the search of that
    // window would end without a contact (or "leaving" one just processed). Such windows are
    // skipped. The plate speed is at most |A| w; the sphere's speed only decreases (g > 0).
    // Right after a bounce, the common case at A3, this saves the search's evaluations.
    const double plate_speed = max_plate_speed(drive);
    double r1 = 0.0, r2 = 0.0, exit_speed = 0.0;
    if (!parabola_level(z0 - up_b, vz, g, r1, r2, exit_speed)) {
      wb[nb++] = {s_from, kInf};
    } else {
      // Rising out of the band: the slowest point is the exit r1, at speed exit_speed.
      if (s_from < r1 && !(exit_speed > plate_speed)) wb[nb++] = {s_from, r1};
      wb[nb++] = {std::max(s_from, r2), kInf};      // falling into it
    }
    double q1 = 0.0, q2 = 0.0;
    if (parabola_level(z0 - low_t, vz, g, q1, q2) && q2 >= s_from) {
      wt = {std::max(s_from, q1), q2};
      // Already in the top band and falling away from it: the sphere's upward velocity is
      // largest at s_from, so falling faster than the plate there, it does so all along.
      has_t = !(s_from > q1 && -(vz - g * s_from) > plate_speed);
    }
  } else {  // g == 0: straight flight
    const double z_from = z0 + vz * s_from;
    if (vz < 0.0) {
      wb[nb++] = {std::max(s_from, (up_b - z0) / vz), kInf};
      if (z_from >= low_t) {
        wt = {s_from, (low_t - z0) / vz};
        has_t = true;
      }
    } else if (vz > 0.0) {
      if (z_from <= up_b) wb[nb++] = {s_from, (up_b - z0) / vz};
      wt = {std::max(s_from, (low_t - z0) / vz), kInf};
      has_t = true;
    } else {
      // At rest the gap functions are periodic: within reach of a plate, the plate's extreme
      // position gives F <= 0 within one period and the search ends there; otherwise no contact.
      if (z0 <= up_b) wb[nb++] = {s_from, kInf};
      if (z0 >= low_t) {
        wt = {s_from, kInf};
        has_t = true;
      }
    }
  }
  // Every window search ends: within a window the plate's extreme position (offset = +|A| for
  // the bottom, -|A| for the top) comes once per period and gives F <= 0 there, so a root lies
  // at most one period after the window opens, unless the window closes first.

  // Search the side whose window opens first, then the other one only up to what was found
  // (or up to the horizon: a window opening at or after it is not searched at all).
  const double s_limit = t_limit < kInf ? t_limit - t0 : kInf;
  double best = s_limit;
  PlateSide side = PlateSide::none;
  auto search_bottom = [&]() {
    for (int i = 0; i < nb; ++i) {
      if (wb[i].lo >= best) return;
      const double s =
          search_window(Fb, wb[i], wb[i].lo <= s_from, best, bounds_b, iterations);
      if (s < best) {
        best = s;
        side = PlateSide::bottom;
        return;
      }
    }
  };
  auto search_top = [&]() {
    if (!has_t || wt.lo >= best) return;
    const double s = search_window(Ft, wt, wt.lo <= s_from, best, bounds_t, iterations);
    if (s < best) {
      best = s;
      side = PlateSide::top;
    }
  };
  if (has_t && (nb == 0 || wt.lo < wb[0].lo)) {
    search_top();
    search_bottom();
  } else {
    search_bottom();
    search_top();
  }
  if (side == PlateSide::none) return {t_limit, PlateSide::none};  // none before the horizon
  return result(best, side);
}

}  // namespace detail

/// Earliest time t >= t_from at which a sphere whose centre height is
///   z(t) = z0 + vz (t - t0) - g/2 (t - t0)^2     (g >= 0, t_from >= t0)
/// touches the bottom plate (z(t) = z_lo + offset(t)) or the top plate (z(t) = z_hi + offset(t)).
///
/// Algorithm (in s = t - t0 throughout, so absolute times up to ~1e6 cost no accuracy):
///  1. A = 0 or omega = 0: exact quadratic roots.
///  2. Otherwise the windows where a plate is within reach (sphere within |A| of the plate's rest
///     position) come from quadratic roots; outside them the gap is positive, nothing is evaluated.
///  3. In a window, safe steps (detail::safe_step): from a point with gap f > 0 no root exists
///     before the first root of a rigorous lower bound of the gap function, built from
///     F'' >= -(g + |A| w^2) (conservative advancement) and |F'''| <= |A| w^3 (Taylor). The
///     iterates increase monotonically towards the earliest root, never past it.
///  4. Stop at the first iterate with gap <= 2e-11 (a contact, possibly a graze), except right
///     after a contact with that plate while the sphere is still leaving it.
/// Returns the time and side of the earliest contact; {+inf, none} if provably none, ever.
/// The gap at the returned time is in [0, 2e-11] up to roundoff (~1e-14 at t ~ 10), except in a
/// degenerate grazing configuration that exhausts the iteration budget (10 000 steps; never seen
/// in the tests), where the returned time is still a safe lower bound of the contact time.
/// Preconditions: g >= 0 and t_from >= t0 (t_from < t0 is treated as t_from = t0).
inline PlateContact predict_plate_contact(double t0, double z0, double vz, double g,
                                          double t_from, const PlateGap& gap,
                                          const PlateDrive& drive) {
  int iterations = 0;
  return detail::predict_plate_contact_impl(t0, z0, vz, g, t_from, gap, drive, iterations);
}

/// As predict_plate_contact, but only up to a horizon t_limit >= t_from: the search stops
/// there, and a window of reach that opens at or after it is not searched at all. Returns the
/// contact if it comes before t_limit (the same contact predict_plate_contact finds), else
/// {t_limit, none}: no contact in [t_from, t_limit), search again from t_limit when needed.
/// Static plates (A = 0 or omega = 0) are solved exactly whatever the horizon.
/// Why: the engine re-predicts a sphere's plate contact after every collision, and most of
/// these predictions are discarded by the next collision; a horizon at the sphere's earliest
/// other event skips their searches (the engine's deferred plate prediction, edmd/plan_rules.hpp).
inline PlateContact predict_plate_contact_before(double t0, double z0, double vz, double g,
                                                 double t_from, double t_limit,
                                                 const PlateGap& gap, const PlateDrive& drive) {
  if (t_limit < detail::kInf && drive.amplitude != 0.0 && drive.omega != 0.0) {
    // Quick exclusion, no square root. Over the h until the horizon the centre flies a concave
    // parabola (g >= 0): its lowest point is an end point, its highest the apex or an end
    // point. If the flight stays out of a plate's band of reach (within |A| of the plate's rest
    // position, with a margin far above roundoff) that plate cannot be touched before the
    // horizon. Nor can it be while the sphere leaves the band faster than the plate can move
    // (|A| w; within the band the gap only grows, see predict_plate_contact_impl): the common
    // case right after a bounce. Either way the full search would find no contact either.
    const double s_from = std::max(t_from - t0, 0.0);
    const double h = (t_limit - t0) - s_from;
    const double zf = z0 + s_from * (vz - 0.5 * g * s_from);
    const double vf = vz - g * s_from;
    const double a = std::abs(drive.amplitude) + 1e-9;
    const double up_b = gap.z_lo + a, low_t = gap.z_hi - a;
    const double plate_speed = detail::max_plate_speed(drive);
    const double z_end = zf + h * (vf - 0.5 * g * h);
    // Bottom: above the band all along, or rising out of it at more than the plate speed at
    // its exit (speed^2 there = vf^2 - 2 g (up_b - zf)) and above it at the horizon.
    // (The tests are combined with & and |, not && and ||: each is a coin flip, and all their
    // operands are at hand, so one branch at the end costs less than a branch per test.)
    const bool bottom_clear =
        (std::min(zf, z_end) > up_b) |
        ((vf > 0.0) & (z_end > up_b) &
         (vf * vf - 2.0 * g * (up_b - zf) > plate_speed * plate_speed));
    // Top: below the band all along (apex zf + vf^2 / 2g if it comes before the horizon), or
    // falling away from it faster than the plate speed (the slowest point is the start).
    const bool apex_inside = (vf > 0.0) & (vf < g * h);
    const bool below_top = (apex_inside & (vf * vf < 2.0 * g * (low_t - zf))) |
                           (!apex_inside & (std::max(zf, z_end) < low_t));
    const bool top_clear = below_top | (-vf > plate_speed);
    if ((h >= 0.0) & bottom_clear & top_clear)
      return {t_limit, PlateSide::none};
  }
  int iterations = 0;
  return detail::predict_plate_contact_impl(t0, z0, vz, g, t_from, gap, drive, iterations,
                                            t_limit);
}

}  // namespace shaker::kernels
