#include "core/engine/initial_state.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>

#include "core/scene/scene_toml.hpp"

namespace shaker {

std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ull + (stream + 1) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

namespace {

/// A lattice of ncol columns x nrow rows; odd columns shifted by half a row and lifted in z
/// by dz, so that neighbouring columns are as far apart as possible in 3D.
struct Lattice {
  int ncol = 0, nrow = 0;
  double x0 = 0, dx = 0, dy = 0, dz = 0;
  double min_distance = 0;
};

Lattice best_lattice(const Scene& s) {
  const double sigma = s.diameter;
  const bool periodic = s.periodic_x();
  const double width = periodic ? s.Lx : s.Lx - sigma;  // accessible extent of centres in x
  const double free_z = s.Lz - sigma;                    // accessible extent in z
  Lattice best;
  const int max_cols = static_cast<int>(std::floor(width / (0.5 * sigma))) + 1;
  for (int ncol = 1; ncol <= std::max(1, max_cols); ++ncol) {
    if (periodic && ncol > 1 && ncol % 2 == 1) continue;  // staggering must close on itself
    const int nrow = static_cast<int>((s.N + ncol - 1) / ncol);
    Lattice l;
    l.ncol = ncol;
    l.nrow = nrow;
    l.dy = s.Ly / nrow;
    l.dx = periodic ? s.Lx / ncol : (ncol > 1 ? width / (ncol - 1) : 0.0);
    l.x0 = periodic ? 0.5 * l.dx : 0.5 * sigma;
    l.dz = std::min(0.9 * free_z, sigma);
    // Nearest sites: same column (dy); adjacent columns (dx, dy/2, dz apart); columns two
    // apart, same height (2 dx), which for a periodic box of one or two columns is the image.
    double d = l.dy;
    if (ncol >= 2) d = std::min(d, std::sqrt(l.dx * l.dx + 0.25 * l.dy * l.dy + l.dz * l.dz));
    if (ncol >= 3 || periodic) d = std::min(d, (periodic && ncol == 1) ? l.dx : 2.0 * l.dx);
    if (!periodic && ncol == 1) l.x0 = 0.5 * s.Lx;
    l.min_distance = d;
    if (d > best.min_distance) best = l;
  }
  return best;
}

}  // namespace

ParticleSnapshot initial_state(const Scene& s, double plate_offset, double temperature,
                               std::uint64_t seed) {
  const Lattice lat = best_lattice(s);
  const double need = s.diameter * (1.0 + 1e-9);
  if (lat.ncol == 0 || lat.min_distance < need)
    throw SceneError("particles: " + std::to_string(s.N) + " spheres (density " +
                     std::to_string(s.density()) + ") cannot be packed without overlap in a " +
                     to_string(s.geometry) + " box of " + std::to_string(s.Lx) + " x " +
                     std::to_string(s.Ly) + "; lower particles.N or particles.density");
  std::mt19937_64 rng(seed);
  const std::size_t sites = static_cast<std::size_t>(lat.ncol) * lat.nrow;
  std::vector<std::size_t> order(sites);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  order.resize(s.N);
  std::sort(order.begin(), order.end());  // keep spatial locality of the particle index

  ParticleSnapshot p;
  p.resize(s.N);
  std::normal_distribution<double> gauss(0.0, std::sqrt(temperature / s.mass));
  const double zmid = plate_offset;  // centre of the accessible band at t0
  for (std::size_t k = 0; k < s.N; ++k) {
    const int col = static_cast<int>(order[k] / lat.nrow);
    const int row = static_cast<int>(order[k] % lat.nrow);
    const bool odd = col % 2 == 1;
    p.x[k] = lat.x0 + col * lat.dx;
    p.y[k] = (row + (odd ? 0.5 : 0.0) + 0.25) * lat.dy;
    p.z[k] = zmid + (odd ? 0.5 : -0.5) * lat.dz;
    if (p.y[k] >= s.Ly) p.y[k] -= s.Ly;
    p.vx[k] = gauss(rng);
    p.vy[k] = gauss(rng);
    p.vz[k] = gauss(rng);
    p.image_x[k] = p.image_y[k] = 0;
  }
  // Zero total horizontal momentum (a periodic box must not drift).
  const double mx = std::accumulate(p.vx.begin(), p.vx.end(), 0.0) / s.N;
  const double my = std::accumulate(p.vy.begin(), p.vy.end(), 0.0) / s.N;
  for (std::size_t k = 0; k < s.N; ++k) {
    p.vx[k] -= mx;
    p.vy[k] -= my;
  }
  p.time = 0.0;
  return p;
}

}  // namespace shaker
