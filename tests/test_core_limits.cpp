// How a run uses its threads on a machine it may not have to itself (docs/parallel.md,
// "Shared cores"): a single system's engine gets no more threads than the cores this process
// may use (affinity mask, cgroup quota) or, when measured, finds idle, and the driver says so;
// ensembles share their tasks over threads and MPI ranks alike; the summary's times add up.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/run/protocol.hpp"
#include "core/run/resources.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

/// A bulk box of side L (N = L^2 / 2 spheres).
Scene system_of(int L, int realizations, int threads) {
  return parse_scene("", "limits",
                     {"geometry.L=" + std::to_string(L),
                      "protocol.realizations=" + std::to_string(realizations),
                      "run.threads=" + std::to_string(threads)});
}

struct Result {
  int status = -1;
  std::string out, err;
};

/// Runs `cmd`, stdout and stderr apart.
Result shell(const std::string& cmd) {
  const fs::path err = fs::temp_directory_path() / ("shaker_limits_" + std::to_string(::getpid()) + ".err");
  Result r;
  FILE* p = popen((cmd + " 2>'" + err.string() + "'").c_str(), "r");
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  r.status = WEXITSTATUS(pclose(p));
  FILE* e = std::fopen(err.string().c_str(), "r");
  while (e && std::fgets(buf.data(), buf.size(), e)) r.err += buf.data();
  if (e) std::fclose(e);
  fs::remove(err);
  return r;
}

}  // namespace

TEST(CoreLimits, ASingleSystemGetsNoMoreEngineThreadsThanCores) {
  const Scene big = system_of(100, 1, 2);
  EXPECT_EQ(choose_parallelism(big).mode, "engine");
  ParallelContext one_core;
  one_core.cores = 1;
  one_core.limit_text = "1 core (affinity mask)";
  const Parallelism p = choose_parallelism(big, one_core);
  EXPECT_EQ(p.mode, "serial");
  EXPECT_EQ(p.engine_threads, 1);
  EXPECT_NE(p.note.find("1 core (affinity mask)"), std::string::npos) << p.note;
  // Two cores, one of them busy with other work (measured): the serial engine, and why.
  ParallelContext busy;
  busy.cores = 2;
  busy.idle = 1.0;
  const Parallelism q = choose_parallelism(big, busy);
  EXPECT_EQ(q.mode, "serial");
  EXPECT_NE(q.note.find("other work keeps 1.0"), std::string::npos) << q.note;
  busy.idle = 1.8;
  EXPECT_EQ(choose_parallelism(big, busy).mode, "engine");
  // A quota of 1.5 cores is one whole core.
  ParallelContext quota;
  quota.cores = 1.5;
  EXPECT_EQ(choose_parallelism(big, quota).engine_threads, 1);
}

TEST(CoreLimits, EnsemblesShareTasksOverThreadsAndRanksAlike) {
  const Scene ens = system_of(30, 5, 4);
  Parallelism p = choose_parallelism(ens);
  EXPECT_EQ(p.mode, "realizations");
  EXPECT_EQ(p.realization_threads, 4);
  EXPECT_EQ(p.engine_threads, 1);
  ParallelContext two_cores;
  two_cores.cores = 2;
  two_cores.limit_text = "2 cores (affinity mask)";
  p = choose_parallelism(ens, two_cores);
  EXPECT_EQ(p.realization_threads, 2);
  EXPECT_NE(p.note.find("2 cores"), std::string::npos);
  // Rank 1 of 2 holds tasks 1 and 3; rank 2 of 3 of a 2-task ensemble holds none. A rank
  // with one task still gives it one engine thread, as a one-process run of many does.
  ParallelContext r1;
  r1.ranks = 2;
  r1.rank = 1;
  p = choose_parallelism(ens, r1);
  EXPECT_EQ(p.mode, "realizations");
  EXPECT_EQ(p.realization_threads, 2);
  ParallelContext r2;
  r2.ranks = 3;
  r2.rank = 2;
  EXPECT_EQ(choose_parallelism(system_of(30, 2, 4), r2).mode, "idle");
  ParallelContext r4;
  r4.ranks = 4;
  r4.rank = 3;
  p = choose_parallelism(system_of(100, 4, 4), r4);
  EXPECT_EQ(p.mode, "serial");
  EXPECT_EQ(p.engine_threads, 1);
  // Branched: the chains are the tasks.
  Scene br = system_of(30, 12, 4);
  br.protocol.branch_interval = 1;
  br.protocol.branch_chains = 3;
  EXPECT_EQ(ensemble_tasks(br), 3);
  EXPECT_EQ(choose_parallelism(br).realization_threads, 3);
}

TEST(CoreLimits, TheMachinesLimitsAreReadable) {
  const CoreLimit l = core_limit();
  EXPECT_GE(l.affinity, 1);
  EXPECT_GE(l.cores(), 1.0);
  EXPECT_LE(l.cores(), l.affinity);
  const double idle = idle_cores(std::chrono::milliseconds(20));
  EXPECT_LE(idle, l.cores() + 1e-9);
}

TEST(CoreLimits, TheDriverSaysWhenAnAffinityMaskLeavesOneCore) {
  if (std::system("command -v taskset > /dev/null 2>&1") != 0) GTEST_SKIP() << "no taskset";
  const fs::path out = fs::temp_directory_path() / ("shaker_limits_" + std::to_string(::getpid()) + ".h5");
  const Result r = shell("taskset -c 0 " + std::string(SHAKER_BINARY) +
                         " bulk --L 100 --threads 2 --equilibrate 0.05 --time 0.5 "
                         "--sample-interval 0.5 --json --overwrite -o '" + out.string() + "'");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["parallelism"], "serial");
  EXPECT_EQ(j["threads"], 1);
  EXPECT_NE(r.err.find("run.threads = 2 but this process may use 1 core (affinity mask)"),
            std::string::npos)
      << r.err;
  fs::remove(out);
}

TEST(CoreLimits, TheSummarysTimesAddUp) {
  // The parallel engine whatever the load (--core-check off): its phases add up to its wall
  // time, and the run's parts to the run's.
  const fs::path out = fs::temp_directory_path() / ("shaker_times_" + std::to_string(::getpid()) + ".h5");
  const Result r = shell(std::string(SHAKER_BINARY) +
                         " bulk --L 100 --threads 2 --core-check off --equilibrate 0.2 --time 0.5 "
                         "--sample-interval 0.25 --json --quiet --overwrite -o '" + out.string() + "'");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["parallelism"], "engine");
  double parts = 0;
  for (const char* k : {"seconds_run", "seconds_imbalance_wait", "seconds_check", "seconds_rerun",
                        "seconds_sync", "seconds_rebalance", "seconds_renumber", "seconds_other"})
    parts += j[k].get<double>();
  const double engine = j["seconds_engine"].get<double>();
  EXPECT_NEAR(parts, engine, 1e-9 * engine + 1e-12) << j.dump(1);
  EXPECT_GT(j["cpu_seconds_run"].get<double>(), 0.0);
  const double eff = j["parallel_efficiency"].get<double>();
  EXPECT_GT(eff, 0.0);
  EXPECT_LE(eff, 1.0 + 1e-9);
  const auto& t = j["timing"];
  EXPECT_NEAR(t["setup_seconds"].get<double>() + t["simulation_seconds"].get<double>() +
                  t["output_seconds"].get<double>(),
              t["wall_seconds"].get<double>(), 1e-9);
  EXPECT_GE(t["simulation_seconds"].get<double>(), engine);
  fs::remove(out);
}

TEST(CoreLimits, ARunWhoseThreadsIdleHalfTheTimeSaysSo) {
  // The case: 67 s with 52.7 s waiting at barriers and syncing, on two threads.
  const nlohmann::json engine = {{"seconds_engine", 67.0}, {"seconds_run", 9.0}, {"seconds_sync", 52.7}};
  const std::string w = efficiency_warning(0.13, 67.0, 2, engine);
  EXPECT_NE(w.find("parallel efficiency 0.13"), std::string::npos) << w;
  EXPECT_NE(w.find("the 2 threads were busy 13 %"), std::string::npos) << w;
  EXPECT_NE(w.find("run 9.0"), std::string::npos) << w;
  EXPECT_NE(w.find("fewer threads (--threads)"), std::string::npos) << w;
  // Realizations one per thread: no engine times to name.
  const std::string r = efficiency_warning(0.4, 30.0, 4, nlohmann::json::object());
  EXPECT_NE(r.find("the 4 threads were busy 40 %"), std::string::npos) << r;
  EXPECT_EQ(r.find("engine"), std::string::npos) << r;
  // Not below one half, too short to judge, or not measured: nothing.
  EXPECT_EQ(efficiency_warning(0.5, 67.0, 2, engine), "");
  EXPECT_EQ(efficiency_warning(0.2, 9.9, 2, engine), "");
  EXPECT_EQ(efficiency_warning(-1.0, 67.0, 2, engine), "");
}
