#include "core/study/bulk_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/observe/observer.hpp"

namespace shaker::study {

using observe::json_number;

double relaxation_time(const analysis::RelaxationFit& fit, double* error) {
  // exponential: |Y - Y_inf| ~ exp(-t/tau) -> 1/e at tau. Haff: (1 + t/t0)^-2 = 1/e at
  // t = t0 (sqrt(e) - 1).
  const double f =
      fit.model == analysis::RelaxationModel::exponential ? 1.0 : std::sqrt(std::exp(1.0)) - 1.0;
  if (error) *error = f * fit.p_error[2];
  return f * fit.p[2];
}

double relaxation_time_from_data(const Series& s, double fraction) {
  const std::size_t n = s.t.size();
  if (n < 10) return 0.0;
  const std::size_t tail = std::max<std::size_t>(2, n / 5);
  double end = 0, first_half = 0, second_half = 0;
  for (std::size_t i = n - tail; i < n; ++i) {
    end += s.value[i] / tail;
    (i < n - tail / 2 ? first_half : second_half) += s.value[i];
  }
  first_half /= double(tail - tail / 2);
  second_half /= double(tail / 2);
  const double jump = s.value.front() - end;
  if (!(std::abs(jump) > 0) || std::abs(second_half - first_half) > 0.1 * std::abs(jump)) return 0.0;
  for (std::size_t i = 0; i < n; ++i)
    if (std::abs(s.value[i] - end) <= std::abs(jump) * fraction) return s.t[i];
  return 0.0;
}

RelaxationResult analyse_relaxation(const Series& s, double t_min) {
  RelaxationResult out;
  out.time_from_data = relaxation_time_from_data(s);
  std::vector<double> t, y, e;
  const bool has_err = s.error.size() == s.t.size();
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    if (s.t[i] < t_min || !std::isfinite(s.value[i])) continue;
    t.push_back(s.t[i]);
    y.push_back(s.value[i]);
    if (has_err) e.push_back(s.error[i]);
  }
  if (t.size() < 6) return out;
  // Zero errors (a bin with identical realizations) would get infinite weight.
  if (has_err) {
    double mean_err = 0;
    for (double x : e) mean_err += x / e.size();
    if (!(mean_err > 0)) e.clear();
    for (double& x : e) x = std::max(x, 1e-3 * mean_err);
  }
  out.choice = analysis::classify_relaxation(t, y, e);
  const analysis::RelaxationFit& best = out.choice.best == analysis::RelaxationModel::exponential
                                            ? out.choice.exponential
                                            : out.choice.haff;
  out.model = out.choice.best == analysis::RelaxationModel::exponential ? "exponential" : "haff";
  out.time = relaxation_time(best, &out.time_error);
  // A poor fit (chi^2/nu > 1: the law misses part of the relaxation, or the errors are low)
  // gets its parameter errors scaled by sqrt(chi^2/nu), the usual inflation.
  out.error_scale = std::max(1.0, std::sqrt(best.chi2_per_dof()));
  out.time_error *= out.error_scale;
  // A relaxation time far beyond the window (a flat or noisy series) is no measurement.
  const double window = t.back() - t.front();
  out.ok = best.converged && std::isfinite(out.time) && std::isfinite(out.time_error) &&
           out.time > 0 && out.time < 10 * window;
  out.y_inf = best.p[0];
  out.y_inf_error = best.p_error[0] * out.error_scale;
  return out;
}

std::size_t best_split(const std::vector<double>& x, const std::vector<double>& y,
                       const std::vector<double>& sigma) {
  const std::size_t n = x.size();
  if (n < 6) return 0;
  std::size_t best = 0;
  double best_chi2 = std::numeric_limits<double>::infinity();
  for (std::size_t b = 3; b + 3 <= n; ++b) {
    auto part = [&](std::size_t lo, std::size_t hi) {
      std::vector<double> xs(x.begin() + lo, x.begin() + hi), ys(y.begin() + lo, y.begin() + hi),
          ss;
      if (!sigma.empty()) ss.assign(sigma.begin() + lo, sigma.begin() + hi);
      return analysis::fit_power_law(xs, ys, ss, 0.0, std::numeric_limits<double>::infinity()).chi2;
    };
    const double chi2 = part(0, b) + part(b, n);
    if (chi2 < best_chi2) {
      best_chi2 = chi2;
      best = b;
    }
  }
  return best;
}

namespace {
analysis::PowerLawFit power_fit(const std::vector<double>& x, const std::vector<double>& y,
                                const std::vector<double>& s) {
  analysis::PowerLawFit f;
  std::vector<double> xs, ys, ss;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i] > 0 && y[i] > 0) {
      xs.push_back(x[i]);
      ys.push_back(y[i]);
      if (!s.empty()) ss.push_back(std::max(s[i], 1e-12 * y[i]));
    }
  if (xs.size() < 2) return f;
  std::vector<double> distinct(xs);
  std::sort(distinct.begin(), distinct.end());
  if (distinct.front() == distinct.back()) return f;
  return analysis::fit_power_law(xs, ys, ss, 0.0, std::numeric_limits<double>::infinity());
}
}  // namespace

PropagationResult analyse_propagation(const ExtremumTrack& e, double ve_t_min, double ve_t_max,
                                      double crossover, double relaxation_time) {
  PropagationResult out;
  if (e.size() < 2) return out;
  std::vector<double> t, r, s;
  for (std::size_t i = 0; i < e.size(); ++i)
    if (e.t[i] >= ve_t_min && e.t[i] <= ve_t_max) {
      t.push_back(e.t[i]);
      r.push_back(e.r[i]);
      s.push_back(std::max(e.r_error[i], 1e-6));
    }
  if (t.size() < 2) {
    t = e.t;
    r = e.r;
    s.clear();
    for (double x : e.r_error) s.push_back(std::max(x, 1e-6));
  }
  out.window_min = t.front();
  out.window_max = t.back();
  if (t.front() != t.back()) {
    out.ve_fit = analysis::fit_linear(t, r, s);
    out.v_e = out.ve_fit.b;
    out.v_e_error = out.ve_fit.b_error;
    out.ok = true;
  }
  // Regimes.
  const std::size_t n = e.size();
  std::vector<double> habs(n);
  for (std::size_t i = 0; i < n; ++i) habs[i] = std::abs(e.h[i]);
  std::size_t split = 0;
  auto split_at = [&](double time) {
    const auto b =
        static_cast<std::size_t>(std::lower_bound(e.t.begin(), e.t.end(), time) - e.t.begin());
    return b < 3 || b + 3 > n ? std::size_t{0} : b;
  };
  if (crossover > 0) {
    split = split_at(crossover);
    if (split) {
      out.crossover = crossover;
      out.crossover_source = "given";
    }
  } else if (relaxation_time > 0) {
    split = split_at(relaxation_time);
    if (split) {
      out.crossover = relaxation_time;
      out.crossover_source = "relaxation";
    }
  } else {
    split = best_split(e.t, e.r, e.r_error);
    if (split > 0) {
      out.crossover = std::sqrt(e.t[split - 1] * e.t[split]);
      out.crossover_source = "chi2";
    }
  }
  auto regime = [&](const std::string& name, std::size_t lo, std::size_t hi) {
    Regime g;
    g.name = name;
    g.t_min = e.t[lo];
    g.t_max = e.t[hi - 1];
    g.points = hi - lo;
    const std::vector<double> tt(e.t.begin() + lo, e.t.begin() + hi),
        rr(e.r.begin() + lo, e.r.begin() + hi), re(e.r_error.begin() + lo, e.r_error.begin() + hi),
        hh(habs.begin() + lo, habs.begin() + hi),
        he(e.h_error.begin() + lo, e.h_error.begin() + hi);
    std::vector<double> rs;
    for (double x : re) rs.push_back(std::max(x, 1e-6));
    if (g.points >= 2 && tt.front() != tt.back()) {
      g.ve = analysis::fit_linear(tt, rr, rs);
      g.ve_ok = true;
    }
    g.alpha = power_fit(tt, rr, re);
    g.beta = power_fit(rr, hh, he);
    return g;
  };
  if (split == 0) {
    out.regimes.push_back(regime("all", 0, n));
  } else {
    out.regimes.push_back(regime("short", 0, split));
    out.regimes.push_back(regime("long", split, n));
  }
  return out;
}

RescaledCorrelation rescale(const CorrelationData& c, const ExtremumTrack& e,
                            bool subtract_offset) {
  // Delta h on the wide bins where the run has it (no offset to remove), else the fine h.
  const bool delta = c.has_delta();
  const std::vector<double>& r = delta ? c.wide_r : c.r;
  RescaledCorrelation out;
  for (std::size_t j = 0; j < e.size(); ++j) {
    const auto it = std::find(c.t.begin(), c.t.end(), e.t[j]);
    if (it == c.t.end()) continue;
    const std::size_t i = static_cast<std::size_t>(it - c.t.begin());
    std::vector<double> x(r.size()), y(r.size());
    for (std::size_t b = 0; b < r.size(); ++b) {
      x[b] = r[b] / e.r[j];
      y[b] = delta ? c.delta[i][b] / std::abs(e.h[j])
                   : (c.h[i][b] - (subtract_offset ? c.offset[i] : 0.0)) / std::abs(e.h[j]);
    }
    out.t.push_back(e.t[j]);
    out.x.push_back(std::move(x));
    out.y.push_back(std::move(y));
  }
  return out;
}

BrownianReference brownian_reference(const CorrelationData& c, double s_i, double s_f, double rho,
                                     double d_f) {
  BrownianReference b;
  b.s_i = s_i;
  b.s_f = s_f;
  b.rho = rho;
  b.d_f = d_f;
  for (std::size_t i = 0; i < c.t.size(); ++i) {
    const double t = c.t[i];
    b.t.push_back(t);
    if (!(t > 0) || !(d_f > 0)) {
      b.r_d.push_back(0.0);
      b.h_d_at_r_d.push_back(0.0);
      b.h.emplace_back((c.has_delta() ? c.wide_r : c.r).size(), 0.0);
      continue;
    }
    b.r_d.push_back(analysis::brownian_r_d(d_f, t));
    b.h_d_at_r_d.push_back(analysis::brownian_h_at_r_d(t, s_i, s_f, rho, d_f));
    const std::vector<double>& r = c.has_delta() ? c.wide_r : c.r;
    std::vector<double> h(r.size());
    for (std::size_t k = 0; k < r.size(); ++k)
      h[k] = analysis::brownian_h(r[k], t, s_i, s_f, rho, d_f);
    b.h.push_back(std::move(h));
  }
  return b;
}

nlohmann::json to_json(const RelaxationResult& r) {
  nlohmann::json j;
  j["ok"] = r.ok;
  if (!r.ok && r.model.empty()) return j;
  j["model"] = r.model;
  j["relaxation_time"] = {{"value", json_number(r.time)}, {"error", json_number(r.time_error)}};
  j["error_scale"] = json_number(r.error_scale);
  j["relaxation_time_from_data"] =
      r.time_from_data > 0 ? json_number(r.time_from_data) : nlohmann::json(nullptr);
  j["final_value"] = {{"value", json_number(r.y_inf)}, {"error", json_number(r.y_inf_error)}};
  j["delta_aic"] = json_number(r.choice.delta_aic);
  auto fit = [](const analysis::RelaxationFit& f) {
    return nlohmann::json{
        {"p", {json_number(f.p[0]), json_number(f.p[1]), json_number(f.p[2])}},
        {"p_error",
         {json_number(f.p_error[0]), json_number(f.p_error[1]), json_number(f.p_error[2])}},
        {"chi2_per_dof", json_number(f.chi2_per_dof())},
        {"aic", json_number(f.aic)},
        {"converged", f.converged}};
  };
  j["exponential"] = fit(r.choice.exponential);
  j["exponential"]["parameters"] = "Y_inf, Y_0, tau";
  j["haff"] = fit(r.choice.haff);
  j["haff"]["parameters"] = "T_inf, T0, t0";
  return j;
}

nlohmann::json to_json(const ExtremumTrack& e) {
  return {{"t", e.t},
          {"r_E", e.r},
          {"r_E_error", e.r_error},
          {"h_E", e.h},
          {"h_E_error", e.h_error},
          {"significance", e.significance},
          {"half_window", e.half_window},
          {"is_maximum", e.is_maximum},
          {"extrema", e.extrema},
          {"times_searched", e.searched},
          {"times_found", e.size()},
          {"method", e.method}};
}

nlohmann::json to_json(const analysis::PowerLawFit& f) {
  // A power law needs two distinct points; fewer leave a default-constructed fit.
  const bool ok = f.prefactor > 0 && std::isfinite(f.exponent) && std::isfinite(f.exponent_error);
  if (!ok) return {{"value", nullptr}, {"error", nullptr}, {"dof", f.dof}};
  return {{"value", f.exponent},
          {"error", f.exponent_error},
          {"prefactor", json_number(f.prefactor)},
          {"chi2", json_number(f.chi2)},
          {"dof", f.dof}};
}

namespace {
/// {value, error}, or null when nothing was measured: a missing result is never 0 +- 0.
nlohmann::json measured_or_null(bool ok, double v, double e) {
  if (!ok || !std::isfinite(v) || !std::isfinite(e)) return nullptr;
  return {{"value", v}, {"error", e}};
}
}  // namespace

nlohmann::json to_json(const PropagationResult& p, double plate_speed) {
  nlohmann::json j;
  j["ok"] = p.ok;
  j["v_E"] = measured_or_null(p.ok, p.v_e, p.v_e_error);
  j["v_E_over_AF_omega"] =
      measured_or_null(p.ok && plate_speed > 0, p.v_e / plate_speed, p.v_e_error / plate_speed);
  j["window"] = p.ok ? nlohmann::json{p.window_min, p.window_max} : nlohmann::json(nullptr);
  j["crossover_time"] = p.crossover > 0 ? json_number(p.crossover) : nlohmann::json(nullptr);
  j["crossover_source"] = p.crossover_source.empty() ? nlohmann::json(nullptr)
                                                     : nlohmann::json(p.crossover_source);
  nlohmann::json regimes = nlohmann::json::array();
  for (const auto& g : p.regimes)
    regimes.push_back({{"name", g.name},
                       {"t_min", g.t_min},
                       {"t_max", g.t_max},
                       {"points", g.points},
                       {"v_E", measured_or_null(g.ve_ok, g.ve.b, g.ve.b_error)},
                       {"v_E_chi2_per_dof", g.ve_ok ? json_number(g.ve.chi2_per_dof())
                                                    : nlohmann::json(nullptr)},
                       {"alpha", to_json(g.alpha)},
                       {"beta", to_json(g.beta)}});
  j["regimes"] = regimes;
  return j;
}

}  // namespace shaker::study
