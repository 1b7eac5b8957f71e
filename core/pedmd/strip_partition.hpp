#pragma once
/// \file
/// How the cell columns are split into strips ("domains") for the parallel event-driven engine,
/// and what each column is to each domain (docs/parallel.md, "Domains, halos and zones").
///
/// Domain d owns the columns [first[d], first[d+1]) (first[0] = 0, first[D] = nx). It also
/// *knows* a halo of `halo` columns on each side that belong to its neighbours: it simulates
/// them redundantly, so that cross-boundary events need no communication inside a window.
/// Two further column classes drive the exactness check and the halo refresh:
///   zone: the two columns touching a boundary (last owned column on one side, first on the
///         other). Every event that touches a zone column is logged by both domains of that
///         boundary; the window is exact up to the first disagreement of the two logs.
///   band: columns within `halo` of a boundary on either side: the only place where a sphere
///         can enter or leave a neighbour's halo, so the only spheres the refresh looks at.

#include <cstdint>
#include <vector>

namespace shaker::pedmd {

/// Bit flags of a column (and so of every cell in it) as seen from one domain.
enum ColumnRole : std::uint8_t {
  role_owned = 1,       ///< the domain owns it: its simulation of it is authoritative
  role_known = 2,       ///< owned or halo: its spheres are simulated by the domain
  role_zone_left = 4,   ///< one of the two columns at the domain's left boundary
  role_zone_right = 8,  ///< one of the two columns at the domain's right boundary
  role_band = 16,       ///< within `halo` columns of a boundary
  role_band_left = 32,  ///< within `halo` columns of the left boundary: the left neighbour knows it
  role_band_right = 64, ///< within `halo` columns of the right boundary: the right neighbour knows it
};

class StripPartition {
 public:
  StripPartition() = default;
  /// Columns split as evenly as possible into `domains` strips.
  StripPartition(int nx, bool periodic, int halo, int domains);
  /// Explicit strip starts (first[0] must be 0, strictly increasing, all < nx).
  StripPartition(int nx, bool periodic, int halo, std::vector<int> first);

  int nx() const { return nx_; }
  bool periodic() const { return periodic_; }
  int halo() const { return halo_; }
  int domains() const { return static_cast<int>(first_.size()); }
  int first(int d) const { return first_[d]; }
  int end(int d) const { return d + 1 < domains() ? first_[d + 1] : nx_; }
  int width(int d) const { return end(d) - first(d); }
  const std::vector<int>& firsts() const { return first_; }
  /// Narrowest strip that keeps the scheme exact: zones, bands and halos of one domain must not
  /// wrap onto each other or reach past the neighbour (docs/parallel.md).
  int min_width() const { return 2 * halo_ + 2; }
  bool valid() const;

  /// Whether domain d has a left (right) neighbour: always when periodic with D > 1; in a slit
  /// the outermost strips end at the side walls.
  bool has_left(int d) const { return domains() > 1 && (periodic_ || d > 0); }
  bool has_right(int d) const { return domains() > 1 && (periodic_ || d + 1 < domains()); }
  int left(int d) const { return (d + domains() - 1) % domains(); }
  int right(int d) const { return (d + 1) % domains(); }

  int owner_of_column(int c) const;
  /// Role flags of every column for domain d (size nx).
  std::vector<std::uint8_t> column_roles(int d) const;

 private:
  int nx_ = 1;
  bool periodic_ = true;
  int halo_ = 0;
  std::vector<int> first_{0};
};

}  // namespace shaker::pedmd
