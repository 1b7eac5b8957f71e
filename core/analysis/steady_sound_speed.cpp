#include "core/analysis/steady_sound_speed.hpp"

#include <cmath>

namespace shaker::analysis {

SteadySoundSpeed steady_sound_speed(double n_minus, double p_minus, double p_minus_error,
                                    double n_plus, double p_plus, double p_plus_error,
                                    double mass) {
  SteadySoundSpeed out;
  const double dn = mass * (n_plus - n_minus);
  if (!(dn > 0)) return out;
  out.c2 = (p_plus - p_minus) / dn;
  out.c2_error = std::hypot(p_plus_error, p_minus_error) / dn;
  if (!(out.c2 > 0)) return out;
  out.c = std::sqrt(out.c2);
  out.c_error = out.c2_error / (2.0 * out.c);
  out.ok = true;
  return out;
}

}  // namespace shaker::analysis
