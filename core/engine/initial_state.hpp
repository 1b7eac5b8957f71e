#pragma once
/// \file
/// Non-overlapping initial placement at the scene's density and Maxwellian velocities with
/// zero total horizontal momentum (issue: "Initial state"). O(N): spheres are put on a
/// staggered lattice that fills the accessible region, a random subset of the sites is used;
/// equilibration then melts the lattice.

#include <cstdint>

#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"

namespace shaker {

/// Deterministic 64-bit seed of stream `stream` (realization k) of a run with `seed`
/// (SplitMix64 finaliser): distinct streams are statistically independent.
std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t stream);

/// Places scene.N spheres at time t0 with plates displaced by `plate_offset`, velocities
/// Maxwellian at temperature `temperature` (per component), total horizontal momentum zero.
/// Throws SceneError if the density cannot be packed in this geometry.
ParticleSnapshot initial_state(const Scene& scene, double plate_offset, double temperature,
                               std::uint64_t seed);

}  // namespace shaker
