// `shaker study`: every study runs end to end at the test budget (tiny), prints its headline
// numbers with errors as JSON, and draws every figure as non-empty PNG and PDF files.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "core/observe/correlation_grid.hpp"
#include "core/study/quench_plan.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/study/studies.hpp"

namespace fs = std::filesystem;

namespace {

struct Result {
  int status;
  std::string out;
};
Result shell(const std::string& args) {
  // stderr (progress, the cost estimate) goes to a file; stdout is the JSON.
  const fs::path err =
      fs::temp_directory_path() / ("shaker_test_studies_" + std::to_string(::getpid()) + ".err");
  const std::string cmd = std::string(SHAKER_BINARY) + " " + args + " 2> " + err.string();
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int rc = pclose(p);
  return {WEXITSTATUS(rc), out};
}

fs::path dir(const std::string& kind) {
  return fs::temp_directory_path() / ("shaker_test_studies_" + std::to_string(::getpid())) / kind;
}

nlohmann::json run_study(const std::string& kind, const std::vector<std::string>& figures) {
  const fs::path d = dir(kind);
  const Result r = shell("study " + kind + " --budget tiny --threads 2 --json --quiet --out " +
                         d.string() + " --scripts " + SHAKER_SOURCE_DIR + "/python");
  EXPECT_EQ(r.status, 0) << r.out;
  if (r.status != 0) return {};
  for (const auto& f : figures)
    for (const char* ext : {".png", ".pdf"}) {
      const fs::path p = d / "figures" / (f + ext);
      EXPECT_TRUE(fs::exists(p)) << p;
      if (fs::exists(p)) {
        EXPECT_GT(fs::file_size(p), 1000u) << p;
      }
    }
  EXPECT_TRUE(fs::exists(d / "study.json"));
  EXPECT_TRUE(fs::exists(d / "analysis.json"));
  EXPECT_TRUE(fs::exists(d / "headline.json"));
  return nlohmann::json::parse(r.out);
}

bool measured(const nlohmann::json& j) {
  return j.is_object() && j.contains("value") && j.contains("error");
}

}  // namespace

TEST(Studies, PlanAndCostEstimate) {
  using namespace shaker::study;
  for (auto kind : {StudyKind::bulk_steady, StudyKind::bulk_quench, StudyKind::slit_steady,
                    StudyKind::slit_quench}) {
    const StudyPlan tiny = plan_study(kind, Budget::tiny, "/tmp/x", 2);
    const StudyPlan paper = plan_study(kind, Budget::paper, "/tmp/x", 2);
    EXPECT_GT(tiny.estimated_seconds, 0.0);
    EXPECT_GT(paper.estimated_events, 100 * tiny.estimated_events) << to_string(kind);
    EXPECT_NE(describe_cost(tiny).find("estimated"), std::string::npos);
  }
  // The reference study's sizes at the paper budget: fronts in L = 100 and L = 400 for every
  // quench, spent by expected significance; relaxation runs at L = 400.
  const StudyPlan p = plan_study(StudyKind::bulk_quench, Budget::paper, "/tmp/x", 1);
  int small = 0, large = 0, relax = 0;
  for (const auto& r : p.runs) {
    if (r.purpose == "fronts") {
      (r.scene.N == 5000u ? small : large) += r.scene.N == 5000u || r.scene.N == 80000u;
      EXPECT_GT(r.scene.protocol.branch_interval, 0.0) << r.name;
      EXPECT_EQ(r.scene.observers.correlation_grid, shaker::CorrelationGrid::fronts) << r.name;
      // Every quench, strong coolings too, gets the realizations its front needs.
      EXPECT_GE(r.expected_significance, 9.9) << r.name;
      if (!shaker::study::is_type_one(
              int(std::find(amplitudes, amplitudes + 3, r.scene.driving.amplitude) - amplitudes),
              int(std::find(amplitudes, amplitudes + 3, r.scene.amplitude_at(0.0)) - amplitudes))) {
        // Type II: the cooled layer watched long after a front would have left, h(r, t) at
        // log-spaced late times up to the end.
        EXPECT_GE(r.scene.protocol.time, 18.0) << r.name;
        const auto grid = shaker::observe::plan_correlation(r.scene);
        EXPECT_NEAR(grid.times.back(), r.scene.protocol.time, 1e-9) << r.name;
        EXPECT_GT(grid.times.back(), grid.t_exit) << r.name;
      }
    }
    if (r.purpose == "relaxation") {
      ++relax;
      EXPECT_EQ(r.scene.N, 80000u);
    }
  }
  for (const auto& r : plan_study(StudyKind::bulk_quench, Budget::medium, "/tmp/x", 1).runs)
    if (r.purpose == "fronts")  // the strong coolings from A3 at 7 (z_target_type_two)
      EXPECT_GE(r.expected_significance, r.name.find("fronts_A3") == 0 ? 6.9 : 9.9) << r.name;
  EXPECT_EQ(small, 6);
  EXPECT_EQ(large, 6);
  EXPECT_EQ(relax, 6);
  EXPECT_NE(describe_cost(p).find("expected front significance"), std::string::npos);
  EXPECT_EQ(plan_study(StudyKind::slit_steady, Budget::paper, "/tmp/x", 1).runs.back().scene.Ly,
            400.0);
  EXPECT_THROW(parse_budget("huge"), std::invalid_argument);
}

TEST(Studies, BulkSteadyPlansTheSoundRuns) {
  // At each amplitude: paired +-5 % amplitude steps of one seed (common initial states) and
  // steady runs at rho (1 +- 10 %); the main runs sample every shell up to |k| = 0.75.
  using namespace shaker::study;
  for (Budget b : {Budget::tiny, Budget::small, Budget::medium, Budget::paper}) {
    const StudyPlan plan = plan_study(StudyKind::bulk_steady, b, "/tmp/x", 2);
    auto find = [&](const std::string& name) -> const StudyRun& {
      for (const auto& r : plan.runs)
        if (r.name == name) return r;
      throw std::runtime_error("no run " + name);
    };
    for (int a = 0; a < 3; ++a) {
      const std::string A = "A" + std::to_string(a + 1);
      const double amp = amplitudes[a];
      const StudyRun& up = find("step_" + A + "_up");
      const StudyRun& down = find("step_" + A + "_down");
      EXPECT_EQ(up.role, "amplitude_step");
      EXPECT_NEAR(*up.scene.driving.quench_amplitude, 1.05 * amp, 1e-12);
      EXPECT_NEAR(*down.scene.driving.quench_amplitude, 0.95 * amp, 1e-12);
      EXPECT_EQ(up.scene.seed, down.scene.seed);
      EXPECT_EQ(up.scene.protocol.realizations, down.scene.protocol.realizations);
      EXPECT_GE(up.scene.protocol.realizations, 4);  // a jackknife needs a few pairs
      const StudyRun& dilute = find("density_" + A + "_dilute");
      const StudyRun& dense = find("density_" + A + "_dense");
      EXPECT_EQ(dense.role, "density_step");
      EXPECT_NEAR(dilute.scene.density(), 0.45, 0.01);
      EXPECT_NEAR(dense.scene.density(), 0.55, 0.01);
      EXPECT_FALSE(dense.scene.driving.quench_amplitude.has_value());
      EXPECT_EQ(dense.scene.driving.amplitude, amp);
      const StudyRun& main = find("bulk_" + A);
      EXPECT_TRUE(main.scene.observers.dynamic_structure_factor);
      EXPECT_GE(main.scene.observers.dynamic_shells, 4);
    }
  }
  // The small budget's L = 40 box: the 12 shells with |k| <= 0.75 (n^2 = 1 ... 20).
  const StudyPlan small = plan_study(StudyKind::bulk_steady, Budget::small, "/tmp/x", 2);
  EXPECT_EQ(small.runs.front().scene.observers.dynamic_shells, 12);
  EXPECT_EQ(small.runs.size(), 15u);
}

TEST(Studies, BulkSteady) {
  const auto h = run_study("bulk-steady", {"steady_rho_z_and_h", "steady_structure_msd",
                                           "sound_dispersion", "snapshot_A1", "snapshot_A2",
                                           "snapshot_A3"});
  ASSERT_EQ(h["amplitudes"].size(), 3u);
  for (const auto& a : h["amplitudes"]) {
    for (const char* key : {"v_T", "v_T_over_A_omega", "T_z", "r_c", "s", "D", "S_k0"})
      EXPECT_TRUE(measured(a[key])) << key << ": " << a.dump();
    for (const char* key :
         {"gamma", "c_0_model", "c_0_thermo", "c_inf", "c_s", "c_s_is", "c_k_shells"})
      EXPECT_TRUE(a.contains(key)) << key << ": " << a.dump();
    EXPECT_GT(a["v_T"]["value"].get<double>(), 0.0);
  }
  // Even the tiny budget measures gamma and dP/drho at A3 (the tiny box has too few shells
  // with k l <= 0.15 for the model fit).
  const auto& a3 = h["amplitudes"][2];
  EXPECT_TRUE(measured(a3["gamma"])) << a3.dump();
  EXPECT_TRUE(measured(a3["c_0_thermo"])) << a3.dump();
  EXPECT_GT(a3["c_k_shells"]["k"].size(), 2u);
}

TEST(Studies, BulkQuench) {
  std::vector<std::string> figs = {"relaxation",         "extremum_scaling",
                                   "collapse",           "snapshots_A1_to_A3",
                                   "snapshots_A3_to_A1", "reference_steady_rho_z_and_h"};
  for (const char* p : {"A1_to_A2", "A1_to_A3", "A2_to_A1", "A2_to_A3", "A3_to_A1", "A3_to_A2"})
    figs.push_back(std::string("correlation_") + p);
  const auto h = run_study("bulk-quench", figs);
  ASSERT_EQ(h["protocols"].size(), 6u);
  for (const auto& p : h["protocols"]) {
    EXPECT_TRUE(p["relaxation"]["temperature"].contains("model")) << p.dump();
    EXPECT_TRUE(p.contains("v_E") && p.contains("regimes") && p.contains("crossover_time"))
        << p.dump();
  }
}

TEST(Studies, SlitSteady) {
  const auto h = run_study("slit-steady",
                           {"slit_steady_vs_inverse_Lx", "slit_steady_rho_z", "slit_snapshot",
                            "slit_stress_profile_A1", "slit_stress_profile_A2",
                            "slit_stress_profile_A3"});
  ASSERT_EQ(h["amplitudes"].size(), 3u);
  for (const auto& a : h["amplitudes"]) {
    for (const char* key : {"a_T", "a_Pint", "a_Pwall", "a_P", "a_Pxx"})
      EXPECT_TRUE(measured(a[key])) << key << ": " << a.dump();
    // Momentum balance at every Lx: P_xx - P_wall with an error.
    ASSERT_EQ(a["momentum_balance"].size(), 3u) << a.dump();
    for (const auto& b : a["momentum_balance"]) EXPECT_TRUE(measured(b["P_xx_minus_P_wall"]));
    EXPECT_TRUE(a["T_not_stationary_lx"].is_array());
  }
}

TEST(Studies, SlitQuench) {
  const auto h = run_study("slit-quench", {"slit_quench_A1_to_A3", "slit_quench_A3_to_A1",
                                           "slit_quench_scaling", "slit_quench_tE"});
  ASSERT_EQ(h["protocols"].size(), 2u);
  for (const auto& p : h["protocols"]) {
    EXPECT_TRUE(measured(p["temperature"]["a_t"])) << p.dump();
    EXPECT_TRUE(measured(p["pressure_wall"]["a_Y"])) << p.dump();
    EXPECT_EQ(p["t_E"].size(), 3u);
  }
}

TEST(Studies, BulkStudiesRunInTheBoxSizesAskedFor) {
  using namespace shaker::study;
  const StudyPlan steady = plan_study(StudyKind::bulk_steady, Budget::small, "/tmp/x", 2, 1, {800, 1600});
  std::map<double, int> main_runs;
  for (const auto& r : steady.runs)
    if (r.role == "main") ++main_runs[r.scene.Lx];
  EXPECT_EQ(main_runs[800], 3);   // A1, A2, A3 in each box
  EXPECT_EQ(main_runs[1600], 3);
  EXPECT_EQ(steady.runs.front().name, "bulk_A1_L800");
  const StudyPlan quench = plan_study(StudyKind::bulk_quench, Budget::small, "/tmp/x", 2, 1, {800, 1600});
  std::map<double, double> fronts_cpu;
  for (const auto& r : quench.runs)
    if (r.purpose == "fronts") fronts_cpu[r.scene.Lx] += 1.0;
  EXPECT_EQ(fronts_cpu[800], 6.0);  // every quench in both boxes
  EXPECT_EQ(fronts_cpu[1600], 6.0);
  EXPECT_THROW(plan_study(StudyKind::slit_steady, Budget::small, "/tmp/x", 2, 1, {800}), shaker::SceneError);
  EXPECT_THROW(plan_study(StudyKind::bulk_steady, Budget::small, "/tmp/x", 2, 1, {5}), shaker::SceneError);
}
