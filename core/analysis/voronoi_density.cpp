#include "core/analysis/voronoi_density.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <voro++.hh>

namespace shaker::analysis {

std::vector<double> voronoi_areas(std::span<const double> x, std::span<const double> y,
                                  const VoronoiOptions& o) {
  if (x.size() != y.size() || x.empty()) {
    throw std::invalid_argument("voronoi_areas: x and y must be non-empty, equal sizes");
  }
  if (!(o.lx > 0.0) || !(o.ly > 0.0)) throw std::invalid_argument("voronoi_areas: box <= 0");
  const std::size_t n = x.size();
  // About 5 points per voro++ block (its recommended occupancy) in each of nx x ny blocks.
  const double block = std::sqrt(5.0 * o.lx * o.ly / double(n));
  const int nbx = std::max(1, int(o.lx / block)), nby = std::max(1, int(o.ly / block));
  voro::container con(0.0, o.lx, 0.0, o.ly, -0.5, 0.5, nbx, nby, 1, o.periodic_x, true, false, 8);
  for (std::size_t i = 0; i < n; ++i) {
    double xi = x[i], yi = y[i];
    if (o.periodic_x) {
      xi -= o.lx * std::floor(xi / o.lx);
    } else if (!(xi >= 0.0 && xi <= o.lx)) {
      throw std::invalid_argument("voronoi_areas: slit point outside [0, lx]");
    } else {
      // voro++ drops a point at x = bx of a non-periodic container (its block index is nx);
      // a point on the wall moves inside by 1e-14 lx, far below any physical length.
      xi = std::min(xi, o.lx * (1.0 - 1e-14));
    }
    yi -= o.ly * std::floor(yi / o.ly);
    con.put(int(i), xi, yi, 0.0);
  }
  std::vector<double> area(n, -1.0);
  voro::voronoicell cell;
  voro::c_loop_all loop(con);
  if (loop.start()) {
    do {
      if (con.compute_cell(cell, loop)) area[std::size_t(loop.pid())] = cell.volume();
    } while (loop.inc());
  }
  if (std::any_of(area.begin(), area.end(), [](double a) { return !(a > 0.0); })) {
    throw std::runtime_error("voronoi_areas: voro++ failed to compute a cell");
  }
  return area;
}

std::vector<double> voronoi_density(std::span<const double> x, std::span<const double> y,
                                    const VoronoiOptions& options) {
  std::vector<double> d = voronoi_areas(x, y, options);
  for (double& a : d) a = 1.0 / a;
  return d;
}

}  // namespace shaker::analysis
