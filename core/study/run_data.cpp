#include "core/study/run_data.hpp"

#include "core/io/h5md_reader.hpp"
#include "core/run/statistics.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker::study {

namespace {

Series read_series(const io::H5mdReader& r, const std::string& name) {
  Series s;
  const std::string g = "/observables/" + name;
  if (!r.exists(g + "/value")) return s;
  s.t = r.read_doubles(g + "/time");
  s.value = r.read_doubles(g + "/value");
  if (r.exists(g + "/error")) s.error = r.read_doubles(g + "/error");
  return s;
}

std::optional<Measured> read_scalar(const io::H5mdReader& r, const std::string& value,
                                    const std::string& error) {
  if (!r.exists(value)) return std::nullopt;
  Measured m;
  m.value = r.read_doubles(value).at(0);
  if (r.exists(error)) m.error = r.read_doubles(error).at(0);
  return m;
}

}  // namespace

RunData load_run(const std::string& path) {
  io::H5mdReader r(path);
  if (!r.exists("/parameters/scene_toml"))
    throw std::runtime_error("'" + path + "' is not a shaker output (no /parameters/scene_toml)");
  RunData d;
  d.path = path;
  d.scene = parse_scene(r.read_string("/parameters/scene_toml"), path + ":/parameters");
  if (r.has_attribute("/", "realizations"))
    d.realizations = static_cast<int>(r.read_double_attribute("/", "realizations"));
  if (r.has_attribute("/", "summary_json"))
    d.summary = nlohmann::json::parse(r.read_string_attribute("/", "summary_json"));
  d.temperature = read_series(r, "temperature");
  d.temperature_z = read_series(r, "temperature_z");
  d.pressure_internal = read_series(r, "pressure_internal");
  d.pressure_wall = read_series(r, "pressure_wall");
  const std::string pc = "/observables/pair_correlation/";
  if (r.exists(pc + "value")) {
    CorrelationData& c = d.correlation;
    c.r = r.read_doubles(pc + "r");
    c.t = r.read_doubles(pc + "time");
    const auto v = r.read_doubles(pc + "value"), e = r.read_doubles(pc + "error");
    const std::size_t nb = c.r.size();
    for (std::size_t i = 0; i < c.t.size(); ++i) {
      c.h.emplace_back(v.begin() + i * nb, v.begin() + (i + 1) * nb);
      c.error.emplace_back(e.begin() + i * nb, e.begin() + (i + 1) * nb);
    }
    c.offset = r.read_doubles(pc + "offset");
    c.offset_error = r.read_doubles(pc + "offset_error");
  }
  d.s0 =
      read_scalar(r, "/observables/structure_factor/s0", "/observables/structure_factor/s0_error");
  d.diffusion = read_scalar(r, "/observables/msd/d", "/observables/msd/d_error");
  const std::string dsf = "/observables/dynamic_structure_factor/";
  if (r.exists(dsf + "c_shell")) {
    SoundShells& s = d.sound;
    s.k = r.read_doubles(dsf + "k");
    s.omega = r.read_doubles(dsf + "omega_peak");
    s.omega_error = r.read_doubles(dsf + "omega_peak_error");
    s.c = r.read_doubles(dsf + "c_shell");
    s.c_error = r.read_doubles(dsf + "c_shell_error");
    s.found = r.read_doubles(dsf + "found");
    double found = 0;
    for (double x : s.found) found += x;
    if (found > 0) s.c_origin_fit = read_scalar(r, dsf + "c_origin_fit", dsf + "c_origin_fit_error");
  }
  if (r.exists("/ensemble/temperature/realizations")) {
    const auto v = r.read_doubles("/ensemble/temperature/realizations");
    const std::size_t nb = d.temperature.t.size();
    for (std::size_t i = 0; nb > 0 && i + nb <= v.size(); i += nb)
      d.temperature_rows.emplace_back(v.begin() + long(i), v.begin() + long(i + nb));
    if (r.exists("/ensemble/realizations/stream"))
      d.streams = r.read_doubles("/ensemble/realizations/stream");
  }
  d.collision_rate =
      read_scalar(r, "/observables/collisions/rate", "/observables/collisions/rate_error");
  d.contact_distance = read_scalar(r, "/observables/collisions/contact_distance",
                                   "/observables/collisions/contact_distance_error");
  if (r.exists("/observables/density_profile/value")) {
    d.rho_z_z = r.read_doubles("/observables/density_profile/z");
    d.rho_z = r.read_doubles("/observables/density_profile/value");
  }
  return d;
}

Measured steady_mean(const Series& s, double t_min) {
  std::vector<double> v;
  for (std::size_t i = 0; i < s.t.size(); ++i)
    if (s.t[i] >= t_min) v.push_back(s.value[i]);
  const MeanError m = block_average(v);
  Measured out;
  out.value = m.mean;
  out.error = std::isfinite(m.stderr_) ? m.stderr_ : 0.0;
  return out;
}

}  // namespace shaker::study
