#include "core/pedmd/strip_partition.hpp"

#include <stdexcept>

namespace shaker::pedmd {

StripPartition::StripPartition(int nx, bool periodic, int halo, int domains)
    : nx_(nx), periodic_(periodic), halo_(halo) {
  if (domains < 1) throw std::invalid_argument("StripPartition: domains must be >= 1");
  first_.resize(domains);
  for (int d = 0; d < domains; ++d) first_[d] = static_cast<int>(static_cast<long>(d) * nx / domains);
}

StripPartition::StripPartition(int nx, bool periodic, int halo, std::vector<int> first)
    : nx_(nx), periodic_(periodic), halo_(halo), first_(std::move(first)) {
  if (first_.empty() || first_[0] != 0) throw std::invalid_argument("StripPartition: first[0] must be 0");
  for (std::size_t d = 1; d < first_.size(); ++d)
    if (first_[d] <= first_[d - 1] || first_[d] >= nx_)
      throw std::invalid_argument("StripPartition: strip starts must increase and stay < nx");
}

bool StripPartition::valid() const {
  if (domains() == 1) return true;
  for (int d = 0; d < domains(); ++d)
    if (width(d) < min_width()) return false;
  return true;
}

int StripPartition::owner_of_column(int c) const {
  int d = domains() - 1;
  while (d > 0 && c < first_[d]) --d;
  return d;
}

std::vector<std::uint8_t> StripPartition::column_roles(int d) const {
  std::vector<std::uint8_t> role(nx_, 0);
  const int a = first(d), b = end(d);
  if (domains() == 1) {
    for (auto& r : role) r = role_owned | role_known;
    return role;
  }
  // Column index c + k, wrapped (periodic) or -1 if it leaves the slit.
  auto wrap = [&](int c) {
    if (c >= 0 && c < nx_) return c;
    if (!periodic_) return -1;
    return (c % nx_ + nx_) % nx_;
  };
  auto add = [&](int c, std::uint8_t flag) {
    const int w = wrap(c);
    if (w >= 0) role[w] |= flag;
  };
  for (int c = a; c < b; ++c) role[c] |= role_owned | role_known;
  if (has_left(d)) {
    for (int k = 1; k <= halo_; ++k) add(a - k, role_known);
    add(a - 1, role_zone_left);
    add(a, role_zone_left);
    for (int k = -halo_; k < halo_; ++k) add(a + k, role_band | role_band_left);
  }
  if (has_right(d)) {
    for (int k = 0; k < halo_; ++k) add(b + k, role_known);
    add(b - 1, role_zone_right);
    add(b, role_zone_right);
    for (int k = -halo_; k < halo_; ++k) add(b + k, role_band | role_band_right);
  }
  return role;
}

}  // namespace shaker::pedmd
