#pragma once
/// \file
/// Cell grid + full Verlet neighbour list of the soft-sphere engine, stored in compressed rows.
///
/// A build (driven by the engine, which owns the sphere arrays and the threads):
///  1. cell of every sphere (after wrapping positions into the box);
///  2. sort_by_cell(): stable counting sort -> permutation new slot -> old slot and the cell
///     ranges; the engine reorders its arrays with it (spheres of a cell are contiguous);
///  3. count_row(i) for every sphere, then finish_counts() (prefix sum, storage);
///  4. fill_row(i) for every sphere: the row and each entry's contact flag, carried over from
///     the previous list (a pair in contact is in both lists, since the list is rebuilt before
///     any sphere has moved skin/2), so "contacts begun" stay exact across rebuilds.
/// Steps 3 and 4 are per-sphere and may run on any threads.

#include <cstdint>
#include <vector>

#include "core/soft/soft_kernels.hpp"

namespace shaker::soft {

class NeighbourList {
 public:
  /// Grid of cells at least rc = sigma + skin wide over Lx x Ly. Throws SoftStabilityError
  /// (geometry) if a periodic direction has fewer than 3 cells.
  void configure(double Lx, double Ly, double rc, bool periodic_x);
  double cutoff() const { return rc_; }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  CellGrid grid() const { return {nx_, ny_, inv_wx_, inv_wy_, periodic_x_, cell_start_.data()}; }

  /// Stable counting sort of the spheres by cell[i] (serial). perm[new] = old. Also keeps the
  /// old slot -> new slot map of this build for the contact-flag carry-over.
  void sort_by_cell(const std::uint32_t* cell, std::uint32_t n);
  const std::uint32_t* permutation() const { return perm_.data(); }

  /// Step 3: the number of neighbours of sphere i (new slots) into the row table.
  void count_row(std::uint32_t i, const ForceParams& p, const State& s) {
    offset_[i + 1] = particle_neighbours<false>(i, p, s, grid(), rc_ * rc_, nullptr, 0);
  }
  /// Prefix sum of the counts, storage for the rows (serial). The previous list is kept for
  /// fill_row's carry-over.
  void finish_counts(std::uint32_t n);
  /// Step 4: row i and its contact flags.
  void fill_row(std::uint32_t i, const ForceParams& p, const State& s);
  /// Starts a build: the current list becomes the previous one.
  void begin_build(std::uint32_t n);

  Neighbours view() { return {offset_.data(), index_.data(), contact_.data(), owner_.data()}; }
  std::uint32_t entries() const { return offset_.empty() ? 0 : offset_.back(); }
  std::uint32_t row_begin(std::uint32_t i) const { return offset_[i]; }
  std::uint32_t row_end(std::uint32_t i) const { return offset_[i + 1]; }
  std::uint32_t neighbour(std::uint32_t k) const { return index_[k]; }

 private:
  double rc_ = 0, inv_wx_ = 0, inv_wy_ = 0;
  int nx_ = 0, ny_ = 0;
  bool periodic_x_ = true;
  std::vector<std::uint32_t> cell_start_;  ///< nx*ny + 1
  std::vector<std::uint32_t> perm_;        ///< new slot -> old slot (this build)
  std::vector<std::uint32_t> offset_, index_, owner_;
  std::vector<std::uint8_t> contact_;
  std::vector<std::uint32_t> old_offset_, old_index_;
  std::vector<std::uint8_t> old_contact_;
  bool have_old_ = false;
};

}  // namespace shaker::soft
