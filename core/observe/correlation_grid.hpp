#pragma once
/// \file
/// When h(r, t) is sampled (observers.correlation_*): the correlation times, the snapshots
/// pooled into each, and the baseline snapshots of the steady state before the quench.
///
/// Explicit grid: the listed times, each pooling correlation_samples snapshots evenly spread
/// over [t - w/2, t + w/2] (w = correlation_window; the bin is shifted to stay in [0, T]).
///
/// Fronts grid: a correlation front after a quench moves at a speed of order
/// v_F = v_T + s r_c of the final state (thermal motion plus the distance s over which a
/// collision hands momentum on, times the collision rate r_c; core/scene/steady_estimates.hpp,
/// or observers.correlation_front_speed); after a cooling quench the mean of the initial and
/// final states' v_F, since the front starts fast and slows with the temperature. The grid is log-spaced from three collision times
/// after the quench, t_first = 3 / max(r_c(A_I), r_c(A_F)), to the time the front leaves the
/// measured range, t_exit = r_max / v_F (+ the temperature's relaxation time 2/((1 - e^2) r_c)
/// at A_F for a heating quench, during which the front is still slower than v_F), at
/// t_i = t_first 10^(i / correlation_points_per_decade) (the same times in boxes of every
/// size, up to each box's own exit, so that a small and a large box combine time by time),
/// plus correlation_late_points log-spaced times from t_exit to protocol.time for protocols
/// without fronts. Each time t pools correlation_samples snapshots
/// over [t - f t/2, t + f t/2], f = correlation_window_fraction <= 0.1, so the front moves by
/// at most a tenth of its distance within a bin. The runner stops the engine at exactly these
/// times.
///
/// Baseline: correlation_baseline_samples snapshots evenly spread over
/// [-correlation_baseline_window, 0): the steady state at A_I that h(r, t) is compared with.

#include <vector>

#include "core/scene/scene.hpp"

namespace shaker::observe {

struct CorrelationPlan {
  std::vector<double> times;                 ///< nominal correlation times (tau0, ascending)
  std::vector<std::vector<double>> samples;  ///< snapshot times pooled into each (ascending)
  std::vector<double> baseline;              ///< pre-quench snapshot times (< 0, ascending)
  double front_speed = 0.0;                  ///< fronts grid: the speed planned with
  double t_first = 0.0, t_exit = 0.0;        ///< fronts grid: its first time and the exit time
};

/// Largest r of h(r): half the shorter periodic side (bulk min(Lx, Ly)/2, slit Ly/2).
double correlation_r_max(const Scene& scene);

/// The plan of `scene` (empty when h(r, t) is not measured).
CorrelationPlan plan_correlation(const Scene& scene);

/// Front exit time t_exit of the fronts grid for `scene` (tau0; see the file comment).
double front_exit_time(const Scene& scene);

}  // namespace shaker::observe
