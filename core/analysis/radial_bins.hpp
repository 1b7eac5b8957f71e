#pragma once
/// \file
/// Wide radial bins for h(r) at large r, made of whole fine bins [b dr, (b+1) dr) of the pair
/// counters (core/analysis/pair_correlation.hpp). Beyond the liquid structure h varies on the
/// scale of r itself (a front at r_E is a few tenths of r_E wide), while the pair-count noise
/// of a bin falls as 1/sqrt(its width): bins that widen with r (constant relative width) keep
/// the resolution the signal needs and no more. A wide bin's count and uniform-pair
/// expectation are the sums of its fine bins' (both exact), so h = n/E - 1 on wide bins keeps
/// the estimator's exact normalisation in both geometries.

#include <cstddef>
#include <span>
#include <vector>

namespace shaker::analysis {

struct WideBins {
  double dr = 0.0;                  ///< fine bin width (sigma)
  std::vector<std::size_t> first;   ///< first fine bin of each wide bin, then one past the last
  std::size_t size() const { return first.empty() ? 0 : first.size() - 1; }
  double lower(std::size_t j) const { return dr * static_cast<double>(first[j]); }
  double upper(std::size_t j) const { return dr * static_cast<double>(first[j + 1]); }
};

/// Wide bins from r_from to the end of `fine_bins` bins of width dr: the bin starting at r is
/// max(dr, relative_width r) wide, rounded to whole fine bins; a last bin narrower than half
/// its nominal width joins the one before. Preconditions: dr > 0, relative_width > 0.
WideBins make_wide_bins(double dr, std::size_t fine_bins, double r_from, double relative_width);

/// Sums of the fine-bin values in each wide bin.
std::vector<double> sum_into(const WideBins& bins, std::span<const double> fine);

}  // namespace shaker::analysis
