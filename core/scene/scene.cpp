#include "core/scene/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace shaker {

const char* to_string(Geometry g) { return g == Geometry::bulk ? "bulk" : "slit"; }
const char* to_string(EngineKind e) {
  return e == EngineKind::event_driven ? "event-driven" : "soft";
}

double Bodies::area(double Ly) const {
  double a = static_cast<double>(plate_x.size()) * plate_thickness * Ly;
  for (const ImmersedCylinder& c : cylinders) a += std::numbers::pi * c.radius * c.radius;
  return a;
}

std::size_t region_of(const Scene& scene, double x) {
  const std::vector<double>& plates = scene.bodies.plate_x;
  std::size_t k = 0;
  while (k < plates.size() && plates[k] < x) ++k;
  return (scene.periodic_x() && k == plates.size()) ? 0 : k;
}

std::vector<FluidRegion> fluid_regions(const Scene& scene) {
  const Bodies& b = scene.bodies;
  const std::vector<double>& plates = b.plate_x;
  const double half = 0.5 * b.plate_thickness;
  std::vector<FluidRegion> out;
  if (plates.empty()) {
    out.push_back({0.0, scene.Lx, scene.Lx * scene.Ly, 0});
  } else if (scene.periodic_x()) {
    out.push_back({plates.back() + half, plates.front() - half + scene.Lx, 0, 0});
    for (std::size_t k = 0; k + 1 < plates.size(); ++k)
      out.push_back({plates[k] + half, plates[k + 1] - half, 0, 0});
  } else {
    out.push_back({0.0, plates.front() - half, 0, 0});
    for (std::size_t k = 0; k + 1 < plates.size(); ++k)
      out.push_back({plates[k] + half, plates[k + 1] - half, 0, 0});
    out.push_back({plates.back() + half, scene.Lx, 0, 0});
  }
  for (FluidRegion& r : out) r.area = (r.x_hi - r.x_lo) * scene.Ly;
  for (const ImmersedCylinder& c : b.cylinders)
    out[region_of(scene, c.x)].area -= std::numbers::pi * c.radius * c.radius;
  // Spheres in proportion to the open areas, the rounding by largest remainders.
  double total = 0;
  for (const FluidRegion& r : out) total += r.area;
  std::vector<std::pair<double, std::size_t>> rest;
  std::size_t placed = 0;
  for (std::size_t k = 0; k < out.size(); ++k) {
    const double share = static_cast<double>(scene.N) * out[k].area / total;
    out[k].N = static_cast<std::size_t>(std::floor(share));
    placed += out[k].N;
    rest.emplace_back(-(share - std::floor(share)), k);
  }
  std::sort(rest.begin(), rest.end());
  for (std::size_t k = 0; placed < scene.N; ++k, ++placed) ++out[rest[k % rest.size()].second].N;
  return out;
}

}  // namespace shaker
