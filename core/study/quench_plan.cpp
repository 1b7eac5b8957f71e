#include "core/study/quench_plan.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/observe/correlation_grid.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/scene/steady_estimates.hpp"
#include "core/study/plan_text.hpp"

namespace shaker::study {

namespace {

/// Significance of the front's extremum at r ~ L/4 per realization, L = 100, measured on the
/// fronts grid with wide bins (significance at K realizations / sqrt(K); 400 realizations of
/// each quench, `shaker bulk --L 100 --amplitude A_I --quench-to A_F --set
/// observers.correlation_grid=fronts --set protocol.branch_interval=10 --realizations 400`):
/// A1 -> A3 11.6 / 20, A2 -> A3 10.9 / 20 at r_E ~ 22; the medium study (two snapshots per
/// time bin): A1 -> A2 12.7 / sqrt(1583) at r_E = 24.6, A2 -> A1 10.0 / sqrt(1583) at 26,
/// A2 -> A3 7.6 / sqrt(189) at 23; the strong coolings from A3 (400 realizations, the medium
/// plan's scene): A3 -> A1 7.2 / 20 at r_E = 25.3, A3 -> A2 7.0 / 20 at 24.7, a minimum that
/// runs out like A2 -> A1's (48 realizations, the earlier plan for them, found it at 1 and 3
/// of 29 times).
constexpr double significance_per_realization[3][3] = {
    // to:  A1     A2     A3
    {0.0, 0.32, 0.58},   // from A1
    {0.25, 0.0, 0.55},   // from A2
    {0.36, 0.35, 0.0}};  // from A3

/// The temperature's 1/e time after each quench at L = 100 (relaxation_time_from_data of the
/// medium study's relaxation runs, `shaker study bulk-quench --budget medium`): a heating
/// front is watched for both its regimes only if the box holds it for about twice this.
constexpr double temperature_relaxation[3][3] = {
    {0.0, 13.1, 2.34}, {11.8, 0.0, 2.14}, {1.75, 1.23, 0.0}};

constexpr double h_seconds_per_sphere = 0.55e-6;  // one h(r) snapshot (bench_observers)

/// Branch interval per initial amplitude (tau0): about twice the lag at which the correlation
/// between branches of one chain of the baseline h over [5, 15] sigma has fallen below 0.1 at
/// L = 100 (it is 0.45 after 10 tau0 at A1, 0.11 after 5 tau0 at A2, 0.16 after 1.3 tau0 at
/// A3, and still 0.13 +- 0.03 after 10 tau0 at A2 over 1600 branches;
/// `shaker bulk --L 100 --amplitude A --quench-to ... --set protocol.branch_interval=2 ...
/// --realizations 400`, lag correlations of /ensemble/pair_correlation/wide/realization_summary
/// along each chain). The slowest structure of these gases is that of their density field at
/// the box scale, much slower than their collisions (30 tau0 at A1 are 32 collision times).
constexpr double branch_interval_table[3] = {40.0, 20.0, 4.0};
/// Chain equilibration relative to the budget's: the temperature at A1 reaches its steady
/// value within its noise only after ~200 tau0 from the lattice start, A2 within ~50, A3 ~10.
constexpr double equilibration_factor[3] = {1.5, 0.75, 0.25};


}  // namespace

double branch_interval(int from) { return branch_interval_table[from]; }

double chain_equilibration(const FrontBudget& b, int from) {
  return b.chain_equilibrate * equilibration_factor[from];
}

bool is_type_one(int from, int to) { return to > from || (from == 1 && to == 0); }

double front_significance_per_realization(int from, int to, double /*L*/) {
  // Measured the same at r = L/4 in L = 100 and 200 (A2 -> A3: 0.55 and 0.57): a larger box
  // has more pairs at a given r, but the front there is further out and weaker, and the
  // noise of h(r) in a fluid is that of its collective density fluctuations, not of
  // independent pair counts.
  return significance_per_realization[from][to];
}

double estimate_cpu_seconds(const Scene& s) {
  const double n = static_cast<double>(s.N);
  const double a_i = s.driving.amplitude, a_f = s.amplitude_at(0.0);
  const double rate_i = events_per_sphere_time(a_i), rate_f = events_per_sphere_time(a_f);
  const Protocol& p = s.protocol;
  const double K = p.realizations;
  // A heating quench reaches the final rates within the first relaxation time. After a
  // cooling one the rate falls as the collision rate does in Haff's law, rate_i / (1 + t/t0)
  // (T ~ (1 + t/t0)^-2), towards rate_f: its integral is rate_f t + (rate_i - rate_f) t0
  // ln(1 + t/t0), with t0 the initial state's relaxation time.
  double per_sphere = rate_f * p.time;
  if (a_f < a_i) {
    const double t0 = estimate_steady_state(s, a_i).relaxation_time(s.restitution.pair);
    per_sphere += (rate_i - rate_f) * t0 * std::log1p(p.time / t0);
  }
  double events = K * n * per_sphere;
  if (p.branch_interval > 0) {
    const double chains = std::min(p.realizations, p.branch_chains);
    events += chains * n * p.equilibrate * rate_i + K * n * p.branch_interval * rate_i;
  } else {
    events += K * n * p.equilibrate * rate_i;
  }
  const observe::CorrelationPlan c = observe::plan_correlation(s);
  double snapshots = static_cast<double>(c.baseline.size());
  for (const auto& w : c.samples) snapshots += static_cast<double>(w.size());
  return events / events_per_second_per_thread + K * snapshots * h_seconds_per_sphere * n;
}

std::vector<FrontRunPlan> plan_front_runs(const FrontBudget& b, double omega, double restitution) {
  const int pairs[6][2] = {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}};
  std::vector<FrontRunPlan> plans;
  std::vector<double> per_realization, fixed;
  auto scene_of = [&](const FrontRunPlan& p, int K) {
    return parse_scene(
        "", "front plan",
        {"geometry.L=" + scene_number(p.L), "driving.omega=" + scene_number(omega),
         "restitution.pair=" + scene_number(restitution), "driving.amplitude=" + scene_number(amplitudes[p.from]),
         "driving.quench_to=" + scene_number(amplitudes[p.to]),
         "protocol.equilibrate=" + scene_number(chain_equilibration(b, p.from)), "protocol.time=" + scene_number(p.time),
         "protocol.realizations=" + std::to_string(K),
         "protocol.branch_interval=" + scene_number(p.branch_interval),
         "protocol.branch_chains=" + std::to_string(b.chains),
         "observers.correlation_grid=\"fronts\"",
         "observers.correlation_late_points=" + std::to_string(p.late_points)});
  };
  for (const auto& [from, to] : pairs) {
    FrontRunPlan p;
    p.from = from;
    p.to = to;
    p.L = b.L;
    // A heating front should stay in the box until T has relaxed (both regimes): where it
    // would leave before 1.8 x the temperature's 1/e time, a box twice as large (budgets with
    // one box; the paper budget's L = 400 box holds every front).
    if (b.grow_for_heating && to > from) {
      FrontRunPlan q = p;
      q.time = 1.0;
      q.branch_interval = 1.0;
      if (observe::front_exit_time(scene_of(q, 1)) < 1.8 * temperature_relaxation[from][to])
        p.L = 2 * b.L;
    }
    p.time = 1.0;
    p.branch_interval = 1.0;
    const Scene probe = scene_of(p, 1);
    // Branches further apart than the steady state's slowest correlation time at A_I (checked
    // on every run by the lag-1 correlation of the branches' baselines, branch_independence in
    // the output).
    p.branch_interval = branch_interval(from);
    p.time = b.tail * observe::front_exit_time(probe);
    if (!is_type_one(from, to)) {
      p.time = std::max(p.time, b.type_two_watch * temperature_relaxation[from][to]);
      p.late_points = b.type_two_late_points;
    }
    // cost(K) = chains x equilibration + K x (branch interval + production + snapshots)
    // for K >= chains.
    const double c0 = estimate_cpu_seconds(scene_of(p, b.chains)),
                 c1 = estimate_cpu_seconds(scene_of(p, b.chains + 1));
    per_realization.push_back(c1 - c0);
    fixed.push_back(c0 - b.chains * (c1 - c0));
    plans.push_back(p);
  }
  // Realizations needed for z_target at L/4, then scaled together into the budget.
  double need = 0, base = 0;
  for (std::size_t i = 0; i < plans.size(); ++i) {
    FrontRunPlan& p = plans[i];
    base += fixed[i];
    const double z1 = front_significance_per_realization(p.from, p.to, p.L);
    const double z = !is_type_one(p.from, p.to) && b.z_target_type_two > 0 ? b.z_target_type_two
                                                                           : b.z_target;
    p.realizations = static_cast<int>(std::ceil(std::pow(z / z1, 2)));
    p.realizations = std::clamp(p.realizations, b.k_min, b.k_max);
    need += p.realizations * per_realization[i];
  }
  const double scale = need > 0 ? std::min(1.0, std::max(0.0, b.cpu_seconds - base) / need) : 1.0;
  for (std::size_t i = 0; i < plans.size(); ++i) {
    FrontRunPlan& p = plans[i];
    p.realizations = std::max(b.k_min, static_cast<int>(std::floor(scale * p.realizations)));
    p.expected_significance =
        front_significance_per_realization(p.from, p.to, p.L) * std::sqrt(double(p.realizations));
    p.cpu_seconds = fixed[i] + p.realizations * per_realization[i];
  }
  return plans;
}

}  // namespace shaker::study
