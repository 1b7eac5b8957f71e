#include "core/edmd/overlap_validator.hpp"

#include <algorithm>
#include <cmath>

#include "core/edmd/cell_grid.hpp"
#include "core/edmd/immersed_bodies.hpp"

namespace shaker::edmd {

double max_hard_sphere_overlap(const ParticleSnapshot& p, const Scene& scene, double plate_offset) {
  const std::size_t n = p.size();
  const bool slit = scene.geometry == Geometry::slit;
  const double sigma = scene.diameter;
  CellGrid grid(scene.Lx, scene.Ly, sigma, !slit, n);  // cells >= sigma: contacts are neighbours
  for (std::uint32_t i = 0; i < n; ++i) grid.insert(grid.locate(p.x[i], p.y[i]), i);
  // The centre's allowed band between the plates, and between the side walls of a slit.
  const double z_lo = -0.5 * scene.Lz + 0.5 * sigma + plate_offset;
  const double z_hi = 0.5 * scene.Lz - 0.5 * sigma + plate_offset;
  const double wall_lo = 0.5 * sigma, wall_hi = scene.Lx - 0.5 * sigma;
  const BodySet bodies = BodySet::of(scene);
  double worst = 0.0;
  for (std::uint32_t i = 0; i < n; ++i) {
    worst = std::max({worst, z_lo - p.z[i], p.z[i] - z_hi});
    if (slit) worst = std::max({worst, wall_lo - p.x[i], p.x[i] - wall_hi});
    if (bodies.count() > 0) worst = std::max(worst, body_penetration(p.x[i], p.y[i], bodies));
    const std::uint32_t c = grid.locate(p.x[i], p.y[i]);
    const int cx = grid.cx(c), cy = grid.cy(c);
    for (int ddy = -1; ddy <= 1; ++ddy)
      for (int ddx = -1; ddx <= 1; ++ddx) {
        int jx = cx + ddx;
        const int jy = (cy + ddy + grid.ny()) % grid.ny();
        if (jx < 0 || jx >= grid.nx()) {
          if (slit) continue;  // beyond a side wall
          jx = (jx + grid.nx()) % grid.nx();
        }
        grid.for_each(grid.index(jx, jy), [&](std::uint32_t j) {
          if (j <= i) return;  // each pair once
          double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j];
          if (!slit) dx -= scene.Lx * std::nearbyint(dx / scene.Lx);  // minimum image
          dy -= scene.Ly * std::nearbyint(dy / scene.Ly);
          const double dz = p.z[i] - p.z[j];
          worst = std::max(worst, sigma - std::sqrt(dx * dx + dy * dy + dz * dz));
        });
      }
  }
  return worst;
}

}  // namespace shaker::edmd
