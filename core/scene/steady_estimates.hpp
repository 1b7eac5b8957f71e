#pragma once
/// \file
/// A-priori estimates of a steady state's scales from the driving alone, for planning (time
/// grids, sampling, budgets) before anything has run. Calibrated on measured steady states at
/// the reference density rho = 0.5 and restitution e = 0.95 (L = 100, 50 tau0 after 100 tau0
/// of equilibration, `shaker bulk --L 100 --amplitude A --json`):
///
///   A (sigma)   A omega   v_T = sqrt(T/m)   r_c (per sphere per tau0)   s (sigma)
///   0.002       0.10      0.283             1.07                        0.975
///   0.005       0.25      0.718             2.34                        0.884
///   0.05        2.5       7.62              24.3                        0.874
///
/// Between the calibrated amplitudes the logarithms are interpolated linearly in log(A omega);
/// beyond them v_T and r_c scale as A omega (the driving sets the only velocity scale) and s
/// is held. The collision rate is scaled by rho / 0.5 for other densities. These are planning
/// numbers (a factor of ~1.5 off for other e or rho), never measurements: scenes far from the
/// reference should set the speeds they plan with explicitly.

namespace shaker {

struct Scene;

struct SteadyEstimate {
  double v_thermal = 0.0;       ///< sqrt(T/m), T the equipartition temperature in the plane
  double collision_rate = 0.0;  ///< r_c: pair collisions per sphere per tau0
  double contact_distance = 0.0;  ///< s: mean projected distance of colliding spheres (sigma)
  /// Speed scale of a correlation front, v_T + s r_c: thermal motion plus the distance over
  /// which a collision passes momentum on, times the collision rate (sigma / tau0).
  double front_speed() const { return v_thermal + contact_distance * collision_rate; }
  /// Time for the temperature to relax to the driving, 2 / ((1 - e^2) r_c): a collision takes
  /// the fraction (1 - e^2)/2 of the relative normal energy; the factor 2 was measured on the
  /// quenches between the reference amplitudes (1/e times 2-2.5x the single-collision rate).
  double relaxation_time(double restitution) const {
    return 2.0 / ((1.0 - restitution * restitution) * collision_rate);
  }
};

/// Estimate of the steady state of `scene`'s geometry, density and frequency at amplitude A.
SteadyEstimate estimate_steady_state(const Scene& scene, double amplitude);

}  // namespace shaker
