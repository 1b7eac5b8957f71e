#include "core/soft/soft_reference.hpp"

#include <cmath>

#include "kernels/soft_contact.hpp"

namespace shaker::soft {

void reference_forces(const Scene& s, const SoftSetup& setup, const ParticleSnapshot& p,
                      double plate_offset, double plate_velocity, std::vector<double>& ax,
                      std::vector<double>& ay, std::vector<double>& az) {
  const std::size_t n = p.size();
  const bool hertz = setup.spring == SoftSpring::hertz;
  auto force = [hertz](double delta, double ddelta, const Law& l) {
    return hertz ? kernels::hertz_force(delta, ddelta, l.k, l.damp)
                 : kernels::linear_force(delta, ddelta, l.k, l.damp);
  };
  ax.assign(n, 0.0);
  ay.assign(n, 0.0);
  az.assign(n, 0.0);
  std::vector<double>& fx = ax;
  std::vector<double>& fy = ay;
  std::vector<double>& fz = az;
  const double sigma = s.diameter;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j];
      const double dz = p.z[i] - p.z[j];
      if (s.periodic_x()) dx -= s.Lx * std::nearbyint(dx / s.Lx);
      dy -= s.Ly * std::nearbyint(dy / s.Ly);
      const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (r >= sigma) continue;
      const double nx = dx / r, ny = dy / r, nz = dz / r;
      const double vn = (p.vx[i] - p.vx[j]) * nx + (p.vy[i] - p.vy[j]) * ny + (p.vz[i] - p.vz[j]) * nz;
      const double f = force(sigma - r, -vn, setup.pair);
      fx[i] += f * nx; fy[i] += f * ny; fz[i] += f * nz;
      fx[j] -= f * nx; fy[j] -= f * ny; fz[j] -= f * nz;
    }
  const double z_lo = -0.5 * s.Lz + 0.5 * sigma + plate_offset;
  const double z_hi = 0.5 * s.Lz - 0.5 * sigma + plate_offset;
  for (std::size_t i = 0; i < n; ++i) {
    if (p.z[i] < z_lo) fz[i] += force(z_lo - p.z[i], plate_velocity - p.vz[i], setup.plate);
    if (p.z[i] > z_hi) fz[i] -= force(p.z[i] - z_hi, p.vz[i] - plate_velocity, setup.plate);
    if (s.geometry == Geometry::slit) {
      const double lo = 0.5 * sigma, hi = s.Lx - 0.5 * sigma;
      if (p.x[i] < lo) fx[i] += force(lo - p.x[i], -p.vx[i], setup.wall);
      if (p.x[i] > hi) fx[i] -= force(p.x[i] - hi, p.vx[i], setup.wall);
    }
    fx[i] /= s.mass;
    fy[i] /= s.mass;
    fz[i] = fz[i] / s.mass - s.driving.gravity;
  }
}

}  // namespace shaker::soft
