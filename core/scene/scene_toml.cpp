#include "core/scene/scene_toml.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "core/scene/scene_schema.hpp"
#include "core/scene/steady_estimates.hpp"

namespace shaker {
namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os << std::setprecision(17) << v;
  return os.str();
}

/// Reads fields from the parsed table and remembers which keys were read, so that any key
/// left over at the end is reported as unknown (a typo must not be silently ignored).
class FieldReader {
 public:
  explicit FieldReader(const toml::table& root) : root_(root) {}

  const toml::node* find(const std::string& key) {
    used_.insert(key);
    return root_.at_path(key).node();
  }
  bool has(const std::string& key) { return find(key) != nullptr; }

  double number(const std::string& key, double fallback) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    if (auto v = n->value<double>()) {
      if (!std::isfinite(*v))
        throw SceneError("scene field '" + key + "' = " + fmt(*v) + " must be a finite number");
      return *v;
    }
    throw SceneError("scene field '" + key + "' must be a number");
  }
  std::optional<double> optional_number(const std::string& key) {
    if (!has(key)) return std::nullopt;
    return number(key, 0.0);
  }
  std::int64_t integer(const std::string& key, std::int64_t fallback) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    if (auto v = n->value_exact<std::int64_t>()) return *v;
    if (auto d = n->value_exact<double>(); d && std::floor(*d) == *d && std::abs(*d) < 9e15)
      return static_cast<std::int64_t>(*d);
    if (auto d = n->value_exact<double>())
      throw SceneError("scene field '" + key + "' = " + fmt(*d) +
                       " must be an integer (of at most 15 digits when written as a float)");
    throw SceneError("scene field '" + key + "' must be an integer");
  }
  bool boolean(const std::string& key, bool fallback) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    if (auto v = n->value_exact<bool>()) return *v;
    throw SceneError("scene field '" + key + "' must be true or false");
  }
  std::string string(const std::string& key, const std::string& fallback) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    if (auto v = n->value_exact<std::string>()) return *v;
    throw SceneError("scene field '" + key + "' must be a string");
  }
  std::vector<double> numbers(const std::string& key) {
    const toml::node* n = find(key);
    if (!n) return {};
    std::vector<double> out;
    if (auto v = n->value<double>()) {
      if (!std::isfinite(*v))
        throw SceneError("scene field '" + key + "' = " + fmt(*v) + ": allowed finite numbers");
      return {*v};
    }
    const toml::array* a = n->as_array();
    if (!a) throw SceneError("scene field '" + key + "' must be an array of numbers");
    for (const auto& e : *a) {
      auto v = e.value<double>();
      if (!v) throw SceneError("scene field '" + key + "' must be an array of numbers");
      if (!std::isfinite(*v))
        throw SceneError("scene field '" + key + "' holds " + fmt(*v) + ": allowed finite numbers");
      out.push_back(*v);
    }
    return out;
  }

  /// Every leaf key in the file that no field read: a typo or an unsupported option. The
  /// error names the nearest known key.
  void reject_unknown() const {
    std::vector<std::string> unknown;
    collect(root_, "", unknown);
    if (unknown.empty()) return;
    const std::string& key = unknown.front();
    std::string hint;
    if (auto near = nearest_scene_key(key)) hint = "; did you mean '" + *near + "'?";
    throw SceneError("unknown scene field '" + key + "'" + hint +
                     " (every key with its default and range: docs/scenes.md, or `shaker "
                     "scene-reference`)");
  }
  const std::set<std::string>& used() const { return used_; }

 private:
  void collect(const toml::table& t, const std::string& prefix,
               std::vector<std::string>& out) const {
    for (const auto& [k, v] : t) {
      std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      if (const toml::table* sub = v.as_table())
        collect(*sub, key, out);
      else if (!used_.count(key))
        out.push_back(key);
    }
  }
  const toml::table& root_;
  std::set<std::string> used_;
};

void require(bool ok, const std::string& key, double value, const std::string& allowed) {
  if (!ok)
    throw SceneError("scene field '" + key + "' = " + fmt(value) + " is out of range: allowed " +
                     allowed);
}

/// An integer field read in 64 bits and range-checked before it is narrowed to int, so that
/// a value beyond 32 bits (4294967297) is refused instead of wrapping to a small one.
int integer_in(FieldReader& in, const std::string& key, std::int64_t fallback, std::int64_t lo,
               std::int64_t hi, const std::string& allowed) {
  const std::int64_t v = in.integer(key, fallback);
  if (v < lo || v > hi)
    throw SceneError("scene field '" + key + "' = " + std::to_string(v) +
                     " is out of range: allowed " + allowed);
  return static_cast<int>(v);
}

/// `--set a.b=value`: the value is TOML (number, bool, array, quoted string); a bare word
/// such as `slit` is taken as a string so that shells need no extra quoting.
void apply_override(toml::table& root, const std::string& assignment) {
  auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw SceneError("--set expects key=value, got '" + assignment + "'");
  std::string key = assignment.substr(0, eq);
  std::string value = assignment.substr(eq + 1);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    parsed = toml::table{{"v", value}};
  }
  toml::table* t = &root;
  std::size_t start = 0;
  for (;;) {
    auto dot = key.find('.', start);
    std::string part = key.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (part.empty()) throw SceneError("--set key '" + key + "' has an empty component");
    if (dot == std::string::npos) {
      t->insert_or_assign(part, *parsed.get("v"));
      return;
    }
    auto* node = t->get(part);
    if (!node) {
      t->insert(part, toml::table{});
      node = t->get(part);
    }
    t = node->as_table();
    if (!t) throw SceneError("--set key '" + key + "': '" + part + "' is not a table");
    start = dot + 1;
  }
}

/// The immersed bodies (docs/immersed.md): plates normal to x and vertical cylinders. Each
/// must leave room for a sphere between it and the next surface, so no region is sealed off
/// by accident, and a cylinder must be small against the box (the event rules look for a
/// contact with the periodic image nearest to the sphere, which is the first one on its way
/// only while 4 (R + sigma/2) + 2 sigma <= the box side).
void read_bodies(FieldReader& in, Scene& s) {
  Bodies& b = s.bodies;
  const double sigma = s.diameter;
  const bool periodic = s.geometry == Geometry::bulk;
  b.plate_x = in.numbers("bodies.plate_x");
  b.plate_thickness = in.number("bodies.plate_thickness", 1.0);
  require(b.plate_thickness > 0 && b.plate_thickness <= 10 * sigma, "bodies.plate_thickness",
          b.plate_thickness, "(0, 10] diameters");
  b.plate_restitution = in.number("bodies.plate_restitution", 0.95);
  require(b.plate_restitution > 0 && b.plate_restitution <= 1, "bodies.plate_restitution",
          b.plate_restitution, "(0, 1]");
  const std::vector<double> cx = in.numbers("bodies.cylinder_x"), cy = in.numbers("bodies.cylinder_y");
  std::vector<double> radius = in.numbers("bodies.cylinder_radius");
  b.cylinder_restitution = in.number("bodies.cylinder_restitution", 0.95);
  require(b.cylinder_restitution > 0 && b.cylinder_restitution <= 1, "bodies.cylinder_restitution",
          b.cylinder_restitution, "(0, 1]");
  if (cx.size() != cy.size())
    throw SceneError("scene fields 'bodies.cylinder_x' (" + std::to_string(cx.size()) +
                     " values) and 'bodies.cylinder_y' (" + std::to_string(cy.size()) +
                     ") must have one value per cylinder");
  if (radius.empty() && !cx.empty()) radius = {1.0};
  if (radius.size() == 1) radius.resize(cx.size(), radius.front());
  if (!cx.empty() && radius.size() != cx.size())
    throw SceneError("scene field 'bodies.cylinder_radius' holds " + std::to_string(radius.size()) +
                     " values for " + std::to_string(cx.size()) +
                     " cylinders: allowed one value for all or one per cylinder");
  if (b.plate_x.size() + cx.size() > static_cast<std::size_t>(max_immersed_bodies))
    throw SceneError("scene fields 'bodies.plate_x' and 'bodies.cylinder_x' give " +
                     std::to_string(b.plate_x.size() + cx.size()) + " bodies: allowed at most " +
                     std::to_string(max_immersed_bodies) + " plates and cylinders together");
  const double w = b.plate_thickness, room = 1.01 * sigma;
  for (std::size_t k = 0; k < b.plate_x.size(); ++k) {
    const double x = b.plate_x[k];
    if (periodic)
      require(x >= 0 && x < s.Lx, "bodies.plate_x", x, "[0, geometry.L) (the plate's mid-plane)");
    else
      require(x - 0.5 * w >= room && x + 0.5 * w <= s.Lx - room, "bodies.plate_x", x,
              "[thickness/2 + 1.01, Lx - thickness/2 - 1.01] diameters (room for a sphere "
              "between the plate and each side wall)");
    if (k > 0)
      require(x - b.plate_x[k - 1] - w >= room, "bodies.plate_x", x,
              "increasing, each plate's faces at least 1.01 diameters from the previous one's");
  }
  if (periodic && b.plate_x.size() > 0)
    require(b.plate_x.front() + s.Lx - b.plate_x.back() - w >= room, "bodies.plate_x",
            b.plate_x.back(), "at least 1.01 diameters between the last plate's faces and the "
            "first plate's periodic image");
  const double side = std::min(s.Lx, s.Ly);
  for (std::size_t k = 0; k < cx.size(); ++k) {
    const ImmersedCylinder c{cx[k], cy[k], radius[k]};
    require(c.radius > 0 && 4 * (c.radius + 0.5 * sigma) + 2 * sigma <= side,
            "bodies.cylinder_radius", c.radius,
            "(0, (min(Lx, Ly) - 4) / 4] diameters (small against the box)");
    if (periodic)
      require(c.x >= 0 && c.x < s.Lx, "bodies.cylinder_x", c.x, "[0, Lx)");
    else
      require(c.x - c.radius >= room && c.x + c.radius <= s.Lx - room, "bodies.cylinder_x", c.x,
              "[radius + 1.01, Lx - radius - 1.01] (room between the cylinder and the side walls)");
    require(c.y >= 0 && c.y < s.Ly, "bodies.cylinder_y", c.y, "[0, Ly)");
    auto image = [](double d, double L) { return d - L * std::nearbyint(d / L); };
    for (const double xp : b.plate_x) {
      const double dx = periodic ? image(c.x - xp, s.Lx) : c.x - xp;
      require(std::abs(dx) - c.radius - 0.5 * w >= room, "bodies.cylinder_x", c.x,
              "at least radius + 1.01 diameters from every plate's faces");
    }
    for (const ImmersedCylinder& o : b.cylinders) {
      const double dx = periodic ? image(c.x - o.x, s.Lx) : c.x - o.x;
      const double dy = image(c.y - o.y, s.Ly);
      require(std::hypot(dx, dy) - c.radius - o.radius >= 0, "bodies.cylinder_x", c.x,
              "cylinders that do not overlap each other");
    }
    b.cylinders.push_back(c);
  }
  require(b.area(s.Ly) < 0.9 * s.Lx * s.Ly, "bodies.plate_thickness", b.plate_thickness,
          "bodies that leave at least a tenth of the box open");
}

/// What a scene with immersed bodies cannot have: estimators of an unobstructed box and the
/// soft-sphere engine (which has no contact law for the bodies).
void check_bodies_allowed(const Scene& s) {
  if (!s.bodies.any()) return;
  auto refuse = [](const std::string& key, const std::string& why) {
    throw SceneError("scene field '" + key + "' is not available with immersed bodies (" + why +
                     "); allowed without bodies.plate_x and bodies.cylinder_x");
  };
  if (s.engine != EngineKind::event_driven)
    refuse("run.engine", "the bodies are event-driven surfaces; allowed \"event-driven\"");
  const Observers& ob = s.observers;
  const std::string open_box = "its estimator assumes a box open everywhere";
  if (s.measures_correlation()) refuse("observers.correlation_times", open_box);
  if (ob.structure_factor) refuse("observers.structure_factor", open_box);
  if (ob.dynamic_structure_factor) refuse("observers.dynamic_structure_factor", open_box);
  if (ob.voronoi) refuse("observers.voronoi", open_box);
  if (ob.stress_profile_bins > 0)
    refuse("observers.stress_profile_bins", "the profile holds no body impulses");
}

Scene build(FieldReader& in) {
  Scene s;
  s.name = in.string("run.name", s.name);

  const std::string kind = in.string("geometry.kind", "bulk");
  if (kind == "bulk")
    s.geometry = Geometry::bulk;
  else if (kind == "slit")
    s.geometry = Geometry::slit;
  else
    throw SceneError("scene field 'geometry.kind' = '" + kind + "': allowed \"bulk\" or \"slit\"");

  s.diameter = in.number("particles.diameter", 1.0);
  require(s.diameter > 0 && std::isfinite(s.diameter), "particles.diameter", s.diameter, "> 0");
  s.mass = in.number("particles.mass", 1.0);
  require(s.mass > 0 && std::isfinite(s.mass), "particles.mass", s.mass, "> 0");

  // A periodic box holding immersed bodies may be a rectangle (plates span y: the fluid
  // outside them needs room in x); without bodies a bulk box is square (its estimators).
  const bool with_bodies = in.has("bodies.plate_x") || in.has("bodies.cylinder_x");
  if (s.geometry == Geometry::bulk && with_bodies && (in.has("geometry.Lx") || in.has("geometry.Ly"))) {
    if (in.has("geometry.L"))
      throw SceneError("scene fields 'geometry.L' and 'geometry.Lx'/'geometry.Ly' are exclusive: give one");
    s.Lx = in.number("geometry.Lx", 100.0);
    s.Ly = in.number("geometry.Ly", 100.0);
    require(s.Lx >= 3 * s.diameter && std::isfinite(s.Lx), "geometry.Lx", s.Lx,
            ">= 3 diameters (a periodic box needs three cells per side)");
    require(s.Ly >= 3 * s.diameter && std::isfinite(s.Ly), "geometry.Ly", s.Ly,
            ">= 3 diameters (a periodic box needs three cells per side)");
  } else if (s.geometry == Geometry::bulk) {
    if (in.has("geometry.Lx") || in.has("geometry.Ly"))
      throw SceneError("scene fields 'geometry.Lx'/'geometry.Ly' are for a slit or a box with immersed bodies; a bulk box is square: set 'geometry.L'");
    s.Lx = s.Ly = in.number("geometry.L", 100.0);
    require(s.Lx >= 3 * s.diameter && std::isfinite(s.Lx), "geometry.L", s.Lx,
            ">= 3 diameters (a periodic box needs three cells per side)");
  } else {
    if (in.has("geometry.L"))
      throw SceneError("scene field 'geometry.L' is for a bulk box; a slit takes 'geometry.Lx' and 'geometry.Ly'");
    s.Lx = in.number("geometry.Lx", 20.0);
    s.Ly = in.number("geometry.Ly", 400.0);
    // At Lx = diameter a sphere touches both walls at once: its wall collisions follow each
    // other at zero intervals and the run stalls at its start whatever collapse.tc is.
    require(s.Lx >= 1.01 * s.diameter && std::isfinite(s.Lx), "geometry.Lx", s.Lx,
            ">= 1.01 diameters (wall separation; at 1 diameter a sphere touches both walls and "
            "its wall collisions never advance time)");
    require(s.Ly >= 3 * s.diameter && std::isfinite(s.Ly), "geometry.Ly", s.Ly,
            ">= 3 diameters (periodic direction)");
  }
  // The cell grid indexes its cells (at least one diameter wide) with 32 bits.
  require(s.Lx * s.Ly <= 2e9 * s.diameter * s.diameter,
          s.geometry == Geometry::bulk ? "geometry.L" : "geometry.Ly", s.geometry == Geometry::bulk ? s.Lx : s.Ly,
          "a box of at most 2e9 square diameters (Lx Ly; the cell grid's 32-bit index)");
  s.Lz = in.number("geometry.Lz", 2.0);
  require(s.Lz > s.diameter && s.Lz <= 20 * s.diameter, "geometry.Lz", s.Lz,
          "(diameter, 20 diameters] (plate gap between inner surfaces)");

  read_bodies(in, s);

  // N or area density, not both; the hexagonal close packing of discs, 2/(sqrt(3) sigma^2),
  // bounds what a single layer can hold.
  const double rho_max = 2.0 / (std::sqrt(3.0) * s.diameter * s.diameter);
  const bool has_n = in.has("particles.N"), has_rho = in.has("particles.density");
  if (has_n && has_rho)
    throw SceneError("scene fields 'particles.N' and 'particles.density' are exclusive: give one");
  if (has_n) {
    const auto n = in.integer("particles.N", 0);
    require(n >= 1 && n <= 100'000'000, "particles.N", static_cast<double>(n), "[1, 1e8]");
    s.N = static_cast<std::size_t>(n);
  } else {
    const double rho = in.number("particles.density", 0.5);
    require(rho > 0 && rho <= rho_max, "particles.density", rho,
            "(0, " + fmt(rho_max) + "] per sigma^2 (hexagonal close packing)");
    // The count in floating point first: a huge box (L = 1e308) must not wrap the integer
    // (found by the parser fuzz target, scripts/fuzz.sh).
    const double n = std::round(rho * s.area());
    require(n >= 1, "particles.density", rho, "enough for at least one sphere in the box");
    require(n <= 100'000'000, "particles.density", rho,
            "at most 1e8 spheres in the box (particles.N's range); here " + fmt(n));
    s.N = static_cast<std::size_t>(n);
  }
  require(s.density() <= rho_max * (1 + 1e-12), "particles.N", static_cast<double>(s.N),
          "at most " + fmt(std::floor(rho_max * s.area())) + " spheres in this box (close packing)");

  Driving& d = s.driving;
  d.gravity = in.number("driving.gravity", 1.0);
  require(d.gravity >= 0 && d.gravity <= 1e6, "driving.gravity", d.gravity, "[0, 1e6]");
  d.omega = in.number("driving.omega", 50.0);
  require(d.omega > 0 && d.omega <= 1e6, "driving.omega", d.omega, "(0, 1e6]");
  const double a_max = 0.5 * (s.Lz - s.diameter);
  d.amplitude = in.number("driving.amplitude", 0.05);
  require(d.amplitude >= 0 && d.amplitude <= a_max, "driving.amplitude", d.amplitude,
          "[0, " + fmt(a_max) + "] (half the free height Lz - diameter)");
  d.quench_amplitude = in.optional_number("driving.quench_to");
  if (d.quench_amplitude)
    require(*d.quench_amplitude >= 0 && *d.quench_amplitude <= a_max, "driving.quench_to",
            *d.quench_amplitude, "[0, " + fmt(a_max) + "]");
  if (const toml::node* p = in.find("driving.phase")) {
    if (auto str = p->value_exact<std::string>()) {
      if (*str != "random")
        throw SceneError("scene field 'driving.phase' = '" + *str + "': allowed \"random\" or a number in [0, 2pi)");
    } else {
      d.phase = in.number("driving.phase", 0.0);
      require(*d.phase >= 0 && *d.phase < 2 * std::numbers::pi, "driving.phase", *d.phase, "[0, 2pi)");
    }
  }

  Restitution& e = s.restitution;
  e.pair = in.number("restitution.pair", 0.95);
  e.plate = in.number("restitution.plate", 0.95);
  e.wall = in.number("restitution.wall", 0.95);
  require(e.pair > 0 && e.pair <= 1, "restitution.pair", e.pair, "(0, 1]");
  require(e.plate > 0 && e.plate <= 1, "restitution.plate", e.plate, "(0, 1]");
  require(e.wall > 0 && e.wall <= 1, "restitution.wall", e.wall, "(0, 1]");

  const std::string rule = in.string("collapse.rule", "tc");
  if (rule != "tc")
    throw SceneError("scene field 'collapse.rule' = '" + rule + "': allowed \"tc\" (TC model)");
  s.collapse.tc = in.number("collapse.tc", 1e-4);
  require(s.collapse.tc >= 1e-9 && s.collapse.tc <= 1e-1, "collapse.tc", s.collapse.tc,
          "[1e-9, 0.1] tau0 (contact duration)");

  Protocol& pr = s.protocol;
  pr.equilibrate = in.number("protocol.equilibrate", 100.0);
  require(pr.equilibrate >= 0 && pr.equilibrate <= 1e9, "protocol.equilibrate", pr.equilibrate, "[0, 1e9]");
  pr.time = in.number("protocol.time", 100.0);
  require(pr.time > 0 && pr.time <= 1e9, "protocol.time", pr.time, "(0, 1e9]");
  pr.sample_interval = in.number("protocol.sample_interval", 0.5);
  require(pr.sample_interval >= 0 && pr.sample_interval <= pr.time, "protocol.sample_interval",
          pr.sample_interval, "[0, protocol.time]");
  pr.snapshots = in.numbers("protocol.snapshots");
  for (double t : pr.snapshots)
    require(t >= 0 && t <= pr.time, "protocol.snapshots", t, "[0, protocol.time]");
  std::sort(pr.snapshots.begin(), pr.snapshots.end());
  pr.realizations = integer_in(in, "protocol.realizations", 1, 1, 1'000'000, "[1, 1e6]");
  pr.branch_interval = in.number("protocol.branch_interval", 0.0);
  require(pr.branch_interval >= 0 && pr.branch_interval <= 1e9, "protocol.branch_interval",
          pr.branch_interval, "[0, 1e9] tau0 (0 = every realization equilibrates on its own)");
  pr.branch_chains = integer_in(in, "protocol.branch_chains", 16, 1, 1'000'000, "[1, 1e6]");

  const auto seed = in.integer("run.seed", 1);
  require(seed >= 0, "run.seed", static_cast<double>(seed), ">= 0");
  s.seed = static_cast<std::uint64_t>(seed);
  s.output = in.string("run.output", s.name + ".h5");
  if (s.output.empty()) throw SceneError("scene field 'run.output' must not be empty");
  const std::string engine = in.string("run.engine", "event-driven");
  if (engine == "event-driven" || engine == "edmd")
    s.engine = EngineKind::event_driven;
  else if (engine == "soft")
    s.engine = EngineKind::soft_sphere;
  else
    throw SceneError("scene field 'run.engine' = '" + engine + "': allowed \"event-driven\" or \"soft\"");
  s.threads = integer_in(in, "run.threads", 1, 1, 1024, "[1, 1024]");
  s.checkpoint_every = in.number("run.checkpoint_every", 0.0);
  require(s.checkpoint_every == 0 || (s.checkpoint_every >= 1e-3 && s.checkpoint_every <= 1e9),
          "run.checkpoint_every", s.checkpoint_every, "0 (off) or [1e-3, 1e9] tau0");
  s.checkpoint_wall = in.number("run.checkpoint_wall", 0.0);
  require(s.checkpoint_wall >= 0 && s.checkpoint_wall <= 1e9, "run.checkpoint_wall",
          s.checkpoint_wall, "0 (at every checkpoint time) or (0, 1e9] seconds");

  if (s.engine == EngineKind::soft_sphere && s.checkpoint_every > 0)
    throw SceneError("scene field 'run.checkpoint_every' = " + fmt(s.checkpoint_every) +
                     ": checkpoint times need the event-driven engine (the soft engine's time "
                     "step is derived from both amplitudes and is not rebuilt at a checkpoint "
                     "time); allowed 0 with run.engine = \"soft\" (run.checkpoint_wall still "
                     "checkpoints at realization ends)");

  SoftParams& so = s.soft;
  const std::string spring = in.string("soft.spring", "linear");
  if (spring == "linear")
    so.spring = SoftSpring::linear;
  else if (spring == "hertz")
    so.spring = SoftSpring::hertz;
  else
    throw SceneError("scene field 'soft.spring' = '" + spring + "': allowed \"linear\" or \"hertz\"");
  so.stiffness = in.optional_number("soft.stiffness");
  if (so.stiffness) require(*so.stiffness > 0, "soft.stiffness", *so.stiffness, "> 0");
  so.max_overlap = in.number("soft.max_overlap", 0.01);
  require(so.max_overlap > 0 && so.max_overlap <= 0.2, "soft.max_overlap", so.max_overlap,
          "(0, 0.2] sigma");
  so.impact_speed = in.number("soft.impact_speed", 0.0);
  require(so.impact_speed >= 0, "soft.impact_speed", so.impact_speed, ">= 0 (0 = automatic)");
  so.dt = in.optional_number("soft.dt");
  if (so.dt) require(*so.dt > 0 && *so.dt <= 1, "soft.dt", *so.dt, "(0, 1] tau0");
  so.steps_per_contact = in.number("soft.steps_per_contact", 50.0);
  require(so.steps_per_contact >= 1 && so.steps_per_contact <= 1e6, "soft.steps_per_contact",
          so.steps_per_contact, "[1, 1e6]");
  so.skin = in.number("soft.skin", 0.3);
  require(so.skin > 0 && so.skin <= 5, "soft.skin", so.skin, "(0, 5] sigma");

  Observers& ob = s.observers;
  ob.time_series = in.boolean("observers.time_series", true);
  ob.density_profile_bins =
      integer_in(in, "observers.density_profile_bins", 0, 0, 100000, "[0, 100000]");
  ob.correlation_times = in.numbers("observers.correlation_times");
  std::sort(ob.correlation_times.begin(), ob.correlation_times.end());
  for (double t : ob.correlation_times)
    require(t >= 0 && t <= pr.time, "observers.correlation_times", t, "[0, protocol.time]");
  const std::string grid = in.string("observers.correlation_grid", "explicit");
  if (grid == "explicit")
    ob.correlation_grid = CorrelationGrid::explicit_times;
  else if (grid == "fronts")
    ob.correlation_grid = CorrelationGrid::fronts;
  else
    throw SceneError("scene field 'observers.correlation_grid' = '" + grid +
                     "': allowed \"explicit\" (the list observers.correlation_times) or \"fronts\"");
  if (ob.correlation_grid == CorrelationGrid::fronts && !ob.correlation_times.empty())
    throw SceneError("scene fields 'observers.correlation_times' and 'observers.correlation_grid' "
                     "= \"fronts\" exclude each other: give the times or let the fronts grid "
                     "plan them");
  ob.correlation_front_speed = in.number("observers.correlation_front_speed", 0.0);
  require(ob.correlation_front_speed >= 0 && ob.correlation_front_speed <= 1e6,
          "observers.correlation_front_speed", ob.correlation_front_speed,
          "[0, 1e6] sigma/tau0 (0 = estimated from the driving)");
  ob.correlation_points_per_decade =
      in.number("observers.correlation_points_per_decade", 20.0);
  require(ob.correlation_points_per_decade >= 1 && ob.correlation_points_per_decade <= 1000,
          "observers.correlation_points_per_decade", ob.correlation_points_per_decade, "[1, 1000]");
  ob.correlation_late_points =
      integer_in(in, "observers.correlation_late_points", 0, 0, 1000, "[0, 1000]");
  ob.correlation_window_fraction = in.number("observers.correlation_window_fraction", 0.1);
  require(ob.correlation_window_fraction >= 0 && ob.correlation_window_fraction <= 0.1,
          "observers.correlation_window_fraction", ob.correlation_window_fraction,
          "[0, 0.1] (time bin width / t)");
  ob.correlation_dr = in.number("observers.correlation_dr", 0.1);
  require(ob.correlation_dr > 0 && ob.correlation_dr <= 10, "observers.correlation_dr",
          ob.correlation_dr, "(0, 10] sigma");
  ob.correlation_window = in.number("observers.correlation_window", 0.0);
  require(ob.correlation_window >= 0 && ob.correlation_window <= pr.time,
          "observers.correlation_window", ob.correlation_window, "[0, protocol.time]");
  ob.correlation_samples =
      integer_in(in, "observers.correlation_samples", 1, 1, 10000, "[1, 10000]");
  ob.correlation_wide_from = in.number("observers.correlation_wide_from", 4.0);
  require(ob.correlation_wide_from >= ob.correlation_dr && ob.correlation_wide_from <= 1e6,
          "observers.correlation_wide_from", ob.correlation_wide_from,
          "[observers.correlation_dr, 1e6] sigma");
  ob.correlation_relative_width = in.number("observers.correlation_relative_width", 0.05);
  require(ob.correlation_relative_width > 0 && ob.correlation_relative_width <= 1,
          "observers.correlation_relative_width", ob.correlation_relative_width, "(0, 1]");
  // The baseline is resolved here, so that the stored scene says what ran.
  const bool correlation_on = s.measures_correlation();
  ob.correlation_baseline_samples =
      integer_in(in, "observers.correlation_baseline_samples", -1, -1, 10000,
                 "[-1, 10000] (-1 = 8 for a quench, 0 otherwise)");
  if (ob.correlation_baseline_samples < 0)
    ob.correlation_baseline_samples = correlation_on && s.is_quench() ? 8 : 0;
  ob.correlation_baseline_window = in.number("observers.correlation_baseline_window", 0.0);
  require(ob.correlation_baseline_window >= 0 && ob.correlation_baseline_window <= 1e9,
          "observers.correlation_baseline_window", ob.correlation_baseline_window,
          "[0, 1e9] tau0 (0 = ten collision times at A_I)");
  if (ob.correlation_baseline_samples > 0 && ob.correlation_baseline_window == 0.0) {
    const double tau_c = 1.0 / estimate_steady_state(s, s.driving.amplitude).collision_rate;
    ob.correlation_baseline_window = std::min(10.0 * tau_c, pr.equilibrate);
    if (pr.branch_interval > 0)
      ob.correlation_baseline_window = std::min(ob.correlation_baseline_window, pr.branch_interval);
  }
  if (ob.correlation_baseline_samples > 0) {
    require(ob.correlation_baseline_window > 0 && ob.correlation_baseline_window <= pr.equilibrate,
            "observers.correlation_baseline_window", ob.correlation_baseline_window,
            "(0, protocol.equilibrate]: the baseline is sampled before the quench");
    if (pr.branch_interval > 0)
      require(ob.correlation_baseline_window <= pr.branch_interval,
              "observers.correlation_baseline_window", ob.correlation_baseline_window,
              "(0, protocol.branch_interval]: a branch's baseline lies after the previous branch");
  }
  ob.structure_factor = in.boolean("observers.structure_factor", false);
  ob.structure_factor_interval = in.number("observers.structure_factor_interval", 1.0);
  require(ob.structure_factor_interval > 0 &&
              (!ob.structure_factor || ob.structure_factor_interval <= pr.time),
          "observers.structure_factor_interval", ob.structure_factor_interval, "(0, protocol.time]");
  ob.structure_factor_k_max = in.number("observers.structure_factor_k_max", 2 * std::numbers::pi);
  require(ob.structure_factor_k_max > 0 && ob.structure_factor_k_max <= 50,
          "observers.structure_factor_k_max", ob.structure_factor_k_max, "(0, 50] per sigma");
  ob.dynamic_structure_factor = in.boolean("observers.dynamic_structure_factor", false);
  ob.dynamic_interval = in.number("observers.dynamic_interval", 0.1);
  require(ob.dynamic_interval > 0 &&
              (!ob.dynamic_structure_factor || ob.dynamic_interval <= pr.time / 8),
          "observers.dynamic_interval",
          ob.dynamic_interval, "(0, protocol.time / 8] (at least 8 samples)");
  ob.dynamic_shells = integer_in(in, "observers.dynamic_shells", 3, 1, 400, "[1, 400]");
  // Up to 400 shells: c(k) over a useful k range in the large boxes (L = 200: k <= 0.4 is
  // about 100 shells); each costs a few complex products per sphere and sample.
  require(ob.dynamic_shells >= 1 && ob.dynamic_shells <= 400, "observers.dynamic_shells",
          ob.dynamic_shells, "[1, 400]");
  ob.msd = in.boolean("observers.msd", false);
  ob.msd_interval = in.number("observers.msd_interval", 0.5);
  require(ob.msd_interval > 0 && (!ob.msd || ob.msd_interval <= pr.time / 4), "observers.msd_interval",
          ob.msd_interval, "(0, protocol.time / 4] (at least 4 frames)");
  ob.msd_particles = integer_in(in, "observers.msd_particles", 10000, 1, 100'000'000, "[1, 1e8]");
  ob.collisions = in.boolean("observers.collisions", true);
  ob.voronoi = in.boolean("observers.voronoi", false);
  ob.stress_profile_bins = integer_in(in, "observers.stress_profile_bins", 0, 0, 100000,
                                      "[0, 100000] (0 = off)");
  if (ob.stress_profile_bins > 0 && s.engine != EngineKind::event_driven)
    throw SceneError("scene field 'observers.stress_profile_bins' = " +
                     std::to_string(ob.stress_profile_bins) +
                     ": the stress profile needs run.engine = \"event-driven\" (the soft-sphere "
                     "engine has no collision impulses to deposit); allowed 0 with the soft engine");
  ob.stress_profile_interval = in.number("observers.stress_profile_interval", 0.5);
  require(ob.stress_profile_interval > 0 &&
              (ob.stress_profile_bins == 0 || ob.stress_profile_interval <= pr.time),
          "observers.stress_profile_interval", ob.stress_profile_interval,
          "(0, protocol.time] tau0");
  if (s.geometry != Geometry::bulk && (ob.structure_factor || ob.dynamic_structure_factor))
    throw SceneError("scene fields 'observers.structure_factor' and "
                     "'observers.dynamic_structure_factor' need a periodic (bulk) box");
  check_bodies_allowed(s);

  in.reject_unknown();
  return s;
}

}  // namespace

Scene parse_scene(const std::string& toml_text, const std::string& source_name,
                  const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& err) {
    std::ostringstream os;
    os << "malformed TOML in " << source_name << " at line " << err.source().begin.line
       << ", column " << err.source().begin.column << ": " << err.description();
    throw SceneError(os.str());
  }
  for (const auto& o : overrides) apply_override(root, o);
  FieldReader reader(root);
  return build(reader);
}

std::set<std::string> scene_keys_read(const std::string& toml_text) {
  toml::table root = toml::parse(toml_text, std::string_view("scene_keys_read"));
  FieldReader reader(root);
  (void)build(reader);
  return reader.used();
}

std::vector<std::pair<std::string, SceneValue>> scene_parameters(const Scene& scene) {
  std::vector<std::pair<std::string, SceneValue>> out;
  for (const auto& [key, text] : scene_flatten(scene)) {
    const SceneKey* k = find_scene_key(key);
    if (!text.empty() && text.front() == '"') {
      out.emplace_back(key, text.substr(1, text.size() - 2));
      continue;
    }
    const toml::table t = toml::parse("v = " + text);
    const toml::node& v = *t.get("v");
    const KeyType type = k ? k->type : KeyType::string;
    switch (type) {
      case KeyType::integer: out.emplace_back(key, *v.value<std::int64_t>()); break;
      case KeyType::number: out.emplace_back(key, *v.value<double>()); break;
      case KeyType::boolean: out.emplace_back(key, *v.value<bool>()); break;
      case KeyType::numbers: {
        std::vector<double> a;
        for (const auto& e : *v.as_array()) a.push_back(*e.value<double>());
        out.emplace_back(key, std::move(a));
        break;
      }
      case KeyType::string: out.emplace_back(key, text); break;
    }
  }
  return out;
}

std::string read_scene_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw SceneError("scene '" + path + "' is a directory: give a scene file (TOML), e.g. " +
                     "scenes/default.toml");
  std::ifstream in(path);
  if (!in) throw SceneError("cannot read scene file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw SceneError("cannot read scene file '" + path + "'");
  std::string text = ss.str();
  // A file without a single key would silently run every default: refused.
  toml::table root;
  try {
    root = toml::parse(text, path);
  } catch (const toml::parse_error&) {
    return text;  // parse_scene names the line and column
  }
  if (root.empty())
    throw SceneError("scene file '" + path + "' is empty (no scene keys): it would run the "
                     "default scene; give at least one key, e.g. [geometry] kind = \"bulk\"");
  return text;
}

Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides) {
  return parse_scene(read_scene_file(path), path, overrides);
}

std::vector<std::pair<std::string, std::string>> scene_flatten(const Scene& s) {
  std::vector<std::pair<std::string, std::string>> f;
  auto num = [&](const std::string& k, double v) { f.emplace_back(k, fmt(v)); };
  auto str = [&](const std::string& k, const std::string& v) { f.emplace_back(k, "\"" + v + "\""); };
  auto arr = [&](const std::string& k, const std::vector<double>& v) {
    std::string a = "[";
    for (std::size_t i = 0; i < v.size(); ++i) a += (i ? ", " : "") + fmt(v[i]);
    f.emplace_back(k, a + "]");
  };
  auto boolean = [&](const std::string& k, bool v) { f.emplace_back(k, v ? "true" : "false"); };
  str("geometry.kind", to_string(s.geometry));
  if (s.geometry == Geometry::bulk && s.Lx == s.Ly) {
    num("geometry.L", s.Lx);
  } else {
    num("geometry.Lx", s.Lx);
    num("geometry.Ly", s.Ly);
  }
  num("geometry.Lz", s.Lz);
  f.emplace_back("particles.N", std::to_string(s.N));
  num("particles.diameter", s.diameter);
  num("particles.mass", s.mass);
  num("driving.gravity", s.driving.gravity);
  num("driving.omega", s.driving.omega);
  num("driving.amplitude", s.driving.amplitude);
  if (s.driving.quench_amplitude) num("driving.quench_to", *s.driving.quench_amplitude);
  if (s.driving.phase)
    num("driving.phase", *s.driving.phase);
  else
    str("driving.phase", "random");
  num("restitution.pair", s.restitution.pair);
  num("restitution.plate", s.restitution.plate);
  num("restitution.wall", s.restitution.wall);
  str("collapse.rule", "tc");
  num("collapse.tc", s.collapse.tc);
  num("protocol.equilibrate", s.protocol.equilibrate);
  num("protocol.time", s.protocol.time);
  num("protocol.sample_interval", s.protocol.sample_interval);
  arr("protocol.snapshots", s.protocol.snapshots);
  f.emplace_back("protocol.realizations", std::to_string(s.protocol.realizations));
  num("protocol.branch_interval", s.protocol.branch_interval);
  f.emplace_back("protocol.branch_chains", std::to_string(s.protocol.branch_chains));
  str("run.name", s.name);
  f.emplace_back("run.seed", std::to_string(s.seed));
  str("run.output", s.output);
  str("run.engine", to_string(s.engine));
  f.emplace_back("run.threads", std::to_string(s.threads));
  num("run.checkpoint_every", s.checkpoint_every);
  num("run.checkpoint_wall", s.checkpoint_wall);
  str("soft.spring", s.soft.spring == SoftSpring::linear ? "linear" : "hertz");
  if (s.soft.stiffness) num("soft.stiffness", *s.soft.stiffness);
  num("soft.max_overlap", s.soft.max_overlap);
  num("soft.impact_speed", s.soft.impact_speed);
  if (s.soft.dt) num("soft.dt", *s.soft.dt);
  num("soft.steps_per_contact", s.soft.steps_per_contact);
  num("soft.skin", s.soft.skin);
  boolean("observers.time_series", s.observers.time_series);
  f.emplace_back("observers.density_profile_bins", std::to_string(s.observers.density_profile_bins));
  str("observers.correlation_grid",
      s.observers.correlation_grid == CorrelationGrid::fronts ? "fronts" : "explicit");
  arr("observers.correlation_times", s.observers.correlation_times);
  num("observers.correlation_front_speed", s.observers.correlation_front_speed);
  num("observers.correlation_points_per_decade", s.observers.correlation_points_per_decade);
  f.emplace_back("observers.correlation_late_points",
                 std::to_string(s.observers.correlation_late_points));
  num("observers.correlation_window_fraction", s.observers.correlation_window_fraction);
  num("observers.correlation_dr", s.observers.correlation_dr);
  num("observers.correlation_window", s.observers.correlation_window);
  f.emplace_back("observers.correlation_samples", std::to_string(s.observers.correlation_samples));
  num("observers.correlation_wide_from", s.observers.correlation_wide_from);
  num("observers.correlation_relative_width", s.observers.correlation_relative_width);
  f.emplace_back("observers.correlation_baseline_samples",
                 std::to_string(s.observers.correlation_baseline_samples));
  num("observers.correlation_baseline_window", s.observers.correlation_baseline_window);
  boolean("observers.structure_factor", s.observers.structure_factor);
  num("observers.structure_factor_interval", s.observers.structure_factor_interval);
  num("observers.structure_factor_k_max", s.observers.structure_factor_k_max);
  boolean("observers.dynamic_structure_factor", s.observers.dynamic_structure_factor);
  num("observers.dynamic_interval", s.observers.dynamic_interval);
  f.emplace_back("observers.dynamic_shells", std::to_string(s.observers.dynamic_shells));
  boolean("observers.msd", s.observers.msd);
  num("observers.msd_interval", s.observers.msd_interval);
  f.emplace_back("observers.msd_particles", std::to_string(s.observers.msd_particles));
  boolean("observers.collisions", s.observers.collisions);
  boolean("observers.voronoi", s.observers.voronoi);
  // Written only when on, so that files of runs without the stress profile keep their
  // /parameters unchanged (and merge with files written before the field existed).
  if (s.observers.stress_profile_bins > 0) {
    f.emplace_back("observers.stress_profile_bins", std::to_string(s.observers.stress_profile_bins));
    num("observers.stress_profile_interval", s.observers.stress_profile_interval);
  }
  // Likewise the bodies: only scenes that have them list them.
  const Bodies& b = s.bodies;
  if (!b.plate_x.empty()) {
    arr("bodies.plate_x", b.plate_x);
    num("bodies.plate_thickness", b.plate_thickness);
    num("bodies.plate_restitution", b.plate_restitution);
  }
  if (!b.cylinders.empty()) {
    std::vector<double> x, y, r;
    for (const ImmersedCylinder& c : b.cylinders) {
      x.push_back(c.x);
      y.push_back(c.y);
      r.push_back(c.radius);
    }
    arr("bodies.cylinder_x", x);
    arr("bodies.cylinder_y", y);
    arr("bodies.cylinder_radius", r);
    num("bodies.cylinder_restitution", b.cylinder_restitution);
  }
  return f;
}

std::string scene_to_toml(const Scene& s) {
  std::string out, section;
  for (const auto& [key, value] : scene_flatten(s)) {
    const auto dot = key.find('.');
    const std::string sec = key.substr(0, dot);
    if (sec != section) {
      out += (out.empty() ? "[" : "\n[") + sec + "]\n";
      section = sec;
    }
    out += key.substr(dot + 1) + " = " + value + "\n";
  }
  return out;
}

}  // namespace shaker
