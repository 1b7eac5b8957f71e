#pragma once
/// \file
/// Per-sphere state of the event-driven engine. Spheres are updated lazily: each stores its
/// position and velocity at its own reference time t and flies a parabola from there
/// (docs/model.md "The model"); it is advanced only when it takes part in an event.
///
/// The hot state is an array of 64-byte records (one cache line per sphere) rather than one
/// array per coordinate: an event touches all fields of two random spheres, so one line per
/// sphere is the cache-friendly layout for event-driven access (the soft-sphere engine, which
/// sweeps over all spheres, uses struct-of-arrays instead).

#include <cstdint>

namespace shaker::edmd {

struct alignas(64) Sphere {
  double x, y, z;        ///< position at time t (sigma)
  double vx, vy, vz;     ///< velocity at time t (sigma/tau0)
  double t;              ///< reference time of (x, v)
  std::uint32_t count;   ///< collisions so far; a prediction against count c is stale once it moves
  std::uint32_t cell;    ///< index of the xy cell that holds the sphere
};
static_assert(sizeof(Sphere) == 64);

enum class EventKind : std::uint8_t { pair = 0, plate = 1, wall = 2, cell = 3, none = 4 };

/// One sphere's cached predictions for its current trajectory. The plate, wall and cell
/// predictions depend only on the sphere's own flight, so they stay valid until the sphere's
/// velocity changes; only the pair prediction can go stale (partner_count check).
struct Plan {
  double t_plate, t_wall, t_cell, t_pair;
  double t_pair2;              ///< second-earliest pair prediction (valid if second_known)
  double last_collision;       ///< time of the sphere's previous collision (TC model)
  std::uint32_t partner;       ///< pair partner of t_pair
  std::uint32_t partner_count; ///< partner's collision count when t_pair was predicted
  std::uint32_t partner2, partner2_count;
  bool second_known;           ///< t_pair2 is the true runner-up of the last full scan
  std::uint8_t plate_side;     ///< kernels::PlateSide
  std::uint8_t wall_side;      ///< 0: wall at x = sigma/2, 1: at x = Lx - sigma/2
  std::uint8_t cell_dir;       ///< 0: -x, 1: +x, 2: -y, 3: +y
  EventKind next;              ///< which of the four is earliest
};

/// One executed event, for tests comparing calendars and engines.
struct EventRecord {
  double time;
  std::uint32_t i, j;
  EventKind kind;
  bool operator==(const EventRecord&) const = default;
};

}  // namespace shaker::edmd
