#include "core/analysis/radial_bins.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace shaker::analysis {

WideBins make_wide_bins(double dr, std::size_t fine_bins, double r_from, double relative_width) {
  if (!(dr > 0) || !(relative_width > 0))
    throw std::invalid_argument("wide bins: dr and relative width must be > 0");
  WideBins w;
  w.dr = dr;
  std::size_t b = static_cast<std::size_t>(std::max(0.0, std::ceil(r_from / dr - 1e-9)));
  if (b >= fine_bins) return w;
  auto width = [&](std::size_t lo) {
    return std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(relative_width * lo)));
  };
  w.first.push_back(b);
  while (b < fine_bins) {
    const std::size_t nominal = width(b);
    std::size_t next = std::min(fine_bins, b + nominal);
    if (next == fine_bins && w.first.size() > 1 && 2 * (next - b) < nominal) {
      w.first.back() = fine_bins;  // too narrow a last bin: part of the one before
      return w;
    }
    w.first.push_back(next);
    b = next;
  }
  return w;
}

std::vector<double> sum_into(const WideBins& bins, std::span<const double> fine) {
  std::vector<double> out(bins.size(), 0.0);
  for (std::size_t j = 0; j < bins.size(); ++j)
    for (std::size_t b = bins.first[j]; b < bins.first[j + 1] && b < fine.size(); ++b)
      out[j] += fine[b];
  return out;
}

}  // namespace shaker::analysis
