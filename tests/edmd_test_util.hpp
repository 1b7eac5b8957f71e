#pragma once
// Helpers shared by the event-driven engine tests.
#include <cmath>
#include <vector>

#include "core/edmd/edmd_engine.hpp"
#include "core/engine/initial_state.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker::testing {

using CalendarEngine = edmd::EventDrivenEngine<edmd::CalendarQueue>;  // production
using HeapEngine = edmd::EventDrivenEngine<edmd::MinHeapQueue>;
using ReferenceEngine = edmd::EventDrivenEngine<edmd::ReferenceQueue>;

/// A steady-state start: lattice + Maxwellian at t0, plates at the scene's amplitude.
inline ParticleSnapshot start(const Scene& s, double phase, double t0, std::uint64_t seed) {
  ParticleSnapshot p =
      initial_state(s, s.driving.amplitude * std::sin(s.driving.omega * t0 + phase), 1.0, seed);
  p.time = t0;
  return p;
}

/// The engine's events from index `from` on, without its cell crossings (the brute-force
/// reference has no cells).
inline std::vector<edmd::EventRecord> collisions(const std::vector<edmd::EventRecord>& log,
                                                 std::size_t from) {
  std::vector<edmd::EventRecord> out;
  for (std::size_t k = from; k < log.size(); ++k)
    if (log[k].kind != edmd::EventKind::cell) out.push_back(log[k]);
  return out;
}

/// Total energy m v^2/2 + m g z (z relative to the static midplane).
inline double total_energy(const Scene& s, const ParticleSnapshot& p) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i)
    e += 0.5 * s.mass * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]) +
         s.mass * s.driving.gravity * p.z[i];
  return e;
}

}  // namespace shaker::testing
