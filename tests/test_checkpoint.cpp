// Exact checkpoint and resume (core/run/checkpoint.hpp) and the stop signals
// (core/run/stop_signal.hpp): a run stopped at a checkpoint time and resumed writes the same
// output as the uninterrupted run (every dataset and attribute bit for bit, wall-time fields
// apart), for the serial engine, the parallel engine, ensembles and branched chains; a study
// stopped by SIGTERM resumes without running any realization twice.
#include <gtest/gtest.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "core/io/h5md_reader.hpp"
#include "core/run/checkpoint.hpp"
#include "core/run/protocol.hpp"
#include "core/run/stop_signal.hpp"
#include "core/scene/scene_toml.hpp"
#include "h5_compare.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("shaker_ckpt_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

Scene scene_of(const std::string& out, std::vector<std::string> sets) {
  sets.push_back("run.output=\"" + out + "\"");
  return parse_scene("", "test", sets);
}

RunOptions quiet_options() {
  RunOptions o;
  o.overwrite = true;
  o.core_check = CoreCheck::off;
  return o;
}

/// The run stopped by SIGTERM at its n-th checkpoint time (stops.size() sessions, each
/// stopped at its own n-th), then resumed to the end; returns the final summary.
nlohmann::json stop_and_resume(const Scene& scene, const std::vector<int>& stops) {
  stop_signal::install();
  fs::remove(scene.output);
  const std::string ckpt = checkpoint_path(scene);
  for (std::size_t s = 0; s < stops.size(); ++s) {
    ::setenv("SHAKER_STOP_AFTER_CHECKPOINTS", std::to_string(stops[s]).c_str(), 1);
    if (s == 0) EXPECT_THROW(run_scene(scene, quiet_options()), RunStopped);
    else EXPECT_THROW(resume_run(ckpt, quiet_options()), RunStopped);
    ::unsetenv("SHAKER_STOP_AFTER_CHECKPOINTS");
    stop_signal::clear();
    EXPECT_TRUE(fs::exists(ckpt)) << "session " << s;
    EXPECT_FALSE(fs::exists(scene.output + ".tmp")) << "the partial output is removed";
    EXPECT_FALSE(fs::exists(scene.output));
  }
  const nlohmann::json j = resume_run(ckpt, quiet_options());
  EXPECT_FALSE(fs::exists(ckpt)) << "a complete run removes its checkpoint";
  return j;
}

void expect_exact_resume(const std::string& name, const std::vector<std::string>& sets,
                         const std::vector<std::vector<int>>& stop_plans) {
  // One output name for all (it is stored in the file): the uninterrupted run's is moved aside.
  const std::string out = scratch(name + ".h5").string();
  const std::string ref = scratch(name + "_uninterrupted.h5").string();
  const nlohmann::json whole = run_scene(scene_of(out, sets), quiet_options());
  EXPECT_FALSE(fs::exists(out + ".ckpt"));
  fs::rename(out, ref);
  for (const auto& plan : stop_plans) {
    std::string tag = name;
    for (int n : plan) tag += "_" + std::to_string(n);
    const nlohmann::json j = stop_and_resume(scene_of(out, sets), plan);
    EXPECT_EQ(h5cmp::compare_files(ref, out), "") << "stopped at checkpoint times " << tag;
    EXPECT_EQ(j["checkpoint"]["realizations_started"], whole["checkpoint"]["realizations_started"])
        << "no realization ran twice";
    EXPECT_EQ(j["checkpoint"]["sessions"].get<int>(), static_cast<int>(plan.size()) + 1);
  }
}

}  // namespace

TEST(Checkpoint, SerialRunResumesBitIdenticalFromAnyCheckpointTime) {
  // Checkpoint times -2, -1, 0 (equilibration; 0 just before the quench) and 1, 2, 3
  // (production), frames at 1 and 2.5 with a per-particle field, a quench, and every observer
  // that saves its sums mid-realization (time series, collisions, density profile, Voronoi,
  // MSD, S(k), S(k, omega), the stress profile).
  expect_exact_resume("serial",
                      {"particles.N=200", "geometry.L=20", "protocol.equilibrate=3",
                       "protocol.time=4", "driving.quench_to=0.002", "protocol.snapshots=[1.0, 2.5]",
                       "observers.voronoi=true", "observers.density_profile_bins=8",
                       "observers.msd=true", "observers.structure_factor=true",
                       "observers.dynamic_structure_factor=true", "observers.stress_profile_bins=4",
                       "run.checkpoint_every=1"},
                      {{1}, {3}, {5}, {2, 2}});
}

TEST(Checkpoint, CheckpointTimesDoNotDependOnWhetherOneIsWritten) {
  // run.checkpoint_wall only decides when the file is written; the dynamics (rebuilt at each
  // checkpoint time) are the same.
  const std::vector<std::string> sets = {"particles.N=200", "geometry.L=20",
                                         "protocol.equilibrate=2", "protocol.time=3",
                                         "run.checkpoint_every=1"};
  const std::string a = scratch("every.h5").string(), b = scratch("wall.h5").string();
  run_scene(scene_of(b, sets), quiet_options());
  fs::rename(b, a);
  std::vector<std::string> wall = sets;
  wall.push_back("run.checkpoint_wall=1e6");
  run_scene(scene_of(b, wall), quiet_options());
  // Only the stored parameter run.checkpoint_wall differs.
  const std::string diff = h5cmp::compare_files(a, b);
  EXPECT_TRUE(diff.empty() || diff.find("parameters/run") != std::string::npos) << diff;
}

TEST(Checkpoint, ParallelEngineRunResumesBitIdentical) {
  // Two threads on one system of 4000 spheres: the parallel engine's two domains.
  const std::vector<std::string> sets = {"particles.N=4000", "geometry.L=90",
                                         "protocol.equilibrate=1", "protocol.time=1.5",
                                         "run.threads=2", "run.checkpoint_every=0.5"};
  const std::string ref = scratch("parallel_probe.h5").string();
  const nlohmann::json j = run_scene(scene_of(ref, sets), quiet_options());
  ASSERT_EQ(j["domains"].get<int>(), 2) << j["parallelism"];
  expect_exact_resume("parallel", sets, {{2}, {4}});
}

TEST(Checkpoint, EnsembleResumesWithItsFinishedRealizations) {
  // Four realizations on two threads: a stop finds some finished, some in progress.
  // h(r, t) at two times with its baseline before the quench (fed in equilibration).
  expect_exact_resume("ensemble",
                      {"particles.N=150", "geometry.L=18", "protocol.equilibrate=2",
                       "protocol.time=3", "protocol.realizations=4", "run.threads=2",
                       "driving.quench_to=0.005", "observers.correlation_times=[0.5, 2.0]",
                       "observers.correlation_baseline_samples=2",
                       "observers.correlation_baseline_window=1.5", "run.checkpoint_every=1"},
                      {{3}, {9}, {4, 5}});
}

TEST(Checkpoint, BranchedChainsResumeBitIdentical) {
  expect_exact_resume("branched",
                      {"particles.N=150", "geometry.L=18", "protocol.equilibrate=2",
                       "protocol.time=2", "protocol.realizations=4", "protocol.branch_interval=1",
                       "protocol.branch_chains=2", "driving.quench_to=0.005",
                       "run.checkpoint_every=1"},
                      {{1}, {3}, {2, 1}});
}

TEST(Checkpoint, EnsembleWithoutCheckpointTimesKeepsItsFinishedRealizations) {
  // No run.checkpoint_* at all: a signal still stops at the next realization end with a
  // checkpoint of those finished, which are not run again (the ensemble killed in
  // its 9th realization keeps 8). The soft engine takes the same path.
  for (const std::string engine : {"event-driven", "soft"}) {
    const std::vector<std::string> sets = {"particles.N=150", "geometry.L=18",
                                           "protocol.equilibrate=1", "protocol.time=2",
                                           "protocol.realizations=4", "run.engine=\"" + engine + "\""};
    const std::string out = scratch("ends_" + engine + ".h5").string();
    const std::string ref = scratch("ends_" + engine + "_uninterrupted.h5").string();
    run_scene(scene_of(out, sets), quiet_options());
    fs::rename(out, ref);
    stop_signal::install();
    ::setenv("SHAKER_STOP_AFTER_REALIZATIONS", "2", 1);
    EXPECT_THROW(run_scene(scene_of(out, sets), quiet_options()), RunStopped) << engine;
    ::unsetenv("SHAKER_STOP_AFTER_REALIZATIONS");
    stop_signal::clear();
    const RunCheckpoint c = read_checkpoint(out + ".ckpt");
    EXPECT_EQ(c.realizations_started, 2u) << engine;
    EXPECT_TRUE(c.in_progress.empty());
    const nlohmann::json j = resume_run(out + ".ckpt", quiet_options());
    EXPECT_EQ(j["checkpoint"]["realizations_restored"].get<int>(), 2) << engine;
    EXPECT_EQ(j["checkpoint"]["realizations_started"].get<int>(), 4) << engine;
    EXPECT_EQ(h5cmp::compare_files(ref, out), "") << engine;
  }
}

TEST(Checkpoint, SoftEngineRefusesCheckpointTimes) {
  try {
    parse_scene("[run]\nengine = \"soft\"\ncheckpoint_every = 1.0\n", "t");
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("run.checkpoint_every"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(parse_scene("[run]\nengine = \"soft\"\ncheckpoint_wall = 60.0\n", "t"));
}

TEST(Checkpoint, ForeignOrTruncatedFilesAreRefused) {
  const std::string p = scratch("foreign.ckpt").string();
  { std::FILE* f = std::fopen(p.c_str(), "wb"); std::fputs("not a checkpoint", f); std::fclose(f); }
  EXPECT_THROW(read_checkpoint(p), std::runtime_error);
  RunCheckpoint c;
  c.scene_toml = "x";
  c.tiles_x = 3;  // the parallel engine's grid (--domains AxB) is resumed with the run
  c.tiles_y = 2;
  write_checkpoint(p, c);
  const RunCheckpoint back = read_checkpoint(p);
  EXPECT_EQ(back.scene_toml, "x");
  EXPECT_EQ(back.tiles_x, 3);
  EXPECT_EQ(back.tiles_y, 2);
  fs::resize_file(p, fs::file_size(p) - 3);
  EXPECT_THROW(read_checkpoint(p), std::runtime_error);
}

namespace {

int spawn(const std::vector<std::string>& args) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

int wait_status(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

bool any_file_ending(const fs::path& dir, const std::string& suffix) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return false;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().string();
    if (n.size() >= suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
      return true;
  }
  return false;
}

}  // namespace

TEST(Checkpoint, StudyStoppedBySigtermResumesWithoutRerunningARealization) {
  const fs::path dir = scratch("study");
  fs::remove_all(dir);
  const pid_t pid = spawn({SHAKER_BINARY, "study", "slit-quench", "--budget", "tiny", "--threads",
                           "1", "--checkpoint-every", "1", "--no-figures", "--quiet", "-o",
                           dir.string()});
  // The scheduler's pre-kill signal, once the first run has written a checkpoint.
  while (!any_file_ending(dir / "runs", ".ckpt")) {
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, WNOHANG), 0) << "the study ended before its first checkpoint";
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, SIGTERM);
  ASSERT_EQ(wait_status(pid), stop_signal::stopped_exit_code);
  EXPECT_TRUE(fs::exists(dir / "study_resume.json"));
  EXPECT_TRUE(any_file_ending(dir / "runs", ".ckpt"));
  EXPECT_FALSE(any_file_ending(dir / "runs", ".tmp"));

  const pid_t again = spawn({SHAKER_BINARY, "resume", dir.string(), "--quiet"});
  ASSERT_EQ(wait_status(again), 0);
  EXPECT_FALSE(fs::exists(dir / "study_resume.json"));
  EXPECT_TRUE(fs::exists(dir / "headline.json"));
  int runs = 0, resumed = 0;
  for (const auto& e : fs::directory_iterator(dir / "runs")) {
    ASSERT_NE(e.path().extension(), ".ckpt") << e.path();
    if (e.path().extension() != ".h5") continue;
    io::H5mdReader in(e.path().string());
    const nlohmann::json j = nlohmann::json::parse(in.read_string_attribute("/", "summary_json"));
    const Scene s = parse_scene(in.read_string("/parameters/scene_toml"), "t");
    ASSERT_TRUE(j.contains("checkpoint")) << e.path();
    // Every realization of every run began exactly once over both processes.
    EXPECT_EQ(j["checkpoint"]["realizations_started"].get<int>(), s.protocol.realizations) << e.path();
    if (j["checkpoint"]["sessions"].get<int>() > 1) ++resumed;
    ++runs;
  }
  EXPECT_GT(runs, 0);
  EXPECT_EQ(resumed, 1) << "the run in progress at the signal was resumed";
}

TEST(Checkpoint, RunKilledAtRandomPointsResumesFromItsLastCheckpoint) {
  // SIGKILL (no chance to stop) at arbitrary moments of a child process: the last checkpoint
  // written (atomically) continues the run, and the output equals the uninterrupted run's.
  const fs::path out = scratch("killed.h5"), ref = scratch("killed_uninterrupted.h5");
  const std::vector<std::string> run = {SHAKER_BINARY, "bulk", "--L", "20", "--N", "200",
                                        "--equilibrate", "2", "--time", "40", "--quench-to",
                                        "0.005", "--quiet", "--core-check", "off", "--set",
                                        "run.checkpoint_every=0.5", "-o", out.string()};
  fs::remove(out);
  ASSERT_EQ(wait_status(spawn(run)), 0);
  fs::rename(out, ref);
  int resumed = 0;
  for (int delay_ms : {0, 7, 23}) {
    fs::remove(out);
    const pid_t pid = spawn(run);
    while (!fs::exists(out.string() + ".ckpt")) {
      int status = 0;
      ASSERT_EQ(::waitpid(pid, &status, WNOHANG), 0) << "ended before its first checkpoint";
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    ::kill(pid, SIGKILL);
    if (wait_status(pid) == 0) continue;  // finished first: nothing to resume
    ASSERT_EQ(wait_status(spawn({SHAKER_BINARY, "resume", out.string() + ".ckpt", "--quiet"})), 0);
    EXPECT_EQ(h5cmp::compare_files(ref.string(), out.string()), "") << "killed after " << delay_ms << " ms";
    ++resumed;
  }
  EXPECT_GT(resumed, 0);
}

TEST(Checkpoint, SecondSignalEndsAtOnceAndRemovesThePartialOutput) {
  const fs::path out = scratch("second_signal.h5");
  fs::remove(out);
  // No checkpoint time before the end: the first signal waits for one, the second ends it.
  const pid_t pid = spawn({SHAKER_BINARY, "bulk", "--L", "20", "--N", "200", "--equilibrate", "1",
                           "--time", "400", "--quiet", "--core-check", "off", "--set", "run.checkpoint_every=1000", "-o",
                           out.string()});
  while (!fs::exists(out.string() + ".tmp")) {
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, WNOHANG), 0) << "ended before it opened its output";
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  // Back to back, before any safe point (the start of a realization is one); two different
  // signals, since a second SIGTERM still pending would merge with the first.
  ::kill(pid, SIGTERM);
  ::kill(pid, SIGINT);
  const int status = wait_status(pid);
  EXPECT_TRUE(status == 128 + SIGTERM || status == 128 + SIGINT) << status;
  EXPECT_FALSE(fs::exists(out.string() + ".tmp"));
  EXPECT_FALSE(fs::exists(out));
}

#ifdef SHAKER_MPIEXEC
TEST(Checkpoint, MpiJobStoppedOnRankZeroResumesBitIdentical) {
  // Rank 0 writes the checkpoint with every finished realization (those of rank 1 reach it as
  // they finish) and ends the job with status 3; the resumed two-rank job writes the file a
  // two-rank uninterrupted job writes (which is the one-process file: test_mpi_ensemble.cpp).
  const std::string mpirun = std::string("OMPI_MCA_btl_vader_single_copy_mechanism=none ") +
                             SHAKER_MPIEXEC + " --allow-run-as-root --oversubscribe --bind-to none -np 2 ";
  const std::string out = scratch("mpi.h5").string(), ref = scratch("mpi_uninterrupted.h5").string();
  const std::string run = std::string(SHAKER_BINARY) +
                          " bulk --L 18 --N 150 --equilibrate 2 --time 3 --realizations 4 "
                          "--quench-to 0.005 --set run.checkpoint_every=1 --quiet --core-check off -o " + out;
  fs::remove(out);
  ASSERT_EQ(WEXITSTATUS(std::system((mpirun + run + " > /dev/null 2>&1").c_str())), 0);
  fs::rename(out, ref);
  ASSERT_EQ(WEXITSTATUS(std::system(("SHAKER_STOP_AFTER_CHECKPOINTS=3 " + mpirun + run +
                                     " > /dev/null 2>&1").c_str())),
            stop_signal::stopped_exit_code);
  ASSERT_TRUE(fs::exists(out + ".ckpt"));
  EXPECT_FALSE(fs::exists(out + ".tmp"));
  ASSERT_EQ(WEXITSTATUS(std::system((mpirun + SHAKER_BINARY + " resume " + out +
                                     ".ckpt --quiet > /dev/null 2>&1").c_str())),
            0);
  EXPECT_FALSE(fs::exists(out + ".ckpt"));
  EXPECT_EQ(h5cmp::compare_files(ref, out), "");
}
#endif
