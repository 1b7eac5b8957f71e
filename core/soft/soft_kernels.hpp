#pragma once
/// \file
/// The soft-sphere hot loops as free functions over flat arrays: one sphere per call, no
/// virtual calls, no allocation, no STL containers, so the same code compiles for the host
/// (OpenMP over blocks of spheres, soft_engine.cpp) and for a GPU (one thread per sphere,
/// kernels/cuda/). Every function reads only its own sphere's slots and its neighbours'
/// positions / predicted velocities and writes only its own sphere's slots, so any partition of
/// the spheres over threads is race-free and gives bit-identical results.
///
/// Time stepping is velocity Verlet (Swope et al. 1982) split into two passes:
///   drift:  v <- v + dt/2 a;  r <- r + dt v;  p <- v + dt/2 a   (p ~ v(t+dt), see below)
///   force:  a(t+dt) from r(t+dt) and p;  v <- v + dt/2 a(t+dt)   (the closing half kick)
/// The dashpot needs the velocity at t+dt, which velocity Verlet only knows after the force;
/// it uses the prediction p = v(t) + dt a(t) = v(t+dt) + O(dt^2) (LAMMPS uses v(t+dt/2) =
/// v(t+dt) + O(dt)); neighbours' v is being overwritten by the closing kick in the same pass,
/// which is why p has its own arrays.

#include <cstddef>
#include <cstdint>

#include "kernels/soft_contact.hpp"

namespace shaker::soft {

/// One contact kind's law: stiffness k and damping coefficient (linear: gamma, force per
/// velocity; Hertz: alpha sqrt(m_eff k), see soft_contact.hpp).
struct Law {
  double k = 0.0;
  double damp = 0.0;
};

template <bool Hertz>
SHAKER_HD inline double law_force(double delta, double ddelta, const Law& l) {
  if constexpr (Hertz)
    return kernels::hertz_force(delta, ddelta, l.k, l.damp);
  else
    return kernels::linear_force(delta, ddelta, l.k, l.damp);
}
template <bool Hertz>
SHAKER_HD inline double law_energy(double delta, const Law& l) {
  if constexpr (Hertz)
    return kernels::hertz_energy(delta, l.k);
  else
    return kernels::linear_energy(delta, l.k);
}

/// Minimum image of a coordinate difference d, valid for |d| < 3L/2. half = L/2 for a periodic
/// direction, +infinity for a bounded one (no image). Branch-free (two selects).
SHAKER_HD inline double min_image(double d, double L, double half) {
  d -= (d > half) ? L : 0.0;
  d += (d < -half) ? L : 0.0;
  return d;
}

/// Struct-of-arrays sphere state (n spheres). All arrays are the engine's.
struct State {
  double *x, *y, *z;
  double *vx, *vy, *vz;
  double *px, *py, *pz;  ///< predicted v(t+dt) for the dashpot
  double *ax, *ay, *az;  ///< acceleration F/m (gravity included)
  double *x0, *y0, *z0;  ///< positions at the last neighbour-list build
  std::uint8_t* boundary;  ///< contact bits at the last force pass: 1 bottom, 2 top, 4 left, 8 right
  std::uint32_t n;
};

/// Full (both directions) Verlet list in compressed rows: the neighbours of sphere i are
/// index[offset[i] .. offset[i+1]). contact[k] = entry k's pair overlapped at the last force
/// pass.
struct Neighbours {
  const std::uint32_t* offset;
  const std::uint32_t* index;
  std::uint8_t* contact;
  const std::uint32_t* owner;  ///< owner[k] = the sphere whose row holds entry k
};

/// Everything a force pass needs besides the arrays, at the time of the evaluation.
struct ForceParams {
  double Lx, Ly, half_x, half_y;  ///< box; half_x = +inf in a slit
  double sigma, sigma2;
  double mass, inv_mass, gravity;
  Law pair, plate, wall;
  double z_lo, z_hi;  ///< centre band [z_lo, z_hi] including the plate offset now
  double plate_u;     ///< plate velocity now
  double x_lo, x_hi;  ///< side-wall centre limits (slit)
  double half_dt;     ///< for the closing half kick
};

/// What one force pass adds up over a range of spheres (fixed ranges, summed in a fixed order
/// by the caller, so totals do not depend on the thread count).
struct ForceSums {
  double virial = 0.0;        ///< sum over the full list of F_i . r_ij (xy) = 2 x sum over pairs
  double wall_force = 0.0;    ///< sum of side-wall normal forces on the spheres (> 0 inward)
  double plate_power = 0.0;   ///< sum of F_plate,z * u_plate: work rate of the plates
  double max_pair = 0.0;      ///< largest pair overlap
  double max_boundary = 0.0;  ///< largest plate / wall penetration
  std::uint64_t pair_begun = 0;   ///< contacts begun, full list (= 2 x pairs)
  std::uint64_t plate_begun = 0;
  std::uint64_t wall_begun = 0;
};

/// step: closing half kick and contact bookkeeping; init: bookkeeping only (first pass);
/// evaluate: forces only, nothing but a written (diagnostics).
enum class ForceMode : std::uint8_t { step, init, evaluate };

/// Running sums of sphere i's pair contacts.
struct PairAccum {
  double fx = 0.0, fy = 0.0, fz = 0.0;
  double virial = 0.0;
};

/// Force on sphere i from an overlapping neighbour at separation (dx, dy, dz), r2 < sigma^2,
/// with predicted relative velocity (dpx, dpy, dpz) = p_i - p_j.
struct PairForce {
  double fx, fy, fz;  ///< on i
  double virial;      ///< F_i . r_ij, xy projection
  double delta;       ///< overlap
};
template <bool Hertz>
SHAKER_HD inline PairForce pair_contact(double dx, double dy, double dz, double r2, double dpx,
                                        double dpy, double dpz, const ForceParams& p) {
  const double r = sqrt(r2);
  const double inv = 1.0 / r;
  const double delta = p.sigma - r;
  const double nx = dx * inv, ny = dy * inv, nz = dz * inv;
  const double dd = -(dpx * nx + dpy * ny + dpz * nz);  // overlap rate, n from j to i
  const double fn = law_force<Hertz>(delta, dd, p.pair);
  return {fn * nx, fn * ny, fn * nz, fn * (dx * nx + dy * ny), delta};
}

/// List entry k (sphere i, neighbour index[k]): adds the pair force on i to `f` and updates
/// the entry's contact flag; `acc` collects virial, largest overlap and contacts begun.
template <bool Hertz, ForceMode Mode>
SHAKER_HD inline void pair_entry(std::uint32_t i, std::uint32_t k, const ForceParams& p,
                                 const State& s, const Neighbours& nb, PairAccum& f,
                                 ForceSums& acc) {
  const std::uint32_t j = nb.index[k];
  const double dx = min_image(s.x[i] - s.x[j], p.Lx, p.half_x);
  const double dy = min_image(s.y[i] - s.y[j], p.Ly, p.half_y);
  const double dz = s.z[i] - s.z[j];
  const double r2 = dx * dx + dy * dy + dz * dz;
  std::uint8_t touching = 0;
  if (r2 < p.sigma2) {
    const PairForce c = pair_contact<Hertz>(dx, dy, dz, r2, s.px[i] - s.px[j],
                                            s.py[i] - s.py[j], s.pz[i] - s.pz[j], p);
    f.fx += c.fx;
    f.fy += c.fy;
    f.fz += c.fz;
    f.virial += c.virial;
    acc.max_pair = c.delta > acc.max_pair ? c.delta : acc.max_pair;
    touching = 1;
  }
  if constexpr (Mode != ForceMode::evaluate) {
    acc.pair_begun += touching > nb.contact[k];
    nb.contact[k] = touching;
  }
}

/// Completes sphere i given its pair sums: plates (infinitely massive, moving with velocity
/// u; penetration rates u - vz and vz - u), side walls if Slit, gravity -> a_i; the closing
/// half kick (step mode); plate/wall contact bookkeeping.
template <bool Hertz, bool Slit, ForceMode Mode>
SHAKER_HD inline void finish_sphere(std::uint32_t i, const ForceParams& p, const State& s,
                                    PairAccum f, ForceSums& acc) {
  const double xi = s.x[i], zi = s.z[i], pxi = s.px[i], pzi = s.pz[i];
  std::uint8_t bits = 0;
  double fplate = 0.0, maxb = acc.max_boundary;
  const double dlo = p.z_lo - zi;
  if (dlo > 0.0) {
    fplate += law_force<Hertz>(dlo, p.plate_u - pzi, p.plate);
    bits |= 1;
    maxb = dlo > maxb ? dlo : maxb;
  }
  const double dhi = zi - p.z_hi;
  if (dhi > 0.0) {
    fplate -= law_force<Hertz>(dhi, pzi - p.plate_u, p.plate);
    bits |= 2;
    maxb = dhi > maxb ? dhi : maxb;
  }
  f.fz += fplate;
  acc.plate_power += fplate * p.plate_u;
  if constexpr (Slit) {
    const double dl = p.x_lo - xi;
    if (dl > 0.0) {
      const double fw = law_force<Hertz>(dl, -pxi, p.wall);
      f.fx += fw;
      acc.wall_force += fw;
      bits |= 4;
      maxb = dl > maxb ? dl : maxb;
    }
    const double dr = xi - p.x_hi;
    if (dr > 0.0) {
      const double fw = law_force<Hertz>(dr, pxi, p.wall);
      f.fx -= fw;
      acc.wall_force += fw;
      bits |= 8;
      maxb = dr > maxb ? dr : maxb;
    }
  }
  const double ax = f.fx * p.inv_mass, ay = f.fy * p.inv_mass;
  const double az = f.fz * p.inv_mass - p.gravity;
  s.ax[i] = ax;
  s.ay[i] = ay;
  s.az[i] = az;
  if constexpr (Mode == ForceMode::step) {
    s.vx[i] += p.half_dt * ax;
    s.vy[i] += p.half_dt * ay;
    s.vz[i] += p.half_dt * az;
  }
  if constexpr (Mode != ForceMode::evaluate) {
    const std::uint8_t fresh = static_cast<std::uint8_t>(bits & ~s.boundary[i]);
    acc.plate_begun += (fresh & 1u) + ((fresh >> 1) & 1u);
    acc.wall_begun += ((fresh >> 2) & 1u) + ((fresh >> 3) & 1u);
    s.boundary[i] = bits;
  }
  acc.virial += f.virial;
  acc.max_boundary = maxb;
}

/// Force on sphere i (pairs from its list row, plates, side walls if Slit, gravity) -> a_i.
/// One thread per sphere (GPU; the reference order of the CPU pass below).
template <bool Hertz, bool Slit, ForceMode Mode>
SHAKER_HD inline void particle_force(std::uint32_t i, const ForceParams& p, const State& s,
                                     const Neighbours& nb, ForceSums& acc) {
  PairAccum f;
  const std::uint32_t end = nb.offset[i + 1];
  for (std::uint32_t k = nb.offset[i]; k < end; ++k) pair_entry<Hertz, Mode>(i, k, p, s, nb, f, acc);
  finish_sphere<Hertz, Slit, Mode>(i, p, s, f, acc);
}

/// Pair part of the host force pass: list entries [k_begin, k_end) in one flat loop (rows are
/// short, ~1-3 entries, and a loop per row costs a mispredicted branch per sphere), the same
/// arithmetic and per-sphere summation order as particle_force. f* must be zero on entry for
/// the rows' owners. Restrict-qualified parameters: no aliasing between the arrays.
template <bool Hertz, ForceMode Mode>
inline void pair_pass_flat(std::uint32_t k_begin, std::uint32_t k_end, const ForceParams& p,
                           const std::uint32_t* __restrict owner,
                           const std::uint32_t* __restrict index,
                           std::uint8_t* __restrict contact, const double* __restrict x,
                           const double* __restrict y, const double* __restrict z,
                           const double* __restrict px, const double* __restrict py,
                           const double* __restrict pz, double* __restrict fx,
                           double* __restrict fy, double* __restrict fz,
                           double* __restrict fvir, ForceSums& out) {
  double maxp = out.max_pair;
  std::uint64_t begun = 0;
  for (std::uint32_t k = k_begin; k < k_end; ++k) {
    const std::uint32_t i = owner[k], j = index[k];
    const double dx = min_image(x[i] - x[j], p.Lx, p.half_x);
    const double dy = min_image(y[i] - y[j], p.Ly, p.half_y);
    const double dz = z[i] - z[j];
    const double r2 = dx * dx + dy * dy + dz * dz;
    std::uint8_t touching = 0;
    if (r2 < p.sigma2) {
      const PairForce c =
          pair_contact<Hertz>(dx, dy, dz, r2, px[i] - px[j], py[i] - py[j], pz[i] - pz[j], p);
      fx[i] += c.fx;
      fy[i] += c.fy;
      fz[i] += c.fz;
      fvir[i] += c.virial;
      maxp = c.delta > maxp ? c.delta : maxp;
      touching = 1;
    }
    if constexpr (Mode != ForceMode::evaluate) {
      begun += touching > contact[k];
      contact[k] = touching;
    }
  }
  out.max_pair = maxp;
  out.pair_begun += begun;
}

/// Per-sphere pair sums of the host force pass (the engine's arrays, n each; all zero between
/// passes).
struct PairScratch {
  double *fx, *fy, *fz, *virial;
};

/// Host force pass over spheres [begin, end): flat pair loop, then every sphere completed.
template <bool Hertz, bool Slit, ForceMode Mode>
inline ForceSums force_range(std::uint32_t begin, std::uint32_t end, const ForceParams& p,
                             const State& s, const Neighbours& nb, const PairScratch& w) {
  ForceSums acc;
  pair_pass_flat<Hertz, Mode>(nb.offset[begin], nb.offset[end], p, nb.owner, nb.index, nb.contact,
                              s.x, s.y, s.z, s.px, s.py, s.pz, w.fx, w.fy, w.fz, w.virial, acc);
  for (std::uint32_t i = begin; i < end; ++i) {
    finish_sphere<Hertz, Slit, Mode>(i, p, s, PairAccum{w.fx[i], w.fy[i], w.fz[i], w.virial[i]},
                                     acc);
    w.fx[i] = w.fy[i] = w.fz[i] = w.virial[i] = 0.0;  // zero again for the next pass
  }
  return acc;
}

/// First half of a velocity Verlet step for one coordinate: half kick, drift, prediction.
SHAKER_HD inline void verlet_drift(double& x, double& v, double& p, double a, double dt,
                                   double half_dt) {
  v += half_dt * a;
  x += dt * v;
  p = v + half_dt * a;
}

/// First half of a velocity Verlet step for sphere i; returns 1 if the sphere moved more than
/// sqrt(limit2) from its position at the last list build, or if its position is not finite.
SHAKER_HD inline std::uint32_t particle_drift(std::uint32_t i, const State& s, double dt,
                                              double half_dt, double limit2) {
  verlet_drift(s.x[i], s.vx[i], s.px[i], s.ax[i], dt, half_dt);
  verlet_drift(s.y[i], s.vy[i], s.py[i], s.ay[i], dt, half_dt);
  verlet_drift(s.z[i], s.vz[i], s.pz[i], s.az[i], dt, half_dt);
  const double dx = s.x[i] - s.x0[i], dy = s.y[i] - s.y0[i], dz = s.z[i] - s.z0[i];
  return !(dx * dx + dy * dy + dz * dz < limit2);  // NaN compares false: flagged too
}

/// The drift over spheres [begin, end) of plain arrays (restrict-qualified parameters, which
/// GCC honours where it ignores restrict locals, so that the SoA loop is vectorised). Returns
/// how many spheres moved more than sqrt(limit2) since the last build or are not finite
/// (counted in a double: an integer flag from a double compare blocks vectorisation).
inline double drift_arrays(std::size_t begin, std::size_t end, double* __restrict x,
                           double* __restrict y, double* __restrict z, double* __restrict vx,
                           double* __restrict vy, double* __restrict vz, double* __restrict px,
                           double* __restrict py, double* __restrict pz,
                           const double* __restrict ax, const double* __restrict ay,
                           const double* __restrict az, const double* __restrict x0,
                           const double* __restrict y0, const double* __restrict z0, double dt,
                           double half_dt, double limit2) {
  double flagged = 0.0;  // a sum of 0s and 1s: exact in any order, so simd may reorder it
#if defined(_OPENMP)
#pragma omp simd reduction(+ : flagged)
#endif
  for (std::size_t i = begin; i < end; ++i) {
    verlet_drift(x[i], vx[i], px[i], ax[i], dt, half_dt);
    verlet_drift(y[i], vy[i], py[i], ay[i], dt, half_dt);
    verlet_drift(z[i], vz[i], pz[i], az[i], dt, half_dt);
    const double dx = x[i] - x0[i], dy = y[i] - y0[i], dz = z[i] - z0[i];
    flagged += (dx * dx + dy * dy + dz * dz < limit2) ? 0.0 : 1.0;  // NaN counts too
  }
  return flagged;
}

/// Host range wrapper for the drift (the same arithmetic as particle_drift): nonzero if any
/// sphere of [begin, end) needs a rebuild or is not finite.
inline std::uint32_t drift_range(std::uint32_t begin, std::uint32_t end, const State& s, double dt,
                                 double half_dt, double limit2) {
  return drift_arrays(begin, end, s.x, s.y, s.z, s.vx, s.vy, s.vz, s.px, s.py, s.pz, s.ax, s.ay,
                      s.az, s.x0, s.y0, s.z0, dt, half_dt, limit2) != 0.0
             ? 1u
             : 0u;
}

/// Total energy of sphere i: kinetic + m g z + its plate/wall springs + half of its pair
/// springs (each pair is listed twice). Uses v (the full-step velocity).
template <bool Hertz, bool Slit>
SHAKER_HD inline double particle_energy(std::uint32_t i, const ForceParams& p, const State& s,
                                        const Neighbours& nb) {
  const double xi = s.x[i], yi = s.y[i], zi = s.z[i];
  double e = 0.5 * p.mass * (s.vx[i] * s.vx[i] + s.vy[i] * s.vy[i] + s.vz[i] * s.vz[i]) +
             p.mass * p.gravity * zi;
  double pair = 0.0;
  for (std::uint32_t k = nb.offset[i]; k < nb.offset[i + 1]; ++k) {
    const std::uint32_t j = nb.index[k];
    const double dx = min_image(xi - s.x[j], p.Lx, p.half_x);
    const double dy = min_image(yi - s.y[j], p.Ly, p.half_y);
    const double dz = zi - s.z[j];
    const double r2 = dx * dx + dy * dy + dz * dz;
    if (r2 < p.sigma2) pair += law_energy<Hertz>(p.sigma - sqrt(r2), p.pair);
  }
  e += 0.5 * pair;
  if (p.z_lo - zi > 0.0) e += law_energy<Hertz>(p.z_lo - zi, p.plate);
  if (zi - p.z_hi > 0.0) e += law_energy<Hertz>(zi - p.z_hi, p.plate);
  if constexpr (Slit) {
    if (p.x_lo - xi > 0.0) e += law_energy<Hertz>(p.x_lo - xi, p.wall);
    if (xi - p.x_hi > 0.0) e += law_energy<Hertz>(xi - p.x_hi, p.wall);
  }
  return e;
}

/// 2D cell grid over the xy projection (cells at least the list cutoff wide). Cell c = cy nx + cx;
/// the spheres of cell c are start[c] .. start[c+1] (spheres are stored sorted by cell).
struct CellGrid {
  int nx, ny;
  double inv_wx, inv_wy;
  bool periodic_x;
  const std::uint32_t* start;
};

/// Cell of a position (x, y wrapped into the box; out-of-range values are clamped, which a
/// sphere pressed into a side wall needs).
SHAKER_HD inline std::uint32_t cell_of(double x, double y, const CellGrid& g) {
  int cx = static_cast<int>(x * g.inv_wx);
  int cy = static_cast<int>(y * g.inv_wy);
  cx = cx < 0 ? 0 : (cx >= g.nx ? g.nx - 1 : cx);
  cy = cy < 0 ? 0 : (cy >= g.ny ? g.ny - 1 : cy);
  return static_cast<std::uint32_t>(cy) * static_cast<std::uint32_t>(g.nx) +
         static_cast<std::uint32_t>(cx);
}

/// Appends the spheres j of storage range [jb, je) within rc of sphere i to out (if Fill;
/// branch-free: every candidate is written, only neighbours advance the count, writes past
/// `capacity` go to a sink) and returns the new count.
template <bool Fill>
SHAKER_HD inline std::uint32_t scan_range(std::uint32_t i, double xi, double yi, double zi,
                                          std::uint32_t jb, std::uint32_t je, const ForceParams& p,
                                          const State& s, double rc2, std::uint32_t* out,
                                          std::uint32_t capacity, std::uint32_t count) {
  std::uint32_t sink = 0;
  for (std::uint32_t j = jb; j < je; ++j) {
    const double dx = min_image(xi - s.x[j], p.Lx, p.half_x);
    const double dy = min_image(yi - s.y[j], p.Ly, p.half_y);
    const double dz = zi - s.z[j];
    const bool near = (dx * dx + dy * dy + dz * dz < rc2) & (j != i);
    if constexpr (Fill) *(count < capacity ? out + count : &sink) = j;
    count += near ? 1u : 0u;
  }
  (void)sink;
  return count;
}

/// Neighbours of sphere i within rc (3D distance, minimum image) from the 3x3 cells around
/// its cell, in a fixed order (cell rows, then cells, then storage order). Writes them to
/// out[0 .. capacity) (if Fill; capacity = the count of the counting pass) and returns their
/// number. Needs nx, ny >= 3 in periodic directions. The three cells of a row are one
/// contiguous storage range unless the row wraps or is clipped.
template <bool Fill>
SHAKER_HD inline std::uint32_t particle_neighbours(std::uint32_t i, const ForceParams& p,
                                                   const State& s, const CellGrid& g, double rc2,
                                                   std::uint32_t* out, std::uint32_t capacity) {
  const double xi = s.x[i], yi = s.y[i], zi = s.z[i];
  const std::uint32_t c = cell_of(xi, yi, g);
  const std::uint32_t nx = static_cast<std::uint32_t>(g.nx);
  const int cx = static_cast<int>(c % nx);
  const int cy = static_cast<int>(c / nx);
  const bool inner = cx >= 1 && cx + 1 < g.nx;
  std::uint32_t count = 0;
  for (int ddy = -1; ddy <= 1; ++ddy) {
    int jy = cy + ddy;
    jy = jy < 0 ? jy + g.ny : (jy >= g.ny ? jy - g.ny : jy);
    const std::uint32_t row = static_cast<std::uint32_t>(jy) * nx;
    if (inner) {
      const std::uint32_t c0 = row + static_cast<std::uint32_t>(cx) - 1;
      count = scan_range<Fill>(i, xi, yi, zi, g.start[c0], g.start[c0 + 3], p, s, rc2, out,
                               capacity, count);
      continue;
    }
    for (int ddx = -1; ddx <= 1; ++ddx) {
      int jx = cx + ddx;
      if (jx < 0 || jx >= g.nx) {
        if (!g.periodic_x) continue;
        jx = jx < 0 ? jx + g.nx : jx - g.nx;
      }
      const std::uint32_t cell = row + static_cast<std::uint32_t>(jx);
      count = scan_range<Fill>(i, xi, yi, zi, g.start[cell], g.start[cell + 1], p, s, rc2, out,
                               capacity, count);
    }
  }
  return count;
}

}  // namespace shaker::soft
