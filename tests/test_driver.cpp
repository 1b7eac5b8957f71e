// The shaker command line: exit codes, messages naming the field, the JSON summary, and
// that a bad command never destroys an existing output.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace {
struct Result {
  int status;
  std::string out;
};
Result shell(const std::string& args) {
  const std::string cmd = std::string(SHAKER_BINARY) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int rc = pclose(p);
  return {WEXITSTATUS(rc), out};
}
fs::path scratch() {
  fs::path d = fs::temp_directory_path() / ("shaker_test_driver_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST(Driver, BulkShortcutPrintsTheJsonSummary) {
  const auto out = scratch() / "bulk.h5";
  const Result r = shell("bulk --L 10 --amplitude 0.05 --equilibrate 1 --time 2 --seed 3 --quiet --json --overwrite --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"engine", "geometry", "N", "Lx", "Ly", "amplitude", "omega", "simulated_time",
                          "wall_seconds", "events", "events_per_second", "temperature", "temperature_z",
                          "pressure_internal", "pressure_wall", "collision_rate", "collapse_rule_fired",
                          "max_overlap", "peak_memory_bytes", "threads", "domains"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["geometry"], "bulk");
  EXPECT_EQ(j["N"], 50);
  EXPECT_DOUBLE_EQ(j["simulated_time"].get<double>(), 2.0);
  const double rate = 2.0 * j["events"]["pair"].get<double>() / (50 * 2.0);
  EXPECT_NEAR(j["collision_rate"].get<double>(), rate, 1e-12);
  EXPECT_TRUE(fs::exists(out));
}

TEST(Driver, SlitShortcutReportsWallPressure) {
  const auto out = scratch() / "slit.h5";
  const Result r = shell("slit --Lx 5 --Ly 20 --equilibrate 1 --time 2 --quiet --json --overwrite --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["geometry"], "slit");
  EXPECT_GT(j["pressure_wall"]["mean"].get<double>(), 0.0);
  EXPECT_GT(j["events"]["wall"].get<double>(), 0.0);
}

TEST(Driver, BadInputNamesTheFieldAndKeepsExistingOutput) {
  const auto out = scratch() / "keep.h5";
  { std::ofstream(out) << "old"; }
  struct Case { std::string args, needle; };
  const std::vector<Case> cases = {
      {"bulk --L -4", "geometry.L"},
      {"bulk --restitution 1.5", "restitution.pair"},
      {"bulk --set geometry.Lz=0.5", "geometry.Lz"},
      {"bulk --density 2", "particles.density"},
      {"bulk --set driving.amplitud=1", "driving.amplitud"},
      {"run /nonexistent/scene.toml", "cannot read"},
  };
  for (const auto& c : cases) {
    const Result r = shell(c.args + " --quiet --out " + out.string());
    EXPECT_EQ(r.status, 2) << c.args << ": " << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << c.args << ": " << r.out;
  }
  // A valid run onto an existing file without --overwrite is refused too.
  const Result r = shell("bulk --L 10 --time 1 --equilibrate 0 --quiet --out " + out.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("--overwrite"), std::string::npos) << r.out;
  std::ifstream in(out);
  std::string content;
  in >> content;
  EXPECT_EQ(content, "old");
}

TEST(Driver, MalformedTomlReportsTheLine) {
  const auto scene = scratch() / "bad.toml";
  { std::ofstream(scene) << "[geometry]\nkind = \"bulk\"\nL = [\n"; }
  const Result r = shell("run " + scene.string() + " --quiet");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("line"), std::string::npos) << r.out;
}

TEST(Driver, RepeatsARunFromItsOutputFile) {
  const auto a = scratch() / "first.h5", b = scratch() / "again.h5";
  const Result r1 = shell("bulk --L 10 --time 1 --equilibrate 1 --seed 9 --quiet --json --overwrite --out " + a.string());
  ASSERT_EQ(r1.status, 0) << r1.out;
  const Result r2 = shell("run " + a.string() + " --quiet --json --overwrite --out " + b.string());
  ASSERT_EQ(r2.status, 0) << r2.out;
  const auto j1 = nlohmann::json::parse(r1.out), j2 = nlohmann::json::parse(r2.out);
  EXPECT_EQ(j1["events"], j2["events"]);
  EXPECT_EQ(j1["temperature"], j2["temperature"]);
}

TEST(Driver, HelpOnEverySubcommand) {
  for (const char* sub : {"run", "bulk", "slit"}) {
    const Result r = shell(std::string(sub) + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("--json"), std::string::npos) << sub;
  }
}

TEST(Driver, DomainsAsATileGridReachTheParallelEngine) {
  // `--domains AxB` sets the parallel engine's tile grid; results depend on the grid only and
  // every grid executes the serial events, so 2 x 2 tiles and 1 x 2 strips give the same
  // temperatures (from the same positions and velocities) bit for bit. Malformed grids are
  // refused with the allowed forms. (N = 4050: the driver runs smaller single systems serially.)
  const std::string base = "bulk --L 90 --amplitude 0.05 --equilibrate 0.5 --time 1 --seed 5 "
                           "--threads 2 --core-check off --quiet --json --overwrite ";
  nlohmann::json j[2];
  const char* grids[2] = {"2x2", "1x2"};
  for (int k = 0; k < 2; ++k) {
    const Result r = shell(base + "--domains " + grids[k] + " --out " +
                           (scratch() / ("grid" + std::to_string(k) + ".h5")).string());
    ASSERT_EQ(r.status, 0) << r.out;
    j[k] = nlohmann::json::parse(r.out);
  }
  EXPECT_EQ(j[0]["domains"], 4);
  EXPECT_EQ(j[1]["domains"], 2);
  EXPECT_EQ(j[0]["temperature"]["mean"], j[1]["temperature"]["mean"]);
  EXPECT_EQ(j[0]["events"]["pair"], j[1]["events"]["pair"]);
  for (const char* bad : {"2x", "x2", "0x2", "2x65", "2y2"}) {
    const Result r = shell(base + "--domains " + bad + " --out " + (scratch() / "bad.h5").string());
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.out.find("AxB with A, B in [1, 64]"), std::string::npos) << r.out;
  }
}
