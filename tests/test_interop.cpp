// The field's tools read shaker's outputs: MDAnalysis opens the H5MD file of either geometry
// (positions, velocities, box, time, step of every frame equal to shaker's own reader), and the
// exports read back equal with their own readers (gsd.hoomd for GSD, MDAnalysis for extended
// XYZ and the LAMMPS dump). Python checks run through /usr/bin/python3 (Debian's
// python3-mdanalysis and python3-gsd), tests/interop_read.py.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "core/io/h5md_reader.hpp"

namespace fs = std::filesystem;

namespace {

struct Result {
  int status;
  std::string out;
};

/// Runs `cmd`; stdout is the result, stderr is appended to it only when `merge_stderr`.
Result shell(const std::string& cmd, bool merge_stderr = true) {
  FILE* p = popen((cmd + (merge_stderr ? " 2>&1" : " 2>/dev/null")).c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int rc = pclose(p);
  return {WEXITSTATUS(rc), out};
}

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("shaker_test_interop_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

std::string shaker_cmd(const std::string& args) { return std::string(SHAKER_BINARY) + " " + args; }

/// Runs a small run of `geometry` into `path` with `extra` flags.
void run(const std::string& geometry, const fs::path& path, const std::string& extra) {
  const std::string size = geometry == "bulk" ? "--L 10" : "--Lx 6 --Ly 12";
  const Result r = shell(shaker_cmd(geometry + " " + size + " --equilibrate 1 --time 2 --quiet --overwrite " +
                                extra + " --out " + path.string()));
  ASSERT_EQ(r.status, 0) << r.out;
}

nlohmann::json read_with_tools(const std::vector<fs::path>& files) {
  std::string cmd = std::string("/usr/bin/python3 ") + SHAKER_SOURCE_DIR + "/tests/interop_read.py";
  for (const auto& f : files) cmd += " '" + f.string() + "'";
  const Result r = shell(cmd, false);
  EXPECT_EQ(r.status, 0) << shell(cmd).out;
  const auto start = r.out.find('{');
  return start == std::string::npos ? nlohmann::json{} : nlohmann::json::parse(r.out.substr(start));
}

/// Shaker's own reader: one frame's data.
struct Frame {
  double time;
  std::int64_t step;
  std::vector<double> position, velocity, box;
  std::map<std::string, std::vector<double>> fields;
};

std::vector<Frame> own_frames(const fs::path& path) {
  shaker::io::H5mdReader r(path.string());
  std::vector<std::size_t> shape;
  const auto pos = r.read_doubles("/particles/all/position/value", &shape);
  const auto vel = r.read_doubles("/particles/all/velocity/value");
  const auto edges = r.read_doubles("/particles/all/box/edges/value");
  const auto time = r.read_doubles("/particles/all/position/time");
  const auto step = r.read_ints("/particles/all/position/step");
  const std::size_t n = shape.at(1), frames = shape.at(0);
  std::vector<Frame> out(frames);
  for (std::size_t k = 0; k < frames; ++k) {
    out[k].time = time[k];
    out[k].step = step[k];
    out[k].position.assign(pos.begin() + 3 * n * k, pos.begin() + 3 * n * (k + 1));
    out[k].velocity.assign(vel.begin() + 3 * n * k, vel.begin() + 3 * n * (k + 1));
    out[k].box = {edges[9 * k], edges[9 * k + 4], edges[9 * k + 8]};
  }
  if (r.exists("/particles/all/voronoi_density/value")) {
    const auto v = r.read_doubles("/particles/all/voronoi_density/value");
    for (std::size_t k = 0; k < frames; ++k)
      out[k].fields["voronoi_density"].assign(v.begin() + n * k, v.begin() + n * (k + 1));
  }
  return out;
}

/// |a - b| <= rel |b| + abs elementwise.
void expect_close(const nlohmann::json& got, const std::vector<double>& want, double rel, double abs,
                  const std::string& what) {
  ASSERT_TRUE(got.is_array()) << what;
  ASSERT_EQ(got.size(), want.size()) << what;
  std::size_t bad = 0;
  for (std::size_t i = 0; i < want.size(); ++i)
    if (!(std::abs(got[i].get<double>() - want[i]) <= rel * std::abs(want[i]) + abs)) ++bad;
  EXPECT_EQ(bad, 0u) << what;
}

void check_mdanalysis(const fs::path& h5) {
  const auto own = own_frames(h5);
  const auto j = read_with_tools({h5});
  ASSERT_TRUE(j.contains("h5md")) << j.dump();
  const auto& f = j["h5md"];
  ASSERT_EQ(f.size(), own.size());
  for (std::size_t k = 0; k < own.size(); ++k) {
    // MDAnalysis keeps single precision.
    expect_close(f[k]["position"], own[k].position, 1e-6, 1e-6, "position");
    expect_close(f[k]["velocity"], own[k].velocity, 1e-6, 1e-6, "velocity");
    expect_close(f[k]["box"], own[k].box, 1e-7, 0, "box");
    expect_close(f[k]["angles"], {90, 90, 90}, 0, 1e-9, "box angles");
    EXPECT_DOUBLE_EQ(f[k]["time"].get<double>(), own[k].time);
    EXPECT_EQ(f[k]["step"].get<std::int64_t>(), own[k].step);
  }
}

}  // namespace

TEST(Interop, MDAnalysisOpensTheFinalFrameOfAPlainRun) {
  for (const char* g : {"bulk", "slit"}) {
    const fs::path h5 = scratch(std::string("plain_") + g + ".h5");
    run(g, h5, "");
    const auto own = own_frames(h5);
    ASSERT_EQ(own.size(), 1u) << g;  // the final frame, stored by default
    EXPECT_EQ(own[0].time, 2.0);
    check_mdanalysis(h5);
  }
}

TEST(Interop, MDAnalysisOpensEveryFrameOfBothGeometries) {
  for (const char* g : {"bulk", "slit"}) {
    const fs::path h5 = scratch(std::string("frames_") + g + ".h5");
    // More frames than time-series bins and ensemble results of every length beside them.
    run(g, h5, "--snapshot-every 0.1 --sample-interval 1 --realizations 2 --set observers.voronoi=true "
               "--set observers.density_profile_bins=3");
    ASSERT_EQ(own_frames(h5).size(), 20u) << g;
    check_mdanalysis(h5);
  }
}

TEST(Interop, ExportsReadBackEqual) {
  for (const char* g : {"bulk", "slit"}) {
    const std::string base = std::string("export_") + g;
    const fs::path h5 = scratch(base + ".h5");
    run(g, h5, "--snapshots 0.5,1 --set observers.voronoi=true");
    const fs::path gsd = scratch(base + ".gsd"), xyz = scratch(base + ".xyz"),
                   dump = scratch(base + ".dump");
    for (const auto& [fmt, out] : {std::pair{"gsd", gsd}, {"xyz", xyz}, {"lammps-dump", dump}}) {
      const Result r = shell(shaker_cmd("export " + h5.string() + " --format " + fmt + " --overwrite --out " +
                                    out.string() + " --scripts " + SHAKER_SOURCE_DIR + "/python"));
      ASSERT_EQ(r.status, 0) << r.out;
    }
    // An existing output is kept without --overwrite.
    EXPECT_NE(shell(shaker_cmd("export " + h5.string() + " --format xyz --out " + xyz.string() +
                           " --scripts " + SHAKER_SOURCE_DIR + "/python"))
                  .status,
              0);
    const auto own = own_frames(h5);
    ASSERT_EQ(own.size(), 3u);
    const auto j = read_with_tools({gsd, xyz, dump});
    const std::size_t n = own[0].position.size() / 3;
    for (std::size_t k = 0; k < own.size(); ++k) {
      const Frame& o = own[k];
      // GSD: box centred at the origin, single precision.
      const auto& s = j["gsd"][k];
      std::vector<double> centred(o.position);
      for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) centred[3 * i + c] -= 0.5 * o.box[c];
      expect_close(s["position"], centred, 1e-6, 1e-6, std::string(g) + " gsd position");
      expect_close(s["velocity"], o.velocity, 1e-6, 1e-6, std::string(g) + " gsd velocity");
      expect_close(s["box"], o.box, 0, 0, "gsd box");
      EXPECT_EQ(s["time"].get<double>(), o.time);
      EXPECT_EQ(s["step"].get<std::int64_t>(), o.step);
      expect_close(s["fields"]["voronoi_density"], o.fields.at("voronoi_density"), 0, 0, "gsd field");
      // Extended XYZ: exact in the text (17 digits), single precision through MDAnalysis.
      const auto& x = j["xyz"][k];
      expect_close(x["position_text"], o.position, 0, 0, "xyz position");
      expect_close(x["position"], o.position, 1e-6, 1e-6, "xyz position (MDAnalysis)");
      expect_close(x["velocity"], o.velocity, 0, 0, "xyz velocity");
      expect_close(x["lattice"], {o.box[0], 0, 0, 0, o.box[1], 0, 0, 0, o.box[2]}, 0, 0, "xyz lattice");
      expect_close(x["fields"]["voronoi_density"], o.fields.at("voronoi_density"), 0, 0, "xyz field");
      EXPECT_EQ(x["time"].get<double>(), o.time);
      // LAMMPS dump through MDAnalysis.
      const auto& d = j["dump"][k];
      expect_close(d["position"], o.position, 1e-6, 1e-6, "dump position");
      expect_close(d["velocity"], o.velocity, 1e-6, 1e-6, "dump velocity");
      expect_close(d["box"], o.box, 1e-7, 0, "dump box");
      EXPECT_EQ(d["step"].get<std::int64_t>(), o.step);
    }
  }
}
