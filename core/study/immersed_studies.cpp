#include "core/study/immersed_studies.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

#include "core/analysis/fits.hpp"
#include "core/run/statistics.hpp"
#include "core/study/plan_text.hpp"
#include "core/study/run_data.hpp"
#include "core/study/slit_analysis.hpp"

namespace shaker::study {

namespace {

constexpr double plate_thickness = 1.0;

/// Budgets. The small one runs all three studies in about 10 minutes on this machine's two
/// cores (docs/immersed.md); gaps of exactly one diameter between cylinders are left out (a
/// sphere that fits exactly touches both at once and chatters under the TC model: a real but
/// degenerate configuration, with errors ten times the neighbours'). Production and equilibration per amplitude follow the slit studies' measured
/// relaxation and correlation times (T settles within ~200 tau0 at A1, ~50 at A2, ~10 at A3;
/// its blocking error converges for blocks of ~40, ~20, ~2 tau0), so A1 runs longest. Ly * rho
/// and the widths are whole numbers of spheres per unit width: both sides of a plate hold
/// exactly the density rho (scene fluid_regions).
struct SteadyParams {
  double ly, w_out;
  std::vector<double> gaps;
  std::vector<int> amps;
  double eq[3], time[3];
  int k;
};
struct QuenchParams {
  double ly, w_out;
  std::vector<double> gaps;
  std::vector<std::pair<int, int>> protocols;
  double eq[3], time;
  int k;
  double dt;
};
struct InclusionParams {
  double box;
  std::vector<double> radii, gaps;
  std::vector<int> amps;
  double eq[3], time[3];
  int k;
};

SteadyParams steady_params(Budget b) {
  switch (b) {
    case Budget::tiny: return {10, 10, {3, 6}, {2}, {5, 5, 5}, {10, 10, 10}, 1};
    case Budget::small:
      return {50, 40, {2, 3, 4, 6, 8, 16, 32}, {0, 1, 2}, {250, 80, 20}, {1200, 600, 300}, 4};
    case Budget::medium:
      return {100, 80, {2, 3, 4, 6, 8, 12, 16, 32, 64}, {0, 1, 2}, {300, 100, 30}, {3000, 1500, 800}, 4};
    case Budget::paper:
      // 16 realizations of a quarter the length: as many collisions as 4 long ones, and a
      // 16-core node busy (the runs go one after the other, their realizations together).
      return {400, 200, {2, 3, 4, 5, 6, 8, 12, 16, 24, 32, 64, 128}, {0, 1, 2}, {300, 100, 30},
              {1000, 500, 250}, 16};
  }
  throw std::logic_error("budget");
}

QuenchParams quench_params(Budget b) {
  const std::vector<std::pair<int, int>> strong = {{0, 2}, {2, 0}};
  const std::vector<std::pair<int, int>> every = {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}};
  switch (b) {
    case Budget::tiny: return {10, 10, {3, 6}, {{0, 2}}, {5, 5, 5}, 4, 2, 0.5};
    case Budget::small: return {50, 40, {3, 6, 12}, strong, {250, 80, 20}, 30, 64, 0.5};
    case Budget::medium: return {100, 80, {3, 6, 12, 24}, every, {300, 100, 30}, 60, 16, 0.5};
    case Budget::paper: return {400, 200, {3, 6, 12, 24, 48}, every, {300, 100, 30}, 100, 32, 0.25};
  }
  throw std::logic_error("budget");
}

InclusionParams inclusion_params(Budget b) {
  switch (b) {
    case Budget::tiny: return {24, {1, 2}, {1, 3}, {2}, {5, 5, 5}, {10, 10, 10}, 1};
    case Budget::small:
      return {60, {2, 4}, {0.5, 0.8, 1.2, 1.5, 2, 3, 5, 10}, {2}, {250, 80, 20}, {1200, 600, 600}, 2};
    case Budget::medium:
      return {100, {2, 4}, {0.5, 0.8, 1.2, 1.5, 2, 2.5, 3, 4, 6, 10, 20}, {0, 2}, {300, 100, 30},
              {3000, 1500, 1000}, 4};
    case Budget::paper:
      return {200, {2, 4, 8}, {0.5, 0.8, 1.2, 1.5, 2, 2.5, 3, 4, 6, 10, 20, 40}, {0, 1, 2}, {300, 100, 30},
              {1000, 500, 250}, 16};
  }
  throw std::logic_error("budget");
}

/// The two plates of a box W_out + D + 2 w wide: the fluid between their inner faces is D
/// wide, the fluid outside them (across the periodic seam) W_out.
std::vector<std::string> plates_box(double d, double w_out, double ly) {
  const double w = plate_thickness;
  const double x0 = 0.5 * w_out + 0.5 * w, x1 = x0 + w + d;
  return {"geometry.kind=bulk", "geometry.Lx=" + scene_number(d + w_out + 2 * w), "geometry.Ly=" + scene_number(ly),
          "bodies.plate_x=[" + scene_number(x0) + ", " + scene_number(x1) + "]",
          "bodies.plate_thickness=" + scene_number(w)};
}

std::vector<std::string> slit_box(double lx, double ly) {
  return {"geometry.kind=slit", "geometry.Lx=" + scene_number(lx), "geometry.Ly=" + scene_number(ly)};
}

std::vector<std::string> join(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

const RunData* find(const std::map<std::string, RunData>& runs, const std::string& name) {
  auto it = runs.find(name);
  return it == runs.end() ? nullptr : &it->second;
}

nlohmann::json measured(const Measured& m) { return {{"value", m.value}, {"error", m.error}}; }

/// Mean of two series bin by bin (errors combined as independent: the faces of one run are
/// correlated, so this is a bound used for display only; the net pressure has its own series).
Series average(const Series& a, const Series& b) {
  Series s = a;
  for (std::size_t i = 0; i < s.value.size(); ++i) {
    s.value[i] = 0.5 * (a.value[i] + b.value[i]);
    if (!s.error.empty()) s.error[i] = 0.5 * std::hypot(a.error[i], b.error[i]);
  }
  return s;
}

/// a - b bin by bin, errors of independent runs combined.
Series difference(const Series& a, const Series& b) {
  Series s = a;
  const std::size_t n = std::min(a.value.size(), b.value.size());
  s.t.resize(n);
  s.value.resize(n);
  s.error.assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    s.value[i] = a.value[i] - b.value[i];
    const double ea = a.error.empty() ? 0.0 : a.error[i], eb = b.error.empty() ? 0.0 : b.error[i];
    s.error[i] = std::hypot(ea, eb);
  }
  return s;
}

nlohmann::json series_json(const Series& s) {
  return {{"t", s.t}, {"value", s.value}, {"error", s.error}};
}

/// chi^2 of a - b over the bins where both have errors (independent runs): whether the two
/// measurements agree, bin by bin.
std::pair<double, int> chi2_between(const Series& a, const Series& b) {
  double chi2 = 0;
  int dof = 0;
  const std::size_t n = std::min(a.value.size(), b.value.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double e2 = (a.error.empty() ? 0 : a.error[i] * a.error[i]) +
                      (b.error.empty() ? 0 : b.error[i] * b.error[i]);
    if (!(e2 > 0)) continue;
    chi2 += (a.value[i] - b.value[i]) * (a.value[i] - b.value[i]) / e2;
    ++dof;
  }
  return {chi2, dof};
}

std::map<std::string, RunData> load_runs(const StudyPlan& plan) {
  std::map<std::string, RunData> runs;
  for (const StudyRun& r : plan.runs) runs.emplace(r.name, load_run(r.scene.output));
  return runs;
}

std::string gap_name(double d) { return scene_number(d); }

nlohmann::json analyse_steady(const StudyPlan& plan) {
  const SteadyParams p = steady_params(plan.budget);
  const auto runs = load_runs(plan);
  nlohmann::json out = nlohmann::json::array();
  for (int a : p.amps) {
    nlohmann::json entry = {{"amplitude", amplitudes[a]}, {"W_out", p.w_out}, {"Ly", p.ly}};
    // The slits: P_wall(Lx) at every D and at W_out, and the reference study's fit in 1/Lx.
    std::map<double, Measured> slit;
    std::vector<double> x, y, e;
    for (double lx : [&] { auto v = p.gaps; v.push_back(p.w_out); return v; }()) {
      const RunData* r = find(runs, "slit_" + amplitude_label(a) + "_Lx" + gap_name(lx));
      if (!r || r->pressure_wall.empty()) continue;
      slit[lx] = steady_mean(r->pressure_wall);
      x.push_back(1.0 / lx);
      y.push_back(slit[lx].value);
      e.push_back(slit[lx].error);
    }
    const bool fitted = x.size() >= 3;
    analysis::LinearFit fit;
    if (fitted) fit = analysis::fit_linear(x, y, e);
    if (fitted)
      entry["slit_fit"] = {{"P_bulk", measured({fit.a, fit.a_error})},
                           {"B", measured({fit.b, fit.b_error})},
                           {"a_Pwall", fit.a != 0 ? fit.b / fit.a : 0.0},
                           {"chi2", fit.chi2},
                           {"dof", fit.dof},
                           {"definition", "P_wall(Lx) = P_bulk + B sigma / Lx over the slits"}};
    nlohmann::json rows = nlohmann::json::array();
    for (double d : p.gaps) {
      const RunData* r = find(runs, "plates_" + amplitude_label(a) + "_D" + gap_name(d));
      if (!r || !r->bodies.count("plate_net_pressure")) continue;
      const Series& net = r->bodies.at("plate_net_pressure");
      nlohmann::json row = {{"D", d}, {"net", measured(steady_mean(net))}};
      row["P_inner"] = measured(steady_mean(average(r->bodies.at("plate0_pressure_right"),
                                                    r->bodies.at("plate1_pressure_left"))));
      row["P_outer"] = measured(steady_mean(average(r->bodies.at("plate0_pressure_left"),
                                                    r->bodies.at("plate1_pressure_right"))));
      if (slit.count(d) && slit.count(p.w_out)) {
        const Measured in = slit.at(d), outer = slit.at(p.w_out);
        row["slit_difference"] = measured({outer.value - in.value, std::hypot(outer.error, in.error)});
      }
      if (fitted) {
        // The fit's prediction of the same difference, P_wall(W_out) - P_wall(D) = B (1/W - 1/D),
        // and the reference study's Delta P_wall(D) = P_wall(inf) - P_wall(D) = -B / D.
        const double u = 1.0 / p.w_out - 1.0 / d;
        row["slit_fit_prediction"] = measured({fit.b * u, std::abs(u) * fit.b_error});
        row["slit_extrapolated_delta"] = measured({-fit.b / d, fit.b_error / d});
      }
      const Measured m = steady_mean(net);
      row["significance"] = m.error > 0 ? m.value / m.error : 0.0;
      rows.push_back(row);
    }
    entry["rows"] = rows;
    if (!rows.empty()) {
      const nlohmann::json& last = rows.back();
      const double v = last["net"]["value"], err = last["net"]["error"];
      entry["largest_D"] = last["D"];
      entry["largest_D_net_zero_within_3_errors"] = std::abs(v) <= 3 * err;
      double chi2 = 0;
      int dof = 0;
      for (const auto& row : rows)
        if (row.contains("slit_difference")) {
          const double dv = double(row["net"]["value"]) - double(row["slit_difference"]["value"]);
          const double e2 = std::pow(double(row["net"]["error"]), 2) +
                            std::pow(double(row["slit_difference"]["error"]), 2);
          if (e2 > 0) {
            chi2 += dv * dv / e2;
            ++dof;
          }
        }
      entry["direct_vs_slit_difference"] = {{"chi2", chi2}, {"dof", dof}};
    }
    out.push_back(entry);
  }
  return {{"immersed_steady", out}};
}

nlohmann::json analyse_quench(const StudyPlan& plan) {
  const QuenchParams p = quench_params(plan.budget);
  const auto runs = load_runs(plan);
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [i, f] : p.protocols) {
    const std::string tag = amplitude_label(i) + "_" + amplitude_label(f);
    nlohmann::json entry = {{"A_I", amplitudes[i]}, {"A_F", amplitudes[f]}, {"W_out", p.w_out},
                            {"Ly", p.ly}};
    std::vector<double> lx;
    std::vector<const Series*> walls;
    std::map<double, const Series*> wall_of;
    for (double w : [&] { auto v = p.gaps; v.push_back(p.w_out); return v; }()) {
      const RunData* r = find(runs, "slitq_" + tag + "_Lx" + gap_name(w));
      if (!r || r->pressure_wall.empty()) continue;
      lx.push_back(w);
      walls.push_back(&r->pressure_wall);
      wall_of[w] = &r->pressure_wall;
    }
    Series bulk;
    if (lx.size() >= 2) bulk = extrapolate_to_bulk(lx, walls);
    nlohmann::json rows = nlohmann::json::array();
    for (double d : p.gaps) {
      const RunData* r = find(runs, "platesq_" + tag + "_D" + gap_name(d));
      if (!r || !r->bodies.count("plate_net_pressure")) continue;
      const Series& net = r->bodies.at("plate_net_pressure");
      nlohmann::json row = {{"D", d}, {"net", series_json(net)}};
      // The bin of the largest |net pressure| and its significance.
      std::size_t k = 0;
      for (std::size_t b = 0; b < net.value.size(); ++b)
        if (std::abs(net.value[b]) > std::abs(net.value[k])) k = b;
      if (!net.value.empty())
        row["peak"] = {{"t", net.t[k]}, {"value", net.value[k]},
                       {"error", net.error.empty() ? 0.0 : net.error[k]}};
      if (wall_of.count(d) && wall_of.count(p.w_out)) {
        const Series diff = difference(*wall_of.at(p.w_out), *wall_of.at(d));
        row["slit_difference"] = series_json(diff);
        const auto [chi2, dof] = chi2_between(net, diff);
        row["direct_vs_slit_difference"] = {{"chi2", chi2}, {"dof", dof}};
      }
      if (!bulk.empty() && wall_of.count(d))
        row["slit_extrapolated_delta"] = series_json(difference(bulk, *wall_of.at(d)));
      rows.push_back(row);
    }
    entry["rows"] = rows;
    out.push_back(entry);
  }
  return {{"immersed_quench", out}};
}

nlohmann::json analyse_inclusions(const StudyPlan& plan) {
  const InclusionParams p = inclusion_params(plan.budget);
  const auto runs = load_runs(plan);
  nlohmann::json out = nlohmann::json::array();
  for (int a : p.amps)
    for (double radius : p.radii) {
      nlohmann::json entry = {{"amplitude", amplitudes[a]}, {"radius", radius}, {"box", p.box}};
      nlohmann::json rows = nlohmann::json::array();
      for (double h : p.gaps) {
        const RunData* r =
            find(runs, "cyl_" + amplitude_label(a) + "_R" + scene_number(radius) + "_h" + gap_name(h));
        if (!r || !r->bodies.count("cylinder_attraction")) continue;
        const Measured f = steady_mean(r->bodies.at("cylinder_attraction"));
        // The force on each cylinder across the line: zero by symmetry, a check of the errors.
        const Measured fy0 = steady_mean(r->bodies.at("cylinder0_force_y"));
        rows.push_back({{"gap", h},
                        {"distance", 2 * radius + h},
                        {"attraction", measured(f)},
                        {"significance", f.error > 0 ? f.value / f.error : 0.0},
                        {"transverse_force_0", measured(fy0)}});
      }
      entry["rows"] = rows;
      out.push_back(entry);
    }
  return {{"inclusions", out}};
}

}  // namespace

bool is_immersed_study(StudyKind kind) {
  return kind == StudyKind::immersed_steady || kind == StudyKind::immersed_quench ||
         kind == StudyKind::inclusions;
}

std::vector<PlannedRun> plan_immersed_study(StudyKind kind, Budget budget) {
  std::vector<PlannedRun> out;
  auto timing = [](double eq, double time, int k, double dt) {
    return std::vector<std::string>{"protocol.equilibrate=" + scene_number(eq), "protocol.time=" + scene_number(time),
                                    "protocol.realizations=" + std::to_string(k),
                                    "protocol.sample_interval=" + scene_number(dt)};
  };
  switch (kind) {
    case StudyKind::immersed_steady: {
      const SteadyParams p = steady_params(budget);
      for (int a : p.amps) {
        const auto common = join({"driving.amplitude=" + scene_number(amplitudes[a])},
                                 timing(p.eq[a], p.time[a], p.k, std::min(1.0, p.time[a] / 20)));
        for (double d : p.gaps)
          out.push_back({"plates_" + amplitude_label(a) + "_D" + gap_name(d), "main",
                         join(plates_box(d, p.w_out, p.ly), common)});
        for (double lx : p.gaps)
          out.push_back({"slit_" + amplitude_label(a) + "_Lx" + gap_name(lx), "slit", join(slit_box(lx, p.ly), common)});
        out.push_back({"slit_" + amplitude_label(a) + "_Lx" + gap_name(p.w_out), "slit",
                       join(slit_box(p.w_out, p.ly), common)});
      }
      break;
    }
    case StudyKind::immersed_quench: {
      const QuenchParams p = quench_params(budget);
      for (const auto& [i, f] : p.protocols) {
        const std::string tag = amplitude_label(i) + "_" + amplitude_label(f);
        const auto common =
            join({"driving.amplitude=" + scene_number(amplitudes[i]), "driving.quench_to=" + scene_number(amplitudes[f])},
                 timing(p.eq[i], p.time, p.k, p.dt));
        for (double d : p.gaps)
          out.push_back({"platesq_" + tag + "_D" + gap_name(d), "main",
                         join(plates_box(d, p.w_out, p.ly), common)});
        for (double lx : [&] { auto v = p.gaps; v.push_back(p.w_out); return v; }())
          out.push_back({"slitq_" + tag + "_Lx" + gap_name(lx), "slit", join(slit_box(lx, p.ly), common)});
      }
      break;
    }
    case StudyKind::inclusions: {
      const InclusionParams p = inclusion_params(budget);
      for (int a : p.amps)
        for (double radius : p.radii)
          for (double h : p.gaps) {
            const double d = 2 * radius + h, mid = 0.5 * p.box;
            out.push_back(
                {"cyl_" + amplitude_label(a) + "_R" + scene_number(radius) + "_h" + gap_name(h), "main",
                 join({"geometry.kind=bulk", "geometry.L=" + scene_number(p.box),
                       "bodies.cylinder_x=[" + scene_number(mid - 0.5 * d) + ", " + scene_number(mid + 0.5 * d) + "]",
                       "bodies.cylinder_y=[" + scene_number(mid) + ", " + scene_number(mid) + "]",
                       "bodies.cylinder_radius=" + scene_number(radius),
                       "driving.amplitude=" + scene_number(amplitudes[a])},
                      timing(p.eq[a], p.time[a], p.k, std::min(1.0, p.time[a] / 20)))});
          }
      break;
    }
    default:
      throw std::logic_error("not an immersed study");
  }
  return out;
}

nlohmann::json analyse_immersed_study(const StudyPlan& plan) {
  switch (plan.kind) {
    case StudyKind::immersed_steady: return analyse_steady(plan);
    case StudyKind::immersed_quench: return analyse_quench(plan);
    case StudyKind::inclusions: return analyse_inclusions(plan);
    default: throw std::logic_error("not an immersed study");
  }
}

nlohmann::json immersed_headline(StudyKind kind, const nlohmann::json& analysis) {
  nlohmann::json h = nlohmann::json::array();
  auto value_error = [](const nlohmann::json& m) { return nlohmann::json::array({m["value"], m["error"]}); };
  switch (kind) {
    case StudyKind::immersed_steady:
      for (const auto& e : analysis.at("immersed_steady")) {
        nlohmann::json rows = nlohmann::json::array();
        for (const auto& r : e["rows"]) {
          nlohmann::json row = {{"D", r["D"]}, {"net", value_error(r["net"])},
                                {"significance", r["significance"]}};
          if (r.contains("slit_difference")) row["slit_difference"] = value_error(r["slit_difference"]);
          if (r.contains("slit_fit_prediction"))
            row["slit_fit_prediction"] = value_error(r["slit_fit_prediction"]);
          rows.push_back(row);
        }
        h.push_back({{"amplitude", e["amplitude"]},
                     {"W_out", e["W_out"]},
                     {"rows", rows},
                     {"largest_D", e.value("largest_D", nlohmann::json(nullptr))},
                     {"largest_D_net_zero_within_3_errors",
                      e.value("largest_D_net_zero_within_3_errors", nlohmann::json(nullptr))},
                     {"direct_vs_slit_difference", e.value("direct_vs_slit_difference", nlohmann::json(nullptr))},
                     {"a_Pwall", e.contains("slit_fit") ? e["slit_fit"]["a_Pwall"] : nlohmann::json(nullptr)}});
      }
      break;
    case StudyKind::immersed_quench:
      for (const auto& e : analysis.at("immersed_quench")) {
        nlohmann::json rows = nlohmann::json::array();
        for (const auto& r : e["rows"])
          rows.push_back({{"D", r["D"]},
                          {"peak", r.value("peak", nlohmann::json(nullptr))},
                          {"direct_vs_slit_difference",
                           r.value("direct_vs_slit_difference", nlohmann::json(nullptr))}});
        h.push_back({{"A_I", e["A_I"]}, {"A_F", e["A_F"]}, {"W_out", e["W_out"]}, {"rows", rows}});
      }
      break;
    case StudyKind::inclusions:
      for (const auto& e : analysis.at("inclusions")) {
        nlohmann::json rows = nlohmann::json::array();
        for (const auto& r : e["rows"])
          rows.push_back({{"gap", r["gap"]}, {"attraction", value_error(r["attraction"])},
                          {"significance", r["significance"]}});
        h.push_back({{"amplitude", e["amplitude"]}, {"radius", e["radius"]}, {"rows", rows}});
      }
      break;
    default:
      throw std::logic_error("not an immersed study");
  }
  return {{"results", h}};
}

}  // namespace shaker::study
