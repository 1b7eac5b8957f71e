// Issue 18, parts 3-5: input that cannot mislead, no silent replacement, resource faults.
// Every bad input is refused before anything is written, with the field, the value and the
// allowed range; study, tradeoff and export refuse an existing output without --overwrite; a
// full disk (a file-size limit) ends with one clear error, no crash, the old output intact.
#include <gtest/gtest.h>

#include <array>
#include <climits>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include "core/run/input_checks.hpp"
#include "core/scene/scene_toml.hpp"

namespace fs = std::filesystem;
using namespace shaker;

namespace {

struct Result {
  int status;       ///< exit status, or 128 + signal
  std::string out;  ///< stdout and stderr
};
/// Runs `args` through sh: `env` is put before the binary, so "ulimit" and variables work.
Result shell(const std::string& args, const std::string& env = "") {
  const std::string cmd = "(" + env + " " + std::string(SHAKER_BINARY) + " " + args + ") 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int rc = pclose(p);
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc), out};
}
fs::path scratch() {
  fs::path d = fs::temp_directory_path() / ("shaker_test_robust_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
bool contains(const std::string& s, const std::string& needle) {
  return s.find(needle) != std::string::npos;
}
// A deterministic memory budget for the memory checks, whatever the machine has.
const std::string kMemory = "SHAKER_MEMORY_AVAILABLE=8e9";

}  // namespace

// Each class of bad input of the list: refused (status 2: bad input) naming the field,
// the value and the range, before the output is opened (the old file is untouched and no .tmp
// appears).
TEST(RobustInput, EveryBadInputIsRefusedNamingTheField) {
  const fs::path d = scratch();
  const fs::path out = d / "keep.h5";
  { std::ofstream(out) << "old"; }
  const fs::path empty = d / "empty.toml";
  { std::ofstream(empty) << "# only a comment\n\n"; }
  struct Case {
    std::string args;
    std::vector<std::string> needles;
  };
  const std::string quick = " --L 10 --time 1 --equilibrate 0";
  const std::vector<Case> cases = {
      {"run " + empty.string(), {"is empty", empty.string()}},
      {"run " + d.string(), {"is a directory"}},
      {"bulk" + quick + " --set protocol.realizations=4294967297",
       {"protocol.realizations", "4294967297", "[1, 1e6]"}},
      {"bulk" + quick + " --set run.threads=4294967298", {"run.threads", "4294967298", "[1, 1024]"}},
      {"bulk" + quick + " --threads 4294967298", {"run.threads", "4294967298", "[1, 1024]"}},
      {"bulk" + quick + " --realizations 4294967297", {"protocol.realizations", "[1, 1e6]"}},
      {"bulk" + quick + " --set protocol.realizations=2.5", {"protocol.realizations", "2.5", "integer"}},
      {"bulk" + quick + " --set observers.dynamic_shells=4294967297", {"observers.dynamic_shells", "[1, 400]"}},
      {"bulk" + quick + " --set soft.stiffness=inf", {"soft.stiffness", "finite"}},
      {"bulk" + quick + " --first-realization 2147483647",
       {"--first-realization", "2147483647", "[0, 2147483646]"}},
      {"bulk" + quick + " --first-realization 9999999999", {"--first-realization", "9999999999"}},
      {"bulk" + quick + " --realizations 4 --first-realization 2147483645",
       {"--first-realization", "[0, 2147483643]"}},
      {"bulk" + quick + " --first-realization -1", {"--first-realization", "-1"}},
      {"bulk" + quick + " --domains 0", {"--domains", "0", "[1, 4096]"}},
      {"bulk" + quick + " --domains -3", {"--domains", "-3", "[1, 4096]"}},
      {"slit --Lx 1 --Ly 20 --time 1 --equilibrate 0", {"geometry.Lx", "1"}},
      {"bulk" + quick + " --set driving.omega=1e6", {"driving.omega", "Gamma", "1e5"}},
      {"bulk --L 10 --time 100 --equilibrate 0 --sample-interval 1e-9",
       {"protocol.sample_interval", "1e-09", "memory"}},
      {"bulk --L 40 --time 1 --equilibrate 0 --set observers.correlation_dr=1e-7 --set 'observers.correlation_times=[0.5]'",
       {"observers.correlation_dr", "1e-07", "memory"}},
      {"bulk --L 15000 --N 100000000 --time 1 --equilibrate 0", {"particles.N", "1e+08", "memory"}},
  };
  for (const auto& c : cases) {
    const Result r = shell(c.args + " --quiet --out " + out.string(), kMemory);
    EXPECT_EQ(r.status, 2) << c.args << ": " << r.out;
    for (const auto& n : c.needles) EXPECT_TRUE(contains(r.out, n)) << c.args << " lacks '" << n << "': " << r.out;
    EXPECT_EQ(slurp(out), "old") << c.args;
    EXPECT_FALSE(fs::exists(out.string() + ".tmp")) << c.args;
  }
}

// The parser alone: 64-bit integers are range-checked before they are narrowed.
TEST(RobustInput, ParserRefusesIntegersBeyond32Bits) {
  for (const char* key : {"protocol.realizations", "protocol.branch_chains", "run.threads",
                          "observers.density_profile_bins", "observers.correlation_samples",
                          "observers.msd_particles", "observers.stress_profile_bins"}) {
    for (const char* v : {"4294967297", "-4294967295", "9223372036854775807"}) {
      try {
        (void)parse_scene("", "t", {std::string(key) + "=" + v});
        ADD_FAILURE() << key << "=" << v << " accepted";
      } catch (const SceneError& e) {
        EXPECT_TRUE(contains(e.what(), key)) << e.what();
        EXPECT_TRUE(contains(e.what(), v)) << e.what();
        EXPECT_TRUE(contains(e.what(), "allowed")) << e.what();
      }
    }
  }
  EXPECT_EQ(parse_scene("", "t", {"protocol.realizations=1000000"}).protocol.realizations, 1000000);
  // Found by the fuzz target (fuzz/regressions): a huge box wrapped the sphere count from the
  // density; the box is capped by the cell grid's 32-bit index, the count at 1e8.
  for (const auto& sets : std::vector<std::vector<std::string>>{
           {"geometry.L=1e308"},
           {"geometry.kind=\"slit\"", "geometry.Lx=1e300", "geometry.Ly=1e300", "particles.density=1e-300"},
           {"geometry.L=40000", "particles.density=0.5"}}) {
    try {
      (void)parse_scene("", "t", sets);
      ADD_FAILURE() << sets.front() << " accepted";
    } catch (const SceneError& e) {
      EXPECT_TRUE(contains(e.what(), "geometry.L") || contains(e.what(), "particles.density")) << e.what();
      EXPECT_TRUE(contains(e.what(), "allowed")) << e.what();
    }
  }
}

TEST(RobustInput, StreamRangeAndMemoryChecks) {
  Scene s = parse_scene("", "t", {"protocol.realizations=10"});
  EXPECT_NO_THROW((void)check_run_input(s, INT_MAX - 10, 1, 1));
  EXPECT_THROW((void)check_run_input(s, INT_MAX - 9, 1, 1), SceneError);
  EXPECT_THROW((void)check_run_input(s, 0, 0, 1), SceneError);
  // The estimate grows with what the request asks for and names the field that dominates.
  const MemoryEstimate base = estimate_memory(s, 1);
  EXPECT_GT(base.total(), 0.0);
  EXPECT_LT(base.total(), 1e9);
  s.protocol.sample_interval = 1e-9;
  const MemoryEstimate fine = estimate_memory(s, 1);
  EXPECT_GT(fine.total(), 1e12);
  EXPECT_EQ(fine.dominant_field, "protocol.sample_interval");
  EXPECT_GT(available_memory_bytes(), 0.0);  // /proc/meminfo and the cgroup are read here
}

// Warnings where the run is allowed but would mislead: Gamma far beyond the studied range, the
// soft engine's start transient above its target overlap.
TEST(RobustInput, UnresolvedScalesAndTheSoftStartTransientAreWarned) {
  const Scene hot = parse_scene("", "t", {"driving.omega=300"});  // Gamma = 4500
  const auto w = check_run_input(hot, 0, 1, 1);
  ASSERT_FALSE(w.empty());
  EXPECT_TRUE(contains(w.front(), "Gamma")) << w.front();
  const Scene soft = parse_scene("", "t", {"run.engine=\"soft\"", "driving.amplitude=0.002"});
  bool transient = false;
  for (const auto& m : check_run_input(soft, 0, 1, 1))
    transient = transient || (contains(m, "soft.impact_speed") && contains(m, "start transient"));
  EXPECT_TRUE(transient);
  const Scene fixed = parse_scene("", "t", {"run.engine=\"soft\"", "driving.amplitude=0.002",
                                            "soft.impact_speed=4.5"});
  EXPECT_TRUE(check_run_input(fixed, 0, 1, 1).empty());
  // The driver prints it.
  const fs::path out = scratch() / "soft.h5";
  const Result r = shell("bulk --L 8 --engine soft --amplitude 0.002 --time 0.05 --sample-interval 0.01 --equilibrate 0 "
                         "--overwrite --out " + out.string());
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "warning: soft engine")) << r.out;
}

// A directory as the output file: refused before the run, even with --overwrite.
TEST(RobustInput, DirectoryAsOutputIsRefusedUpFront) {
  const fs::path d = scratch() / "outdir";
  fs::create_directories(d);
  const Result r = shell("bulk --L 10 --time 1 --equilibrate 0 --quiet --overwrite -o " + d.string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "is a directory")) << r.out;
  EXPECT_TRUE(fs::is_directory(d));
  EXPECT_FALSE(fs::exists(d.string() + ".tmp"));
}

// A failure after the output was opened removes the partial .tmp and says so.
TEST(RobustInput, FailureAfterOpenRemovesThePartialFileAndSaysSo) {
  const fs::path out = scratch() / "failing.h5";
  { std::ofstream(out) << "previous"; }
  const Result r = shell("bulk --L 10 --time 1 --equilibrate 0 --quiet --overwrite -o " + out.string(),
                         "SHAKER_FAIL_STREAM=0");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "failed on purpose")) << r.out;
  EXPECT_TRUE(contains(r.out, "partial output '" + out.string() + ".tmp' was removed")) << r.out;
  EXPECT_FALSE(fs::exists(out.string() + ".tmp"));
  EXPECT_EQ(slurp(out), "previous");
}

// A full disk, provoked by a file-size limit (SIGXFSZ ignored, so write() fails with EFBIG):
// one error naming the file, exit status 1 (not a crash in HDF5's shutdown), the previous
// output byte for byte intact and no partial file left.
TEST(RobustInput, FullDiskGivesOneErrorAndKeepsTheOldOutput) {
  const fs::path out = scratch() / "big.h5";
  // A complete earlier run at that name.
  Result r = shell("bulk --L 10 --time 1 --equilibrate 0 --quiet --overwrite -o " + out.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string before = slurp(out);
  r = shell("bulk --L 40 --time 20 --equilibrate 1 --quiet --overwrite -o " + out.string() +
                " --set 'protocol.snapshots=[0.0,10.0,20.0]'",
            "trap '' XFSZ; ulimit -f 100;");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "shaker: error:")) << r.out;
  EXPECT_TRUE(contains(r.out, "big.h5.tmp")) << r.out;
  EXPECT_FALSE(contains(r.out, "Segmentation")) << r.out;
  EXPECT_EQ(slurp(out), before);
  EXPECT_FALSE(fs::exists(out.string() + ".tmp"));
}

// No silent replacement: study, tradeoff and export refuse an existing output.
TEST(RobustInput, StudyTradeoffAndExportRefuseExistingOutput) {
  const fs::path d = scratch() / "existing";
  fs::create_directories(d / "runs");
  { std::ofstream(d / "runs" / "keep.h5") << "first study"; }
  Result r = shell("study bulk-steady --budget tiny --quiet --out " + d.string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "already exists")) << r.out;
  EXPECT_TRUE(contains(r.out, "--overwrite")) << r.out;
  EXPECT_FALSE(contains(r.out, "estimated")) << "refused before the plan: " << r.out;
  EXPECT_EQ(slurp(d / "runs" / "keep.h5"), "first study");

  const std::string scene = std::string(SHAKER_SOURCE_DIR) + "/scenes/default.toml";
  r = shell("tradeoff " + scene + " --quiet --out " + d.string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "already exists")) << r.out;
  EXPECT_EQ(slurp(d / "runs" / "keep.h5"), "first study");
  // Tradeoff flags out of range, before any run.
  r = shell("tradeoff " + scene + " --quiet --steps-per-contact 0 --out " + (d / "t").string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--steps-per-contact")) << r.out;
  EXPECT_TRUE(contains(r.out, "[1, 1e6]")) << r.out;
  r = shell("tradeoff " + scene + " --quiet --overlaps -1 --out " + (d / "t").string());
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--overlaps")) << r.out;
  EXPECT_TRUE(contains(r.out, "(0, 0.2]")) << r.out;
  EXPECT_FALSE(fs::exists(d / "t"));
  // A sweep in which every soft point fails (one step per contact time: the stability guard)
  // measured nothing: exit status 1 with the reason, not a headline.
  r = shell("tradeoff " + scene + " --quiet --steps-per-contact 1 --overlaps 0.01 --set "
            "protocol.time=0.5 --set protocol.equilibrate=0.5 --set 'protocol.snapshots=[0.0]' --out " + (d / "allfail").string());
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "every one of the 1 soft points failed")) << r.out;

  const fs::path run = scratch() / "frames.h5";
  r = shell("bulk --L 10 --time 1 --equilibrate 0 --quiet --overwrite -o " + run.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const fs::path xyz = scratch() / "frames.xyz";
  { std::ofstream(xyz) << "old frames"; }
  r = shell("export " + run.string() + " --format xyz");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "already exists")) << r.out;
  EXPECT_EQ(slurp(xyz), "old frames");
}
