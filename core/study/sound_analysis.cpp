#include "core/study/sound_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>

#include "core/observe/observer.hpp"

namespace shaker::study {

using observe::json_number;

namespace {

bool same(double a, double b, double rel) {
  return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b));
}

bool is_bulk_at(const RunData& r, double amplitude) {
  return r.scene.geometry == Geometry::bulk && same(r.scene.driving.amplitude, amplitude, 1e-9);
}

/// Rows of `run` ordered by stream, so that rows of two runs of one seed pair up.
std::vector<std::vector<double>> rows_by_stream(const RunData& run) {
  std::vector<std::size_t> order(run.temperature_rows.size());
  std::iota(order.begin(), order.end(), 0);
  if (run.streams.size() == order.size())
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return run.streams[a] < run.streams[b]; });
  std::vector<std::vector<double>> out;
  for (std::size_t i : order) out.push_back(run.temperature_rows[i]);
  return out;
}

nlohmann::json measured(double v, double e) {
  return {{"value", json_number(v)}, {"error", json_number(e)}};
}

nlohmann::json scaled(double v, double e, double aw) {
  return aw > 0 ? measured(v / aw, e / aw) : nlohmann::json(nullptr);
}

}  // namespace

std::optional<Measured> steady_pressure(const RunData& run) {
  const Series& t = run.temperature;
  const Series& p = run.pressure_internal;
  if (t.empty() || p.t.size() != t.t.size()) return std::nullopt;
  Series sum;
  sum.t = t.t;
  const double n = run.scene.density();
  for (std::size_t i = 0; i < t.t.size(); ++i) sum.value.push_back(n * t.value[i] + p.value[i]);
  return steady_mean(sum);
}

SoundRuns find_sound_runs(const RunData& steady, const std::vector<const RunData*>& pool) {
  SoundRuns out;
  out.steady = &steady;
  const double a = steady.scene.driving.amplitude, n = steady.scene.density();
  // Steps: same amplitude and density; the best pair has one seed (common initial states),
  // then the same box.
  std::vector<const RunData*> ups, downs;
  for (const RunData* r : pool) {
    if (!r->is_quench() || !is_bulk_at(*r, a) || !same(r->scene.density(), n, 1e-3) ||
        r->temperature_rows.empty())
      continue;
    const double rel = r->final_amplitude() / a - 1.0;
    if (rel > 0 && rel <= 0.2) ups.push_back(r);
    if (rel < 0 && rel >= -0.2) downs.push_back(r);
  }
  int best = -1;
  for (const RunData* u : ups)
    for (const RunData* d : downs) {
      const double step_u = u->final_amplitude() / a - 1, step_d = 1 - d->final_amplitude() / a;
      if (!same(step_u, step_d, 1e-6)) continue;
      const int score = 2 * (u->scene.seed == d->scene.seed) +
                        (same(u->scene.Lx, steady.scene.Lx, 1e-9) ? 1 : 0);
      if (score > best) {
        best = score;
        out.step_up = u;
        out.step_down = d;
      }
    }
  // Densities: the nearest steady runs either side within 25 %, same box preferred.
  for (const RunData* r : pool) {
    if (r->is_quench() || !is_bulk_at(*r, a) || r->temperature.empty() ||
        r->pressure_internal.empty())
      continue;
    const double nr = r->scene.density();
    if (std::abs(nr / n - 1.0) > 0.25 || same(nr, n, 1e-3)) continue;
    const RunData*& slot = nr < n ? out.dilute : out.dense;
    if (!slot || std::abs(nr - n) < std::abs(slot->scene.density() - n)) slot = r;
  }
  return out;
}

SoundResult analyse_sound(const SoundRuns& runs, const SoundOptions& options) {
  SoundResult out;
  const RunData& s = *runs.steady;
  out.amplitude = s.scene.driving.amplitude;
  out.a_omega = out.amplitude * s.scene.driving.omega;
  out.k_fit_max = std::numeric_limits<double>::infinity();
  if (s.collision_rate && s.collision_rate->value > 0 && !s.temperature.empty()) {
    // Mean speed of the projected motion of a 2-D Maxwellian: sqrt(pi T / (2 m)).
    const double t = steady_mean(s.temperature).value;
    out.mean_free_path =
        std::sqrt(std::numbers::pi * std::max(0.0, t) / (2 * s.scene.mass)) / s.collision_rate->value;
    if (out.mean_free_path > 0) out.k_fit_max = options.kl_max / out.mean_free_path;
  }
  for (std::size_t i = 0; i < s.sound.k.size(); ++i)
    if (s.sound.found[i] > 0 && s.sound.c_error[i] > 0) {
      out.k.push_back(s.sound.k[i]);
      out.c.push_back(s.sound.c[i]);
      out.c_error.push_back(s.sound.c_error[i]);
    }
  out.c_origin_fit = s.sound.c_origin_fit;
  if (runs.step_up && runs.step_down &&
      runs.step_up->temperature.t.size() == runs.step_down->temperature.t.size()) {
    auto up = rows_by_stream(*runs.step_up), down = rows_by_stream(*runs.step_down);
    const std::size_t pairs = std::min(up.size(), down.size());
    up.resize(pairs);
    down.resize(pairs);
    out.step = runs.step_up->final_amplitude() / out.amplitude - 1.0;
    if (pairs > 0) out.relaxation = analysis::fit_step_relaxation(runs.step_up->temperature.t, up, down);
  }
  std::vector<double> fk, fc, fe;
  for (std::size_t i = 0; i < out.k.size(); ++i)
    if (out.k[i] <= out.k_fit_max) {
      fk.push_back(out.k[i]);
      fc.push_back(out.c[i]);
      fe.push_back(out.c_error[i]);
    }
  if (out.relaxation && out.relaxation->ok && fk.size() >= 3) {
    out.model = analysis::fit_sound_dispersion(fk, fc, fe, out.relaxation->rate,
                                               out.relaxation->rate_error);
    if (out.model->ok && out.relaxation->rate_late > 0) {
      out.model_late = analysis::fit_sound_dispersion(fk, fc, fe, out.relaxation->rate_late, 0.0);
      if (out.model_late->ok) {
        out.c_0_systematic = std::abs(out.model_late->c_0 - out.model->c_0);
        out.c_inf_systematic = std::abs(out.model_late->c_inf - out.model->c_inf);
      }
    }
    if (out.model->ok) {
      const double k_max = 1.1 * *std::max_element(out.k.begin(), out.k.end());
      for (int i = 0; i <= 200; ++i) {
        const double k = k_max * i / 200.0;
        out.model_k.push_back(k);
        out.model_c.push_back(analysis::relaxation_phase_velocity(k, out.model->c_0,
                                                                  out.model->c_inf, out.model->gamma));
      }
    }
  }
  if (runs.dilute && runs.dense) {
    const auto pm = steady_pressure(*runs.dilute), pp = steady_pressure(*runs.dense);
    if (pm && pp) {
      out.n_minus = runs.dilute->scene.density();
      out.n_plus = runs.dense->scene.density();
      out.p_minus = *pm;
      out.p_plus = *pp;
      out.thermo = analysis::steady_sound_speed(out.n_minus, pm->value, pm->error, out.n_plus,
                                                pp->value, pp->error, s.scene.mass);
    }
  }
  return out;
}

nlohmann::json to_json(const SoundResult& r, const SoundRuns& runs) {
  const double aw = r.a_omega;
  nlohmann::json j;
  j["amplitude"] = r.amplitude;
  j["A_omega"] = aw;
  j["L"] = runs.steady->scene.Lx;
  j["shells"] = {{"k", r.k}, {"c", r.c}, {"c_error", r.c_error}};
  j["mean_free_path"] = json_number(r.mean_free_path);
  j["k_fit_max"] = json_number(r.k_fit_max);  // null: no cut (no collision rate)
  j["c_origin_fit"] = r.c_origin_fit ? measured(r.c_origin_fit->value, r.c_origin_fit->error)
                                     : nlohmann::json(nullptr);
  j["c_origin_fit_is"] =
      "omega_B = c k through the origin over the 3 lowest shells: depends on the box";
  nlohmann::json g = nullptr, model = nullptr, thermo = nullptr;
  j["gamma"] = nullptr;
  if (r.relaxation) {
    const auto& f = *r.relaxation;
    g = {{"ok", f.ok},
         {"step", r.step},
         {"realization_pairs", f.realizations},
         {"jackknife_groups", f.groups},
         {"rate_error_fit_independent_bins", json_number(f.rate_error_fit)},
         {"jump", measured(f.jump, f.jump_error)},
         {"chi2_per_dof", json_number(f.chi2_per_dof)},
         {"rate_late", json_number(f.rate_late)},
         {"chi2_per_dof_late", json_number(f.chi2_per_dof_late)},
         {"runs", {runs.step_up->path, runs.step_down->path}}};
    if (f.ok) j["gamma"] = measured(f.rate, f.rate_error);
  }
  j["gamma_fit"] = g;
  j["c_0_model"] = j["c_0_squared_model"] = j["c_inf"] = j["c_s"] = nullptr;
  if (r.model) {
    const auto& m = *r.model;
    model = {{"ok", m.ok},
             {"chi2_per_dof", json_number(m.chi2_per_dof())},
             {"dof", m.dof},
             {"c_0_determined", m.c_0_determined},
             {"c_0_squared_error_fit", json_number(m.c_0_squared_error_fit)},
             {"c_0_squared_error_gamma", json_number(m.c_0_squared_error_gamma)},
             {"c_inf_error_fit", json_number(m.c_inf_error_fit)},
             {"c_inf_error_gamma", json_number(m.c_inf_error_gamma)},
             {"covariance_c0sq_cinfsq", json_number(m.covariance)},
             {"shells", m.dof + 2},
             {"k_min", r.k.empty() ? 0.0 : r.k.front()},
             {"k_max", json_number(r.k_fit_max)},
             {"kl_max", json_number(r.k_fit_max * r.mean_free_path)}};
    if (m.ok) {
      // c_0^2 always (comparable with dP/drho); c_0 and c_s only where the shells reach the
      // dispersive range, c_0^2 > 2 sigma (else sqrt and its linear error mean nothing).
      j["c_0_squared_model"] = measured(m.c_0_squared, m.c_0_squared_error);
      if (m.c_0_determined) {
        // error: statistical (fit and sigma_gamma); systematic: the shift with the late rate.
        j["c_0_model"] = measured(m.c_0, m.c_0_error);
        j["c_0_model"]["systematic"] = json_number(r.c_0_systematic);
        j["c_0_model_over_A_omega"] = scaled(m.c_0, m.c_0_error, aw);
        if (aw > 0) j["c_0_model_over_A_omega"]["systematic"] = json_number(r.c_0_systematic / aw);
        j["c_s"] = j["c_0_model"];
        j["c_s_over_A_omega"] = j["c_0_model_over_A_omega"];
      } else {
        j["c_s_note"] = "not determined in this box: every fitted shell has omega tau >> 1, so "
                        "c(k) stays near c_inf; see c_0_squared_model and c_0_thermo";
      }
      j["c_inf"] = measured(m.c_inf, m.c_inf_error);
      j["c_inf"]["systematic"] = json_number(r.c_inf_systematic);
      j["c_inf_over_A_omega"] = scaled(m.c_inf, m.c_inf_error, aw);
    }
  }
  if (!r.model)
    j["c_s_note"] = "no model fit: needs gamma (paired amplitude-step runs) and >= 3 shells with "
                    "k l <= kl_max";
  else if (!r.model->ok)
    j["c_s_note"] = "the relaxation-model fit did not converge";
  j["model_fit"] = model;
  j["c_s_is"] = "c_0_model: the k -> 0 limit of the relaxation model fitted to c(k) with gamma "
                "fixed (box-independent)";
  j["c_0_thermo"] = nullptr;
  if (r.thermo) {
    const auto& t = *r.thermo;
    thermo = {{"ok", t.ok},
              {"n_minus", r.n_minus},
              {"n_plus", r.n_plus},
              {"P_minus", measured(r.p_minus.value, r.p_minus.error)},
              {"P_plus", measured(r.p_plus.value, r.p_plus.error)},
              {"dP_drho", measured(t.c2, t.c2_error)},
              {"runs", {runs.dilute->path, runs.dense->path}}};
    if (t.ok) {
      j["c_0_thermo"] = measured(t.c, t.c_error);
      j["c_0_thermo_over_A_omega"] = scaled(t.c, t.c_error, aw);
    }
  }
  j["thermo"] = thermo;
  // The cross-check: (c_s - c_0_thermo) / combined error (a one-rate relaxation that misses
  // part of the dispersion shows as a large pull, docs/analysis.md "Sound").
  j["c_s_vs_thermo_pull"] = nullptr;
  if (r.model && r.model->ok && r.model->c_0_determined && r.thermo && r.thermo->ok)
    j["c_s_vs_thermo_pull"] =
        json_number((r.model->c_0 - r.thermo->c) /
                    std::hypot(std::hypot(r.model->c_0_error, r.c_0_systematic), r.thermo->c_error));
  return j;
}

}  // namespace shaker::study
