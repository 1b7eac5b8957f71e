#include "core/soft/neighbour_list.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/soft/soft_setup.hpp"

namespace shaker::soft {

void NeighbourList::configure(double Lx, double Ly, double rc, bool periodic_x) {
  rc_ = rc;
  periodic_x_ = periodic_x;
  nx_ = std::max(1, static_cast<int>(std::floor(Lx / rc)));
  ny_ = std::max(1, static_cast<int>(std::floor(Ly / rc)));
  if (ny_ < 3 || (periodic_x && nx_ < 3))
    throw SoftStabilityError(
        Instability::geometry,
        "a periodic box side must be at least 3 neighbour cells of sigma + skin = " +
            std::to_string(rc) + " (box " + std::to_string(Lx) + " x " + std::to_string(Ly) +
            "); enlarge the box or lower soft.skin");
  inv_wx_ = nx_ / Lx;
  inv_wy_ = ny_ / Ly;
  cell_start_.assign(static_cast<std::size_t>(nx_) * ny_ + 1, 0);
}

void NeighbourList::sort_by_cell(const std::uint32_t* cell, std::uint32_t n) {
  std::fill(cell_start_.begin(), cell_start_.end(), 0u);
  for (std::uint32_t i = 0; i < n; ++i) ++cell_start_[cell[i] + 1];
  for (std::size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  perm_.resize(n);
  // cell_start_[c] is used as the insertion cursor, then restored.
  for (std::uint32_t i = 0; i < n; ++i) perm_[cell_start_[cell[i]]++] = i;
  for (std::size_t c = cell_start_.size() - 1; c > 0; --c) cell_start_[c] = cell_start_[c - 1];
  cell_start_[0] = 0;
}

void NeighbourList::begin_build(std::uint32_t n) {
  have_old_ = !offset_.empty();
  std::swap(old_offset_, offset_);
  std::swap(old_index_, index_);
  std::swap(old_contact_, contact_);
  offset_.assign(static_cast<std::size_t>(n) + 1, 0);
}

void NeighbourList::finish_counts(std::uint32_t n) {
  offset_[0] = 0;
  for (std::uint32_t i = 0; i < n; ++i) offset_[i + 1] += offset_[i];
  index_.resize(offset_[n]);
  owner_.resize(offset_[n]);
  contact_.resize(offset_[n]);
}

void NeighbourList::fill_row(std::uint32_t i, const ForceParams& p, const State& s) {
  const std::uint32_t b = offset_[i], len = offset_[i + 1] - b;
  particle_neighbours<true>(i, p, s, grid(), rc_ * rc_, index_.data() + b, len);
  std::fill(owner_.begin() + b, owner_.begin() + offset_[i + 1], i);
  if (!have_old_) {
    std::fill(contact_.begin() + b, contact_.begin() + offset_[i + 1], std::uint8_t{0});
    return;
  }
  // Old row of this sphere (old slots); a pair's flag is found by the partner's old slot.
  const std::uint32_t oi = perm_[i];
  const std::uint32_t ob = old_offset_[oi], oe = old_offset_[oi + 1];
  for (std::uint32_t k = b; k < offset_[i + 1]; ++k) {
    const std::uint32_t oj = perm_[index_[k]];
    std::uint8_t flag = 0;
    for (std::uint32_t q = ob; q < oe; ++q)
      if (old_index_[q] == oj) {
        flag = old_contact_[q];
        break;
      }
    contact_[k] = flag;
  }
}

}  // namespace shaker::soft
