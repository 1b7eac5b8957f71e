#pragma once
/// \file
/// The speed-accuracy trade of the soft-sphere engine, measured against the exact
/// event-driven engine on the same scene (issue: soft-sphere engine, "The trade, measured").
/// For every (target maximum overlap, steps per contact time) the soft engine runs the scene;
/// its cost (wall seconds per simulated tau0 per 1000 spheres) and its relative error in
/// T, T_z, P_int, the pair-collision rate and rho_z against the event-driven run are
/// reported with their statistical errors, with the effective restitution of an isolated
/// binary collision at that stiffness and step against the target e.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker::tradeoff {

struct Options {
  std::vector<double> max_overlaps{0.001, 0.005, 0.01, 0.05};  ///< sigma
  std::vector<double> steps_per_contact{10, 25, 50, 100};
  std::string out_dir = "tradeoff";
  /// Replace an existing, non-empty out_dir (the runs and tables of an earlier sweep);
  /// without it such a directory is refused before any run.
  bool overwrite = false;
  bool plot = true;        ///< draw tradeoff.png with python/plot_tradeoff.py
  bool verbose = false;
};

/// Effective restitution of a head-on binary collision of two free spheres (no gravity, no
/// plates in reach) at relative speed v, integrated by the soft engine itself.
double binary_restitution(const Scene& scene, double v);

/// Refuses (SceneError naming the flag, the value and the range) an empty or out-of-range
/// --overlaps ((0, 0.2] sigma) or --steps-per-contact ([1, 1e6]) list, and (std::runtime_error)
/// an existing non-empty out_dir without overwrite.
void check_options(const Options& options);

/// Runs the sweep; writes out_dir/tradeoff.{json,csv} (and .png); returns the JSON. After
/// check_options. A point whose soft run fails is recorded with its reason ("failed"); when
/// every point fails, throws std::runtime_error with the first reason (tradeoff.json is kept).
nlohmann::json run_tradeoff(const Scene& scene, const Options& options);

}  // namespace shaker::tradeoff
