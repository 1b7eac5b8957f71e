#pragma once
/// \file
/// The 2-D grid of cells in xy (columns spanning the full plate gap in z). A cell is at least
/// one diameter wide, so a sphere can only touch spheres in its own and the 8 adjacent cells.
///
/// Membership is a short array per cell: a 16-byte row {three members, count} (one load gives
/// the count and the usual members, and the three cells of a block row are contiguous), with
/// the rare members beyond three in a per-cell overflow list. At the reference densities a
/// cell holds 0.5 to 1 sphere on average, so the overflow is almost never used. The pair scans
/// copy a whole row in one store and advance by its count: no branch depends on how many
/// spheres a cell holds, where walking a linked list ends in a branch on each cell's length
/// (1.07x the throughput of the linked lists at L = 100, A3; docs/benchmarks.md). Insert and
/// remove are O(1) (remove moves the cell's last member into the hole); each sphere knows its
/// position in its cell.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "core/memory/huge_pages.hpp"

namespace shaker::edmd {

class CellGrid {
 public:
  static constexpr int inline_slots = 3;  ///< members stored in the cell's own row

  /// A cell's row: its first three members, and how many members it has (last, so that a
  /// copy of the whole row puts the members first).
  struct alignas(16) Row {
    std::uint32_t member[inline_slots];
    std::uint32_t count;
  };

  CellGrid() = default;
  CellGrid(double Lx, double Ly, double min_width, bool periodic_x, std::size_t n_spheres)
      : nx_(std::max(1, static_cast<int>(std::floor(Lx / min_width)))),
        ny_(std::max(1, static_cast<int>(std::floor(Ly / min_width)))),
        wx_(Lx / nx_),
        wy_(Ly / ny_),
        periodic_x_(periodic_x),
        row_magic_((std::uint64_t{1} << 63) / static_cast<std::uint64_t>(nx_) + 1),
        rows_(static_cast<std::size_t>(nx_) * ny_, Row{{0, 0, 0}, 0}),
        position_(n_spheres, 0) {}

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double wx() const { return wx_; }
  double wy() const { return wy_; }
  bool periodic_x() const { return periodic_x_; }
  std::uint32_t index(int cx, int cy) const { return static_cast<std::uint32_t>(cy * nx_ + cx); }
  /// Row and column of a cell. cell / nx by a multiply and a shift instead of a division
  /// (a division is ~15 cycles on the chain of every event): with m = floor(2^63 / nx) + 1,
  /// cell * m / 2^63 = cell / nx + delta, 0 < delta < cell / 2^63 < 2^-31 <= 1 / nx, which
  /// never reaches the next integer, so the floor is exact for every 32-bit cell.
  int cy(std::uint32_t cell) const {
    __extension__ typedef unsigned __int128 u128;  // GCC/Clang; one mul instruction on x86-64
    return static_cast<int>((static_cast<u128>(cell) * row_magic_) >> 63);
  }
  /// In unsigned arithmetic: the same value for every cell of the grid, and no signed
  /// overflow (UBSan) for a cell index beyond INT_MAX such as an unset sentinel.
  int cx(std::uint32_t cell) const {
    return static_cast<int>(cell - static_cast<std::uint32_t>(cy(cell)) * static_cast<std::uint32_t>(nx_));
  }

  /// Cell of a point inside the box (clamped, so a point on the far face is in the last cell).
  std::uint32_t locate(double x, double y) const {
    const int ix = std::min(nx_ - 1, std::max(0, static_cast<int>(std::floor(x / wx_))));
    const int iy = std::min(ny_ - 1, std::max(0, static_cast<int>(std::floor(y / wy_))));
    return index(ix, iy);
  }

  void insert(std::uint32_t cell, std::uint32_t i) {
    Row& r = rows_[cell];
    const std::uint32_t p = r.count++;
    position_[i] = p;
    if (p < inline_slots)
      r.member[p] = i;
    else
      overflow_[cell].push_back(i);
  }
  void remove(std::uint32_t cell, std::uint32_t i) {
    Row& r = rows_[cell];
    const std::uint32_t p = position_[i], last = --r.count;
    if (last < inline_slots) {  // no overflow: the last member fills the hole
      const std::uint32_t m = r.member[last];
      r.member[p] = m;
      position_[m] = p;
      return;
    }
    auto it = overflow_.find(cell);
    std::vector<std::uint32_t>& extra = it->second;
    const std::uint32_t m = extra.back();  // the last member, at position `last`
    extra.pop_back();
    if (m != i) {
      if (p < inline_slots)
        r.member[p] = m;
      else
        extra[p - inline_slots] = m;
      position_[m] = p;
    }
    if (extra.empty()) overflow_.erase(it);
  }

  /// Room for sphere indices below n (a grid over a growing local numbering).
  void reserve_spheres(std::size_t n) {
    if (n <= position_.size()) return;
    position_.reserve(n);  // exactly n (resize alone would double a growing grid's array)
    position_.resize(n, 0);
  }
  /// Gives the pages of the (empty) cell rows back to the system, to be faulted in as zero
  /// pages (an empty row) when first written: a grid of which only a part is ever used (a
  /// domain of the parallel engine) then holds only that part. Call on an empty grid.
  void release_rows() {
    const auto page = static_cast<std::uintptr_t>(4096);
    const std::size_t bytes = rows_.size() * sizeof(Row);
    const auto lo = (reinterpret_cast<std::uintptr_t>(rows_.data()) + page - 1) & ~(page - 1);
    auto hi = reinterpret_cast<std::uintptr_t>(rows_.data() + rows_.size()) & ~(page - 1);
    // A block of huge pages (HugePageAllocator) is whole 2 MB pages from its start: its tail
    // beyond the rows is ours too, and resident once the last huge page was touched.
    if (bytes >= memory::kHugeThreshold)
      hi = reinterpret_cast<std::uintptr_t>(rows_.data()) + (bytes + memory::kHugePage - 1) / memory::kHugePage * memory::kHugePage;
    if (hi <= lo) return;
#ifdef MADV_NOHUGEPAGE
    madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_NOHUGEPAGE);
#endif
    madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_DONTNEED);
  }

  /// Empties every cell (the grid keeps its size and memory).
  void clear() {
    for (Row& r : rows_) r.count = 0;
    overflow_.clear();
  }

  std::uint32_t count(std::uint32_t cell) const { return rows_[cell].count; }
  const Row& row(std::uint32_t cell) const { return rows_[cell]; }
  /// All rows, cell index order (a block row of cells is contiguous).
  const Row* rows() const { return rows_.data(); }
  /// Members of a cell beyond the three of its row (call only when count > inline_slots).
  const std::vector<std::uint32_t>& overflow(std::uint32_t cell) const {
    return overflow_.at(cell);
  }
  /// Position of sphere i among the members of its cell (row slots first, then the overflow).
  std::uint32_t position(std::uint32_t i) const { return position_[i]; }

  /// Calls f(j) for every member j of the cell, in position order.
  template <class F>
  void for_each(std::uint32_t cell, F&& f) const {
    const Row& r = rows_[cell];
    const std::uint32_t n = std::min<std::uint32_t>(r.count, inline_slots);
    for (std::uint32_t p = 0; p < n; ++p) f(r.member[p]);
    if (r.count > inline_slots)
      for (const std::uint32_t j : overflow_.at(cell)) f(j);
  }

 private:
  int nx_ = 1, ny_ = 1;
  double wx_ = 1, wy_ = 1;
  bool periodic_x_ = true;
  std::uint64_t row_magic_ = (std::uint64_t{1} << 63) + 1;  ///< for nx = 1
  memory::huge_vector<Row> rows_;
  memory::huge_vector<std::uint32_t> position_;
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> overflow_;
};

}  // namespace shaker::edmd
