#pragma once
/// \file
/// The exactness check of a window (docs/parallel.md, "Why it is exact"). Both domains of a
/// boundary simulate the two zone columns at it: one as owner, one as halo. Each logs every
/// event that touches a zone column, with the post-event records of the spheres involved. If
/// the two logs agree up to time t, both simulations are the serial dynamics up to t; the first
/// disagreement is the commit horizon of the window.

#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "core/edmd/sphere.hpp"

namespace shaker::pedmd {

struct ZoneEvent {
  double time;
  std::uint32_t i, j;       ///< j == i for one-sphere events
  edmd::EventKind kind;
  edmd::Sphere after_i;     ///< records after the event
  edmd::Sphere after_j;     ///< zero for one-sphere events
};

inline bool same_event(const ZoneEvent& a, const ZoneEvent& b) {
  return a.time == b.time && a.i == b.i && a.j == b.j && a.kind == b.kind &&
         std::memcmp(&a.after_i, &b.after_i, sizeof(edmd::Sphere)) == 0 &&
         std::memcmp(&a.after_j, &b.after_j, sizeof(edmd::Sphere)) == 0;
}

/// Time of the first disagreement of two zone logs (each in execution order, i.e. sorted by
/// (time, sphere)), or +infinity if they are identical.
inline double first_disagreement(const std::vector<ZoneEvent>& a, const std::vector<ZoneEvent>& b) {
  const std::size_t n = std::min(a.size(), b.size());
  for (std::size_t k = 0; k < n; ++k)
    if (!same_event(a[k], b[k])) return std::min(a[k].time, b[k].time);
  if (a.size() > n) return a[n].time;
  if (b.size() > n) return b[n].time;
  return std::numeric_limits<double>::infinity();
}

}  // namespace shaker::pedmd
