#pragma once
/// \file
/// The overlap validator that runs after every event-driven run (issue: engine, "An overlap
/// validator runs after every run"): the largest pair overlap, plate penetration or side-wall
/// penetration of a snapshot, in sigma (0 if there is none). Independent of the engines'
/// bookkeeping: the positions are binned afresh and every pair within one cell is measured.
/// The serial and the parallel event-driven engines both call it on their snapshot.

#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"

namespace shaker::edmd {

/// `plate_offset` is the plates' common offset A sin(w t + phase) at the snapshot's time.
double max_hard_sphere_overlap(const ParticleSnapshot& p, const Scene& scene, double plate_offset);

}  // namespace shaker::edmd
