// The protocol runner and its H5MD output: reproducibility, read-back, the /parameters
// round trip, and the never-lose-data rules.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/io/h5md_reader.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_run_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

Scene small_quench(const std::string& out) {
  return parse_scene("[geometry]\nL = 12\n", "t",
                     {"driving.amplitude=0.05", "driving.quench_to=0.002", "protocol.equilibrate=2",
                      "protocol.time=3", "protocol.sample_interval=0.5", "protocol.snapshots=[0.0, 1.5, 3.0]",
                      "observers.density_profile_bins=10", "run.output=\"" + out + "\""});
}

std::vector<std::string> datasets(const io::H5mdReader& r, const std::string& group) {
  std::vector<std::string> out;
  for (const auto& name : r.list(group)) {
    const std::string path = group == "/" ? "/" + name : group + "/" + name;
    auto children = r.exists(path) ? r.list(path) : std::vector<std::string>{};
    if (children.empty())
      out.push_back(path);
    else
      for (auto& c : datasets(r, path)) out.push_back(c);
  }
  return out;
}

}  // namespace

TEST(RunOutput, SameSeedGivesBitIdenticalOutput) {
  const auto a = scratch("a.h5"), b = scratch("b.h5");
  RunOptions opt;
  opt.overwrite = true;
  run_scene(small_quench(a), opt);
  run_scene(small_quench(b), opt);
  io::H5mdReader ra(a), rb(b);
  int compared = 0;
  for (const char* ds : {"/particles/all/position/value", "/particles/all/velocity/value",
                         "/results/temperature/value", "/results/pressure_internal/value",
                         "/results/temperature_z/value", "/results/events/value",
                         "/results/density_profile/value"}) {
    ASSERT_TRUE(ra.exists(ds)) << ds;
    EXPECT_EQ(ra.read_doubles(ds), rb.read_doubles(ds)) << ds;
    ++compared;
  }
  EXPECT_EQ(compared, 7);
}

TEST(RunOutput, ContentsReadBackAndMatchTheSummary) {
  const auto f = scratch("c.h5");
  RunOptions opt;
  opt.overwrite = true;
  const Scene scene = small_quench(f);
  const nlohmann::json j = run_scene(scene, opt);
  io::H5mdReader r(f);
  // H5MD layout.
  EXPECT_TRUE(r.exists("/h5md"));
  EXPECT_TRUE(r.exists("/particles/all/box"));
  std::vector<std::size_t> shape;
  const auto pos = r.read_doubles("/particles/all/position/value", &shape);
  ASSERT_EQ(shape.size(), 3u);
  EXPECT_EQ(shape[0], 3u);  // three snapshots
  EXPECT_EQ(shape[1], scene.N);
  EXPECT_EQ(r.read_doubles("/particles/all/position/time"), (std::vector<double>{0.0, 1.5, 3.0}));
  // Every coordinate inside the box's edges [0, L]: z from the bottom plate's rest position.
  for (std::size_t k = 0; k < pos.size(); k += 3) {
    ASSERT_GE(pos[k], 0.0);
    ASSERT_LT(pos[k], scene.Lx);
    ASSERT_GE(pos[k + 2], 0.5 * scene.diameter - scene.driving.amplitude - 1e-9);
    ASSERT_LE(pos[k + 2], scene.Lz - 0.5 * scene.diameter + scene.driving.amplitude + 1e-9);
  }
  EXPECT_EQ(r.read_ints("/particles/all/position/step"),
            (std::vector<std::int64_t>{0, 1500000, 3000000}));
  EXPECT_EQ(r.read_doubles("/particles/all/box/edges/time"), (std::vector<double>{0.0, 1.5, 3.0}));
  // The time series: 6 bins of 0.5; the summary's mean is the mean of the stored series.
  const auto T = r.read_doubles("/results/temperature/value");
  const auto time = r.read_doubles("/results/temperature/time");
  ASSERT_EQ(T.size(), 6u);
  EXPECT_DOUBLE_EQ(time.front(), 0.25);
  double mean = 0;
  for (double x : T) mean += x / T.size();
  EXPECT_NEAR(j["temperature"]["mean"].get<double>(), mean, 1e-12 * mean);
  // Every time series has step (ticks of 1e-6 tau0), time and value.
  EXPECT_EQ(r.read_ints("/results/temperature/step").front(), 250000);
  EXPECT_EQ(r.read_strings_attribute("/results/events/value", "columns"),
            (std::vector<std::string>{"cell, pair, plate"}));
  std::vector<std::size_t> eshape;
  const auto events = r.read_doubles("/results/events/value", &eshape);
  ASSERT_EQ(eshape, (std::vector<std::size_t>{6, 3}));
  double total = 0;
  for (std::size_t b = 0; b < 6; ++b) total += events[3 * b + 1];
  EXPECT_LE(total, j["events"]["pair"].get<double>());
  EXPECT_GT(total, 0.9 * j["events"]["pair"].get<double>());
  // rho_z integrates to rho: (1/Lz) sum rho_z dz = N / A.
  const auto rho = r.read_doubles("/results/density_profile/value");
  const double dz = (scene.Lz - scene.diameter) / rho.size();
  double integral = 0;
  for (double x : rho) integral += x * dz / scene.Lz;
  EXPECT_NEAR(integral, scene.density(), 1e-12);
  EXPECT_EQ(r.read_string_attribute("/results/temperature/value", "unit"), "m sigma+2 tau0-2");
  // /parameters attributes carry their types: counts as integers, lengths as numbers.
  EXPECT_EQ(r.read_ints_attribute("/parameters/particles", "N"),
            (std::vector<std::int64_t>{static_cast<std::int64_t>(scene.N)}));
  EXPECT_EQ(r.read_double_attribute("/parameters/driving", "amplitude"), scene.driving.amplitude);
  EXPECT_EQ(r.read_doubles_attribute("/parameters/protocol", "snapshots"),
            (std::vector<double>{0.0, 1.5, 3.0}));
  EXPECT_EQ(r.read_string_attribute("/parameters/geometry", "kind"), "bulk");
  EXPECT_EQ(r.read_string_attribute("/", "validator"), "passed");
}

TEST(RunOutput, ParametersReproduceTheRun) {
  const auto f = scratch("p.h5"), g = scratch("p2.h5");
  RunOptions opt;
  opt.overwrite = true;
  run_scene(small_quench(f), opt);
  io::H5mdReader r(f);
  Scene again = parse_scene(r.read_string("/parameters/scene_toml"), "from-output",
                            {"run.output=\"" + g.string() + "\""});
  run_scene(again, opt);
  io::H5mdReader r2(g);
  for (const char* ds : {"/particles/all/position/value", "/results/temperature/value",
                         "/results/pressure_internal/value"})
    EXPECT_EQ(r.read_doubles(ds), r2.read_doubles(ds)) << ds;
}

TEST(RunOutput, ExistingOutputIsNeverOverwrittenWithoutPermission) {
  const auto f = scratch("keep.h5");
  { std::ofstream(f) << "precious"; }
  RunOptions opt;  // no overwrite
  EXPECT_THROW(run_scene(small_quench(f), opt), std::runtime_error);
  std::ifstream in(f);
  std::string content;
  in >> content;
  EXPECT_EQ(content, "precious");
  opt.overwrite = true;
  run_scene(small_quench(f), opt);
  EXPECT_TRUE(io::H5mdReader(f).exists("/h5md"));
}

TEST(RunOutput, EnsembleStoresMeanErrorAndSums) {
  const auto f = scratch("ens.h5");
  Scene s = small_quench(f);
  s.protocol.realizations = 3;
  RunOptions opt;
  opt.overwrite = true;
  run_scene(s, opt);
  io::H5mdReader r(f);
  const auto mean = r.read_doubles("/results/temperature/value");
  const auto err = r.read_doubles("/results/temperature/error");
  const auto sum = r.read_doubles("/ensemble/temperature/sum");
  ASSERT_EQ(mean.size(), err.size());
  for (std::size_t b = 0; b < mean.size(); ++b) {
    EXPECT_NEAR(mean[b], sum[b] / 3, 1e-12 * mean[b]);
    EXPECT_GT(err[b], 0.0);  // independent realizations with their own phases differ
  }
}

TEST(RunOutput, EnsembleDoesNotDependOnTheThreadCount) {
  const auto a = scratch("t1.h5"), b = scratch("t2.h5");
  RunOptions opt;
  opt.overwrite = true;
  Scene s1 = small_quench(a), s2 = small_quench(b);
  s1.protocol.realizations = s2.protocol.realizations = 4;
  s1.threads = 1;
  s2.threads = 2;
  EXPECT_EQ(choose_parallelism(s2).mode, "realizations");
  const auto j1 = run_scene(s1, opt);
  const auto j2 = run_scene(s2, opt);
  EXPECT_EQ(j1["events"], j2["events"]);
  io::H5mdReader r1(a), r2(b);
  for (const char* ds : {"/results/temperature/value", "/results/temperature/error",
                         "/results/pressure_internal/value", "/particles/all/position/value"})
    EXPECT_EQ(r1.read_doubles(ds), r2.read_doubles(ds)) << ds;
}
