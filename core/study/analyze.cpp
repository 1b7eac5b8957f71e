#include "core/study/analyze.hpp"

#include <cmath>
#include <map>
#include <memory>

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

void add_relaxation(const std::string& name, const Series& s, nlohmann::json& out, Arrays& arrays) {
  const RelaxationResult r = analyse_relaxation(s);
  out[name] = to_json(r);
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

}  // namespace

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
    if (!run->is_quench()) {
      j["steady"] = steady_headline(*run);
    } else {
      j["A_I"] = run->scene.driving.amplitude;
      j["A_F"] = run->final_amplitude();
      nlohmann::json rel;
      if (!run->temperature.empty()) add_relaxation("temperature", run->temperature, rel, arr);
      if (!run->pressure_internal.empty())
        add_relaxation("pressure_internal", run->pressure_internal, rel, arr);
      j["relaxation"] = rel;
      if (!run->correlation.empty() && run->scene.geometry == Geometry::bulk) {
        const ExtremumTrack e = track_extremum(run->correlation, o.extremum);
        const PropagationResult p = analyse_propagation(e, o.ve_t_min, o.ve_t_max, o.crossover);
        nlohmann::json c = to_json(e);
        c["propagation"] = to_json(p, run->plate_speed());
        arr.add("correlation/t", e.t, "tau0");
        arr.add("correlation/r_E", e.r, "sigma");
        arr.add("correlation/r_E_error", e.r_error, "sigma");
        arr.add("correlation/h_E", e.h, "1");
        arr.add("correlation/h_E_error", e.h_error, "1");
        if (e.size() > 0) {
          const RescaledCorrelation col = rescale(run->correlation, e, o.extremum.subtract_offset);
          arr.add("collapse/t", col.t, "tau0");
          arr.add2("collapse/x", col.x, "1");
          arr.add2("collapse/y", col.y, "1");
        }
        const RunData* ri = reference(run->scene.driving.amplitude, run->scene, true, false);
        const RunData* rf = reference(run->final_amplitude(), run->scene, true, true);
        if (ri && rf) {
          const BrownianReference b =
              brownian_reference(run->correlation, ri->s0->value, rf->s0->value,
                                 run->scene.density(), rf->diffusion->value);
          c["brownian"] = {{"S_I", b.s_i},
                           {"S_F", b.s_f},
                           {"rho", b.rho},
                           {"D_F", b.d_f},
                           {"references", {ri->path, rf->path}}};
          arr.add("brownian/t", b.t, "tau0");
          arr.add("brownian/r_d", b.r_d, "sigma");
          arr.add("brownian/h_d_at_r_d", b.h_d_at_r_d, "1");
          arr.add2("brownian/h", b.h, "1");
        } else {
          c["brownian"] = nullptr;
        }
        j["correlation"] = c;
      }
    }
    per_file[run->path] = j;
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
