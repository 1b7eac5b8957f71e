#include "core/study/studies.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <stdexcept>

#include "core/run/checkpoint.hpp"
#include "core/run/ensemble_tasks.hpp"
#include "core/run/protocol.hpp"
#include "core/run/ranks.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/study/analyze.hpp"
#include "core/study/immersed_studies.hpp"
#include "core/study/plan_text.hpp"
#include "core/study/quench_plan.hpp"
#include "core/scene/steady_estimates.hpp"

namespace shaker::study {

namespace fs = std::filesystem;

StudyKind parse_study_kind(const std::string& s) {
  if (s == "bulk-steady") return StudyKind::bulk_steady;
  if (s == "bulk-quench") return StudyKind::bulk_quench;
  if (s == "slit-steady") return StudyKind::slit_steady;
  if (s == "slit-quench") return StudyKind::slit_quench;
  if (s == "immersed-steady") return StudyKind::immersed_steady;
  if (s == "immersed-quench") return StudyKind::immersed_quench;
  if (s == "inclusions") return StudyKind::inclusions;
  throw std::invalid_argument("unknown study '" + s +
                              "': allowed bulk-steady, bulk-quench, slit-steady, slit-quench, "
                              "immersed-steady, immersed-quench, inclusions");
}

Budget parse_budget(const std::string& s) {
  if (s == "tiny") return Budget::tiny;
  if (s == "small") return Budget::small;
  if (s == "medium") return Budget::medium;
  if (s == "paper") return Budget::paper;
  throw std::invalid_argument("unknown budget '" + s + "': allowed tiny, small, medium, paper");
}

const char* to_string(StudyKind k) {
  switch (k) {
    case StudyKind::bulk_steady:
      return "bulk-steady";
    case StudyKind::bulk_quench:
      return "bulk-quench";
    case StudyKind::slit_steady:
      return "slit-steady";
    case StudyKind::slit_quench:
      return "slit-quench";
    case StudyKind::immersed_steady:
      return "immersed-steady";
    case StudyKind::immersed_quench:
      return "immersed-quench";
    case StudyKind::inclusions:
      return "inclusions";
  }
  return "?";
}

const char* to_string(Budget b) {
  switch (b) {
    case Budget::tiny:
      return "tiny";
    case Budget::small:
      return "small";
    case Budget::medium:
      return "medium";
    case Budget::paper:
      return "paper";
  }
  return "?";
}

double events_per_sphere_time(double a) {
  // Measured at rho = 0.5, L = 40, every event kind (pair, plate, wall, cell crossing) per
  // sphere per tau0: 2.2 at A1, 3.4 at A2, 34.7 at A3; linear in between (the rate follows
  // the temperature, roughly (A omega)^2 at strong driving).
  const double a1 = amplitudes[0], a2 = amplitudes[1], a3 = amplitudes[2];
  if (a <= a1) return 2.2;
  if (a <= a2) return 2.2 + (a - a1) / (a2 - a1) * 1.2;
  if (a <= a3) return 3.4 + (a - a2) / (a3 - a2) * 31.3;
  return 34.7 * (a / a3) * (a / a3);
}

namespace {

struct Params {
  double L, equilibrate, steady_time, quench_time, slit_time, slit_quench_time, ly;
  int k_steady, k_quench, k_slit, k_slit_quench, corr_times;
  double corr_window;
  int corr_samples;
  std::vector<double> lx;
  std::vector<std::pair<int, int>> slit_protocols;  // indices into amplitudes
};

Params params(Budget b) {
  const std::vector<std::pair<int, int>> strong = {{0, 2}, {2, 0}};
  const std::vector<std::pair<int, int>> every = {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}};
  switch (b) {
    case Budget::tiny:
      return {20, 8, 16, 8, 16, 8, 20, 2, 2, 1, 2, 5, 0.5, 2, {5, 10, 20}, strong};
    case Budget::small:
      return {40, 40, 300, 30, 100, 40, 40, 2, 32, 4, 8, 8, 2.0, 2, {5, 10, 20, 40}, strong};
    case Budget::medium:
      return {100,  100, 200, 100, 200, 100, 100, 4, 16, 2, 8, 12, 2.0, 5, {5, 10, 20, 50, 100},
              every};
    case Budget::paper:
      return {
          400,  200, 200, 100, 200, 100, 400, 4, 10, 2, 10, 16, 2.0, 5, {5, 10, 20, 50, 100, 200},
          every};
  }
  throw std::logic_error("budget");
}

/// The boxes and budgets of the fronts runs (quench_plan.hpp): thread-seconds of simulation,
/// the significance aimed at, realization bounds. The paper budget combines L = 100 for
/// r < 50 with L = 400 beyond, as the reference study did.
std::vector<FrontBudget> front_budgets(Budget b) {
  switch (b) {
    case Budget::tiny:
      return {{.L = 20, .chain_equilibrate = 8, .chains = 2, .cpu_seconds = 3, .z_target = 8,
               .k_min = 2, .k_max = 8}};
    case Budget::small:
      return {{.L = 40, .chain_equilibrate = 50, .chains = 8, .cpu_seconds = 150, .z_target = 8,
               .k_min = 16, .k_max = 2000}};
    case Budget::medium:
      // The strong coolings' fronts at z = 7 (found at 13 of 45 times with 400 realizations at
      // z ~ 7): the whole study stays within half an hour here.
      return {{.L = 100, .chain_equilibrate = 200, .chains = 16, .cpu_seconds = 4700,
               .z_target = 10, .z_target_type_two = 7, .k_min = 32, .k_max = 4000}};
    case Budget::paper:
      return {{.L = 100, .chain_equilibrate = 200, .chains = 16, .cpu_seconds = 4000,
               .z_target = 10, .k_min = 64, .k_max = 8000,
               .grow_for_heating = false},
              {.L = 400, .chain_equilibrate = 200, .chains = 16, .cpu_seconds = 90000,
               .z_target = 10, .k_min = 16, .k_max = 2000,
               .grow_for_heating = false}};
      // (both boxes at their own size: L = 400 holds the long regime of every heating front)
  }
  throw std::logic_error("budget");
}


std::string array(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + scene_number(v[i]);
  return s + "]";
}

std::vector<double> log_times(double t1, double t2, int n) {
  std::vector<double> t;
  for (int i = 0; i < n; ++i)
    t.push_back(t1 * std::pow(t2 / t1, n > 1 ? double(i) / (n - 1) : 0.0));
  return t;
}

std::vector<double> even_times(double t_end, int n) {
  std::vector<double> t;
  for (int i = 0; i < n; ++i) t.push_back(t_end * (i + 1) / n);
  return t;
}

// ---------------------------------------------------------------- bulk-steady: sound
// The runs the sound analysis adds at each amplitude of the bulk-steady study
// (core/study/sound_analysis.hpp, docs/analysis.md "Sound"), kept apart from the Params table:
// paired amplitude steps A -> A(1 +- 5 %) for the temperature relaxation rate gamma, and
// steady runs at densities rho (1 +- 10 %) for dP/drho. Both are k = 0 properties, so the
// medium and paper budgets run them in an L = 100 box (N = 5000): the O(1/N) finite-size
// effects on gamma and P are far below their errors, and larger boxes would cost hours.
struct SoundParams {
  double k_max;        // S(k, omega) shells up to |k| = k_max (1/sigma) in the main runs
  double box;          // L of the step and density runs (0: the main runs' L)
  int step_k;          // realization pairs of the amplitude steps
  double step_relax;   // step production time in relaxation times 1/gamma
  int density_k;       // realizations of each density run
  double density_time; // production time of the density runs (tau0)
};

SoundParams sound_params(Budget b) {
  switch (b) {
    case Budget::tiny:
      return {0.75, 0, 4, 4, 1, 16};
    case Budget::small:
      return {0.75, 0, 32, 6, 2, 100};
    case Budget::medium:
      return {0.5, 100, 8, 6, 2, 100};
    case Budget::paper:
      // k <= 0.15 at L = 400: 40 shells, ~140 modes, about 13 % of the engine (the cost of a
      // sample grows with modes x N, the engine's with N); the crossover is at k ~ 0.05-0.1.
      return {0.15, 100, 8, 6, 2, 100};
  }
  throw std::logic_error("budget");
}

/// 1/gamma at A1, A2, A3 (rho = 0.5): measured from +-5 % steps at L = 40 with 128 pairs
/// (gamma = 0.0386, 0.122, 1.41 per tau0; docs/analysis.md "Sound"). Sets the steps' duration
/// and sampling.
constexpr double relaxation_times[3] = {26.0, 8.2, 0.71};
constexpr double amplitude_step = 0.05;  // relative step a of A -> A(1 +- a)
constexpr double density_step = 0.10;    // relative density step of rho (1 +- d)

/// The number of |k| shells of an L x L box with |k| <= k_max (at least 3, at most 400): the
/// distinct n_x^2 + n_y^2 <= (k_max L / 2 pi)^2, as observe::smallest_shells orders them.
int shells_up_to(double L, double k_max) {
  const double r = k_max * L / (2 * std::acos(-1.0));
  const long r2 = static_cast<long>(std::floor(r * r * (1 + 1e-9)));
  std::vector<bool> seen(static_cast<std::size_t>(r2) + 1, false);
  for (long nx = 0; nx * nx <= r2; ++nx)
    for (long ny = 0; nx * nx + ny * ny <= r2; ++ny) seen[std::size_t(nx * nx + ny * ny)] = true;
  const long n = std::count(seen.begin() + 1, seen.end(), true);
  return static_cast<int>(std::clamp<long>(n, 3, 400));
}

}  // namespace

double StudyPlan::estimated_utilisation() const {
  const double slots = static_cast<double>(std::max(1, ranks)) * std::max(1, threads);
  return estimated_seconds > 0 ? estimated_cpu_seconds / (slots * estimated_seconds) : 1.0;
}

StudyPlan plan_study(StudyKind kind, Budget budget, const std::string& out_dir, int threads,
                     int ranks, const std::vector<double>& box_sizes) {
  StudyPlan plan;
  plan.ranks = std::max(1, ranks);
  plan.kind = kind;
  plan.budget = budget;
  plan.out_dir = out_dir;
  plan.threads = std::max(1, threads);
  const Params p = params(budget);
  if (!box_sizes.empty()) {
    if (kind != StudyKind::bulk_steady && kind != StudyKind::bulk_quench)
      throw SceneError(std::string("--boxes is for bulk-steady and bulk-quench (the bulk box "
                                   "sides L); ") + to_string(kind) + " sizes its own boxes");
    for (double L : box_sizes)
      if (!(L >= 20 && L <= 40000))
        throw SceneError("--boxes: L = " + scene_number(L) + " is out of range: allowed [20, 40000] sigma");
  }
  // The bulk boxes: the budget's, or the list asked for (runs named _L<side> when several).
  const std::vector<double> sides = box_sizes.empty() ? std::vector<double>{p.L} : box_sizes;
  auto side_tag = [&](double L) { return sides.size() > 1 ? "_L" + scene_number(L) : std::string(); };
  int seed = 1;
  auto add = [&](const std::string& name, const std::string& role, std::vector<std::string> sets) {
    sets.push_back("run.name=\"" + name + "\"");
    sets.push_back("run.output=\"" + (fs::path(out_dir) / "runs" / (name + ".h5")).string() + "\"");
    sets.push_back("run.seed=" + std::to_string(seed++));
    sets.push_back("run.threads=" + std::to_string(plan.threads));
    plan.runs.push_back({name, role, parse_scene("", "study " + name, sets)});
    // One realization of a small system gains nothing from engine threads (measured 10x
    // slower on 2 threads at N = 200): those run serially.
    Scene& sc = plan.runs.back().scene;
    if (sc.protocol.realizations == 1 && sc.N < 20000) sc.threads = 1;
  };
  // Steady bulk run at amplitude index a with every observer (the references of the quench
  // and slit studies use the same, so they are full steady-state measurements too).
  // Sampling intervals scale with the decorrelation time sigma / v_T of each amplitude
  // (v_T = 0.29, 0.72, 7.6 at A1, A2, A3), which also scales the engine time per tau0, so the
  // observers cost about the same fraction of the engine time at every amplitude (see
  // benchmarks/bench_observers.cpp): S(k) every 10 sigma / v_T, rho_k(t) every sigma / v_T
  // (Nyquist pi v_T / sigma, about 4 times the sound frequency c_s k of the third shell).
  const double tau_d[3] = {2.5, 1.4, 0.15};
  // MSD frames every 0.5 tau0, but every 1.0 tau0 = 0.4 sigma / v_T at A1: D (fitted over lags
  // T/8 .. T/2) and its error are the same with frames every 0.5 or 1.0 at all three
  // amplitudes (measured, small budget, K = 4: A1 D = 0.13029 +- 0.00205 and 0.13034 +-
  // 0.00205), since time origins 0.2 sigma / v_T apart add no independent information, and
  // the ballistic regime t < sigma / v_T keeps 2 frames. At A1 the engine costs least per tau0,
  // and the denser frames were the largest observer cost (docs/analysis.md section 6).
  const double msd_dt[3] = {1.0, 0.5, 0.5};
  auto bulk_steady = [&](int a, const std::string& name, const std::string& role, double time,
                         int k, double L) {
    const double amp = amplitudes[a];
    const double dsf_dt = std::min(time / 16, tau_d[a]), sk_dt = std::min(time / 8, 10 * tau_d[a]);
    add(name, role,
        {"geometry.kind=bulk", "geometry.L=" + scene_number(L), "driving.amplitude=" + scene_number(amp),
         "protocol.equilibrate=" + scene_number(p.equilibrate), "protocol.time=" + scene_number(time),
         "protocol.sample_interval=0.5", "protocol.realizations=" + std::to_string(k),
         "protocol.snapshots=" + array({time}), "observers.density_profile_bins=40",
         "observers.correlation_times=" + array(even_times(time, p.corr_times)),
         "observers.structure_factor=true", "observers.structure_factor_interval=" + scene_number(sk_dt),
         "observers.dynamic_structure_factor=true", "observers.dynamic_interval=" + scene_number(dsf_dt),
         "observers.msd=true", "observers.msd_interval=" + scene_number(std::min(msd_dt[a], time / 16)),
         "observers.voronoi=true"});
  };
  switch (kind) {
    case StudyKind::bulk_steady: {
      // Sound (sound_params above): c(k) over |k| <= k_max in the main runs; at each
      // amplitude the paired steps (role "amplitude_step", one seed for both: common initial
      // states) and the density neighbours (role "density_step").
      const SoundParams q = sound_params(budget);
      const double box = q.box > 0 ? q.box : p.L;
      for (double L : sides)
        for (int a = 0; a < 3; ++a) {
          bulk_steady(a, "bulk_" + amplitude_label(a) + side_tag(L), "main", p.steady_time, p.k_steady, L);
          plan.runs.back().scene.observers.dynamic_shells = shells_up_to(L, q.k_max);
        }
      for (int a = 0; a < 3; ++a) {
        const double amp = amplitudes[a], relax = relaxation_times[a];
        const double t_step = q.step_relax * relax;
        const double eq = std::min(p.equilibrate, 15 * relax);
        for (const int sign : {+1, -1}) {
          add("step_" + amplitude_label(a) + (sign > 0 ? "_up" : "_down"), "amplitude_step",
              {"geometry.kind=bulk", "geometry.L=" + scene_number(box), "driving.amplitude=" + scene_number(amp),
               "driving.quench_to=" + scene_number(amp * (1 + sign * amplitude_step)),
               "protocol.equilibrate=" + scene_number(eq), "protocol.time=" + scene_number(t_step),
               "protocol.sample_interval=" + scene_number(t_step / 120),
               "protocol.realizations=" + std::to_string(q.step_k)});
        }
        plan.runs.back().scene.seed = plan.runs[plan.runs.size() - 2].scene.seed;
        for (const int sign : {-1, +1}) {
          add("density_" + amplitude_label(a) + (sign > 0 ? "_dense" : "_dilute"), "density_step",
              {"geometry.kind=bulk", "geometry.L=" + scene_number(box), "driving.amplitude=" + scene_number(amp),
               "particles.density=" + scene_number(0.5 * (1 + sign * density_step)),
               "protocol.equilibrate=" + scene_number(p.equilibrate),
               "protocol.time=" + scene_number(q.density_time), "protocol.sample_interval=0.5",
               "protocol.realizations=" + std::to_string(q.density_k)});
        }
      }
      break;
    }
    case StudyKind::bulk_quench: {
      // Fronts runs (realizations by expected significance, quench_plan.hpp) and relaxation
      // runs per quench; the paper budget's fronts combine L = 100 (r < 50) and L = 400.
      std::vector<FrontBudget> boxes = front_budgets(budget);
      if (!box_sizes.empty()) {
        // The budget's first box, moved to each side asked for: its CPU budget scaled with the
        // number of spheres, the realizations (set by significance per realization, which
        // does not depend on the box) as planned there.
        const FrontBudget base = boxes.front();
        boxes.clear();
        for (double L : box_sizes) {
          FrontBudget fb = base;
          fb.L = L;
          fb.cpu_seconds = base.cpu_seconds * (L / base.L) * (L / base.L);
          fb.grow_for_heating = box_sizes.size() == 1 && base.grow_for_heating;
          boxes.push_back(fb);
        }
      }
      for (const FrontBudget& fb : boxes)
        for (const FrontRunPlan& f : plan_front_runs(fb, 50.0, 0.95)) {
          const std::string name = "fronts_" + amplitude_label(f.from) + "_" + amplitude_label(f.to) +
                                   (boxes.size() > 1 ? "_L" + scene_number(f.L) : "");
          add(name, "main",
              {"geometry.kind=bulk", "geometry.L=" + scene_number(f.L),
               "driving.amplitude=" + scene_number(amplitudes[f.from]),
               "driving.quench_to=" + scene_number(amplitudes[f.to]),
               "protocol.equilibrate=" + scene_number(chain_equilibration(fb, f.from)),
               "protocol.time=" + scene_number(f.time),
               "protocol.sample_interval=" + scene_number(f.time / 40),
               "protocol.realizations=" + std::to_string(f.realizations),
               "protocol.branch_interval=" + scene_number(f.branch_interval),
               "protocol.branch_chains=" + std::to_string(fb.chains),
               "observers.correlation_grid=\"fronts\"",
               "observers.correlation_late_points=" + std::to_string(f.late_points),
               // Two snapshots per time bin: the second, up to 0.05 t later, is partly
               // decorrelated and costs far less than a realization.
               "observers.correlation_samples=" + std::to_string(budget == Budget::tiny ? 1 : 2)});
          plan.runs.back().purpose = "fronts";
          plan.runs.back().expected_significance = f.expected_significance;
        }
      for (const auto& [i, f] : std::vector<std::pair<int, int>>{
               {0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}}) {
        // Eight relaxation times of the temperature at A_F (estimated), branched from four
        // chains: the fits of the relaxation laws need the tail.
        const Scene probe = parse_scene("", "probe", {"geometry.L=" + scene_number(p.L)});
        const double t = std::clamp(
            8.0 * estimate_steady_state(probe, amplitudes[f]).relaxation_time(0.95), 8.0,
            p.quench_time);
        add("relax_" + amplitude_label(i) + "_" + amplitude_label(f), "main",
            {"geometry.kind=bulk", "geometry.L=" + scene_number(p.L),
             "driving.amplitude=" + scene_number(amplitudes[i]), "driving.quench_to=" + scene_number(amplitudes[f]),
             "protocol.equilibrate=" + scene_number(chain_equilibration(front_budgets(budget).front(), i)),
             "protocol.time=" + scene_number(t), "protocol.sample_interval=" + scene_number(t / 200),
             "protocol.realizations=" + std::to_string(p.k_quench),
             "protocol.branch_interval=" + scene_number(branch_interval(i)),
             "protocol.branch_chains=4", "protocol.snapshots=" + array({0.0, 0.1 * t, t}),
             "observers.voronoi=true"});
        plan.runs.back().purpose = "relaxation";
      }
      for (int a = 0; a < 3; ++a)
        bulk_steady(a, "ref_" + amplitude_label(a), "reference", p.steady_time / 2, p.k_steady, sides.front());
      break;
    }
    case StudyKind::slit_steady: {
      // Equilibration and production per amplitude, long against the relaxation of T. From
      // the T = 1 start (rho = 0.5, Lx, Ly, L = 100, 4 realizations) T is within 0.3 % of its
      // steady value after ~200 tau0 at A1, ~50 at A2, ~10 at A3; in the steady state its
      // blocking error stops growing only for blocks of ~40 tau0 at A1, ~20 at A2, ~2 at A3.
      // The medium budget's 100 + 200 tau0 at A1 therefore started production ~1 % hot and gave
      // errors half the true ones: the slit fits' Lx -> inf limit missed the bulk run by 4.3
      // standard errors in T; with 250 + 600 tau0, by +1.1 (docs/analysis.md, "Slit steady
      // states"). A1 is the cheapest amplitude per tau0 (2.2 events per sphere, A3: 35): +8 %
      // on the whole study at the medium and paper budgets.
      const double equilibrate_min[3] = {250.0, 80.0, 15.0}, time_min[3] = {600.0, 300.0, 0.0};
      auto times = [&](int a) {
        return std::vector<std::string>{
            "protocol.equilibrate=" + scene_number(std::max(p.equilibrate, equilibrate_min[a])),
            "protocol.time=" + scene_number(std::max(p.slit_time, time_min[a]))};
      };
      // The pressure tensor across every slit in bins of sigma/2 (the layering at the walls)
      // and across the bulk references in bins of sigma; kinetic samples every 0.5 tau0, and
      // every sigma / v_T at A3 where that is shorter (the collisional part is exact).
      auto stress = [&](int a, double width, double lx) {
        return std::vector<std::string>{
            "observers.stress_profile_bins=" +
                std::to_string(std::max(1L, std::lround(lx / width))),
            "observers.stress_profile_interval=" + scene_number(std::min(0.5, tau_d[a]))};
      };
      auto with = [](std::vector<std::string> a, const std::vector<std::string>& b) {
        a.insert(a.end(), b.begin(), b.end());
        return a;
      };
      for (int a = 0; a < 3; ++a)
        for (double lx : p.lx)
          add("slit_" + amplitude_label(a) + "_Lx" + scene_number(lx), "main",
              with(with({"geometry.kind=slit", "geometry.Lx=" + scene_number(lx),
                         "geometry.Ly=" + scene_number(p.ly), "driving.amplitude=" + scene_number(amplitudes[a]),
                         "protocol.sample_interval=0.5",
                         "protocol.realizations=" + std::to_string(p.k_slit),
                         "protocol.snapshots=" +
                             array({std::max(p.slit_time, time_min[a])}),
                         "observers.density_profile_bins=40", "observers.voronoi=true"},
                        times(a)),
                   stress(a, 0.5, lx)));
      for (int a = 0; a < 3; ++a)
        add("bulk_" + amplitude_label(a), "reference",
            with(with({"geometry.kind=bulk", "geometry.L=" + scene_number(p.ly),
                       "driving.amplitude=" + scene_number(amplitudes[a]), "protocol.sample_interval=0.5",
                       "protocol.realizations=" + std::to_string(p.k_slit),
                       "observers.density_profile_bins=40"},
                      times(a)),
                 stress(a, 1.0, p.ly)));
      break;
    }
    case StudyKind::immersed_steady:
    case StudyKind::immersed_quench:
    case StudyKind::inclusions:
      for (const PlannedRun& r : plan_immersed_study(kind, budget)) add(r.name, r.role, r.sets);
      break;
    case StudyKind::slit_quench:
      for (const auto& [i, f] : p.slit_protocols)
        for (double lx : p.lx)
          add("slitq_" + amplitude_label(i) + "_" + amplitude_label(f) + "_Lx" + scene_number(lx), "main",
              {"geometry.kind=slit", "geometry.Lx=" + scene_number(lx), "geometry.Ly=" + scene_number(p.ly),
               "driving.amplitude=" + scene_number(amplitudes[i]), "driving.quench_to=" + scene_number(amplitudes[f]),
               "protocol.equilibrate=" + scene_number(p.equilibrate),
               "protocol.time=" + scene_number(p.slit_quench_time),
               "protocol.sample_interval=" + scene_number(budget == Budget::tiny ? 0.5 : 0.25),
               "protocol.realizations=" + std::to_string(p.k_slit_quench)});
      break;
  }
  double parallel = 0.0;  // realizations (or chains) run one per thread
  std::vector<std::vector<double>> task_cpu;  // each run's tasks' shares of its cost
  for (const auto& r : plan.runs) {
    const Scene& s = r.scene;
    const double cpu = estimate_cpu_seconds(s);
    plan.estimated_cpu_seconds += cpu;
    plan.estimated_events += cpu * events_per_second_per_thread;
    const int tasks = std::max(1, ensemble_tasks(s));
    if (plan.ranks == 1) parallel += cpu / std::min(plan.threads, tasks);
    task_cpu.emplace_back(static_cast<std::size_t>(tasks), cpu / tasks);
  }
  if (plan.ranks > 1) {
    // The runs go together (run_scenes): their tasks spread over the ranks by cost, each
    // rank's on its threads; the job lasts as long as the busiest rank, or its longest task.
    const std::vector<std::vector<int>> where = task_ranks(task_cpu, plan.ranks);
    std::map<int, std::pair<double, double>> rank_load;  // rank -> (sum, longest task)
    for (std::size_t i = 0; i < where.size(); ++i)
      for (std::size_t t = 0; t < where[i].size(); ++t) {
        auto& [sum, longest] = rank_load[where[i][t]];
        sum += task_cpu[i][t];
        longest = std::max(longest, task_cpu[i][t]);
      }
    for (const auto& [rank, load] : rank_load)
      parallel = std::max(parallel, std::max(load.first / plan.threads, load.second));
  }
  plan.estimated_seconds = parallel;
  return plan;
}

std::string describe_cost(const StudyPlan& plan) {
  std::ostringstream os;
  os << "shaker study " << to_string(plan.kind) << " --budget " << to_string(plan.budget) << ": "
     << plan.runs.size() << " runs, about " << std::scientific << std::setprecision(2)
     << plan.estimated_events << " events, estimated " << std::fixed << std::setprecision(1);
  const double sec = std::max(1.0, plan.estimated_seconds);
  if (sec < 120)
    os << std::setprecision(0) << sec << " s";
  else if (sec < 7200)
    os << sec / 60 << " min";
  else if (sec < 3 * 86400)
    os << sec / 3600 << " h";
  else
    os << sec / 86400 << " days";
  os << " of simulation on ";
  if (plan.ranks > 1) os << plan.ranks << " MPI ranks x ";
  os << plan.threads << " thread" << (plan.threads > 1 ? "s" : "") << " (+ analysis and figures)";
  os << "; " << std::setprecision(1) << plan.estimated_cpu_seconds / 3600.0 << " thread-hours, "
     << std::setprecision(0) << 100 * plan.estimated_utilisation() << " % of the threads busy\n";
  for (const auto& r : plan.runs) {
    const Scene& s = r.scene;
    os << "  " << r.name << " (" << r.role << "): " << to_string(s.geometry) << " " << s.Lx << " x "
       << s.Ly << ", N = " << s.N << ", K = " << s.protocol.realizations
       << ", t = " << s.protocol.equilibrate << " + " << s.protocol.time;
    if (s.protocol.branch_interval > 0)
      os << " (branched from " << std::min(s.protocol.realizations, s.protocol.branch_chains)
         << " chains every " << std::setprecision(2) << s.protocol.branch_interval << ")";
    if (r.expected_significance > 0)
      os << ", expected front significance " << std::setprecision(1) << r.expected_significance
         << " at r = L/4";
    os << std::setprecision(6) << ", ~" << std::setprecision(0) << estimate_cpu_seconds(s)
       << " thread-s\n";
  }
  return os.str();
}

std::string find_script_dir() {
  if (const char* env = std::getenv("SHAKER_PYTHON_DIR"); env && *env) return env;
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec)
    for (fs::path d = exe.parent_path(); !d.empty() && d != d.root_path(); d = d.parent_path())
      if (fs::exists(d / "python" / "plot_study.py", ec)) return (d / "python").string();
  return "python";
}

nlohmann::json study_headline(StudyKind kind, const nlohmann::json& analysis,
                              const StudyPlan& plan) {
  nlohmann::json h;
  h["study"] = to_string(kind);
  h["budget"] = to_string(plan.budget);
  if (is_immersed_study(kind)) {
    h.update(immersed_headline(kind, analysis));
    return h;
  }
  const nlohmann::json& files = analysis.at("files");
  auto file = [&](const StudyRun& r) -> const nlohmann::json& { return files.at(r.scene.output); };
  switch (kind) {
    case StudyKind::bulk_steady: {
      nlohmann::json list = nlohmann::json::array();
      for (const auto& r : plan.runs)
        if (r.role == "main") {
          nlohmann::json s = file(r).at("steady");
          s["run"] = r.name;
          // Sound (sound_analysis.hpp): c(k) shells, gamma, c_0 from the model and from
          // dP/drho, c_inf, and c_s = the model's c_0.
          const nlohmann::json snd = file(r).value("sound", nlohmann::json::object());
          for (const char* key :
               {"gamma", "c_0_model", "c_0_model_over_A_omega", "c_0_squared_model",
                "c_0_thermo", "c_0_thermo_over_A_omega", "c_inf", "c_inf_over_A_omega", "c_s",
                "c_s_over_A_omega", "c_s_is", "c_s_note", "c_s_vs_thermo_pull"})
            s[key] = snd.value(key, nlohmann::json(nullptr));
          s["c_k_shells"] = snd.value("shells", nlohmann::json(nullptr));
          list.push_back(s);
        }
      h["amplitudes"] = list;
      break;
    }
    case StudyKind::bulk_quench: {
      // One entry per quench: the relaxation from its relaxation run, the front from its
      // fronts run (or, with several boxes, from their combination).
      nlohmann::json list = nlohmann::json::array();
      std::vector<std::pair<double, double>> seen;
      for (const auto& r : plan.runs) {
        if (r.role != "main") continue;
        const std::pair<double, double> key{r.scene.driving.amplitude, r.scene.amplitude_at(0.0)};
        if (std::find(seen.begin(), seen.end(), key) != seen.end()) continue;
        seen.push_back(key);
        const StudyRun *relax = nullptr, *fronts = nullptr;
        for (const auto& x : plan.runs)
          if (x.role == "main" && x.scene.driving.amplitude == key.first &&
              x.scene.amplitude_at(0.0) == key.second) {
            if (x.purpose == "relaxation" && !relax) relax = &x;
            if (x.purpose != "relaxation" && !fronts) fronts = &x;
          }
        const int from = static_cast<int>(std::find(amplitudes, amplitudes + 3, key.first) - amplitudes);
        const int to = static_cast<int>(std::find(amplitudes, amplitudes + 3, key.second) - amplitudes);
        nlohmann::json p = {{"A_I", key.first},
                            {"A_F", key.second},
                            {"A_F_omega", key.second * r.scene.driving.omega},
                            {"type", from < 3 && to < 3 && is_type_one(from, to) ? "I" : "II"}};
        const StudyRun* rel_run = relax ? relax : fronts;
        if (rel_run) {
          const nlohmann::json& f = file(*rel_run);
          p["relaxation_run"] = rel_run->name;
          for (const char* q : {"temperature", "pressure_internal"}) {
            const nlohmann::json& rel = f.at("relaxation").value(q, nlohmann::json::object());
            p["relaxation"][q] = {
                {"model", rel.value("model", "")},
                {"time", rel.value("ok", false) ? rel.value("relaxation_time", nlohmann::json(nullptr))
                                                : nlohmann::json(nullptr)},
                {"time_times_AF_omega",
                 rel.value("relaxation_time_times_AF_omega", nlohmann::json(nullptr))},
                {"error_scale", rel.value("error_scale", nlohmann::json(nullptr))},
                {"time_from_data", rel.value("relaxation_time_from_data", nlohmann::json(nullptr))},
                {"fit_from", rel.value("fit_from", nlohmann::json(nullptr))},
                {"ok", rel.value("ok", false)}};
          }
        }
        p["front"] = nullptr;
        p["v_E"] = nullptr;
        p["extrema_found"] = 0;
        const nlohmann::json* c = nullptr;
        if (analysis.contains("combined_fronts"))
          for (const auto& x : analysis["combined_fronts"])
            if (x["A_I"] == key.first && x["A_F"] == key.second) c = &x["correlation"];
        if (!c && fronts && file(*fronts).contains("correlation")) c = &file(*fronts)["correlation"];
        if (fronts) {
          p["fronts_run"] = fronts->name;
          p["realizations"] = fronts->scene.protocol.realizations;
          p["planned_significance_at_L_over_4"] = fronts->expected_significance;
        }
        if (c) {
          const nlohmann::json& pr = (*c)["propagation"];
          p["front"] = (*c)["front"];
          p["v_E"] = pr["v_E"];
          p["v_E_over_AF_omega"] = pr.value("v_E_over_AF_omega", nlohmann::json(nullptr));
          p["crossover_time"] = pr["crossover_time"];
          p["crossover_source"] = pr.value("crossover_source", nlohmann::json(nullptr));
          nlohmann::json reg = nlohmann::json::array();
          for (const auto& g : pr["regimes"])
            reg.push_back({{"name", g["name"]},
                           {"t_min", g["t_min"]},
                           {"t_max", g["t_max"]},
                           {"points", g["points"]},
                           {"v_E", g.value("v_E", nlohmann::json(nullptr))},
                           {"alpha", {{"value", g["alpha"]["value"]}, {"error", g["alpha"]["error"]}}},
                           {"beta", {{"value", g["beta"]["value"]}, {"error", g["beta"]["error"]}}},
                           {"mechanism", g.value("mechanism", nlohmann::json(nullptr))}});
          p["regimes"] = reg;
          p["extrema_found"] = (*c)["t"].size();
          p["times_searched"] = c->value("times_searched", 0);
          p["rightmost_found"] = (*c)["rightmost"].value("times_found", 0);
          p["branch_independence"] =
              fronts ? file(*fronts).value("branch_independence", nlohmann::json(nullptr))
                     : nlohmann::json(nullptr);
        }
        list.push_back(p);
      }
      h["protocols"] = list;
      break;
    }
    case StudyKind::slit_steady: {
      nlohmann::json list = nlohmann::json::array();
      for (const auto& g : analysis.at("slit_steady")) {
        nlohmann::json a = {{"amplitude", g["amplitude"]}};
        const std::pair<const char*, const char*> names[] = {{"temperature", "a_T"},
                                                             {"pressure_internal", "a_Pint"},
                                                             {"pressure_wall", "a_Pwall"},
                                                             {"pressure_total", "a_P"},
                                                             {"pressure_xx", "a_Pxx"}};
        for (const auto& [q, key] : names)
          if (g.contains(q)) {
            a[key] = g[q]["a"];
            a[std::string(key) + "_Y_bulk"] = g[q]["Y_bulk"];
            if (g[q].contains("pull")) a[std::string(key) + "_pull_vs_bulk_run"] = g[q]["pull"];
          }
        if (g.contains("temperature")) {
          // Runs whose T drifts between the halves of production, and runs too short for the
          // correlation time of T (their errors are lower bounds).
          nlohmann::json drift = nlohmann::json::array(), short_runs = nlohmann::json::array();
          const nlohmann::json& t = g["temperature"];
          for (std::size_t i = 0; i < t["lx"].size(); ++i) {
            const nlohmann::json& st = t["stationarity"][i];
            if (!st.is_object()) continue;
            if (!st["stationary"].get<bool>()) drift.push_back(t["lx"][i]);
            if (!st["converged"].get<bool>()) short_runs.push_back(t["lx"][i]);
          }
          a["T_not_stationary_lx"] = drift;
          a["T_error_not_converged_lx"] = short_runs;
        }
        if (g.contains("momentum_balance")) {
          // Per Lx: P_xx - P_wall with its error and the p-value of P_xx(x) uniform.
          nlohmann::json rows = nlohmann::json::array();
          for (const auto& b : g["momentum_balance"])
            rows.push_back({{"lx", b["lx"]},
                            {"P_xx_minus_P_wall", b["residual"]},
                            {"uniform_p", b["uniform_p"]}});
          a["momentum_balance"] = rows;
        }
        list.push_back(a);
      }
      h["amplitudes"] = list;
      break;
    }
    case StudyKind::slit_quench: {
      nlohmann::json list = nlohmann::json::array();
      for (const auto& g : analysis.at("slit_quench")) {
        nlohmann::json p = {{"A_I", g["A_I"]}, {"A_F", g["A_F"]}};
        for (const char* q : {"temperature", "pressure_wall"})
          if (g.contains(q))
            p[q] = {{"a_t", g[q].value("a_t", nlohmann::json(nullptr))},
                    {"a_Y", g[q].value("a_Y", nlohmann::json(nullptr))}};
        nlohmann::json te = nlohmann::json::array();
        for (const auto& x : g["t_E"]) {
          nlohmann::json times = nlohmann::json::array();
          for (const auto& e : x["extrema"])
            times.push_back({{"value", e["t_E"]}, {"error", e["t_E_error"]}});
          te.push_back({{"lx", x["lx"]}, {"t_E", times}});
        }
        p["t_E"] = te;
        list.push_back(p);
      }
      h["protocols"] = list;
      break;
    }
    default:
      break;  // the immersed studies returned above
  }
  return h;
}

void check_study_output(const std::string& dir, bool overwrite) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return;
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error("study output '" + dir + "' exists and is not a directory");
  if (overwrite || fs::is_empty(dir, ec)) return;
  throw std::runtime_error("study output directory '" + dir +
                           "' already exists and is not empty; pass --overwrite to replace its "
                           "runs, or give another --out");
}

namespace {

/// One run of a study, with the study's checkpoint settings; resumed: continued from its
/// checkpoint, or kept when its output is complete (core/run/checkpoint.hpp).
/// A study run's scene with the study's checkpoint settings.
Scene with_checkpoints(const Scene& run_scene, const StudyOptions& options) {
  Scene scene = run_scene;
  scene.checkpoint_every = options.checkpoint_every;
  scene.checkpoint_wall = options.checkpoint_wall;
  return scene;
}

void run_study_run(const StudyRun& r, const StudyOptions& options) {
  const Scene scene = with_checkpoints(r.scene, options);
  RunOptions ro;
  ro.overwrite = true;
  if (options.resume) {
    const std::string ckpt = checkpoint_path(scene);
    if (fs::exists(ckpt)) {
      resume_run(ckpt, ro);
      return;
    }
    if (fs::exists(scene.output)) {
      if (!options.quiet && ranks::root())
        std::fprintf(stderr, "shaker study: %s is complete, kept\n", scene.output.c_str());
      return;
    }
  }
  run_scene(scene, ro);
}

}  // namespace

namespace {
/// Writes the analysis, the headline and the figures of a study whose runs are done.
nlohmann::json finish_study(const StudyPlan& plan, const StudyOptions& options,
                            const nlohmann::json& analysis,
                            std::chrono::steady_clock::time_point start);
}  // namespace

nlohmann::json run_study(const StudyPlan& plan, const StudyOptions& options) {
  // In an MPI job the study's runs go together: all their realizations (or chains) spread
  // over the ranks at once, each rank's threads busy with whichever run's (run_scenes).
  // Resumed: a run with a checkpoint continues alone, a complete one is kept, the others
  // go together.
  auto run_all_together = [&] {
    std::vector<Scene> scenes;
    for (const StudyRun& r : plan.runs) {
      const Scene scene = with_checkpoints(r.scene, options);
      if (options.resume && (fs::exists(checkpoint_path(scene)) || fs::exists(scene.output)))
        run_study_run(r, options);
      else
        scenes.push_back(scene);
    }
    RunOptions ro;
    ro.overwrite = true;
    run_scenes(scenes, ro);
  };
  if (!ranks::root()) {
    // Another rank of an MPI job: its share of the runs' realizations, nothing else.
    if (!options.analyze_only) run_all_together();
    return nlohmann::json::object();
  }
  if (!options.analyze_only && !options.resume) check_study_output(plan.out_dir, options.overwrite);
  const fs::path dir(plan.out_dir);
  fs::create_directories(dir / "runs");
  fs::create_directories(dir / "figures");
  const auto start = std::chrono::steady_clock::now();

  nlohmann::json manifest = {{"study", to_string(plan.kind)},
                             {"budget", to_string(plan.budget)},
                             {"runs", nlohmann::json::array()}};
  for (const auto& r : plan.runs) {
    const Scene& s = r.scene;
    manifest["runs"].push_back({{"name", r.name},
                                {"role", r.role},
                                {"purpose", r.purpose},
                                {"expected_significance", r.expected_significance},
                                {"path", s.output},
                                {"geometry", to_string(s.geometry)},
                                {"Lx", s.Lx},
                                {"Ly", s.Ly},
                                {"N", s.N},
                                {"A_I", s.driving.amplitude},
                                {"A_F", s.amplitude_at(0.0)},
                                {"quench", s.driving.quench_amplitude.has_value()},
                                {"realizations", s.protocol.realizations}});
  }
  if (!options.analyze_only) std::ofstream(dir / "study.json") << manifest.dump(2) << "\n";

  const bool together = ranks::distributed() && !options.analyze_only;
  if (together) {
    if (!options.quiet)
      std::fprintf(stderr, "shaker study: the %zu runs together on %d MPI ranks\n", plan.runs.size(),
                   ranks::size());
    run_all_together();
  }
  std::vector<std::string> main, refs;
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    const StudyRun& r = plan.runs[i];
    if (!options.quiet && !together)
      std::fprintf(stderr, "shaker study: [%zu/%zu] %s\n", i + 1, plan.runs.size(), r.name.c_str());
    if (options.analyze_only) {
      if (!fs::exists(r.scene.output))
        throw std::runtime_error("--analyze-only: run output '" + r.scene.output +
                                 "' is missing (run the study without --analyze-only first)");
    } else if (!together) {
      run_study_run(r, options);
    }
    (r.role == "main" ? main : refs).push_back(r.scene.output);
  }
  if (is_immersed_study(plan.kind)) return finish_study(plan, options, analyse_immersed_study(plan), start);
  AnalyzeOptions ao;
  ao.references = refs;
  if (plan.kind == StudyKind::bulk_steady) {
    main.insert(main.end(), refs.begin(), refs.end());
    ao.references.clear();
  }
  return finish_study(plan, options, analyze_files(main, ao), start);
}

namespace {

nlohmann::json finish_study(const StudyPlan& plan, const StudyOptions& options,
                            const nlohmann::json& analysis,
                            std::chrono::steady_clock::time_point start) {
  const fs::path dir(plan.out_dir);
  std::ofstream(dir / "analysis.json") << analysis.dump(2) << "\n";
  nlohmann::json headline = study_headline(plan.kind, analysis, plan);

  if (options.figures) {
    const std::string scripts = options.script_dir.empty() ? find_script_dir() : options.script_dir;
    const std::string cmd = "'" + options.python + "' '" +
                            (fs::path(scripts) / "plot_study.py").string() + "' '" + dir.string() +
                            "'" + (options.quiet ? " > /dev/null" : " >&2");
    if (!options.quiet) std::fprintf(stderr, "shaker study: figures: %s\n", cmd.c_str());
    const int rc = std::system(cmd.c_str());
    if (rc != 0)
      throw std::runtime_error("plot script failed (" + cmd + ", status " + std::to_string(rc) +
                               ")");
    nlohmann::json figs = nlohmann::json::array();
    for (const auto& e : fs::directory_iterator(dir / "figures"))
      figs.push_back(e.path().filename().string());
    std::sort(figs.begin(), figs.end());
    headline["figures"] = figs;
  }
  headline["wall_seconds"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  headline["estimated_seconds"] = plan.estimated_seconds;
  std::ofstream(dir / "headline.json") << headline.dump(2) << "\n";
  return headline;
}

}  // namespace

}  // namespace shaker::study
