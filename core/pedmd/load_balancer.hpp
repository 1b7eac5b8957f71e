#pragma once
/// \file
/// Where the strip boundaries go: equal events per strip. The profile is the number of owned
/// events per cell column over the last load-check period (sampled 1 in 8, deterministic), so
/// the boundaries follow the clusters that form after a strong-cooling quench.

#include <cstdint>
#include <vector>

namespace shaker::pedmd {

/// Strip starts (first[0] = 0) that split the cumulative profile into `domains` equal parts,
/// each strip at least `min_width` columns wide. `profile` has one entry per column.
std::vector<int> balance_strips(const std::vector<double>& profile, int domains, int min_width);

/// Largest load over the mean minus one: 0 for a perfect balance.
double imbalance(const std::vector<double>& load);

}  // namespace shaker::pedmd
