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
  bool overwrite = true;
  bool plot = true;        ///< draw tradeoff.png with python/plot_tradeoff.py
  bool verbose = false;
};

/// Effective restitution of a head-on binary collision of two free spheres (no gravity, no
/// plates in reach) at relative speed v, integrated by the soft engine itself.
double binary_restitution(const Scene& scene, double v);

/// Runs the sweep; writes out_dir/tradeoff.{json,csv} (and .png); returns the JSON.
nlohmann::json run_tradeoff(const Scene& scene, const Options& options);

}  // namespace shaker::tradeoff
