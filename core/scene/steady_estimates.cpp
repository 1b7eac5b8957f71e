#include "core/scene/steady_estimates.hpp"

#include <algorithm>
#include <cmath>

#include "core/scene/scene.hpp"

namespace shaker {

namespace {
// The calibration table of the header (rho = 0.5, e = 0.95).
constexpr double table_a_omega[3] = {0.10, 0.25, 2.5};
constexpr double table_v[3] = {0.283, 0.718, 7.62};
constexpr double table_rc[3] = {1.07, 2.34, 24.3};
constexpr double table_s[3] = {0.975, 0.884, 0.874};

/// Log-log interpolation inside the table, proportional (exponent `tail`) beyond it.
double interpolate(const double (&y)[3], double a_omega, double tail) {
  const double x = std::log(a_omega);
  if (a_omega <= table_a_omega[0]) return y[0] * std::pow(a_omega / table_a_omega[0], tail);
  if (a_omega >= table_a_omega[2]) return y[2] * std::pow(a_omega / table_a_omega[2], tail);
  const int i = a_omega <= table_a_omega[1] ? 0 : 1;
  const double x0 = std::log(table_a_omega[i]), x1 = std::log(table_a_omega[i + 1]);
  const double f = (x - x0) / (x1 - x0);
  return std::exp(std::log(y[i]) + f * (std::log(y[i + 1]) - std::log(y[i])));
}
}  // namespace

SteadyEstimate estimate_steady_state(const Scene& scene, double amplitude) {
  // Plates at rest (A = 0) keep no temperature: plan with the smallest calibrated driving.
  const double a_omega = std::max(amplitude * scene.driving.omega, 1e-3);
  SteadyEstimate e;
  e.v_thermal = interpolate(table_v, a_omega, 1.0);
  e.collision_rate = interpolate(table_rc, a_omega, 1.0) * scene.density() / 0.5;
  e.contact_distance = interpolate(table_s, a_omega, 0.0);
  return e;
}

}  // namespace shaker
