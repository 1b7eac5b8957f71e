#include "core/observe/correlation_grid.hpp"

#include <algorithm>
#include <cmath>

#include "core/scene/steady_estimates.hpp"

namespace shaker::observe {

namespace {

/// n snapshot times evenly spread over a bin of width w around t, inside [0, end].
std::vector<double> bin_samples(double t, double w, int n, double end) {
  if (n <= 1 || w <= 0) return {t};
  const double lo = std::clamp(t - 0.5 * w, 0.0, std::max(0.0, end - w));
  std::vector<double> out;
  for (int j = 0; j < n; ++j) out.push_back(std::min(end, lo + w * (j + 0.5) / n));
  return out;
}

std::vector<double> log_spaced(double t1, double t2, int n) {
  std::vector<double> t;
  for (int i = 0; i < n; ++i) t.push_back(n > 1 ? t1 * std::pow(t2 / t1, double(i) / (n - 1)) : t1);
  return t;
}

double front_speed(const Scene& s) {
  if (s.observers.correlation_front_speed > 0) return s.observers.correlation_front_speed;
  const double v_f = estimate_steady_state(s, s.amplitude_at(0.0)).front_speed();
  // A cooling front starts at the hotter state's speed and slows with the temperature: plan
  // with the mean of the two (A2 -> A1 measured 2.13 +- 0.03 against 2.07 planned; the final
  // state's 1.33 alone would run the grid 60 % too long).
  if (s.amplitude_at(0.0) < s.driving.amplitude)
    return 0.5 * (v_f + estimate_steady_state(s, s.driving.amplitude).front_speed());
  return v_f;
}

double first_time(const Scene& s) {
  const double rc = std::max(estimate_steady_state(s, s.driving.amplitude).collision_rate,
                             estimate_steady_state(s, s.amplitude_at(0.0)).collision_rate);
  return std::min(3.0 / rc, 0.5 * s.protocol.time);
}

}  // namespace

double correlation_r_max(const Scene& scene) {
  return scene.periodic_x() ? 0.5 * std::min(scene.Lx, scene.Ly) : 0.5 * scene.Ly;
}

double front_exit_time(const Scene& s) {
  const double a_i = s.driving.amplitude, a_f = s.amplitude_at(0.0);
  double t = correlation_r_max(s) / front_speed(s);
  if (a_f > a_i) t += estimate_steady_state(s, a_f).relaxation_time(s.restitution.pair);
  return t;
}

CorrelationPlan plan_correlation(const Scene& s) {
  CorrelationPlan p;
  if (!s.measures_correlation()) return p;
  const Observers& o = s.observers;
  const double end = s.protocol.time;
  if (o.correlation_grid == CorrelationGrid::explicit_times) {
    p.times = o.correlation_times;
    for (double t : p.times)
      p.samples.push_back(bin_samples(t, o.correlation_window, o.correlation_samples, end));
  } else {
    p.front_speed = front_speed(s);
    p.t_first = first_time(s);
    p.t_exit = std::clamp(front_exit_time(s), 1.5 * p.t_first, end);
    // t_i = t_first 10^(i/n): the same times for every box size up to its own exit.
    const double n = o.correlation_points_per_decade;
    for (int i = 0;; ++i) {
      const double t = p.t_first * std::pow(10.0, i / n);
      if (t > p.t_exit * (1 + 1e-12)) break;
      p.times.push_back(t);
    }
    if (o.correlation_late_points > 0 && end > p.t_exit * 1.0001) {
      const std::vector<double> late = log_spaced(p.t_exit, end, o.correlation_late_points + 1);
      p.times.insert(p.times.end(), late.begin() + 1, late.end());
    }
    for (double t : p.times)
      p.samples.push_back(bin_samples(t, o.correlation_window_fraction * t, o.correlation_samples, end));
  }
  const int nb = o.correlation_baseline_samples;
  for (int j = 0; j < nb; ++j)
    p.baseline.push_back(-o.correlation_baseline_window * (nb - j - 0.5) / nb);
  return p;
}

}  // namespace shaker::observe
