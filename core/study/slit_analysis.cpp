#include "core/study/slit_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include "core/observe/observer.hpp"

namespace shaker::study {

using observe::json_number;

namespace {

bool all_positive(const std::vector<double>& v) {
  return !v.empty() && std::all_of(v.begin(), v.end(), [](double x) { return x > 0; });
}

}  // namespace

namespace {

/// P = rho T + P_int per time bin (the trace of the pressure tensor, kinetic + collisional).
Series total_pressure(const RunData& r) {
  Series p;
  const Series &t = r.temperature, &q = r.pressure_internal;
  if (t.empty() || q.empty() || t.t.size() != q.t.size()) return p;
  const double rho = r.scene.density();
  const bool err = t.error.size() == t.t.size() && q.error.size() == q.t.size();
  for (std::size_t i = 0; i < t.t.size(); ++i) {
    p.t.push_back(t.t[i]);
    p.value.push_back(rho * t.value[i] + q.value[i]);
    if (err) p.error.push_back(std::hypot(rho * t.error[i], q.error[i]));
  }
  return p;
}

/// The time series of quantity q of run r (empty if it has none or q is not one).
Series series_of(const RunData& r, const std::string& q) {
  if (q == "temperature") return r.temperature;
  if (q == "pressure_internal") return r.pressure_internal;
  if (q == "pressure_wall") return r.pressure_wall;
  if (q == "pressure_total") return total_pressure(r);
  return {};
}

/// The steady value of quantity q of run r, if it has it.
std::optional<Measured> steady_value(const RunData& r, const std::string& q) {
  if (q == "pressure_xx") return r.stress ? std::optional<Measured>(r.stress->xx_mean) : std::nullopt;
  const Series s = series_of(r, q);
  return s.empty() ? std::nullopt : std::optional<Measured>(steady_mean(s));
}

}  // namespace

SlitSteadyResult analyse_slit_steady(const std::vector<const RunData*>& runs, const RunData* bulk) {
  SlitSteadyResult out;
  if (runs.empty()) return out;
  out.amplitude = runs.front()->final_amplitude();
  for (const char* q : {"temperature", "pressure_internal", "pressure_wall", "pressure_total",
                        "pressure_xx"}) {
    FiniteSizeResult f;
    f.quantity = q;
    for (const RunData* r : runs) {
      const std::optional<Measured> m = steady_value(*r, q);
      if (!m) continue;
      f.lx.push_back(r->scene.Lx);
      f.value.push_back(m->value);
      f.error.push_back(m->error);
      const Series s = series_of(*r, q);
      f.stationarity.push_back(s.empty() ? std::nullopt
                                         : std::optional<Stationarity>(stationarity(s)));
    }
    std::vector<double> distinct(f.lx);
    std::sort(distinct.begin(), distinct.end());
    distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
    if (distinct.size() < 2) continue;
    f.fit = analysis::fit_finite_size(f.lx, f.value,
                                      all_positive(f.error) ? f.error : std::vector<double>{});
    if (bulk && std::string(q) != "pressure_wall") {
      // The bulk is isotropic: its P_xx is its P where it has no stress profile.
      std::optional<Measured> b = steady_value(*bulk, q);
      if (!b && std::string(q) == "pressure_xx") b = steady_value(*bulk, "pressure_total");
      if (b) {
        f.bulk = b;
        const double e = std::hypot(f.fit.y_bulk_error, f.bulk->error);
        f.pull = e > 0 ? (f.fit.y_bulk - f.bulk->value) / e : 0.0;
      }
    }
    out.fits.push_back(std::move(f));
  }
  for (const RunData* r : runs)
    if (r->stress) out.balance.push_back({r->scene.Lx, *r->stress});
  return out;
}

Series extrapolate_to_bulk(const std::vector<double>& lx,
                           const std::vector<const Series*>& series) {
  Series out;
  if (series.empty()) return out;
  const std::size_t nt = series.front()->t.size();
  for (const Series* s : series)
    if (s->t.size() != nt)
      throw std::invalid_argument("extrapolate_to_bulk: series of different lengths");
  bool weighted = true;
  for (const Series* s : series) weighted = weighted && s->error.size() == nt;
  std::vector<double> u(lx.size());
  for (std::size_t i = 0; i < lx.size(); ++i) u[i] = 1.0 / lx[i];
  for (std::size_t j = 0; j < nt; ++j) {
    std::vector<double> y, e;
    bool ok = weighted;
    for (const Series* s : series) {
      y.push_back(s->value[j]);
      if (weighted) {
        e.push_back(s->error[j]);
        ok = ok && s->error[j] > 0;
      }
    }
    const analysis::LinearFit f = analysis::fit_linear(u, y, ok ? e : std::vector<double>{});
    out.t.push_back(series.front()->t[j]);
    out.value.push_back(f.a);
    out.error.push_back(f.a_error);
  }
  return out;
}

std::vector<analysis::Extremum> all_extrema(const std::vector<double>& t,
                                            const std::vector<double>& y,
                                            const std::vector<double>& error, double half_width,
                                            double n_sigma) {
  std::vector<analysis::Extremum> out;
  double t_hi = std::numeric_limits<double>::infinity();
  for (int guard = 0; guard < 100; ++guard) {
    std::vector<double> tt, yy, ee;
    for (std::size_t i = 0; i < t.size(); ++i)
      if (t[i] < t_hi) {
        tt.push_back(t[i]);
        yy.push_back(y[i]);
        if (!error.empty()) ee.push_back(error[i]);
      }
    if (tt.size() < 5) break;
    const analysis::Extremum e = analysis::rightmost_extremum(
        tt, yy, ee, -std::numeric_limits<double>::infinity(), half_width, n_sigma);
    if (!e.found) break;
    out.insert(out.begin(), e);
    t_hi = e.r - half_width;
  }
  return out;
}

SlitQuenchResult analyse_slit_quench(const std::vector<const RunData*>& in,
                                     const SlitQuenchOptions& o) {
  SlitQuenchResult out;
  if (in.empty()) return out;
  std::vector<const RunData*> runs(in);
  std::sort(runs.begin(), runs.end(),
            [](const RunData* a, const RunData* b) { return a->scene.Lx < b->scene.Lx; });
  out.a_i = runs.front()->scene.driving.amplitude;
  out.a_f = runs.front()->final_amplitude();
  for (const RunData* r : runs) out.lx.push_back(r->scene.Lx);
  std::vector<double> distinct(out.lx);
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (distinct.size() < 2) return out;
  const double dt = runs.front()->scene.protocol.sample_interval;
  const double hw = o.te_half_width > 0 ? o.te_half_width : 4 * dt;
  for (const char* q : {"temperature", "pressure_wall"}) {
    ScalingResult sr;
    sr.quantity = q;
    std::vector<const Series*> series;
    for (const RunData* r : runs)
      series.push_back(std::string(q) == "temperature" ? &r->temperature : &r->pressure_wall);
    bool have = true;
    for (const Series* s : series) have = have && !s->empty();
    if (!have) continue;
    sr.bulk = extrapolate_to_bulk(out.lx, series);
    const double t_final = sr.bulk.t.back();
    bool nonzero =
        std::all_of(sr.bulk.value.begin(), sr.bulk.value.end(), [](double v) { return v != 0.0; });
    std::vector<double> u, st, st_e, sy, sy_e;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      Series d;
      d.t = sr.bulk.t;
      const bool err = series[i]->error.size() == d.t.size();
      for (std::size_t j = 0; j < d.t.size(); ++j) {
        d.value.push_back(sr.bulk.value[j] - series[i]->value[j]);
        if (err) d.error.push_back(std::hypot(sr.bulk.error[j], series[i]->error[j]));
      }
      sr.delta.push_back(std::move(d));
      if (!nonzero) continue;
      analysis::CollapseOptions co;
      co.t_final = t_final;
      co.n_scan = 801;
      co.n_time = 801;
      CollapsePerLx c;
      c.lx = out.lx[i];
      c.fit = analysis::fit_scaling_collapse(series[i]->t, series[i]->value, sr.bulk.t,
                                             sr.bulk.value, co);
      sr.collapse.push_back(c);
      u.push_back(1.0 / out.lx[i]);
      st.push_back(c.fit.s_t);
      st_e.push_back(c.fit.s_t_error);
      sy.push_back(c.fit.s_y);
      sy_e.push_back(c.fit.s_y_error);
    }
    if (u.size() >= 2) {
      sr.s_t_fit = analysis::fit_linear(u, st, all_positive(st_e) ? st_e : std::vector<double>{});
      sr.s_y_fit = analysis::fit_linear(u, sy, all_positive(sy_e) ? sy_e : std::vector<double>{});
      sr.slopes_ok = true;
    }
    if (std::string(q) == "pressure_wall")
      for (const Series& d : sr.delta) {
        std::vector<double> e = all_positive(d.error) ? d.error : std::vector<double>{};
        out.t_e.push_back(all_extrema(d.t, d.value, e, hw, o.te_n_sigma));
      }
    out.scaling.push_back(std::move(sr));
  }
  return out;
}

nlohmann::json to_json(const SlitSteadyResult& r) {
  nlohmann::json j;
  j["amplitude"] = r.amplitude;
  for (const auto& f : r.fits) {
    nlohmann::json q = {
        {"lx", f.lx},
        {"value", f.value},
        {"error", f.error},
        {"Y_bulk",
         {{"value", json_number(f.fit.y_bulk)}, {"error", json_number(f.fit.y_bulk_error)}}},
        {"a", {{"value", json_number(f.fit.a)}, {"error", json_number(f.fit.a_error)}}},
        {"chi2", json_number(f.fit.chi2)},
        {"dof", f.fit.dof}};
    nlohmann::json st = nlohmann::json::array();
    for (const auto& x : f.stationarity)
      st.push_back(x ? nlohmann::json{{"drift", json_number(x->drift)},
                                      {"error", json_number(x->error)},
                                      {"converged", x->converged},
                                      {"stationary", x->stationary()}}
                     : nlohmann::json(nullptr));
    q["stationarity"] = st;
    if (f.bulk) {
      q["bulk_run"] = {{"value", json_number(f.bulk->value)},
                       {"error", json_number(f.bulk->error)}};
      q["pull"] = json_number(f.pull);
    }
    j[f.quantity] = q;
  }
  if (!r.balance.empty()) {
    // Momentum balance per Lx: the uniform P_xx of the profile equals P_wall.
    nlohmann::json rows = nlohmann::json::array();
    auto m = [](const Measured& x) {
      return nlohmann::json{{"value", json_number(x.value)}, {"error", json_number(x.error)}};
    };
    for (const auto& b : r.balance)
      rows.push_back({{"lx", b.lx},
                      {"P_xx", m(b.stress.xx_mean)},
                      {"P_yy", m(b.stress.yy_mean)},
                      {"P_wall", m(b.stress.pressure_wall)},
                      {"residual", m(b.stress.residual)},
                      {"uniform_chi2", json_number(b.stress.uniform_chi2)},
                      {"uniform_dof", b.stress.uniform_dof},
                      {"uniform_p", json_number(b.stress.uniform_p)},
                      {"balance_chi2", json_number(b.stress.balance_chi2)},
                      {"balance_dof", b.stress.balance_dof},
                      {"balance_p", json_number(b.stress.balance_p)}});
    j["momentum_balance"] = rows;
  }
  return j;
}

nlohmann::json to_json(const SlitQuenchResult& r) {
  nlohmann::json j;
  j["A_I"] = r.a_i;
  j["A_F"] = r.a_f;
  j["lx"] = r.lx;
  for (const auto& s : r.scaling) {
    nlohmann::json q;
    nlohmann::json per = nlohmann::json::array();
    for (const auto& c : s.collapse)
      per.push_back(
          {{"lx", c.lx},
           {"s_t", {{"value", json_number(c.fit.s_t)}, {"error", json_number(c.fit.s_t_error)}}},
           {"s_Y", {{"value", json_number(c.fit.s_y)}, {"error", json_number(c.fit.s_y_error)}}},
           {"E_min", json_number(c.fit.e_min)}});
    q["collapse"] = per;
    if (s.slopes_ok) {
      q["a_t"] = {{"value", json_number(s.s_t_fit.b)},
                  {"error", json_number(s.s_t_fit.b_error)},
                  {"intercept", json_number(s.s_t_fit.a)}};
      q["a_Y"] = {{"value", json_number(s.s_y_fit.b)},
                  {"error", json_number(s.s_y_fit.b_error)},
                  {"intercept", json_number(s.s_y_fit.a)}};
    }
    j[s.quantity] = q;
  }
  nlohmann::json te = nlohmann::json::array();
  for (std::size_t i = 0; i < r.t_e.size(); ++i) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& e : r.t_e[i])
      list.push_back({{"t_E", json_number(e.r)},
                      {"t_E_error", json_number(e.r_error)},
                      {"delta_P_wall", json_number(e.h)},
                      {"delta_P_wall_error", json_number(e.h_error)},
                      {"is_maximum", e.is_maximum}});
    te.push_back({{"lx", i < r.lx.size() ? r.lx[i] : 0.0}, {"extrema", list}});
  }
  j["t_E"] = te;
  return j;
}

}  // namespace shaker::study
