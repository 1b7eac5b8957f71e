#include "core/engine/collisional_stress.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/engine/engine.hpp"

namespace shaker {

CollisionalStressBins::CollisionalStressBins(int bins, double Lx, bool periodic)
    : lx_(Lx), inv_h_(bins / Lx), periodic_(periodic), xx_(bins, 0.0), yy_(bins, 0.0) {
  if (bins < 1 || !(Lx > 0))
    throw std::invalid_argument("collisional stress bins: need bins >= 1 and Lx > 0 (got " +
                                std::to_string(bins) + ", " + std::to_string(Lx) + ")");
}

void CollisionalStressBins::add_segment(double x_from, double r_x, double w_xx, double w_yy) {
  const long n = static_cast<long>(xx_.size());
  double lo = r_x < 0.0 ? x_from + r_x : x_from;
  if (periodic_) lo -= lx_ * std::floor(lo / lx_);
  const auto index = [&](long k) {
    return static_cast<std::size_t>(periodic_ ? ((k % n) + n) % n : std::clamp(k, 0L, n - 1));
  };
  // Positions in units of the bin width: the segment is [u0, u0 + span].
  const double u0 = lo * inv_h_, span = std::abs(r_x) * inv_h_;
  long k = static_cast<long>(std::floor(u0));
  if (!(span > 0.0)) {  // r_x = 0: the segment is a point (the collision is along y)
    xx_[index(k)] += w_xx;
    yy_[index(k)] += w_yy;
    return;
  }
  // Fraction of the x-extent in each bin crossed; the last bin takes what the others left, so
  // that the fractions add up to 1 (the deposit conserves the virial to rounding).
  const double u1 = u0 + span;
  double left = u0, used = 0.0;
  for (;; ++k) {
    const double edge = static_cast<double>(k + 1);
    const std::size_t b = index(k);
    if (!(edge < u1)) {
      xx_[b] += w_xx * (1.0 - used);
      yy_[b] += w_yy * (1.0 - used);
      return;
    }
    const double f = (edge - left) / span;
    xx_[b] += w_xx * f;
    yy_[b] += w_yy * f;
    used += f;
    left = edge;
  }
}

void CollisionalStressBins::clear() {
  std::fill(xx_.begin(), xx_.end(), 0.0);
  std::fill(yy_.begin(), yy_.end(), 0.0);
}

CollisionalStressBins& CollisionalStressBins::operator+=(const CollisionalStressBins& o) {
  if (o.xx_.size() != xx_.size() || o.lx_ != lx_ || o.periodic_ != periodic_)
    throw std::invalid_argument("collisional stress bins: adding a deposit of another binning");
  for (std::size_t b = 0; b < xx_.size(); ++b) {
    xx_[b] += o.xx_[b];
    yy_[b] += o.yy_[b];
  }
  return *this;
}

void Engine::collect_collisional_stress(CollisionalStressBins* bins) {
  if (bins)
    throw std::logic_error("the " + name() +
                           " engine does not collect the collisional stress profile "
                           "(observers.stress_profile_bins needs the event-driven engine)");
}

}  // namespace shaker
