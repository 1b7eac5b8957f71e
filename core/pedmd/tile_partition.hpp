#pragma once
/// \file
/// 2-D tiles of the cell grid for the parallel event-driven engine (docs/parallel.md, "Tiles"):
/// the columns are cut into A strips and the rows into B strips, domain d = a + A b owns the
/// tile (column strip a) x (row strip b). Strips are the case B = 1.
///
/// Each axis is a StripPartition, so the roles of a cell to a domain are the roles of its
/// column (along x) combined with those of its row (along y): two small tables per domain, not
/// a per-cell table (a 400-byte table stays in L1 where a 160 000-byte one would not).
///   owned, known: both axes owned / known (the halo is a frame of `halo` cells, corners in);
///   band: known, and in the band of either axis;
///   zone k: the cell lies in the zone shared with the neighbour in direction k = 3 (dx + 1) +
///     (dy + 1), dx, dy in {-1, 0, 1}, k != 4. Along an axis, the "-1 zone" is the two columns
///     at the low boundary, the "+1 zone" the two at the high one, the "0 zone" the owned
///     columns; zone k is their product. So the zone with the east neighbour is the two boundary
///     columns over the tile's rows, and the zone with a diagonal neighbour is the 2 x 2 cells
///     at the shared corner: every pair of adjacent domains, corners included, has one.

#include <array>
#include <cstdint>
#include <vector>

#include "core/pedmd/strip_partition.hpp"

namespace shaker::pedmd {

/// Bits of a cell's combined role (Domain::cell_role). Zone bits: zone_bit << k.
enum CellRoleBit : std::uint32_t {
  cell_owned = role_owned,
  cell_known = role_known,
  cell_band = role_band,
  zone_shift = 8,
};
/// Directions k = 3 (dx + 1) + (dy + 1); 4 is the domain itself.
constexpr int direction_count = 9;
constexpr int self_direction = 4;
constexpr int opposite(int k) { return 8 - k; }
constexpr int direction_dx(int k) { return k / 3 - 1; }
constexpr int direction_dy(int k) { return k % 3 - 1; }
/// All zone bits of a combined role.
constexpr std::uint32_t zone_mask = 0x1ffu << zone_shift & ~(1u << (zone_shift + self_direction));

/// What the columns and the rows are to one domain (StripPartition role flags).
struct AxisRoles {
  std::vector<std::uint8_t> column, row;
};

/// The directions in which an axis role lies: bit (delta + 1) for delta in {-1, 0, 1}.
inline std::uint8_t axis_zone_sides(std::uint8_t role) {
  return static_cast<std::uint8_t>(((role & role_zone_left) ? 1 : 0) | ((role & role_owned) ? 2 : 0) |
                                   ((role & role_zone_right) ? 4 : 0));
}
/// The neighbours that know a cell of this axis role, as sides: the low neighbour knows the low
/// band, the high one the high band, the neighbours across (same strip along this axis) every
/// known column. Spanned like the zones, they give the directions whose neighbours know a cell.
inline std::uint8_t axis_reach_sides(std::uint8_t role) {
  return static_cast<std::uint8_t>(((role & role_band_left) ? 1 : 0) | ((role & role_known) ? 2 : 0) |
                                   ((role & role_band_right) ? 4 : 0));
}
/// Zone bits spanned by a column with these sides (every dy) or a row (every dx), so that a
/// cell's zones are the AND of its column's and its row's spans.
inline std::uint16_t column_zone_span(std::uint8_t sides) {
  std::uint16_t m = 0;
  for (int s = 0; s < 3; ++s)
    if (sides & (1u << s)) m |= static_cast<std::uint16_t>(0x7u << (3 * s));
  return m;
}
inline std::uint16_t row_zone_span(std::uint8_t sides) {
  std::uint16_t m = 0;
  for (int s = 0; s < 3; ++s)
    if (sides & (1u << s)) m |= static_cast<std::uint16_t>(0x49u << s);
  return m;
}

/// The combined role (CellRoleBit) of cell (cx, cy) from the axis roles and their zone spans.
/// Domain::cell_role computes this with the spans precomputed; here for the partition's users.
inline std::uint32_t combine_roles(std::uint8_t column, std::uint8_t row, std::uint16_t column_span,
                                   std::uint16_t row_span) {
  return (column & row & (cell_owned | cell_known)) | ((column | row) & cell_band) |
         (static_cast<std::uint32_t>(column_span & row_span) << zone_shift & zone_mask);
}
inline std::uint32_t cell_role_of(const AxisRoles& r, int cx, int cy) {
  return combine_roles(r.column[cx], r.row[cy], column_zone_span(axis_zone_sides(r.column[cx])),
                       row_zone_span(axis_zone_sides(r.row[cy])));
}

class TilePartition {
 public:
  TilePartition() = default;
  /// A x B tiles as even as possible; x periodic or walled, y always periodic.
  TilePartition(int nx, int ny, bool periodic_x, int halo, int a, int b);
  /// Explicit axes (moved cuts); they must have the same halo.
  TilePartition(StripPartition x, StripPartition y);

  const StripPartition& x() const { return x_; }
  const StripPartition& y() const { return y_; }
  int nx() const { return x_.nx(); }
  int ny() const { return y_.nx(); }
  int halo() const { return x_.halo(); }
  int tiles_x() const { return x_.domains(); }
  int tiles_y() const { return y_.domains(); }
  int domains() const { return tiles_x() * tiles_y(); }
  int tile_x(int d) const { return d % tiles_x(); }
  int tile_y(int d) const { return d / tiles_x(); }
  bool valid() const { return x_.valid() && y_.valid(); }

  /// The neighbour of domain d in direction k, or -1 (a slit wall, or one tile along an axis).
  int neighbour(int d, int k) const { return neighbour_[static_cast<std::size_t>(d) * direction_count + k]; }
  /// The distinct neighbours of d (up to 8).
  std::vector<int> neighbours(int d) const;
  int owner_of_cell(int cx, int cy) const {
    return x_.owner_of_column(cx) + tiles_x() * y_.owner_of_column(cy);
  }
  AxisRoles roles(int d) const { return {x_.column_roles(tile_x(d)), y_.column_roles(tile_y(d))}; }

 private:
  void link();
  StripPartition x_{1, true, 0, 1}, y_{1, true, 0, 1};
  std::vector<int> neighbour_;
};

/// The grid A x B (A B = P) that the scaling model (docs/parallel.md) prefers for an nx x ny
/// cell box: the least halo and boundary work per owned event, each split axis at least
/// 2 halo + 2 cells wide per tile. Falls back to fewer domains when P tiles do not fit.
std::array<int, 2> choose_tile_grid(int nx, int ny, int halo, int domains);

}  // namespace shaker::pedmd
