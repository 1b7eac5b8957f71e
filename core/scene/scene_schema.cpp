#include "core/scene/scene_schema.hpp"

#include <algorithm>
#include <map>

namespace shaker {

const char* to_string(KeyType t) {
  switch (t) {
    case KeyType::number: return "number";
    case KeyType::integer: return "integer";
    case KeyType::boolean: return "boolean";
    case KeyType::string: return "string";
    case KeyType::numbers: return "array of numbers";
  }
  return "?";
}

namespace {
using K = KeyType;
constexpr bool lit = true, derived = false;

const std::vector<SceneKey> table = {
    {"run.name", K::string, "\"scene\"", lit, "any", "name of the run (default output NAME.h5)"},
    {"run.output", K::string, "NAME.h5 (run.name)", derived, "non-empty path",
     "output file (H5MD); never replaced without --overwrite"},
    {"run.seed", K::integer, "1", lit, ">= 0",
     "random seed; realization k uses stream k of it"},
    {"run.engine", K::string, "\"event-driven\"", lit, "\"event-driven\" (or \"edmd\"), \"soft\"",
     "exact event-driven hard spheres, or time-stepped soft spheres (docs/soft.md)"},
    {"run.threads", K::integer, "1", lit, "[1, 1024]",
     "threads: one realization per thread, or the engine's domains for one large system"},
    {"run.checkpoint_every", K::number, "0", lit, "0 (off) or [1e-3, 1e9] tau0",
     "checkpoint times k x this (protocol time): the engine restarts from its state there, "
     "and a checkpoint NAME.h5.ckpt is written for `shaker resume` (docs/cluster.md)"},
    {"run.checkpoint_wall", K::number, "0", lit, "0 or (0, 1e9] seconds",
     "write a checkpoint at most this often (wall seconds; 0 = at every checkpoint time); "
     "alone: at realization ends"},
    {"geometry.kind", K::string, "\"bulk\"", lit, "\"bulk\", \"slit\"",
     "bulk: periodic in x and y; slit: side walls normal to x, periodic in y"},
    {"geometry.L", K::number, "100", lit, ">= 3 diameters, L^2 <= 2e9 diameters^2",
     "bulk only: side of the square box (sigma)"},
    {"geometry.Lx", K::number, "20", lit, ">= 1.01 diameters",
     "slit: wall separation; a bulk box with immersed bodies: its length in x (sigma)"},
    {"geometry.Ly", K::number, "400", lit, ">= 3 diameters, Lx Ly <= 2e9 diameters^2",
     "slit, or a bulk box with immersed bodies: periodic length in y (sigma)"},
    {"geometry.Lz", K::number, "2", lit, "(diameter, 20 diameters]",
     "gap between the plates' inner surfaces (sigma)"},
    {"particles.N", K::integer, "density x area", derived, "[1, 1e8], at most close packing",
     "number of spheres (exclusive with particles.density)"},
    {"particles.density", K::number, "0.5", lit, "(0, 2/sqrt(3)] per sigma^2",
     "area density N / (Lx Ly) (sigma^-2); sets N when particles.N is absent"},
    {"particles.diameter", K::number, "1", lit, "> 0", "sphere diameter (sigma)"},
    {"particles.mass", K::number, "1", lit, "> 0", "sphere mass (m)"},
    {"driving.gravity", K::number, "1", lit, "[0, 1e6]", "gravitational acceleration (g)"},
    {"driving.omega", K::number, "50", lit, "(0, 1e6]", "plate angular frequency (tau0^-1)"},
    {"driving.amplitude", K::number, "0.05", lit, "[0, (Lz - diameter) / 2]",
     "plate amplitude A_I before t = 0 (sigma); A1 = 0.002, A2 = 0.005, A3 = 0.05"},
    {"driving.quench_to", K::number, "none (no quench)", derived, "[0, (Lz - diameter) / 2]",
     "amplitude A_F from t = 0 on (sigma): a quench A_I -> A_F"},
    {"driving.phase", K::number, "\"random\"", lit, "\"random\" or [0, 2 pi)",
     "plate phase phi (rad); \"random\": uniform per realization"},
    {"restitution.pair", K::number, "0.95", lit, "(0, 1]", "coefficient of restitution, sphere-sphere"},
    {"restitution.plate", K::number, "0.95", lit, "(0, 1]", "coefficient of restitution, sphere-plate"},
    {"restitution.wall", K::number, "0.95", lit, "(0, 1]",
     "coefficient of restitution, sphere-side wall (slit)"},
    {"bodies.plate_x", K::numbers, "[] (no plates)", derived,
     "increasing; faces >= 1.01 diameters apart (and from side walls)",
     "mid-planes of immersed plates normal to x spanning y and the gap (sigma; docs/immersed.md)"},
    {"bodies.plate_thickness", K::number, "1", lit, "(0, 10] diameters", "thickness of every immersed plate (sigma)"},
    {"bodies.plate_restitution", K::number, "0.95", lit, "(0, 1]",
     "coefficient of restitution, sphere-immersed plate"},
    {"bodies.cylinder_x", K::numbers, "[] (no cylinders)", derived, "[0, Lx), clear of plates and walls",
     "axes of immersed vertical cylinders, x (sigma)"},
    {"bodies.cylinder_y", K::numbers, "[]", derived, "[0, Ly), one per cylinder_x",
     "axes of immersed vertical cylinders, y (sigma)"},
    {"bodies.cylinder_radius", K::numbers, "1", lit, "(0, (min(Lx, Ly) - 4) / 4]; one for all or one each",
     "cylinder radii (sigma); cylinders must not overlap"},
    {"bodies.cylinder_restitution", K::number, "0.95", lit, "(0, 1]",
     "coefficient of restitution, sphere-cylinder"},
    {"collapse.rule", K::string, "\"tc\"", lit, "\"tc\"",
     "inelastic-collapse rule: the TC model (docs/physics.md)"},
    {"collapse.tc", K::number, "0.0001", lit, "[1e-9, 0.1]",
     "TC model: a collision within tc of the sphere's previous one is elastic (tau0)"},
    {"protocol.equilibrate", K::number, "100", lit, "[0, 1e9]",
     "equilibration at A_I before t = 0 (tau0)"},
    {"protocol.time", K::number, "100", lit, "(0, 1e9]", "production time after t = 0 (tau0)"},
    {"protocol.sample_interval", K::number, "0.5", lit, "[0, protocol.time]",
     "time-series bin width (tau0); 0 = no time series"},
    {"protocol.snapshots", K::numbers, "[]", lit, "each in [0, protocol.time]",
     "production times of stored frames (positions, velocities, per-particle fields) of "
     "realization 0; the final frame (t = protocol.time) is always stored"},
    {"protocol.realizations", K::integer, "1", lit, "[1, 1e6]", "independent realizations (ensemble)"},
    {"protocol.branch_interval", K::number, "0", lit, "[0, 1e9]",
     "0: every realization equilibrates from its own random start; > 0: realizations branch "
     "from long chains every this many tau0"},
    {"protocol.branch_chains", K::integer, "16", lit, "[1, 1e6]",
     "number of long chains the realizations branch from"},
    {"soft.spring", K::string, "\"linear\"", lit, "\"linear\", \"hertz\"", "soft-sphere contact law"},
    {"soft.stiffness", K::number, "from soft.max_overlap", derived, "> 0",
     "spring constant k_n (m g / sigma)"},
    {"soft.max_overlap", K::number, "0.01", lit, "(0, 0.2]",
     "target maximum overlap at soft.impact_speed (sigma), sets the stiffness"},
    {"soft.impact_speed", K::number, "0", lit, ">= 0",
     "impact speed of the stiffness rule (sigma/tau0); 0 = 5 x peak plate speed, at least 1"},
    {"soft.dt", K::number, "contact time / steps_per_contact", derived, "(0, 1]",
     "time step (tau0)"},
    {"soft.steps_per_contact", K::number, "50", lit, "[1, 1e6]", "time steps per binary contact"},
    {"soft.skin", K::number, "0.3", lit, "(0, 5]", "Verlet-list skin (sigma)"},
    {"observers.time_series", K::boolean, "true", lit, "true, false",
     "T, T_z, P_int, P_wall, event counts, collision rate per time bin"},
    {"observers.density_profile_bins", K::integer, "0", lit, "[0, 100000]",
     "bins of the vertical density profile rho_z(z); 0 = off"},
    {"observers.collisions", K::boolean, "true", lit, "true, false",
     "collision rate r_c and contact distance s with errors"},
    {"observers.correlation_grid", K::string, "\"explicit\"", lit, "\"explicit\", \"fronts\"",
     "h(r, t) times: the list correlation_times, or planned from the front speed"},
    {"observers.correlation_times", K::numbers, "[]", lit, "each in [0, protocol.time]",
     "explicit grid: production times of h(r, t) (tau0)"},
    {"observers.correlation_window", K::number, "0", lit, "[0, protocol.time]",
     "explicit grid: width of the time bin around each time (tau0)"},
    {"observers.correlation_front_speed", K::number, "0", lit, "[0, 1e6]",
     "fronts grid: front speed (sigma/tau0); 0 = estimated from A_F"},
    {"observers.correlation_points_per_decade", K::number, "20", lit, "[1, 1000]",
     "fronts grid: times per decade"},
    {"observers.correlation_late_points", K::integer, "0", lit, "[0, 1000]",
     "fronts grid: further log-spaced times up to protocol.time"},
    {"observers.correlation_window_fraction", K::number, "0.1", lit, "[0, 0.1]",
     "fronts grid: time bin width / t"},
    {"observers.correlation_samples", K::integer, "1", lit, "[1, 10000]",
     "snapshots pooled per h(r, t) time bin"},
    {"observers.correlation_dr", K::number, "0.1", lit, "(0, 10]", "fine radial bin width (sigma)"},
    {"observers.correlation_wide_from", K::number, "4", lit, "[correlation_dr, 1e6]",
     "wide radial bins from this r on (sigma)"},
    {"observers.correlation_relative_width", K::number, "0.05", lit, "(0, 1]",
     "wide bin width / its inner radius"},
    {"observers.correlation_baseline_samples", K::integer, "-1", lit, "[-1, 10000]",
     "snapshots of h_I(r) before the quench; -1 = 8 for a quench with h(r, t), else 0"},
    {"observers.correlation_baseline_window", K::number, "0", lit, "[0, 1e9]",
     "span of the baseline snapshots before t = 0 (tau0); 0 = ten collision times at A_I"},
    {"observers.structure_factor", K::boolean, "false", lit, "true, false",
     "static structure factor S(k) (bulk only)"},
    {"observers.structure_factor_interval", K::number, "1", lit, "(0, protocol.time]",
     "time between S(k) snapshots (tau0)"},
    {"observers.structure_factor_k_max", K::number, "6.2831853071795862", lit, "(0, 50]",
     "largest |k| of S(k) (sigma^-1)"},
    {"observers.dynamic_structure_factor", K::boolean, "false", lit, "true, false",
     "S(k, omega) and c(k) per |k| shell (bulk only)"},
    {"observers.dynamic_interval", K::number, "0.1", lit, "(0, protocol.time / 8]",
     "sampling interval of rho_k(t) (tau0)"},
    {"observers.dynamic_shells", K::integer, "3", lit, "[1, 400]", "number of smallest |k| shells"},
    {"observers.msd", K::boolean, "false", lit, "true, false",
     "mean-squared displacement and diffusion coefficient D"},
    {"observers.msd_interval", K::number, "0.5", lit, "(0, protocol.time / 4]",
     "time between MSD frames (tau0)"},
    {"observers.msd_particles", K::integer, "10000", lit, "[1, 1e8]",
     "MSD of the first this many spheres"},
    {"observers.voronoi", K::boolean, "false", lit, "true, false",
     "Voronoi local density of every sphere with every stored frame, and its distribution"},
    {"observers.stress_profile_bins", K::integer, "0", lit, "[0, 100000]",
     "bins in x of P_xx(x), P_yy(x); 0 = off (event-driven engine only)"},
    {"observers.stress_profile_interval", K::number, "0.5", lit, "(0, protocol.time]",
     "time between samples of the kinetic stress (tau0)"},
};

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

}  // namespace

const std::vector<SceneKey>& scene_schema() { return table; }

const SceneKey* find_scene_key(const std::string& key) {
  for (const auto& k : table)
    if (key == k.key) return &k;
  return nullptr;
}

std::optional<std::string> nearest_word(const std::string& word,
                                        const std::vector<std::string>& candidates) {
  std::optional<std::string> best;
  std::size_t best_d = std::max<std::size_t>(2, word.size() / 3) + 1;
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return best;
}

std::optional<std::string> nearest_scene_key(const std::string& key) {
  std::vector<std::string> keys;
  for (const auto& k : table) keys.emplace_back(k.key);
  if (auto n = nearest_word(key, keys)) return n;
  // A right name in the wrong section ("time" for "protocol.time").
  const std::string leaf = key.substr(key.rfind('.') + 1);
  for (const auto& k : keys)
    if (k.substr(k.rfind('.') + 1) == leaf) return k;
  return std::nullopt;
}

std::string scene_reference_markdown() {
  std::string out =
      "# Scene reference\n\n"
      "Every key of a scene file (TOML), with its type, default, allowed values and meaning.\n"
      "Units: sigma = m = g = 1, times in tau0 = sqrt(sigma/g) (docs/model.md). Any key can be\n"
      "set on the command line with `--set section.key=value`. An unknown key is refused with\n"
      "the nearest known one.\n\n"
      "Generated from the scene schema (core/scene/scene_schema.cpp) by\n"
      "`shaker scene-reference > docs/scenes.md`; a test fails when this page and the schema\n"
      "differ.\n";
  std::string section;
  for (const auto& k : table) {
    const std::string key = k.key;
    const std::string sec = key.substr(0, key.find('.'));
    if (sec != section) {
      section = sec;
      out += "\n## [" + sec + "]\n\n| key | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
    }
    auto esc = [](std::string s) {
      std::string r;
      for (char c : s) r += c == '|' ? std::string("\\|") : std::string(1, c);
      return r;
    };
    out += "| `" + key.substr(key.find('.') + 1) + "` | " + to_string(k.type) + " | " +
           (k.literal_default ? "`" + esc(k.default_text) + "`" : esc(k.default_text)) + " | " +
           esc(k.allowed) + " | " + esc(k.meaning) + " |\n";
  }
  return out;
}

}  // namespace shaker
