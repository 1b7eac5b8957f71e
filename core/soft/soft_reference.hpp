#pragma once
/// \file
/// The obviously-correct twin of the soft-sphere force kernel: every pair of spheres tried,
/// serially, with its own minimum image. Tests compare the neighbour-list kernel (CPU and GPU)
/// against it.

#include <vector>

#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"
#include "core/soft/soft_setup.hpp"

namespace shaker::soft {

/// Accelerations (force / m, gravity included) of every sphere of `p`, the dashpot using the
/// snapshot velocities, plates displaced by `plate_offset` and moving at `plate_velocity`.
void reference_forces(const Scene& scene, const SoftSetup& setup, const ParticleSnapshot& p,
                      double plate_offset, double plate_velocity, std::vector<double>& ax,
                      std::vector<double>& ay, std::vector<double>& az);

}  // namespace shaker::soft
