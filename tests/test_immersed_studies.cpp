// The immersed-body studies (core/study/immersed_studies.hpp): their plans put the fluid on
// both sides of a plate at exactly the scene's density and the cylinders at the planned gaps;
// the paper budget's cost is printed; each study runs end to end at the tiny budget, its
// analysis is consistent with the runs it read (the net pressure is the outer faces' minus
// the inner faces' pressure, the slit difference the slits' own P_wall), and every figure is
// drawn.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/study/run_data.hpp"
#include "core/study/studies.hpp"

namespace fs = std::filesystem;
using namespace shaker;
using namespace shaker::study;

namespace {

std::string shell_json(const std::string& args, int& status) {
  const std::string cmd = std::string(SHAKER_BINARY) + " " + args + " 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
  status = WEXITSTATUS(pclose(p));
  return out;
}

fs::path study_dir(const std::string& kind) {
  return fs::temp_directory_path() / ("shaker_test_immersed_" + std::to_string(::getpid())) / kind;
}

nlohmann::json run_tiny(const std::string& kind, const std::string& figure) {
  const fs::path d = study_dir(kind);
  int status = 0;
  const std::string out = shell_json("study " + kind + " --budget tiny --threads 2 --json --quiet --out " +
                                         d.string() + " --scripts " + SHAKER_SOURCE_DIR + "/python",
                                     status);
  EXPECT_EQ(status, 0) << out;
  for (const char* ext : {".png", ".pdf"}) {
    const fs::path f = d / "figures" / (figure + ext);
    EXPECT_TRUE(fs::exists(f)) << f;
    if (fs::exists(f)) EXPECT_GT(fs::file_size(f), 1000u) << f;
  }
  return status == 0 ? nlohmann::json::parse(out) : nlohmann::json{};
}

}  // namespace

TEST(ImmersedStudies, PlansFillBothSidesOfEveryPlateAtTheDensity) {
  for (Budget b : {Budget::tiny, Budget::small, Budget::medium, Budget::paper}) {
    for (StudyKind k : {StudyKind::immersed_steady, StudyKind::immersed_quench}) {
      const StudyPlan plan = plan_study(k, b, "/tmp/x", 2);
      int plates = 0;
      for (const StudyRun& r : plan.runs) {
        const Scene& s = r.scene;
        if (s.bodies.plate_x.empty()) {
          EXPECT_EQ(s.geometry, Geometry::slit) << r.name;
          continue;
        }
        ++plates;
        const std::vector<FluidRegion> regions = fluid_regions(s);
        ASSERT_EQ(regions.size(), 2u) << r.name;
        for (const FluidRegion& g : regions)
          EXPECT_DOUBLE_EQ(static_cast<double>(g.N) / g.area, 0.5) << r.name;  // exactly rho
      }
      EXPECT_GT(plates, 1) << to_string(k);
    }
    const StudyPlan cyl = plan_study(StudyKind::inclusions, b, "/tmp/x", 2);
    for (const StudyRun& r : cyl.runs) {
      const auto& c = r.scene.bodies.cylinders;
      ASSERT_EQ(c.size(), 2u);
      EXPECT_GT(std::hypot(c[1].x - c[0].x, c[1].y - c[0].y) - c[0].radius - c[1].radius, 0.4);
    }
  }
  // The paper budget's cost is printed, and exceeds the small one's many times.
  const StudyPlan small = plan_study(StudyKind::immersed_steady, Budget::small, "/tmp/x", 2);
  const StudyPlan paper = plan_study(StudyKind::immersed_steady, Budget::paper, "/tmp/x", 2);
  EXPECT_GT(paper.estimated_cpu_seconds, 20 * small.estimated_cpu_seconds);
  EXPECT_NE(describe_cost(paper).find("thread-hours"), std::string::npos);
}

TEST(ImmersedStudies, SteadyStudyRunsAndItsAnalysisIsTheRunsOwn) {
  const nlohmann::json h = run_tiny("immersed-steady", "immersed_net_pressure_vs_D");
  ASSERT_TRUE(h.contains("results"));
  const nlohmann::json& e = h["results"].at(0);
  ASSERT_EQ(e["rows"].size(), 2u);
  for (const auto& row : e["rows"]) {
    EXPECT_TRUE(row["net"].is_array() && row["net"][1].get<double>() > 0);
    EXPECT_TRUE(row.contains("slit_difference"));
    EXPECT_TRUE(row.contains("slit_fit_prediction"));
  }
  // Recompute the analysis of the first gap from the run files.
  const fs::path d = study_dir("immersed-steady");
  const RunData plates = load_run((d / "runs" / "plates_A3_D3.h5").string());
  const RunData slit_in = load_run((d / "runs" / "slit_A3_Lx3.h5").string());
  const RunData slit_out = load_run((d / "runs" / "slit_A3_Lx10.h5").string());
  const auto& b = plates.bodies;
  const Series& net = b.at("plate_net_pressure");
  for (std::size_t i = 0; i < net.value.size(); ++i) {
    const double outer = b.at("plate0_pressure_left").value[i] + b.at("plate1_pressure_right").value[i];
    const double inner = b.at("plate0_pressure_right").value[i] + b.at("plate1_pressure_left").value[i];
    EXPECT_NEAR(net.value[i], 0.5 * (outer - inner), 1e-9 * (1 + std::abs(outer)));
    // Each plate's own net force along +x; the pair's net pressure is half their difference.
    const double f0 = b.at("plate0_force_x").value[i], f1 = b.at("plate1_force_x").value[i];
    EXPECT_NEAR(f0, b.at("plate0_pressure_left").value[i] - b.at("plate0_pressure_right").value[i],
                1e-9 * (1 + std::abs(outer)));
    EXPECT_NEAR(net.value[i], 0.5 * (f0 - f1), 1e-9 * (1 + std::abs(outer)));
  }
  EXPECT_NEAR(e["rows"][0]["net"][0].get<double>(), steady_mean(net).value, 1e-12);
  const double diff = steady_mean(slit_out.pressure_wall).value - steady_mean(slit_in.pressure_wall).value;
  EXPECT_NEAR(e["rows"][0]["slit_difference"][0].get<double>(), diff, 1e-9 * (1 + std::abs(diff)));
  std::error_code ec;
  fs::remove_all(study_dir("").parent_path(), ec);
}

TEST(ImmersedStudies, QuenchAndInclusionStudiesRunEndToEnd) {
  const nlohmann::json q = run_tiny("immersed-quench", "immersed_quench_A1_to_A3");
  ASSERT_TRUE(q.contains("results"));
  for (const auto& row : q["results"].at(0)["rows"]) {
    EXPECT_TRUE(row["peak"].is_object());
    EXPECT_GT(row["direct_vs_slit_difference"]["dof"].get<int>(), 0);
  }
  const nlohmann::json c = run_tiny("inclusions", "inclusions_force_vs_gap");
  ASSERT_TRUE(c.contains("results"));
  ASSERT_EQ(c["results"].size(), 2u);  // two radii
  for (const auto& e : c["results"])
    for (const auto& row : e["rows"]) EXPECT_GT(row["attraction"][1].get<double>(), 0.0);
  std::error_code ec;
  fs::remove_all(study_dir("").parent_path(), ec);
}
