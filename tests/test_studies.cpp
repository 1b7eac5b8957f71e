// `shaker study`: every study runs end to end at the test budget (tiny), prints its headline
// numbers with errors as JSON, and draws every figure as non-empty PNG and PDF files.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/study/quench_plan.hpp"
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
      if (shaker::study::is_type_one(
              int(std::find(amplitudes, amplitudes + 3, r.scene.driving.amplitude) - amplitudes),
              int(std::find(amplitudes, amplitudes + 3, r.scene.amplitude_at(0.0)) - amplitudes)))
        EXPECT_GE(r.expected_significance, 9.9) << r.name;
    }
    if (r.purpose == "relaxation") {
      ++relax;
      EXPECT_EQ(r.scene.N, 80000u);
    }
  }
  EXPECT_EQ(small, 6);
  EXPECT_EQ(large, 6);
  EXPECT_EQ(relax, 6);
  EXPECT_NE(describe_cost(p).find("expected front significance"), std::string::npos);
  EXPECT_EQ(plan_study(StudyKind::slit_steady, Budget::paper, "/tmp/x", 1).runs.back().scene.Ly,
            400.0);
  EXPECT_THROW(parse_budget("huge"), std::invalid_argument);
}

TEST(Studies, BulkSteady) {
  const auto h = run_study("bulk-steady", {"steady_rho_z_and_h", "steady_structure_msd",
                                           "snapshot_A1", "snapshot_A2", "snapshot_A3"});
  ASSERT_EQ(h["amplitudes"].size(), 3u);
  for (const auto& a : h["amplitudes"]) {
    for (const char* key : {"v_T", "v_T_over_A_omega", "T_z", "r_c", "s", "D", "S_k0"})
      EXPECT_TRUE(measured(a[key])) << key << ": " << a.dump();
    EXPECT_TRUE(a.contains("c_s"));
    EXPECT_GT(a["v_T"]["value"].get<double>(), 0.0);
  }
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
