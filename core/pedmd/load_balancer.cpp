#include "core/pedmd/load_balancer.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace shaker::pedmd {

std::vector<int> balance_strips(const std::vector<double>& profile, int domains, int min_width) {
  const int nx = static_cast<int>(profile.size());
  if (domains < 1 || static_cast<long>(domains) * min_width > nx)
    throw std::invalid_argument("balance_strips: too many strips for the columns");
  // A small floor per column keeps empty regions from collapsing strips to nothing.
  std::vector<double> w(profile);
  const double total0 = std::accumulate(w.begin(), w.end(), 0.0);
  const double floor = total0 > 0 ? 1e-3 * total0 / nx : 1.0;
  for (auto& x : w) x += floor;
  std::vector<double> cum(nx + 1, 0.0);
  for (int c = 0; c < nx; ++c) cum[c + 1] = cum[c] + w[c];
  const double total = cum[nx];
  std::vector<int> first(domains, 0);
  for (int d = 1; d < domains; ++d) {
    const double target = total * d / domains;
    // First column start c with cum[c] >= target, then the nearer of c-1 and c.
    int c = static_cast<int>(std::lower_bound(cum.begin(), cum.end(), target) - cum.begin());
    if (c > 0 && target - cum[c - 1] < cum[c] - target) --c;
    first[d] = c;
  }
  // Enforce the minimum width: forward pass, then backward from the end.
  for (int d = 1; d < domains; ++d) first[d] = std::max(first[d], first[d - 1] + min_width);
  int limit = nx - min_width;
  for (int d = domains - 1; d >= 1; --d) {
    first[d] = std::min(first[d], limit);
    limit = first[d] - min_width;
  }
  return first;
}

double imbalance(const std::vector<double>& load) {
  if (load.empty()) return 0.0;
  const double mean = std::accumulate(load.begin(), load.end(), 0.0) / load.size();
  if (mean <= 0) return 0.0;
  return *std::max_element(load.begin(), load.end()) / mean - 1.0;
}

}  // namespace shaker::pedmd
