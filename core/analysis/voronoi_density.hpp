#pragma once
/// \file
/// Local density of each sphere = 1 / area of its 2-D Voronoi cell of the projected positions
/// (docs/model.md "Measurements"), for snapshots coloured by local density.
///
/// voro++ is a 3-D library: the points are put in the mid-plane z = 0 of a slab of height 1
/// (walls at z = +-1/2, periodic in y, periodic in x for the bulk box and walls at x = 0, lx
/// for the slit). Every 3-D cell is then a right prism of height 1 over the 2-D cell, so its
/// volume equals the 2-D area, and the cells tile the box: the areas sum to lx * ly.

#include <cstddef>
#include <span>
#include <vector>

namespace shaker::analysis {

struct VoronoiOptions {
  double lx = 0.0, ly = 0.0;  ///< box (sigma); lx is the wall separation of the slit
  bool periodic_x = true;     ///< false: slit, cells clipped by the walls at x = 0 and x = lx
};

/// Area of each point's Voronoi cell (sigma^2), in input order. Points: any real coordinate in
/// periodic directions, x in [0, lx] in the slit. Precondition: no two points coincide.
/// Throws std::invalid_argument on bad input, std::runtime_error if voro++ loses a cell.
std::vector<double> voronoi_areas(std::span<const double> x, std::span<const double> y,
                                  const VoronoiOptions& options);

/// Local density 1 / area (sigma^-2), in input order.
std::vector<double> voronoi_density(std::span<const double> x, std::span<const double> y,
                                    const VoronoiOptions& options);

}  // namespace shaker::analysis
