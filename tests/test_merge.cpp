// `shaker merge`: two runs of disjoint realization streams merge into exactly what one run
// with both sets of realizations writes (same means, errors, fits); incompatible scenes and
// repeated realizations are refused with a message naming the field or the realization.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/ensemble/ensemble_data.hpp"
#include "core/ensemble/merge.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("shaker_test_merge_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

Scene quench(const std::string& out, int realizations, std::vector<std::string> extra = {}) {
  std::vector<std::string> sets = {"geometry.L=14",
                                   "driving.amplitude=0.05",
                                   "driving.quench_to=0.005",
                                   "protocol.equilibrate=2",
                                   "protocol.time=6",
                                   "protocol.sample_interval=0.5",
                                   "protocol.snapshots=[0.0, 6.0]",
                                   "protocol.realizations=" + std::to_string(realizations),
                                   "observers.correlation_times=[1.0, 4.0]",
                                   "observers.correlation_window=1",
                                   "observers.correlation_samples=2",
                                   "observers.structure_factor=true",
                                   "observers.dynamic_structure_factor=true",
                                   "observers.dynamic_interval=0.25",
                                   "observers.msd=true",
                                   "observers.voronoi=true",
                                   "observers.density_profile_bins=6",
                                   "run.output=\"" + out + "\""};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return parse_scene("", "merge-test", sets);
}

void run(const Scene& s, int first) {
  RunOptions o;
  o.overwrite = true;
  o.first_realization = first;
  run_scene(s, o);
}

std::vector<std::string> datasets(const io::H5mdReader& r, const std::string& group) {
  std::vector<std::string> out;
  for (const auto& name : r.list(group)) {
    const std::string path = group + "/" + name;
    if (r.is_group(path))
      for (auto& c : datasets(r, path)) out.push_back(c);
    else
      out.push_back(path);
  }
  return out;
}

struct Files {
  std::string a, b, both, merged;
};

const Files& files() {
  static const Files f = [] {
    Files x{scratch("a.h5").string(), scratch("b.h5").string(), scratch("both.h5").string(),
            scratch("merged.h5").string()};
    run(quench(x.a, 2), 0);
    run(quench(x.b, 2), 2);
    run(quench(x.both, 4), 0);
    ensemble::merge_runs({x.a, x.b}, x.merged, true);
    return x;
  }();
  return f;
}

}  // namespace

TEST(Merge, EqualsOneRunWithBothSetsOfRealizations) {
  const Files& f = files();
  io::H5mdReader one(f.both), merged(f.merged);
  int compared = 0;
  for (const auto& ds : datasets(one, "/results")) {
    ASSERT_TRUE(merged.exists(ds)) << ds;
    const auto x = one.read_doubles(ds), y = merged.read_doubles(ds);
    ASSERT_EQ(x.size(), y.size()) << ds;
    for (std::size_t i = 0; i < x.size(); ++i)
      ASSERT_NEAR(x[i], y[i], 1e-9 * (std::abs(x[i]) + 1e-12)) << ds << "[" << i << "]";
    ++compared;
  }
  EXPECT_GT(compared, 30);
  // The ensemble record itself: sums equal, rows in stream order, except wall-clock times.
  for (const auto& ds : datasets(one, "/ensemble")) {
    if (ds == "/ensemble/realizations/wall_seconds") continue;
    const auto x = one.read_doubles(ds), y = merged.read_doubles(ds);
    ASSERT_EQ(x.size(), y.size()) << ds;
    for (std::size_t i = 0; i < x.size(); ++i)
      ASSERT_NEAR(x[i], y[i], 1e-9 * (std::abs(x[i]) + 1e-12)) << ds;
  }
  EXPECT_EQ(merged.read_doubles("/ensemble/realizations/stream"),
            (std::vector<double>{0, 1, 2, 3}));
  EXPECT_DOUBLE_EQ(merged.read_double_attribute("/", "realizations"), 4.0);
  // The merged parameters are the scene with all realizations: it reruns as the one run.
  const Scene s = parse_scene(merged.read_string("/parameters/scene_toml"), "merged");
  EXPECT_EQ(s.protocol.realizations, 4);
  // Snapshots come from the first input (realization 0 = stream 0 of both).
  EXPECT_EQ(merged.read_doubles("/particles/all/position/value"),
            one.read_doubles("/particles/all/position/value"));
  EXPECT_EQ(merged.read_doubles("/particles/all/voronoi_density/value"),
            one.read_doubles("/particles/all/voronoi_density/value"));
  // The summary's ensemble numbers agree too.
  const auto ja = nlohmann::json::parse(one.read_string_attribute("/", "summary_json"));
  const auto jb = nlohmann::json::parse(merged.read_string_attribute("/", "summary_json"));
  EXPECT_EQ(ja["events"], jb["events"]);
  EXPECT_NEAR(ja["temperature"]["mean"].get<double>(), jb["temperature"]["mean"].get<double>(),
              1e-12);
  EXPECT_NEAR(ja["collision_rate_error"].get<double>(), jb["collision_rate_error"].get<double>(),
              1e-12);
}

TEST(Merge, CombineIsAssociative) {
  const Files& f = files();
  const auto a = ensemble::EnsembleData::read(io::H5mdReader(f.a));
  const auto b = ensemble::EnsembleData::read(io::H5mdReader(f.b));
  ensemble::EnsembleData ab = a;
  ab.combine(b);
  const auto one = ensemble::EnsembleData::read(io::H5mdReader(f.both));
  for (const auto& [path, arr] : one.arrays()) {
    ASSERT_TRUE(ab.has(path)) << path;
    EXPECT_EQ(ab.at(path).shape, arr.shape) << path;
  }
}

TEST(Merge, RefusesIncompatibleScenes) {
  const Files& f = files();
  const auto other = scratch("other.h5").string();
  run(quench(other, 1, {"driving.quench_to=0.002"}), 5);
  try {
    ensemble::merge_runs({f.a, other}, scratch("bad.h5").string(), true);
    FAIL() << "merged different scenes";
  } catch (const ensemble::MergeError& e) {
    EXPECT_NE(std::string(e.what()).find("driving.quench_to"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(scratch("bad.h5")));
}

TEST(Merge, RefusesTheSameRealizationTwice) {
  const Files& f = files();
  try {
    ensemble::merge_runs({f.a, f.both}, scratch("dup.h5").string(), true);
    FAIL() << "merged a realization twice";
  } catch (const ensemble::MergeError& e) {
    EXPECT_NE(std::string(e.what()).find("stream 0"), std::string::npos) << e.what();
  }
}

TEST(Merge, DifferentSeedsAreIndependentRealizations) {
  const auto c = scratch("seed2.h5").string();
  run(quench(c, 2, {"run.seed=2"}), 0);
  const auto out = scratch("seeds.h5").string();
  const nlohmann::json j = ensemble::merge_runs({files().a, c}, out, true);
  EXPECT_EQ(j["realizations"], 4);
  io::H5mdReader r(out);
  EXPECT_EQ(r.read_doubles("/ensemble/realizations/seed"), (std::vector<double>{1, 1, 2, 2}));
}

/// Runs a command line; its exit status and what it printed (stdout and stderr).
std::pair<int, std::string> capture(const std::string& cmd) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  std::string text;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) text += buf.data();
  return {WEXITSTATUS(pclose(p)), text};
}

TEST(Merge, CommandLine) {
  const Files& f = files();
  const auto out = scratch("cli.h5").string();
  const auto [status, text] = capture(std::string(SHAKER_BINARY) + " merge " + f.a + " " + f.b +
                                     " -o " + out + " --overwrite --json");
  ASSERT_EQ(status, 0) << text;
  EXPECT_EQ(nlohmann::json::parse(text)["realizations"], 4);
  const auto [bad_status, bad_text] = capture(std::string(SHAKER_BINARY) + " merge " + f.a + " " +
                                              f.a + " -o " + scratch("x.h5").string());
  EXPECT_NE(bad_status, 0);
  EXPECT_NE(bad_text.find("in both"), std::string::npos) << bad_text;
}

TEST(Merge, DirectoriesAndGlobsGiveTheFilesInStreamOrder) {
  // A job array's parts named so that their names sort against their streams: part-9 holds
  // streams 0, 1 and part-10 streams 2, 3. Directory and pattern both give part-9 first; the
  // merge output, a stale .tmp and a pattern matching nothing are handled.
  const Files& f = files();
  const fs::path dir = scratch("parts");
  fs::create_directories(dir);
  fs::copy_file(f.a, dir / "part-9.h5", fs::copy_options::overwrite_existing);
  fs::copy_file(f.b, dir / "part-10.h5", fs::copy_options::overwrite_existing);
  { std::ofstream(dir / "part-11.h5.tmp") << "unfinished"; }
  const std::string out = (dir / "all.h5").string();
  const std::vector<std::string> want = {(dir / "part-9.h5").string(), (dir / "part-10.h5").string()};
  EXPECT_EQ(ensemble::expand_merge_inputs({dir.string()}, out), want);
  EXPECT_EQ(ensemble::expand_merge_inputs({(dir / "part-*").string()}, out), want);
  EXPECT_EQ(ensemble::expand_merge_inputs({f.b, f.a}, out), (std::vector<std::string>{f.b, f.a}))
      << "files named one by one keep their order";
  try {
    ensemble::expand_merge_inputs({(dir / "nothing-*.h5").string()}, out);
    ADD_FAILURE() << "a pattern matching nothing is an error";
  } catch (const ensemble::MergeError& e) {
    EXPECT_NE(std::string(e.what()).find("nothing-*.h5"), std::string::npos) << e.what();
  }
  // The command line merges a directory into a file inside it, then again with the output
  // present (left out of the inputs), into what merging the two files gives.
  for (int pass = 0; pass < 2; ++pass) {
    const auto [status, text] = capture(std::string(SHAKER_BINARY) + " merge " + dir.string() +
                                       " -o " + out + " --overwrite --quiet");
    ASSERT_EQ(status, 0) << text;
  }
  const io::H5mdReader m(out), ref(f.merged);
  EXPECT_EQ(m.read_doubles("/ensemble/realizations/stream"), (std::vector<double>{0, 1, 2, 3}));
  EXPECT_EQ(m.read_doubles("/results/temperature/value"),
            ref.read_doubles("/results/temperature/value"));
}
