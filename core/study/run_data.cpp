#include "core/study/run_data.hpp"

#include "core/io/h5md_reader.hpp"
#include "core/run/statistics.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker::study {

namespace {

Series read_series(const io::H5mdReader& r, const std::string& name) {
  Series s;
  const std::string g = "/results/" + name;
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
  d.collision_rate_series = read_series(r, "collision_rate");
  d.contact_distance_series = read_series(r, "contact_distance");
  if (r.is_group("/results"))
    for (const std::string& name : r.list("/results"))
      if (name.rfind("plate", 0) == 0 || name.rfind("cylinder", 0) == 0)
        d.bodies[name] = read_series(r, name);
  const std::string pc = "/results/pair_correlation/";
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
    auto rows = [&](const std::string& path, std::size_t width) {
      const std::vector<double> v = r.read_doubles(path);
      std::vector<std::vector<double>> out;
      for (std::size_t i = 0; i * width < v.size() && width > 0; ++i)
        out.emplace_back(v.begin() + i * width, v.begin() + (i + 1) * width);
      return out;
    };
    if (r.exists(pc + "wide/r")) {
      c.wide_r = r.read_doubles(pc + "wide/r");
      c.wide_lower = r.read_doubles(pc + "wide/r_lower");
      c.wide_upper = r.read_doubles(pc + "wide/r_upper");
      const std::size_t nw = c.wide_r.size();
      c.wide_h = rows(pc + "wide/value", nw);
      c.wide_error = rows(pc + "wide/error", nw);
      if (r.exists(pc + "wide/delta")) {
        c.delta = rows(pc + "wide/delta", nw);
        c.delta_error = rows(pc + "wide/delta_error", nw);
        c.delta_covariance = rows(pc + "wide/delta_covariance", nw * nw);
      }
    }
    if (r.exists(pc + "baseline/value")) {
      c.baseline_r = c.r;
      c.baseline = r.read_doubles(pc + "baseline/value");
      c.baseline_error = r.read_doubles(pc + "baseline/error");
    }
  }
  d.s0 =
      read_scalar(r, "/results/structure_factor/s0", "/results/structure_factor/s0_error");
  d.diffusion = read_scalar(r, "/results/msd/d", "/results/msd/d_error");
  const std::string dsf = "/results/dynamic_structure_factor/";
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
      read_scalar(r, "/results/collisions/rate", "/results/collisions/rate_error");
  d.contact_distance = read_scalar(r, "/results/collisions/contact_distance",
                                   "/results/collisions/contact_distance_error");
  const std::string sp = "/results/stress_profile/";
  if (r.exists(sp + "xx_mean")) {
    StressProfileSummary st;
    const bool slit = d.scene.geometry == Geometry::slit;
    const std::string test = slit ? "balance/" : "isotropy/";
    auto one = [&](const std::string& name) { return r.read_doubles(sp + name).at(0); };
    st.xx_mean = {one("xx_mean"), one("xx_mean_error")};
    st.yy_mean = {one("yy_mean"), one("yy_mean_error")};
    if (slit) st.pressure_wall = {one("pressure_wall"), one("pressure_wall_error")};
    st.residual = {one(test + "residual"), one(test + "residual_error")};
    st.uniform_chi2 = one("uniform_xx/chi2");
    st.uniform_dof = one("uniform_xx/dof");
    st.uniform_p = one("uniform_xx/p_value");
    st.balance_chi2 = one(test + "chi2");
    st.balance_dof = one(test + "dof");
    st.balance_p = one(test + "p_value");
    d.stress = st;
  }
  if (r.exists("/results/density_profile/value")) {
    d.rho_z_z = r.read_doubles("/results/density_profile/z");
    d.rho_z = r.read_doubles("/results/density_profile/value");
  }
  return d;
}

Measured steady_mean(const Series& s, double t_min) {
  std::vector<double> v;
  for (std::size_t i = 0; i < s.t.size(); ++i)
    if (s.t[i] >= t_min) v.push_back(s.value[i]);
  const BlockingResult m = blocking_average(v);
  Measured out;
  out.value = m.mean;
  out.error = std::isfinite(m.stderr_) ? m.stderr_ : 0.0;
  return out;
}

Stationarity stationarity(const Series& s) {
  Stationarity out;
  const std::size_t n = s.value.size(), h = n / 2;
  if (h < 8) return out;
  const std::span<const double> v(s.value);
  const BlockingResult a = blocking_average(v.first(h)), b = blocking_average(v.last(n - h));
  out.drift = b.mean - a.mean;
  out.error = std::hypot(a.stderr_, b.stderr_);
  out.converged = blocking_average(v).converged;
  return out;
}

}  // namespace shaker::study
