#pragma once
/// \file
/// The rate gamma at which the granular temperature relaxes to the driving at k = 0, from small
/// amplitude steps: realizations quenched from a steady state at A to A(1 + a) ("up") and to
/// A(1 - a) ("down"). Linearising the energy balance (d/2) dT/dt = Q(T, A) about the steady
/// state Q(T_s, A) = 0 gives dT/dt = -gamma (T - T_s(A_F)), gamma = -(2/d) dQ/dT: T relaxes
/// exponentially at the rate that enters the sound dispersion (sound_dispersion.hpp).
///
/// The fit uses the half difference D(t) = (T_up(t) - T_down(t)) / 2 of up and down steps that
/// start from the same states (same seed and streams): its rate is gamma(A) up to O(a^2) (the
/// O(a) change of gamma between A(1 - a) and A(1 + a) cancels), a drift of the state before the
/// step common to both cancels, and so does the initial temperature fluctuation, which would
/// otherwise relax at the same rate and be fitted as signal. The exponential law
/// D = D_inf + (D_0 - D_inf) exp(-gamma t) is fitted (fits.hpp, D_0 free: T responds to the
/// plates through T_z with a short delay) to the ensemble mean of D with its per-bin errors.
/// Those errors treat the bins as independent, but the noise of one realization is correlated
/// over 1/gamma, so the error of gamma is a delete-a-group jackknife over the realization
/// pairs (the fit repeated without each group).
///
/// The response is not exactly one exponential: T_xy follows the plates through T_z, so D(t)
/// starts with a short onset (chi2/dof 1.7-7 over the whole window with 128 pairs). The same
/// law fitted only after t_0 + 0.25/gamma describes the rest to within the errors and gives
/// the late (slowest) rate `rate_late`, 15-30 % higher; the difference is a systematic of any
/// one-rate description (sound_analysis.hpp propagates it into c_0).

#include <cstddef>
#include <span>
#include <vector>

#include "core/analysis/fits.hpp"

namespace shaker::analysis {

struct StepRelaxationFit {
  bool ok = false;  ///< fit and every jackknife fit converged, 0 < 1/gamma < 10 x the window
  double rate = 0.0, rate_error = 0.0;  ///< gamma (1/tau0) and its jackknife error
  double rate_error_fit = 0.0;  ///< error from the fit covariance (bins taken as independent)
  double jump = 0.0, jump_error = 0.0;  ///< D_inf: half the difference of the final T
  double chi2_per_dof = 0.0;
  double rate_late = 0.0;  ///< the fit after t_0 + 0.25/gamma (0 if it failed)
  double chi2_per_dof_late = 0.0;
  std::size_t realizations = 0, groups = 0;
  RelaxationFit fit;                           ///< of the ensemble-mean D(t)
  std::vector<double> t, signal, signal_error;  ///< mean D(t) and its standard error
};

/// `up[r]` and `down[r]` are T(t) of realization pair r on the bins `t` (tau0); `down` may be
/// empty (then D = T_up, a single step). At most `max_groups` jackknife groups (delete-one
/// when there are fewer realizations). Throws std::invalid_argument on mismatched sizes.
StepRelaxationFit fit_step_relaxation(std::span<const double> t,
                                      const std::vector<std::vector<double>>& up,
                                      const std::vector<std::vector<double>>& down,
                                      std::size_t max_groups = 32);

}  // namespace shaker::analysis
