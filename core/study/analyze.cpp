#include "core/study/analyze.hpp"

#include <cmath>
#include <map>
#include <memory>
#include <optional>

#include "core/io/h5md_writer.hpp"
#include "core/observe/observer.hpp"
#include "core/study/sound_analysis.hpp"

namespace shaker::study {

using observe::json_number;

namespace {

nlohmann::json measured(double v, double e) {
  return {{"value", json_number(v)}, {"error", json_number(e)}};
}
nlohmann::json measured(const std::optional<Measured>& m) {
  return m ? measured(m->value, m->error) : nlohmann::json(nullptr);
}

/// Arrays destined for one file's /analysis group.
struct Arrays {
  struct Entry {
    std::string path;
    std::vector<double> data;
    std::vector<std::size_t> shape;
    std::string unit;
  };
  std::vector<Entry> entries;
  void add(const std::string& path, std::vector<double> data, const std::string& unit) {
    const std::size_t n = data.size();
    entries.push_back({path, std::move(data), {n}, unit});
  }
  void add2(const std::string& path, const std::vector<std::vector<double>>& rows,
            const std::string& unit) {
    std::vector<double> flat;
    const std::size_t nc = rows.empty() ? 0 : rows.front().size();
    for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
    entries.push_back({path, std::move(flat), {rows.size(), nc}, unit});
  }
};

bool same_density(const Scene& a, const Scene& b) {
  return std::abs(a.density() - b.density()) <= 1e-3 * a.density();
}

/// A steady bulk run at amplitude `a` and the density of `scene` among `pool`.
const RunData* find_reference(const std::vector<std::unique_ptr<RunData>>& pool, double a,
                              const Scene& scene, bool need_s0, bool need_d) {
  for (const auto& r : pool) {
    if (r->is_quench() || r->scene.geometry != Geometry::bulk || !same_density(r->scene, scene))
      continue;
    if (std::abs(r->scene.driving.amplitude - a) > 1e-12 * std::max(1.0, a)) continue;
    if ((need_s0 && !r->s0) || (need_d && !r->diffusion)) continue;
    return r.get();
  }
  return nullptr;
}

void add_relaxation(const std::string& name, const Series& s, double plate_speed, bool heating,
                    nlohmann::json& out, Arrays& arrays) {
  // After a heating quench T(t) first lags (a cold layer gains energy slowly: the plates'
  // collisions are rare while it is cold), then relaxes to the driving: the laws describe the
  // relaxation, so they are fitted from the time half of the jump is done. A cooling quench
  // relaxes from t = 0 on.
  const double t_min = heating ? relaxation_time_from_data(s, 0.5) : 0.0;
  const RelaxationResult r = analyse_relaxation(s, t_min);
  out[name] = to_json(r);
  out[name]["fit_from"] = t_min;
  // tau A_F omega: the relaxation time in units of the final driving's time scale.
  if (r.ok && plate_speed > 0)
    out[name]["relaxation_time_times_AF_omega"] = {
        {"value", json_number(r.time * plate_speed)},
        {"error", json_number(r.time_error * plate_speed)}};
  if (r.model.empty()) return;
  std::vector<double> e, h;
  for (double t : s.t) {
    e.push_back(analysis::relaxation_value(r.choice.exponential, t));
    h.push_back(analysis::relaxation_value(r.choice.haff, t));
  }
  arrays.add("relaxation/" + name + "/t", s.t, "tau0");
  arrays.add("relaxation/" + name + "/exponential", e, "");
  arrays.add("relaxation/" + name + "/haff", h, "");
}

/// Mean of a series over [t0, t1] (the points inside; the nearest one if none).
std::optional<Measured> window_mean(const Series& s, double t0, double t1) {
  if (s.empty()) return std::nullopt;
  double sum = 0, sum_e2 = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.t.size(); ++i)
    if (s.t[i] >= t0 && s.t[i] <= t1) {
      sum += s.value[i];
      if (s.error.size() == s.t.size()) sum_e2 += s.error[i] * s.error[i];
      ++n;
    }
  if (n == 0) {
    std::size_t best = 0;
    for (std::size_t i = 1; i < s.t.size(); ++i)
      if (std::abs(s.t[i] - 0.5 * (t0 + t1)) < std::abs(s.t[best] - 0.5 * (t0 + t1))) best = i;
    return Measured{s.value[best], s.error.size() == s.t.size() ? s.error[best] : 0.0};
  }
  return Measured{sum / n, std::sqrt(sum_e2) / n};
}

/// Whether the front of maxima leads that of minima: at the times both are seen, the one
/// further out more often; with no common time the one further out on average. A front seen
/// at fewer than 3 times leads only if the other is seen less still. The leading front is
/// the one the rightmost extremum follows while both are in the box (after a heating quench
/// a bump at ~v_T + s r_c ahead of a dip at about the speed of sound; after cooling the
/// reverse); the trailing one, often seen at more times, is reported beside it.
bool maxima_lead(const ExtremumTrack& maxima, const ExtremumTrack& minima) {
  const bool max_ok = maxima.size() >= 3, min_ok = minima.size() >= 3;
  if (max_ok != min_ok) return max_ok;
  if (!max_ok) return maxima.size() >= minima.size();
  int ahead = 0, behind = 0;
  for (std::size_t i = 0; i < maxima.size(); ++i)
    for (std::size_t j = 0; j < minima.size(); ++j)
      if (maxima.t[i] == minima.t[j]) (maxima.r[i] > minima.r[j] ? ahead : behind)++;
  if (ahead != behind) return ahead > behind;
  double rmax = 0, rmin = 0;
  for (double r : maxima.r) rmax += r / maxima.size();
  for (double r : minima.r) rmin += r / minima.size();
  return rmax >= rmin;
}

/// The front analysis of one h(r, t) record (one run's, or several boxes' combined): the
/// rightmost extremum, the fronts of maxima and minima, propagation, regimes, the mechanism
/// check, the collapse and the Brownian reference; arrays under `prefix` in /analysis.
nlohmann::json analyse_correlation(const RunData& run, const CorrelationData& corr,
                                   const AnalyzeOptions& o, const RunData* ri, const RunData* rf,
                                   const RunData& relaxation_run, Arrays& arr,
                                   const std::string& prefix) {
  // The regimes split where the temperature has relaxed: its 1/e time from the longest run of
  // this quench among the files (a fronts run stops soon after the front's exit, often before
  // T has relaxed; the study's relaxation run follows it for several relaxation times).
  // The data's 1/e time, not a fitted law's: after a heating quench T(t) is sigmoidal and
  // neither law fits it well (their chi^2/nu reach 10^2-10^3), while the time by which T has
  // covered 1 - 1/e of its jump is what "while T relaxes" means.
  const double crossover_from_t = relaxation_time_from_data(relaxation_run.temperature);
  // The rightmost significant extremum of either sign (r_E of the definition, kept as
  // "rightmost"), and the fronts of maxima and of minima (track_front): the front analysed
  // is the leading one (maxima_lead).
  const ExtremumTrack any = track_extremum(corr, o.extremum);
  const ExtremumTrack maxima = track_front(corr, o.extremum, true);
  const ExtremumTrack minima = track_front(corr, o.extremum, false);
  const bool max_leads = maxima_lead(maxima, minima);
  const ExtremumTrack& e = max_leads ? maxima : minima;
  auto propagation = [&](const ExtremumTrack& x) {
    const PropagationResult p =
        analyse_propagation(x, o.ve_t_min, o.ve_t_max, o.crossover, crossover_from_t);
    nlohmann::json pj = to_json(p, run.plate_speed());
    for (std::size_t g = 0; g < p.regimes.size(); ++g)
      pj["regimes"][g]["mechanism"] = front_mechanism(run, p.regimes[g]);
    return pj;
  };
  nlohmann::json c = to_json(e);
  c["front"] = e.size() > 0 ? nlohmann::json(max_leads ? "maximum" : "minimum")
                            : nlohmann::json(nullptr);
  c["propagation"] = propagation(e);
  c["rightmost"] = to_json(any);
  c["fronts"] = {{"maximum", to_json(maxima)}, {"minimum", to_json(minima)}};
  c["fronts"]["maximum"]["propagation"] = propagation(maxima);
  c["fronts"]["minimum"]["propagation"] = propagation(minima);
  c["crossover_from_temperature"] =
      crossover_from_t > 0 ? json_number(crossover_from_t) : nlohmann::json(nullptr);
  c["crossover_from_run"] = relaxation_run.path;
  const std::string g0 = prefix + "correlation/";
  arr.add(g0 + "t", e.t, "tau0");
  arr.add(g0 + "r_E", e.r, "sigma");
  arr.add(g0 + "r_E_error", e.r_error, "sigma");
  arr.add(g0 + "h_E", e.h, "1");
  arr.add(g0 + "h_E_error", e.h_error, "1");
  const std::pair<const char*, const ExtremumTrack*> tracks[] = {
      {"rightmost", &any}, {"maximum", &maxima}, {"minimum", &minima}};
  for (const auto& [name, x] : tracks) {
    const std::string g = g0 + name + "/";
    arr.add(g + "t", x->t, "tau0");
    arr.add(g + "r_E", x->r, "sigma");
    arr.add(g + "r_E_error", x->r_error, "sigma");
    arr.add(g + "h_E", x->h, "1");
    arr.add(g + "h_E_error", x->h_error, "1");
  }
  if (e.size() > 0) {
    const RescaledCorrelation col = rescale(corr, e, o.extremum.subtract_offset);
    arr.add(prefix + "collapse/t", col.t, "tau0");
    arr.add2(prefix + "collapse/x", col.x, "1");
    arr.add2(prefix + "collapse/y", col.y, "1");
  }
  if (ri && rf) {
    const BrownianReference b = brownian_reference(corr, ri->s0->value, rf->s0->value,
                                                   run.scene.density(), rf->diffusion->value);
    c["brownian"] = {{"S_I", b.s_i},
                     {"S_F", b.s_f},
                     {"rho", b.rho},
                     {"D_F", b.d_f},
                     {"references", {ri->path, rf->path}}};
    arr.add(prefix + "brownian/t", b.t, "tau0");
    arr.add(prefix + "brownian/r_d", b.r_d, "sigma");
    arr.add(prefix + "brownian/h_d_at_r_d", b.h_d_at_r_d, "1");
    arr.add2(prefix + "brownian/h", b.h, "1");
  } else {
    c["brownian"] = nullptr;
  }
  return c;
}

}  // namespace

nlohmann::json front_mechanism(const RunData& run, const Regime& g) {
  // The proposed mechanism v_E = v_T + s r_c: thermal motion plus the distance s over which a
  // collision hands momentum on, r_c times per tau0. The s it implies, (v_E - v_T) / r_c,
  // against the s sampled at the collisions of the same time window.
  nlohmann::json j;
  const auto temp = window_mean(run.temperature, g.t_min, g.t_max);
  const auto rc = window_mean(run.collision_rate_series, g.t_min, g.t_max);
  const auto s = window_mean(run.contact_distance_series, g.t_min, g.t_max);
  if (!g.ve_ok || !temp || !rc || !(rc->value > 0) || !(temp->value > 0)) return nullptr;
  const double vt = std::sqrt(temp->value / run.scene.mass);
  const double vt_err = 0.5 * temp->error / (run.scene.mass * vt);
  const double implied = (g.ve.b - vt) / rc->value;
  const double implied_err =
      std::hypot(g.ve.b_error, vt_err, implied * rc->error) / rc->value;
  j["v_T"] = measured(vt, vt_err);
  j["r_c"] = measured(rc->value, rc->error);
  j["s_implied"] = measured(implied, implied_err);
  if (s) {
    j["s_sampled"] = measured(s->value, s->error);
    const double pull = (implied - s->value) / std::hypot(implied_err, s->error);
    j["pull"] = json_number(pull);
    j["agree"] = std::abs(pull) < 2.0;
  }
  return j;
}

nlohmann::json steady_headline(const RunData& run) {
  nlohmann::json j;
  const double aw = run.scene.driving.amplitude * run.scene.driving.omega;
  j["amplitude"] = run.scene.driving.amplitude;
  j["A_omega"] = aw;
  if (!run.temperature.empty()) {
    const Measured t = steady_mean(run.temperature);
    const double v = std::sqrt(std::max(0.0, t.value / run.scene.mass));
    const double ve = v > 0 ? 0.5 * t.error / (run.scene.mass * v) : 0.0;
    j["T"] = measured(t.value, t.error);
    j["v_T"] = measured(v, ve);
    if (aw > 0) j["v_T_over_A_omega"] = measured(v / aw, ve / aw);
  }
  if (!run.temperature_z.empty()) {
    const Measured tz = steady_mean(run.temperature_z);
    j["T_z"] = measured(tz.value, tz.error);
  }
  if (!run.pressure_internal.empty()) {
    const Measured p = steady_mean(run.pressure_internal);
    j["P_int"] = measured(p.value, p.error);
  }
  if (!run.pressure_wall.empty()) {
    const Measured p = steady_mean(run.pressure_wall);
    j["P_wall"] = measured(p.value, p.error);
  }
  j["r_c"] = measured(run.collision_rate);
  j["s"] = measured(run.contact_distance);
  j["D"] = measured(run.diffusion);
  j["S_k0"] = measured(run.s0);
  // Sound: the per-shell phase velocities and the (box-dependent) through-origin fit; c_s,
  // the k -> 0 limit, needs the step and density runs ("sound", sound_analysis.hpp).
  if (!run.sound.empty()) {
    j["c_shells"] = {{"k", run.sound.k},
                     {"c", run.sound.c},
                     {"c_error", run.sound.c_error},
                     {"found", run.sound.found}};
    j["c_origin_fit"] = measured(run.sound.c_origin_fit);
    if (run.sound.c_origin_fit && aw > 0)
      j["c_origin_fit_over_A_omega"] =
          measured(run.sound.c_origin_fit->value / aw, run.sound.c_origin_fit->error / aw);
  }
  return j;
}

nlohmann::json analyze_files(const std::vector<std::string>& files, const AnalyzeOptions& o) {
  std::vector<std::unique_ptr<RunData>> runs, pool;
  for (const auto& f : files) runs.push_back(std::make_unique<RunData>(load_run(f)));
  for (const auto& f : o.references) pool.push_back(std::make_unique<RunData>(load_run(f)));
  nlohmann::json out = {{"files", nlohmann::json::object()},
                        {"slit_steady", nlohmann::json::array()},
                        {"slit_quench", nlohmann::json::array()}};
  std::map<std::string, nlohmann::json> per_file;
  std::map<std::string, Arrays> arrays;

  // The run of the same quench (amplitudes, density, geometry) with the longest production.
  auto longest_run = [&](const RunData& r) -> const RunData& {
    const RunData* best = &r;
    for (const auto& x : runs)
      if (x->is_quench() && x->scene.geometry == r.scene.geometry && same_density(x->scene, r.scene) &&
          x->scene.driving.amplitude == r.scene.driving.amplitude &&
          x->final_amplitude() == r.final_amplitude() && !x->temperature.empty() &&
          x->scene.protocol.time > best->scene.protocol.time)
        best = x.get();
    return *best;
  };
  auto reference = [&](double a, const Scene& scene, bool s0, bool d) -> const RunData* {
    if (const RunData* r = find_reference(runs, a, scene, s0, d)) return r;
    return find_reference(pool, a, scene, s0, d);
  };

  for (const auto& run : runs) {
    nlohmann::json j;
    Arrays& arr = arrays[run->path];
    j["geometry"] = to_string(run->scene.geometry);
    j["Lx"] = run->scene.Lx;
    j["realizations"] = run->realizations;
    j["initial_states"] = run->summary.value("initial_states", "independent");
    j["branch_independence"] = run->summary.value("branch_independence", nlohmann::json(nullptr));
    if (!run->is_quench()) {
      j["steady"] = steady_headline(*run);
    } else {
      j["A_I"] = run->scene.driving.amplitude;
      j["A_F"] = run->final_amplitude();
      nlohmann::json rel;
      const double aw = run->final_amplitude() * run->scene.driving.omega;
      const bool heating = run->final_amplitude() > run->scene.driving.amplitude;
      if (!run->temperature.empty())
        add_relaxation("temperature", run->temperature, aw, heating, rel, arr);
      if (!run->pressure_internal.empty())
        add_relaxation("pressure_internal", run->pressure_internal, aw, heating, rel, arr);
      j["relaxation"] = rel;
      if (!run->correlation.empty() && run->scene.geometry == Geometry::bulk) {
        const RunData* ri = reference(run->scene.driving.amplitude, run->scene, true, false);
        const RunData* rf = reference(run->final_amplitude(), run->scene, true, true);
        j["correlation"] =
            analyse_correlation(*run, run->correlation, o, ri, rf, longest_run(*run), arr, "");
      }
    }
    per_file[run->path] = j;
  }

  // One quench in several bulk boxes (the paper budget's L = 100 and 400): Delta h combined,
  // the small box below its r_max and the large one beyond, analysed as one record.
  out["combined_fronts"] = nlohmann::json::array();
  std::map<std::pair<double, double>, std::vector<const RunData*>> boxes;
  for (const auto& run : runs)
    if (run->is_quench() && run->scene.geometry == Geometry::bulk && run->correlation.has_delta())
      boxes[{run->scene.driving.amplitude, run->final_amplitude()}].push_back(run.get());
  for (auto& [key, group] : boxes) {
    std::sort(group.begin(), group.end(),
              [](const RunData* a, const RunData* b) { return a->scene.Lx < b->scene.Lx; });
    if (group.size() < 2 || group.front()->scene.Lx == group.back()->scene.Lx) continue;
    const RunData& small = *group.front();
    const RunData& large = *group.back();
    const double r_split = 0.5 * std::min(small.scene.Lx, small.scene.Ly);
    const CorrelationData c = combine_boxes(small.correlation, r_split, large.correlation);
    const RunData* ri = reference(large.scene.driving.amplitude, large.scene, true, false);
    const RunData* rf = reference(large.final_amplitude(), large.scene, true, true);
    nlohmann::json j = {{"A_I", key.first},
                        {"A_F", key.second},
                        {"files", {small.path, large.path}},
                        {"r_split", r_split}};
    j["correlation"] =
        analyse_correlation(large, c, o, ri, rf, longest_run(large), arrays[large.path], "combined/");
    per_file[large.path]["combined_fronts"] = j;
    out["combined_fronts"].push_back(j);
  }

  // Sound at each steady bulk run with S(k, omega): c(k), gamma from amplitude steps, c_0 from
  // the relaxation model and from dP/drho (sound_analysis.hpp).
  {
    std::vector<const RunData*> all;
    for (const auto& r : runs) all.push_back(r.get());
    for (const auto& r : pool) all.push_back(r.get());
    for (const auto& run : runs) {
      if (run->is_quench() || run->scene.geometry != Geometry::bulk || run->sound.empty()) continue;
      const SoundRuns sr = find_sound_runs(*run, all);
      const SoundResult res = analyse_sound(sr, o.sound);
      per_file[run->path]["sound"] = to_json(res, sr);
      Arrays& a = arrays[run->path];
      a.add("sound/k", res.k, "1 / sigma");
      a.add("sound/c", res.c, "sigma / tau0");
      a.add("sound/c_error", res.c_error, "sigma / tau0");
      if (!res.model_k.empty()) {
        a.add("sound/model_k", res.model_k, "1 / sigma");
        a.add("sound/model_c", res.model_c, "sigma / tau0");
      }
      if (res.relaxation && !res.relaxation->signal.empty()) {
        const auto& f = *res.relaxation;
        a.add("sound/step_t", f.t, "tau0");
        a.add("sound/step_signal", f.signal, "m sigma^2 / tau0^2");
        if (!f.signal_error.empty()) a.add("sound/step_signal_error", f.signal_error, "m sigma^2 / tau0^2");
        if (f.ok) {
          std::vector<double> curve;
          for (double t : f.t) curve.push_back(analysis::relaxation_value(f.fit, t));
          a.add("sound/step_fit", curve, "m sigma^2 / tau0^2");
        }
      }
    }
  }

  // Slit groups.
  std::map<double, std::vector<const RunData*>> steady;
  std::map<std::pair<double, double>, std::vector<const RunData*>> quench;
  for (const auto& run : runs) {
    if (run->scene.geometry != Geometry::slit) continue;
    if (run->is_quench())
      quench[{run->scene.driving.amplitude, run->final_amplitude()}].push_back(run.get());
    else
      steady[run->scene.driving.amplitude].push_back(run.get());
  }
  for (const auto& [amp, group] : steady) {
    if (group.size() < 2) continue;
    const RunData* bulk = reference(amp, group.front()->scene, false, false);
    const SlitSteadyResult r = analyse_slit_steady(group, bulk);
    if (r.fits.empty()) continue;
    nlohmann::json j = to_json(r);
    if (bulk) j["bulk_reference"] = bulk->path;
    out["slit_steady"].push_back(j);
    for (const RunData* g : group) {
      per_file[g->path]["slit_steady"] = j;
      for (const auto& f : r.fits) {
        arrays[g->path].add("slit_steady/" + f.quantity + "/lx", f.lx, "sigma");
        arrays[g->path].add("slit_steady/" + f.quantity + "/value", f.value, "");
        arrays[g->path].add("slit_steady/" + f.quantity + "/error", f.error, "");
      }
    }
  }
  for (const auto& [key, group] : quench) {
    if (group.size() < 2) continue;
    const SlitQuenchResult r = analyse_slit_quench(group, o.slit);
    if (r.scaling.empty()) continue;
    const nlohmann::json j = to_json(r);
    out["slit_quench"].push_back(j);
    for (const RunData* g : group) {
      per_file[g->path]["slit_quench"] = j;
      Arrays& a = arrays[g->path];
      a.add("slit_quench/lx", r.lx, "sigma");
      for (const auto& s : r.scaling) {
        a.add("slit_quench/t", s.bulk.t, "tau0");
        a.add("slit_quench/" + s.quantity + "_inf", s.bulk.value, "");
        a.add("slit_quench/" + s.quantity + "_inf_error", s.bulk.error, "");
        std::vector<std::vector<double>> d, de;
        for (const auto& x : s.delta) {
          d.push_back(x.value);
          de.push_back(x.error.size() == x.value.size() ? x.error
                                                        : std::vector<double>(x.value.size(), 0.0));
        }
        a.add2("slit_quench/delta_" + s.quantity, d, "");
        a.add2("slit_quench/delta_" + s.quantity + "_error", de, "");
      }
    }
  }

  for (const auto& run : runs) {
    const nlohmann::json& j = per_file[run->path];
    out["files"][run->path] = j;
    if (!o.write) continue;
    io::H5mdWriter w(run->path, io::H5mdWriter::Update{});
    w.remove("/analysis");
    w.create_group("/analysis");
    std::map<std::string, int> seen;
    for (const auto& e : arrays[run->path].entries) {
      if (seen[e.path]++) continue;  // slit_quench/t is shared by the quantities
      w.write_array("/analysis/" + e.path, e.data, e.shape, e.unit);
    }
    w.set_attribute("/analysis", "json", j.dump());
    w.finalize();
  }
  return out;
}

}  // namespace shaker::study
