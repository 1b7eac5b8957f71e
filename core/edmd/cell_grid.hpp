#pragma once
/// \file
/// The 2-D grid of cells in xy (columns spanning the full plate gap in z). A cell is at least
/// one diameter wide, so a sphere can only touch spheres in its own and the 8 adjacent cells.
/// Membership is an intrusive doubly linked list: O(1) insert/remove at a cell crossing.

#include <cmath>
#include <cstdint>
#include <vector>

namespace shaker::edmd {

class CellGrid {
 public:
  static constexpr std::int32_t empty = -1;

  CellGrid() = default;
  CellGrid(double Lx, double Ly, double min_width, bool periodic_x, std::size_t n_spheres)
      : nx_(std::max(1, static_cast<int>(std::floor(Lx / min_width)))),
        ny_(std::max(1, static_cast<int>(std::floor(Ly / min_width)))),
        wx_(Lx / nx_), wy_(Ly / ny_), periodic_x_(periodic_x),
        head_(static_cast<std::size_t>(nx_) * ny_, empty), next_(n_spheres, empty),
        prev_(n_spheres, empty) {}

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double wx() const { return wx_; }
  double wy() const { return wy_; }
  bool periodic_x() const { return periodic_x_; }
  std::uint32_t index(int cx, int cy) const { return static_cast<std::uint32_t>(cy * nx_ + cx); }
  int cx(std::uint32_t cell) const { return static_cast<int>(cell) % nx_; }
  int cy(std::uint32_t cell) const { return static_cast<int>(cell) / nx_; }

  /// Cell of a point inside the box (clamped, so a point on the far face is in the last cell).
  std::uint32_t locate(double x, double y) const {
    const int ix = std::min(nx_ - 1, std::max(0, static_cast<int>(std::floor(x / wx_))));
    const int iy = std::min(ny_ - 1, std::max(0, static_cast<int>(std::floor(y / wy_))));
    return index(ix, iy);
  }

  void insert(std::uint32_t cell, std::uint32_t i) {
    const std::int32_t h = head_[cell];
    next_[i] = h;
    prev_[i] = empty;
    if (h != empty) prev_[h] = static_cast<std::int32_t>(i);
    head_[cell] = static_cast<std::int32_t>(i);
  }
  void remove(std::uint32_t cell, std::uint32_t i) {
    const std::int32_t p = prev_[i], n = next_[i];
    if (p != empty)
      next_[p] = n;
    else
      head_[cell] = n;
    if (n != empty) prev_[n] = p;
  }
  std::int32_t head(std::uint32_t cell) const { return head_[cell]; }
  std::int32_t next(std::uint32_t i) const { return next_[i]; }

 private:
  int nx_ = 1, ny_ = 1;
  double wx_ = 1, wy_ = 1;
  bool periodic_x_ = true;
  std::vector<std::int32_t> head_, next_, prev_;
};

}  // namespace shaker::edmd
