#include "core/tradeoff/tradeoff.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>

#include "core/engine/engine.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/soft/soft_engine.hpp"

namespace shaker::tradeoff {

namespace fs = std::filesystem;

namespace {

struct Measured {
  double value = 0, error = 0;
};

/// The observables compared, read from a run's summary (mean and block-average stderr).
std::map<std::string, Measured> observables(const nlohmann::json& j) {
  std::map<std::string, Measured> m;
  for (const char* key : {"temperature", "temperature_z", "pressure_internal"}) {
    if (!j.contains(key) || j[key].is_null() || !j[key]["mean"].is_number()) continue;
    m[key] = {j[key]["mean"].get<double>(),
              j[key]["stderr"].is_number() ? j[key]["stderr"].get<double>() : 0.0};
  }
  const double rate = j["collision_rate"].get<double>();
  const double err = j.contains("collision_rate_error") && j["collision_rate_error"].is_number()
                         ? j["collision_rate_error"].get<double>() : 0.0;
  m["collision_rate"] = {rate, err};
  return m;
}

std::vector<double> density_profile(const std::string& file) {
  io::H5mdReader r(file);
  if (!r.exists("/results/density_profile/value")) return {};
  return r.read_doubles("/results/density_profile/value");
}

double cost_per_tau_per_1000(const nlohmann::json& j, const Scene& s) {
  return j["wall_seconds"].get<double>() / s.protocol.time / (s.N / 1000.0);
}

}  // namespace

double binary_restitution(const Scene& scene, double v) {
  // Two spheres in the mid-plane, gravity off and plates at rest, so only the pair contact
  // acts; the engine integrates the collision with the scene's stiffness and time step.
  Scene s = scene;
  s.geometry = Geometry::bulk;
  s.Lx = s.Ly = 10.0;
  s.N = 2;
  s.driving.gravity = 0.0;
  s.driving.amplitude = 0.0;
  s.driving.quench_amplitude.reset();
  s.threads = 1;
  ParticleSnapshot p;
  p.resize(2);
  p.x = {4.0, 5.5};
  p.y = {5.0, 5.0};
  p.z = {0.0, 0.0};
  p.vx = {0.5 * v, -0.5 * v};
  p.vy = {0.0, 0.0};
  p.vz = {0.0, 0.0};
  p.image_x = {0, 0};
  p.image_y = {0, 0};
  auto engine = make_soft_engine(s, p, 0.0, 1);
  engine->advance_to(2.0 / v);  // contact at 0.5/v, lasting ~ a contact time; then apart
  ParticleSnapshot q;
  engine->snapshot(q);
  return (q.vx[1] - q.vx[0]) / v;
}

void check_options(const Options& opt) {
  auto fmt = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return std::string(b);
  };
  if (opt.max_overlaps.empty()) throw SceneError("--overlaps: give at least one value in (0, 0.2] sigma");
  for (double v : opt.max_overlaps)
    if (!(v > 0 && v <= 0.2))
      throw SceneError("--overlaps value " + fmt(v) +
                       " is out of range: allowed (0, 0.2] sigma (soft.max_overlap)");
  if (opt.steps_per_contact.empty())
    throw SceneError("--steps-per-contact: give at least one value in [1, 1e6]");
  for (double v : opt.steps_per_contact)
    if (!(v >= 1 && v <= 1e6))
      throw SceneError("--steps-per-contact value " + fmt(v) +
                       " is out of range: allowed [1, 1e6] (soft.steps_per_contact)");
  if (opt.out_dir.empty()) throw SceneError("--out: the output directory must not be empty");
  std::error_code ec;
  if (fs::exists(opt.out_dir, ec)) {
    if (!fs::is_directory(opt.out_dir, ec))
      throw std::runtime_error("tradeoff output '" + opt.out_dir + "' exists and is not a directory");
    if (!opt.overwrite && !fs::is_empty(opt.out_dir, ec))
      throw std::runtime_error("tradeoff output directory '" + opt.out_dir +
                               "' already exists and is not empty; pass --overwrite to replace "
                               "its runs and tables, or give another --out");
  }
}

nlohmann::json run_tradeoff(const Scene& base, const Options& opt) {
  check_options(opt);
  fs::create_directories(opt.out_dir);
  RunOptions ro;
  ro.overwrite = true;  // the directory was checked: new, empty or --overwrite
  Scene scene = base;
  if (scene.observers.density_profile_bins == 0) scene.observers.density_profile_bins = 20;
  scene.protocol.realizations = 1;

  Scene ed = scene;
  ed.engine = EngineKind::event_driven;
  ed.output = (fs::path(opt.out_dir) / "event_driven.h5").string();
  if (opt.verbose) std::fprintf(stderr, "tradeoff: event-driven reference run\n");
  const nlohmann::json ref = run_scene(ed, ro);
  const auto ref_obs = observables(ref);
  const auto ref_rho = density_profile(ed.output);
  const double ref_cost = cost_per_tau_per_1000(ref, ed);

  nlohmann::json points = nlohmann::json::array();
  std::ofstream csv(fs::path(opt.out_dir) / "tradeoff.csv");
  csv << "engine,max_overlap,steps_per_contact,stiffness,dt,contact_time,cost";
  for (const auto& [k, v] : ref_obs) csv << "," << k << "_rel_error," << k << "_rel_error_sigma";
  csv << ",rho_z_max_rel_error,restitution_effective,restitution_target,max_rel_error\n";
  csv << "event-driven,0,0,inf,0,0," << ref_cost;
  for (std::size_t k = 0; k < ref_obs.size(); ++k) csv << ",0,0";
  csv << ",0," << scene.restitution.pair << "," << scene.restitution.pair << ",0\n";

  for (double overlap : opt.max_overlaps)
    for (double spc : opt.steps_per_contact) {
      Scene s = scene;
      s.engine = EngineKind::soft_sphere;
      s.soft.max_overlap = overlap;
      s.soft.steps_per_contact = spc;
      s.soft.stiffness.reset();
      s.soft.dt.reset();
      char name[96];
      std::snprintf(name, sizeof name, "soft_ov%g_spc%g.h5", overlap, spc);
      s.output = (fs::path(opt.out_dir) / name).string();
      if (opt.verbose)
        std::fprintf(stderr, "tradeoff: soft, max overlap %g sigma, %g steps per contact\n", overlap, spc);
      nlohmann::json pt;
      pt["max_overlap"] = overlap;
      pt["steps_per_contact"] = spc;
      try {
        const nlohmann::json j = run_scene(s, ro);
        const auto obs = observables(j);
        pt["cost"] = cost_per_tau_per_1000(j, s);
        pt["stiffness"] = j.value("stiffness", 0.0);
        pt["dt"] = j.value("dt", 0.0);
        pt["contact_time"] = j.value("contact_time", 0.0);
        double worst = 0;
        for (const auto& [k, r] : ref_obs) {
          if (!obs.count(k) || r.value == 0) continue;
          const double rel = (obs.at(k).value - r.value) / r.value;
          const double sig = std::hypot(obs.at(k).error, r.error) / std::abs(r.value);
          pt["errors"][k] = {{"relative", rel}, {"sigma", sig}, {"soft", obs.at(k).value},
                             {"event_driven", r.value}};
          worst = std::max(worst, std::abs(rel));
        }
        const auto rho = density_profile(s.output);
        double rho_err = 0;
        const double rho_mean = scene.density();
        for (std::size_t b = 0; b < std::min(rho.size(), ref_rho.size()); ++b)
          rho_err = std::max(rho_err, std::abs(rho[b] - ref_rho[b]) / rho_mean);
        pt["errors"]["rho_z"] = {{"max_relative", rho_err}};
        const double v = j.value("impact_speed", 1.0);
        const double e_eff = binary_restitution(s, v);
        pt["restitution"] = {{"effective", e_eff}, {"target", scene.restitution.pair}, {"impact_speed", v}};
        pt["max_relative_error"] = worst;
        csv << "soft," << overlap << "," << spc << "," << pt["stiffness"].get<double>() << ","
            << pt["dt"].get<double>() << "," << pt["contact_time"].get<double>() << ","
            << pt["cost"].get<double>();
        for (const auto& [k, r] : ref_obs) {
          const auto& e = pt["errors"][k];
          csv << "," << e.value("relative", 0.0) << "," << e.value("sigma", 0.0);
        }
        csv << "," << rho_err << "," << e_eff << "," << scene.restitution.pair << "," << worst << "\n";
      } catch (const std::exception& e) {
        pt["failed"] = e.what();  // a stability guard fired: part of the measured trade
      }
      points.push_back(pt);
    }

  // Where the exact engine becomes the cheaper one: the best accuracy that any cheaper
  // soft point reaches. Asking for a smaller error than that, the event-driven run wins.
  double best_cheaper = std::numeric_limits<double>::infinity();
  for (const auto& pt : points)
    if (pt.contains("cost") && pt["cost"].get<double>() < ref_cost)
      best_cheaper = std::min(best_cheaper, pt["max_relative_error"].get<double>());
  nlohmann::json out;
  out["scene"] = {{"geometry", to_string(scene.geometry)}, {"N", scene.N}, {"Lx", scene.Lx},
                  {"Ly", scene.Ly}, {"amplitude", scene.driving.amplitude}, {"time", scene.protocol.time}};
  out["event_driven"] = {{"cost", ref_cost}, {"events_per_second", ref["events_per_second"]}};
  for (const auto& [k, r] : ref_obs) out["event_driven"][k] = {{"mean", r.value}, {"stderr", r.error}};
  out["soft"] = points;
  out["cost_unit"] = "wall seconds per tau0 per 1000 spheres";
  out["event_driven_cheaper_below_relative_error"] =
      std::isfinite(best_cheaper) ? nlohmann::json(best_cheaper) : nlohmann::json("always");
  std::ofstream(fs::path(opt.out_dir) / "tradeoff.json") << out.dump(2) << "\n";
  csv.close();
  if (opt.plot) {
    const std::string cmd = "/usr/bin/python3 " SHAKER_SOURCE_DIR "/python/plot_tradeoff.py " +
                            (fs::path(opt.out_dir) / "tradeoff.json").string() + " > /dev/null 2>&1";
    out["plot"] = std::system(cmd.c_str()) == 0 ? (fs::path(opt.out_dir) / "tradeoff.png").string() : "";
  }
  // A sweep in which no soft point ran measured nothing: an error, not a headline.
  const auto ran = std::count_if(points.begin(), points.end(),
                                 [](const nlohmann::json& p) { return p.contains("cost"); });
  if (ran == 0 && !points.empty())
    throw std::runtime_error("tradeoff: every one of the " + std::to_string(points.size()) +
                             " soft points failed; the first: " +
                             points.front()["failed"].get<std::string>() + " (details in " +
                             (fs::path(opt.out_dir) / "tradeoff.json").string() + ")");
  return out;
}

}  // namespace shaker::tradeoff
