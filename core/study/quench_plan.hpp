#pragma once
/// \file
/// The plan of the bulk-quench study: for every quench A_I -> A_F of the reference amplitudes,
///  - a **fronts** run: many realizations branched from a few long equilibrated chains, each
///    observed only while a correlation front crosses the box (the fronts grid of h(r, t), up
///    to the front's exit time and a little beyond), with the baseline h_I before the quench;
///  - a **relaxation** run: a few realizations observed for several relaxation times of the
///    temperature (T(t), P_int(t), snapshots), where the fits of the relaxation laws need the
///    long tail and the fronts are long gone.
/// The realizations of the fronts runs are spent where the signal is weakest: realization
/// counts follow the expected significance of the front's extremum at r = L/4 per realization
/// (measured, the table in quench_plan.cpp), aiming at z_target, within the budget's CPU time.

#include <string>
#include <vector>

#include "core/study/studies.hpp"

namespace shaker::study {

/// Type I protocols: the heating quenches and the moderate cooling A2 -> A1; type II: the strong
/// coolings from A3, whose front leaves within a few tau0 and whose cooled layer then clusters
/// (their runs watch on to late times).
bool is_type_one(int from, int to);

/// Expected significance of the front's extremum at r = L/4 for ONE realization of the
/// quench from -> to (amplitude indices) in a box of side L: the measured table, the same at
/// L = 100 and 200.
double front_significance_per_realization(int from, int to, double L);

struct FrontBudget {
  double L = 100.0;              ///< box side (sigma)
  double chain_equilibrate = 200.0;  ///< equilibration of each chain (tau0), x 1.5 / 0.75 / 0.25 at A1 / A2 / A3
  int chains = 16;
  double cpu_seconds = 0.0;      ///< simulation budget of the fronts runs (thread-seconds)
  double z_target = 8.0;         ///< aimed significance at r = L/4
  double z_target_type_two = 0;  ///< the same for the strong coolings from A3 (0: z_target)
  int k_min = 8, k_max = 4000;   ///< realizations per fronts run
  double tail = 1.1;             ///< production = tail x the front's exit time
  /// A type II run watches the cooled layer for this many 1/e times of its temperature: its
  /// change of h (clustering at the box scale) grows long after a front would have left.
  double type_two_watch = 15.0;
  int type_two_late_points = 16;  ///< log-spaced h(r, t) times beyond the front's exit time
  /// Twice the box for a heating quench whose front would leave before T has relaxed.
  bool grow_for_heating = true;
};

struct FrontRunPlan {
  int from = 0, to = 0;  ///< amplitude indices
  double L = 0.0;
  int realizations = 0;
  double time = 0.0;             ///< production (tau0)
  double branch_interval = 0.0;  ///< tau0 between branch points of a chain
  int late_points = 0;           ///< h(r, t) times after the front's exit (type II)
  double expected_significance = 0.0;  ///< at r = L/4 with these realizations
  double cpu_seconds = 0.0;      ///< estimated thread-seconds
};

/// Tau0 between the branch points of a chain at the reference amplitude `from` (measured:
/// consecutive branches' baselines correlated below 0.1).
double branch_interval(int from);
/// Equilibration of a chain at the reference amplitude `from` under budget `b`.
double chain_equilibration(const FrontBudget& b, int from);

/// Fronts runs for every quench pair in a box of side b.L (see the file comment).
std::vector<FrontRunPlan> plan_front_runs(const FrontBudget& b, double omega, double restitution);

/// Estimated thread-seconds of `scene` (all realizations, chains or independent
/// equilibrations, production, and the h(r) snapshots).
double estimate_cpu_seconds(const Scene& scene);

}  // namespace shaker::study
