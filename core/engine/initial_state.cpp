#include "core/engine/initial_state.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>

#include "core/edmd/immersed_bodies.hpp"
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

Lattice best_lattice(const Scene& s, std::size_t sites_wanted) {
  const double sigma = s.diameter;
  const bool periodic = s.periodic_x();
  const double width = periodic ? s.Lx : s.Lx - sigma;  // accessible extent of centres in x
  const double free_z = s.Lz - sigma;                    // accessible extent in z
  Lattice best;
  const int max_cols = static_cast<int>(std::floor(width / (0.5 * sigma))) + 1;
  for (int ncol = 1; ncol <= std::max(1, max_cols); ++ncol) {
    if (periodic && ncol > 1 && ncol % 2 == 1) continue;  // staggering must close on itself
    const int nrow = static_cast<int>((sites_wanted + ncol - 1) / ncol);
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


/// Position of lattice site k (column-major) in xy.
void site_xy(const Lattice& lat, std::size_t k, double Ly, double& x, double& y) {
  const int col = static_cast<int>(k / lat.nrow);
  const int row = static_cast<int>(k % lat.nrow);
  x = lat.x0 + col * lat.dx;
  y = (row + (col % 2 == 1 ? 0.5 : 0.0) + 0.25) * lat.dy;
  if (y >= Ly) y -= Ly;
}

/// Whether the open sites hold every region's share of the spheres (fluid_regions).
bool enough_per_region(const Scene& s, const Lattice& lat, const std::vector<std::size_t>& open) {
  if (s.bodies.plate_x.empty()) return true;
  const std::vector<FluidRegion> regions = fluid_regions(s);
  std::vector<std::size_t> count(regions.size(), 0);
  for (std::size_t k : open) {
    double x = 0, y = 0;
    site_xy(lat, k, s.Ly, x, y);
    ++count[region_of(s, x)];
  }
  for (std::size_t r = 0; r < regions.size(); ++r)
    if (count[r] < regions[r].N) return false;
  return true;
}

}  // namespace

ParticleSnapshot initial_state(const Scene& s, double plate_offset, double temperature,
                               std::uint64_t seed) {
  // With immersed bodies the lattice covers the whole box and the sites the bodies close
  // (with a margin against roundoff) are left out: a denser lattice until enough stay open.
  Scene clear = s;
  clear.diameter = s.diameter * (1.0 + 1e-6);
  const edmd::BodySet bodies = edmd::BodySet::of(clear);
  Lattice lat;
  std::vector<std::size_t> open;
  for (std::size_t wanted = s.N;; wanted += wanted / 20 + 1) {
    lat = best_lattice(s, wanted);
    open.clear();
    const std::size_t sites = static_cast<std::size_t>(lat.ncol) * lat.nrow;
    for (std::size_t k = 0; k < sites; ++k) {
      double x = 0, y = 0;
      site_xy(lat, k, s.Ly, x, y);
      if (bodies.count() == 0 || edmd::body_penetration(x, y, bodies) == 0.0) open.push_back(k);
    }
    if (bodies.count() == 0 || lat.min_distance < s.diameter) break;
    if (open.size() >= s.N && enough_per_region(s, lat, open)) break;
  }
  const double need = s.diameter * (1.0 + 1e-9);
  if (lat.ncol == 0 || lat.min_distance < need || open.size() < s.N)
    throw SceneError("particles: " + std::to_string(s.N) + " spheres (density " +
                     std::to_string(s.density()) + ") cannot be packed without overlap in a " +
                     to_string(s.geometry) + " box of " + std::to_string(s.Lx) + " x " +
                     std::to_string(s.Ly) + "; lower particles.N or particles.density");
  std::mt19937_64 rng(seed);
  std::vector<std::size_t> order;
  if (s.bodies.plate_x.empty()) {
    order = open;
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(s.N);
  } else {
    // Plates seal regions off: each gets its own share of the spheres (fluid_regions).
    const std::vector<FluidRegion> regions = fluid_regions(s);
    std::vector<std::vector<std::size_t>> by_region(regions.size());
    for (std::size_t k : open) {
      double x = 0, y = 0;
      site_xy(lat, k, s.Ly, x, y);
      by_region[region_of(s, x)].push_back(k);
    }
    for (std::size_t r = 0; r < regions.size(); ++r) {
      std::vector<std::size_t>& sites = by_region[r];
      if (sites.size() < regions[r].N)
        throw SceneError("particles: " + std::to_string(regions[r].N) + " spheres do not fit "
                         "between x = " + std::to_string(regions[r].x_lo) + " and " +
                         std::to_string(regions[r].x_hi) + " (the region between plates); lower "
                         "particles.density or move bodies.plate_x apart");
      std::shuffle(sites.begin(), sites.end(), rng);
      order.insert(order.end(), sites.begin(), sites.begin() + static_cast<long>(regions[r].N));
    }
  }
  std::sort(order.begin(), order.end());  // keep spatial locality of the particle index

  ParticleSnapshot p;
  p.resize(s.N);
  std::normal_distribution<double> gauss(0.0, std::sqrt(temperature / s.mass));
  const double zmid = plate_offset;  // centre of the accessible band at t0
  for (std::size_t k = 0; k < s.N; ++k) {
    const bool odd = static_cast<int>(order[k] / lat.nrow) % 2 == 1;
    site_xy(lat, order[k], s.Ly, p.x[k], p.y[k]);
    p.z[k] = zmid + (odd ? 0.5 : -0.5) * lat.dz;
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
