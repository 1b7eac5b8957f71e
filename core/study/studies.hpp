#pragma once
/// \file
/// The four studies of docs/model.md, one command each (`shaker study KIND --budget B --out DIR`):
/// every simulation a study needs (run_scene), its analyses (analyze_files) and its figures
/// (python/plot_study.py, Debian's /usr/bin/python3 with matplotlib and h5py).
///
///   bulk-steady   bulk steady states at A1, A2, A3: T, T_z, rho_z, h(r), S(k), S(k, omega),
///                 MSD, collisions, Voronoi snapshots
///   bulk-quench   every quench pair A_I -> A_F of {A1, A2, A3} (K realizations, random phases),
///                 h(r, t) in time bins, plus steady references at A1, A2, A3 (S(k->0), D)
///   slit-steady   slits of several Lx at A1, A2, A3 plus bulk references of the same density
///   slit-quench   slits of several Lx for the quench protocols of the budget
///   immersed-steady, immersed-quench, inclusions: forces on immersed plates and cylinders
///                 (core/study/immersed_studies.hpp, docs/immersed.md)
///
/// Budgets: tiny (tests: all four in well under 3 minutes on 2 cores), small (a few minutes on
/// 2 cores), medium, paper (the reference study's sizes: L = 400, Ly = 400, Lx up to 200).
/// Layout of DIR: runs/*.h5, study.json (the plan: runs, roles, parameters), analysis.json,
/// headline.json, figures/*.png and *.pdf.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker::study {

enum class StudyKind {
  bulk_steady, bulk_quench, slit_steady, slit_quench,
  immersed_steady, immersed_quench, inclusions  ///< core/study/immersed_studies.hpp
};
enum class Budget { tiny, small, medium, paper };

StudyKind parse_study_kind(const std::string& s);  ///< throws std::invalid_argument
Budget parse_budget(const std::string& s);         ///< throws std::invalid_argument
const char* to_string(StudyKind k);
const char* to_string(Budget b);

/// The reference amplitudes A1, A2, A3 (sigma) of docs/model.md.
inline constexpr double amplitudes[3] = {0.002, 0.005, 0.05};

struct StudyRun {
  std::string name;
  std::string role;  ///< "main" or "reference"
  Scene scene;       ///< scene.output = DIR/runs/<name>.h5
  /// bulk-quench: "fronts" (many short branched realizations, h(r, t) on the fronts grid) or
  /// "relaxation" (a few long realizations: T(t), P_int(t), snapshots); empty elsewhere.
  std::string purpose;
  double expected_significance = 0.0;  ///< fronts runs: planned significance at r = L/4
};

struct StudyPlan {
  StudyKind kind = StudyKind::bulk_steady;
  Budget budget = Budget::small;
  std::string out_dir;
  std::vector<StudyRun> runs;
  double estimated_events = 0.0;
  double estimated_seconds = 0.0;  ///< at events_per_second_per_thread on `threads` threads
                                   ///< of each of `ranks` MPI ranks
  double estimated_cpu_seconds = 0.0;  ///< thread-seconds, whatever the thread count
  int threads = 1;
  /// MPI ranks (docs/cluster.md): the study's runs go together, all their realizations (or
  /// chains) spread over the ranks by estimated cost and run one per thread; the job lasts
  /// as long as its busiest rank, or that rank's longest task.
  int ranks = 1;
  /// estimated_cpu_seconds / (ranks x threads x estimated_seconds): the share of the job's
  /// threads kept busy.
  double estimated_utilisation() const;
};

/// Calibrated throughput of the event-driven engine on one core (events of every kind per
/// second on this 2-core machine, 2.4e6 to 2.7e6 measured unloaded; a little less assumed).
inline constexpr double events_per_second_per_thread = 2.0e6;
/// Calibrated events of every kind (pair, plate, wall, cell crossing) per sphere per tau0 at
/// amplitude A, rho = 0.5.
double events_per_sphere_time(double amplitude);

/// `box_sizes`: the bulk box sides L of bulk-steady (every amplitude's main run in each) and
/// bulk-quench (its fronts runs in each, the CPU budget scaled with N); empty = the budget's.
/// Other studies refuse a list, as does a side outside [20, 40000] (SceneError).
StudyPlan plan_study(StudyKind kind, Budget budget, const std::string& out_dir, int threads,
                     int ranks = 1, const std::vector<double>& box_sizes = {});
/// One line per run and the total: what the study will cost.
std::string describe_cost(const StudyPlan& plan);

struct StudyOptions {
  bool figures = true;
  bool quiet = false;
  bool analyze_only = false;  ///< run nothing; every run's output must exist already
  /// Replace the runs of an existing output directory; without it a directory that exists and
  /// is not empty is refused before any run (check_study_output).
  bool overwrite = false;
  std::string python = "/usr/bin/python3";
  std::string script_dir;  ///< holds plot_study.py; empty: found from the executable
  /// Checkpoints of every run (run.checkpoint_every, run.checkpoint_wall; docs/cluster.md).
  double checkpoint_every = 0.0, checkpoint_wall = 0.0;
  /// Continue a stopped study (`shaker resume DIR`): a run with a checkpoint resumes from it,
  /// a run whose output exists is finished and kept, the others run.
  bool resume = false;
};

/// Throws std::runtime_error when `dir` exists and is not an empty directory (a file, or an
/// earlier study's output) and !overwrite: no study replaces another one's runs silently.
void check_study_output(const std::string& dir, bool overwrite);

/// Runs the plan, analyses, draws the figures; returns the headline JSON (also written to
/// DIR/headline.json). Throws std::runtime_error when a run, the analysis or a plot fails.
/// In an MPI job every rank calls it: the runs go together, their realizations spread over the
/// ranks (run_scenes), and rank 0 alone writes the runs, analyses and draws (elsewhere it
/// returns an empty object).
nlohmann::json run_study(const StudyPlan& plan, const StudyOptions& options);

/// The headline numbers of a study from the output of analyze_files (see the list).
nlohmann::json study_headline(StudyKind kind, const nlohmann::json& analysis,
                              const StudyPlan& plan);

/// Directory holding python/plot_study.py: $SHAKER_PYTHON_DIR, else the first python/ found
/// walking up from the running executable, else "python".
std::string find_script_dir();

}  // namespace shaker::study
