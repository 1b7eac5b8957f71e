// Ensembles across MPI ranks (docs/cluster.md): `mpirun -np 2 shaker bulk ...` writes the
// file a one-process run with the same realizations writes, bit for bit (every dataset and
// attribute but the measured wall-clock times), for independent and for branched
// realizations; a realization's packed result combines exactly like the original; an error
// is reported once and ends the job. The mpirun tests need a shaker built with MPI
// (SHAKER_MPI=ON, or AUTO with libopenmpi-dev installed, as scripts/install-deps.sh does).
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "core/ensemble/ensemble_data.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/run/ensemble_tasks.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

[[maybe_unused]] fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_mpi_" + std::to_string(::getpid())) / name;
  fs::create_directories(d);
  return d;
}

struct Result {
  int status = -1;
  std::string text;
};

[[maybe_unused]] Result shell(const std::string& cmd) {
  Result r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.text += buf.data();
  r.status = WEXITSTATUS(pclose(p));
  return r;
}

#ifdef SHAKER_MPIEXEC
/// mpirun as CI runs it: as root in a container (Open MPI refuses root without
/// --allow-run-as-root; no ptrace for its single-copy transfers), on a 2-core machine.
std::string mpirun(int ranks) {
  return std::string("OMPI_MCA_btl_vader_single_copy_mechanism=none ") + SHAKER_MPIEXEC +
         " --allow-run-as-root --oversubscribe --bind-to none -np " + std::to_string(ranks) + " ";
}
#endif

/// The two files hold the same datasets with the same values and the same attributes, all but
/// the measured times (/ensemble/realizations/wall_seconds and the root's summary_json, whose
/// physics is compared separately). h5diff (hdf5-tools) compares values exactly.
[[maybe_unused]] void expect_identical(const fs::path& a, const fs::path& b) {
  const Result d = shell("h5diff --exclude-path /ensemble/realizations/wall_seconds --exclude-attribute / '" +
                         a.string() + "' '" + b.string() + "'");
  EXPECT_EQ(d.status, 0) << "h5diff " << a << " " << b << ":\n" << d.text;
  const io::H5mdReader ra(a.string()), rb(b.string());
  const auto attrs = ra.list_attributes("/");
  EXPECT_EQ(attrs, rb.list_attributes("/"));
  for (const auto& name : attrs) {
    if (name == "summary_json") continue;
    try {
      EXPECT_EQ(ra.read_string_attribute("/", name), rb.read_string_attribute("/", name)) << name;
    } catch (const std::exception&) {
      const double x = ra.read_double_attribute("/", name), y = rb.read_double_attribute("/", name);
      EXPECT_EQ(std::memcmp(&x, &y, sizeof x), 0) << name;
    }
  }
  const auto ja = nlohmann::json::parse(ra.read_string_attribute("/", "summary_json"));
  const auto jb = nlohmann::json::parse(rb.read_string_attribute("/", "summary_json"));
  for (const char* key : {"temperature", "pressure_internal", "events", "realizations",
                          "max_overlap", "collision_rate", "simulated_time", "initial_states"})
    EXPECT_EQ(ja[key], jb[key]) << key;
  // Every dataset was compared: make sure there are some of each kind.
  EXPECT_TRUE(ra.exists("/ensemble/realizations/stream"));
  EXPECT_TRUE(ra.exists("/results/temperature/value"));
  EXPECT_TRUE(ra.exists("/observables/temperature/value"));  // the frames' own
}

#ifdef SHAKER_MPIEXEC
/// Runs `shaker ARGS` in one process and under mpirun -np 2, each in its own directory, and
/// expects the same file; returns the path of the MPI job's.
fs::path expect_two_ranks_write_the_one_process_file(const std::string& name, const std::string& args) {
  const fs::path one = scratch(name + "_one"), two = scratch(name + "_two");
  const std::string bin = SHAKER_BINARY;
  const Result a = shell("cd '" + one.string() + "' && " + bin + " " + args);
  EXPECT_EQ(a.status, 0) << a.text;
  const Result b = shell("cd '" + two.string() + "' && " + mpirun(2) + bin + " " + args);
  EXPECT_EQ(b.status, 0) << b.text;
  if (a.status == 0 && b.status == 0) expect_identical(one / "run.h5", two / "run.h5");
  return two / "run.h5";
}
#endif

/// A quench A3 -> A1 with every kind of ensemble record: time series, h(r, t) at two times
/// with its covariance, S(k), MSD, snapshots of realization 0.
[[maybe_unused]] std::string quench_args(int realizations) {
  return "bulk --L 14 --amplitude 0.05 --quench-to 0.005 --equilibrate 2 --time 4 "
         "--sample-interval 0.5 --realizations " +
         std::to_string(realizations) +
         " --set 'protocol.snapshots=[0.0, 4.0]' --set 'observers.correlation_times=[1.0, 3.0]' "
         "--set observers.correlation_window=1 --set observers.correlation_samples=2 "
         "--set observers.structure_factor=true --set observers.msd=true --quiet -o run.h5";
}

}  // namespace

TEST(MpiEnsemble, PackedResultsCombineBitForBit) {
  RealizationResult r;
  r.threads = 2;
  r.domains = 3;
  r.extra = {{"windows", 17.0}, {"seconds_run", 0.1}};
  const std::vector<double> sums = {0.1, 1.0 / 3.0, -2.5e-300, 7.0, 0.0, -0.0};
  r.data.add_sum("pair_correlation/sum", sums, {2, 3}, "1");
  r.data.append_row("realizations/stream", std::vector<double>{5.0}, "1");
  r.data.append_row("realizations/tally", std::vector<double>{1, 2, 3, 4}, {2, 2}, "1");
  const std::vector<char> bytes = pack_result(41, r);
  const auto [k, back] = unpack_result(bytes);
  EXPECT_EQ(k, 41);
  EXPECT_EQ(back.threads, 2);
  EXPECT_EQ(back.domains, 3);
  EXPECT_EQ(back.extra, r.extra);
  ASSERT_EQ(back.data.arrays().size(), r.data.arrays().size());
  for (const auto& [path, a] : r.data.arrays()) {
    const auto& b = back.data.at(path);
    EXPECT_EQ(a.combine, b.combine) << path;
    EXPECT_EQ(a.shape, b.shape) << path;
    EXPECT_EQ(a.unit, b.unit) << path;
    ASSERT_EQ(a.data.size(), b.data.size()) << path;
    EXPECT_EQ(std::memcmp(a.data.data(), b.data.data(), a.data.size() * sizeof(double)), 0) << path;
  }
  // Combining the copy gives the bits that combining the original gives.
  ensemble::EnsembleData x, y;
  x.combine(r.data);
  x.combine(r.data);
  y.combine(back.data);
  y.combine(back.data);
  EXPECT_EQ(x.at("pair_correlation/sum").data, y.at("pair_correlation/sum").data);
  EXPECT_EQ(y.at("realizations/tally").shape, (std::vector<std::size_t>{2, 2, 2}));
  // Damaged bytes are refused, not misread.
  std::vector<char> cut(bytes.begin(), bytes.end() - 3);
  EXPECT_THROW(unpack_result(cut), std::invalid_argument);
}

TEST(MpiEnsemble, TasksGoRoundRobinWithTaskZeroOnRankZero) {
  EXPECT_EQ(tasks_of_rank(7, 0, 3), (std::vector<int>{0, 3, 6}));
  EXPECT_EQ(tasks_of_rank(7, 2, 3), (std::vector<int>{2, 5}));
  EXPECT_TRUE(tasks_of_rank(1, 1, 2).empty());
  // One run of equal tasks: round robin, as tasks_of_rank.
  const std::vector<std::vector<double>> one = {std::vector<double>(7, 1.0)};
  for (int rank = 0; rank < 3; ++rank) {
    std::vector<int> got;
    for (const TaskRef& t : assign_tasks(one, rank, 3)) got.push_back(t.task);
    EXPECT_EQ(got, tasks_of_rank(7, rank, 3)) << rank;
  }
  // Several runs (a study's): task 0 of each on rank 0 (it writes the frames), the others to
  // the least loaded rank by cost. Run 0: one long task 0 (cost 6) and three of cost 1; run 1:
  // tasks of cost 2.
  const std::vector<std::vector<double>> runs = {{6, 1, 1, 1}, {2, 2, 2}};
  EXPECT_EQ(task_ranks(runs, 2), (std::vector<std::vector<int>>{{0, 1, 1, 1}, {0, 1, 1}}));
  EXPECT_EQ(assign_tasks(runs, 0, 2), (std::vector<TaskRef>{{0, 0}, {1, 0}}));
  EXPECT_EQ(assign_tasks(runs, 1, 2).size(), 5u);
  EXPECT_EQ(task_ranks(runs, 3), (std::vector<std::vector<int>>{{0, 1, 2, 1}, {0, 2, 1}}));
}

TEST(MpiEnsemble, TwoRanksWriteTheOneProcessFileBitForBit) {
#ifndef SHAKER_MPIEXEC
  GTEST_SKIP() << "shaker was built without MPI (SHAKER_MPI=OFF, or AUTO without libopenmpi-dev): "
                  "no mpirun test";
#else
  const fs::path two = expect_two_ranks_write_the_one_process_file("independent", quench_args(5));
  if (HasFailure()) return;
  const io::H5mdReader r(two.string());
  EXPECT_EQ(r.read_doubles("/ensemble/realizations/stream"), (std::vector<double>{0, 1, 2, 3, 4}));
  EXPECT_TRUE(r.exists("/particles/all/position/value"));
  EXPECT_EQ(nlohmann::json::parse(r.read_string_attribute("/", "summary_json"))["mpi_ranks"], 2);
#endif
}

TEST(MpiEnsemble, BranchedChainsOnTwoRanksWithTwoThreadsEachMatchOneProcess) {
#ifndef SHAKER_MPIEXEC
  GTEST_SKIP() << "shaker was built without MPI: no mpirun test";
#else
  // Chains 0 and 2 on rank 0, chain 1 on rank 1; realization s is branch s / 3 of chain s mod 3.
  const std::string args =
      "bulk --L 16 --amplitude 0.005 --quench-to 0.05 --equilibrate 5 --time 1 "
      "--sample-interval 0.25 --realizations 8 --threads 2 --set protocol.branch_interval=2 "
      "--set protocol.branch_chains=3 --set 'observers.correlation_grid=\"fronts\"' "
      "--set observers.correlation_points_per_decade=4 --set observers.correlation_wide_from=2 "
      "--quiet -o run.h5 --first-realization 1";
  const fs::path two = expect_two_ranks_write_the_one_process_file("branched", args);
  if (HasFailure()) return;
  const io::H5mdReader r(two.string());
  EXPECT_EQ(r.read_doubles("/ensemble/realizations/stream"),
            (std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8}));
#endif
}

TEST(MpiEnsemble, AnErrorIsReportedOnceAndEndsTheJob) {
#ifndef SHAKER_MPIEXEC
  GTEST_SKIP() << "shaker was built without MPI: no mpirun test";
#else
  const fs::path dir = scratch("error");
  const std::string bin = SHAKER_BINARY;
  // Rank 0 cannot write its output (it exists): every rank stops before any work.
  ASSERT_EQ(shell("cd '" + dir.string() + "' && " + bin + " " + quench_args(2)).status, 0);
  const Result e = shell("cd '" + dir.string() + "' && " + mpirun(2) + bin + " " + quench_args(2));
  EXPECT_NE(e.status, 0) << e.text;
  const auto first = e.text.find("already exists");
  ASSERT_NE(first, std::string::npos) << e.text;
  EXPECT_EQ(e.text.find("already exists", first + 1), std::string::npos) << e.text;
  // Bad input: named once, exit status 2 as without MPI.
  const Result bad = shell("cd '" + dir.string() + "' && " + mpirun(2) + bin +
                           " bulk --L 14 --time -1 --quiet -o other.h5");
  EXPECT_NE(bad.status, 0);
  const auto named = bad.text.find("protocol.time");
  ASSERT_NE(named, std::string::npos) << bad.text;
  EXPECT_EQ(bad.text.find("protocol.time", named + 1), std::string::npos) << bad.text;
#endif
}

TEST(MpiEnsemble, ARealizationFailingOnAnotherRankEndsTheJobWithItsError) {
#ifndef SHAKER_MPIEXEC
  GTEST_SKIP() << "shaker was built without MPI: no mpirun test";
#else
  // Stream 1 is task 1, on rank 1: its error, named with the rank, ends the job while rank 0
  // is still computing.
  const fs::path dir = scratch("failure");
  const Result e = shell("cd '" + dir.string() + "' && SHAKER_FAIL_STREAM=1 " + mpirun(2) +
                         "-x SHAKER_FAIL_STREAM " + SHAKER_BINARY + " " + quench_args(4));
  EXPECT_NE(e.status, 0) << e.text;
  EXPECT_NE(e.text.find("rank 1 of 2: realization of stream 1 failed"), std::string::npos) << e.text;
  EXPECT_FALSE(fs::exists(dir / "run.h5"));
#endif
}

TEST(MpiEnsemble, AStudyOnTwoRanksWritesTheOneProcessRunsAndAnalysis) {
#ifndef SHAKER_MPIEXEC
  GTEST_SKIP() << "shaker was built without MPI: no mpirun test";
#else
  // The study's runs go together over the ranks (run_scenes); each run file and the analysis
  // are those of the one-process study, which runs them one after the other.
  const fs::path one = scratch("study_one"), two = scratch("study_two");
  const std::string args = std::string(SHAKER_BINARY) +
                           " study slit-quench --budget tiny --threads 2 --no-figures --quiet --out s";
  const Result a = shell("cd '" + one.string() + "' && " + args);
  ASSERT_EQ(a.status, 0) << a.text;
  const Result b = shell("cd '" + two.string() + "' && " + mpirun(2) + args);
  ASSERT_EQ(b.status, 0) << b.text;
  int runs = 0;
  for (const auto& e : fs::directory_iterator(one / "s" / "runs")) {
    ++runs;
    expect_identical(e.path(), two / "s" / "runs" / e.path().filename());
  }
  EXPECT_EQ(runs, 6);
  const auto ja = nlohmann::json::parse(std::ifstream(one / "s" / "analysis.json"));
  const auto jb = nlohmann::json::parse(std::ifstream(two / "s" / "analysis.json"));
  EXPECT_EQ(ja, jb);
#endif
}
