// H5MD writer/reader: bit-exact round trips of every kind of dataset, the H5MD 1.1 root layout,
// and the crash-safety protocol (.tmp file, rename at finalize, no silent overwrite).

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"

namespace fs = std::filesystem;
using shaker::io::BoxSpec;
using shaker::io::H5mdReader;
using shaker::io::H5mdWriter;

namespace {

class H5mdTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::random_device rd;
    dir_ = fs::temp_directory_path() / ("shaker_h5md_" + std::string(info->name()) + "_" +
                                        std::to_string(::getpid()) + "_" + std::to_string(rd()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string file(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

/// N random doubles, with a few special values (signed zero, subnormal, infinities, NaN with a
/// payload, extremes) sprinkled in so that "bit-equal" means more than "equal".
std::vector<double> random_values(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 10.0);
  std::vector<double> v(n);
  for (auto& x : v) x = normal(rng);
  const double specials[] = {-0.0,
                             std::numeric_limits<double>::denorm_min(),
                             std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity(),
                             std::bit_cast<double>(std::uint64_t{0x7ff8'0000'dead'beefULL}),
                             std::numeric_limits<double>::max(),
                             std::numeric_limits<double>::lowest(),
                             std::numeric_limits<double>::min()};
  for (std::size_t k = 0; k < std::size(specials) && k < n; ++k)
    v[(k * 131 + seed) % n] = specials[k];
  return v;
}

::testing::AssertionResult BitEqual(const std::vector<double>& got,
                                    const std::vector<double>& want) {
  if (got.size() != want.size())
    return ::testing::AssertionFailure() << "size " << got.size() << " != " << want.size();
  for (std::size_t i = 0; i < got.size(); ++i)
    if (std::bit_cast<std::uint64_t>(got[i]) != std::bit_cast<std::uint64_t>(want[i]))
      return ::testing::AssertionFailure()
             << "element " << i << ": " << got[i] << " != " << want[i];
  return ::testing::AssertionSuccess();
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Snapshot {
  std::int64_t step;
  double time;
  std::vector<double> x, y, z, vx, vy, vz;
};

Snapshot make_snapshot(std::size_t n, std::int64_t step, double time, std::uint64_t seed) {
  return {step,
          time,
          random_values(n, seed + 1),
          random_values(n, seed + 2),
          random_values(n, seed + 3),
          random_values(n, seed + 4),
          random_values(n, seed + 5),
          random_values(n, seed + 6)};
}

void append(H5mdWriter& w, const std::string& group, const Snapshot& s) {
  w.append_snapshot(group, s.step, s.time, s.x, s.y, s.z, s.vx, s.vy, s.vz);
}

/// value[s][i][k] of an [n x N x 3] dataset.
double at3(const std::vector<double>& v, std::size_t n_particles, std::size_t s, std::size_t i,
           std::size_t k) {
  return v[(s * n_particles + i) * 3 + k];
}

}  // namespace

TEST_F(H5mdTest, H5mdRootFollowsVersion11) {
  const std::string path = file("root.h5");
  {
    H5mdWriter w(path, false, "shaker", "0.1.0");
    w.finalize();
  }
  H5mdReader r(path);
  ASSERT_TRUE(r.exists("/h5md"));
  EXPECT_EQ(r.read_ints_attribute("/h5md", "version"), (std::vector<std::int64_t>{1, 1}));
  EXPECT_EQ(r.read_string_attribute("/h5md/creator", "name"), "shaker");
  EXPECT_EQ(r.read_string_attribute("/h5md/creator", "version"), "0.1.0");
  const std::string author = r.read_string_attribute("/h5md/author", "name");
  const char* user = std::getenv("USER");
  EXPECT_EQ(author, (user != nullptr && *user != '\0') ? std::string(user) : "shaker user");
  EXPECT_EQ(r.list("/h5md"), (std::vector<std::string>{"author", "creator", "modules"}));
  // The units module (1.0.0) with shaker's reduced system; strings of fixed length.
  EXPECT_EQ(r.read_ints_attribute("/h5md/modules/units", "version"),
            (std::vector<std::int64_t>{1, 0}));
  EXPECT_EQ(r.read_string_attribute("/h5md/modules/units", "system"), "reduced");
  EXPECT_EQ(r.list("/"), (std::vector<std::string>{"h5md"}));
}

TEST_F(H5mdTest, SnapshotsRoundTripBitEqual) {
  const std::string path = file("snap.h5");
  constexpr std::size_t N = 1000;
  std::vector<Snapshot> snaps;
  for (int s = 0; s < 4; ++s)
    snaps.push_back(make_snapshot(N, 1000 * s + 7, 0.5 * s - 1.0, 100 * s));
  {
    H5mdWriter w(path, false, "shaker", "test");
    for (const auto& s : snaps) append(w, "all", s);
    w.finalize();
  }
  H5mdReader r(path);
  for (const char* element : {"position", "velocity"}) {
    const std::string base = std::string("/particles/all/") + element;
    std::vector<std::size_t> shape;
    const auto value = r.read_doubles(base + "/value", &shape);
    ASSERT_EQ(shape, (std::vector<std::size_t>{snaps.size(), N, 3}));
    std::vector<std::int64_t> steps;
    std::vector<double> times;
    for (const auto& s : snaps) {
      steps.push_back(s.step);
      times.push_back(s.time);
    }
    EXPECT_EQ(r.read_ints(base + "/step"), steps);
    EXPECT_TRUE(BitEqual(r.read_doubles(base + "/time"), times));
    // Particle data carry no unit (MDAnalysis refuses reduced units); /h5md/modules/units does.
    EXPECT_FALSE(r.has_attribute(base + "/time", "unit"));
    const bool pos = std::string(element) == "position";
    EXPECT_FALSE(r.has_attribute(base + "/value", "unit")) << pos;
    for (std::size_t s = 0; s < snaps.size(); ++s) {
      const auto& a = pos ? snaps[s].x : snaps[s].vx;
      const auto& b = pos ? snaps[s].y : snaps[s].vy;
      const auto& c = pos ? snaps[s].z : snaps[s].vz;
      std::vector<double> got, want;
      for (std::size_t i = 0; i < N; ++i) {
        for (std::size_t k = 0; k < 3; ++k) got.push_back(at3(value, N, s, i, k));
        want.insert(want.end(), {a[i], b[i], c[i]});
      }
      EXPECT_TRUE(BitEqual(got, want)) << element << " snapshot " << s;
    }
  }
}

TEST_F(H5mdTest, SnapshotWithDifferentParticleCountThrows) {
  H5mdWriter w(file("n.h5"), false, "shaker", "test");
  append(w, "all", make_snapshot(10, 0, 0.0, 1));
  const auto bad = make_snapshot(11, 1, 1.0, 2);
  EXPECT_THROW(append(w, "all", bad), std::runtime_error);
  std::vector<double> a(5), b(6);
  EXPECT_THROW(w.append_snapshot("all", 2, 2.0, a, a, a, a, a, b), std::invalid_argument);
}

TEST_F(H5mdTest, ParticleScalarRoundTrip) {
  const std::string path = file("scalar.h5");
  constexpr std::size_t N = 1000;
  std::vector<std::vector<double>> values;
  {
    H5mdWriter w(path, false, "shaker", "test");
    for (int s = 0; s < 3; ++s) {
      values.push_back(random_values(N, 50 + s));
      append(w, "all", make_snapshot(N, s, 2.0 * s, 10 * s));
      w.append_particle_scalar("all", "voronoi_density", s, 2.0 * s, values.back(), "sigma-2");
    }
    w.finalize();
  }
  H5mdReader r(path);
  const std::string base = "/particles/all/voronoi_density";
  std::vector<std::size_t> shape;
  const auto got = r.read_doubles(base + "/value", &shape);
  ASSERT_EQ(shape, (std::vector<std::size_t>{3, N}));
  std::vector<double> want;
  for (const auto& v : values) want.insert(want.end(), v.begin(), v.end());
  EXPECT_TRUE(BitEqual(got, want));
  EXPECT_EQ(r.read_ints(base + "/step"), (std::vector<std::int64_t>{0, 1, 2}));
  EXPECT_TRUE(BitEqual(r.read_doubles(base + "/time"), {0.0, 2.0, 4.0}));
  EXPECT_EQ(r.read_string_attribute(base + "/value", "unit"), "sigma-2");
  EXPECT_EQ(r.list("/particles/all"),
            (std::vector<std::string>{"position", "velocity", "voronoi_density"}));
}

TEST_F(H5mdTest, ObservablesAppendedAndWrittenWhole) {
  const std::string path = file("obs.h5");
  const auto t = random_values(2500, 7);
  const auto T = random_values(2500, 8);
  const auto err = random_values(40, 9);
  const auto ts = random_values(40, 10);
  const auto vs = random_values(40, 11);
  {
    H5mdWriter w(path, false, "shaker", "test");
    for (std::size_t i = 0; i < t.size(); ++i) {
      w.append_observable("T", t[i], T[i], "m g sigma");
      w.append_observable("events/pair", t[i], static_cast<double>(i), "1");
    }
    w.write_observable_series("msd", ts, vs, err, "sigma^2");
    w.write_observable_series("pressure/wall", ts, vs, {}, "m g / sigma");
    w.write_observable_series("empty", {}, {}, {}, "1");
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/time"), t));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/value"), T));
  EXPECT_EQ(r.read_string_attribute("/results/T/value", "unit"), "m g sigma");
  EXPECT_EQ(r.read_string_attribute("/results/T/time", "unit"), "tau0");
  std::vector<double> counts(t.size());
  for (std::size_t i = 0; i < counts.size(); ++i) counts[i] = static_cast<double>(i);
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/events/pair/value"), counts));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/events/pair/time"), t));
  EXPECT_EQ(r.list("/results/events"), (std::vector<std::string>{"pair"}));

  EXPECT_TRUE(BitEqual(r.read_doubles("/results/msd/time"), ts));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/msd/value"), vs));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/msd/error"), err));
  EXPECT_EQ(r.read_string_attribute("/results/msd/value", "unit"), "sigma+2");
  EXPECT_EQ(r.list("/results/pressure/wall"), (std::vector<std::string>{"step", "time", "value"}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/pressure/wall/value"), vs));
  std::vector<std::size_t> shape;
  EXPECT_TRUE(r.read_doubles("/results/empty/value", &shape).empty());
  EXPECT_EQ(shape, (std::vector<std::size_t>{0}));
}

TEST_F(H5mdTest, ObservableSeriesRewriteReplacesIt) {
  const std::string path = file("obs2.h5");
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.write_observable_series("s", std::vector<double>{1, 2, 3}, std::vector<double>{4, 5, 6},
                              std::vector<double>{7, 8, 9}, "1");
    w.write_observable_series("s", std::vector<double>{1, 2}, std::vector<double>{3, 4}, {}, "2");
    EXPECT_THROW(
        w.write_observable_series("s", std::vector<double>{1, 2}, std::vector<double>{3}, {}, "1"),
        std::invalid_argument);
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_EQ(r.list("/results/s"), (std::vector<std::string>{"step", "time", "value"}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/s/value"), {3, 4}));
  EXPECT_EQ(r.read_string_attribute("/results/s/value", "unit"), "2");
}

TEST_F(H5mdTest, ArraysRoundTripAndOverwrite) {
  const std::string path = file("arr.h5");
  const auto rho = random_values(64 * 3, 21);
  const auto h = random_values(5 * 200, 22);
  const auto h2 = random_values(5 * 200, 23);
  const auto small = random_values(6, 24);
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.write_array("/results/rho_z", rho, {64, 3}, "sigma-3");
    w.write_array("/results/correlation/h", h, {5, 200}, "1");
    w.write_array("/results/correlation/h", h2, {5, 200}, "1");  // same shape: in place
    w.write_array("/results/correlation/g", h, {5, 200}, "1");
    w.write_array("/results/correlation/g", small, {2, 3}, "2");  // new shape: replaced
    w.write_array("/scalar", std::vector<double>{42.5}, {}, "tau0");
    EXPECT_THROW(w.write_array("/bad", small, {4, 2}, "1"), std::invalid_argument);
    EXPECT_THROW(w.write_array("/results/correlation", small, {6}, "1"), std::runtime_error);
    w.finalize();
  }
  H5mdReader r(path);
  std::vector<std::size_t> shape;
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/rho_z", &shape), rho));
  EXPECT_EQ(shape, (std::vector<std::size_t>{64, 3}));
  EXPECT_EQ(r.read_string_attribute("/results/rho_z", "unit"), "sigma-3");
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/correlation/h", &shape), h2));
  EXPECT_EQ(shape, (std::vector<std::size_t>{5, 200}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/correlation/g", &shape), small));
  EXPECT_EQ(shape, (std::vector<std::size_t>{2, 3}));
  EXPECT_EQ(r.read_string_attribute("/results/correlation/g", "unit"), "2");
  EXPECT_TRUE(BitEqual(r.read_doubles("/scalar", &shape), {42.5}));
  EXPECT_TRUE(shape.empty());
  EXPECT_FALSE(r.exists("/bad"));
}

TEST_F(H5mdTest, RewritingSameShapeDoesNotGrowFile) {
  const std::string path = file("grow.h5");
  const auto big = random_values(100000, 31);  // 800 kB
  {
    H5mdWriter w(path, false, "shaker", "test");
    for (int i = 0; i < 20; ++i) {
      w.write_array("/results/h", big, {100, 1000}, "1");
      w.write_observable_series("msd", big, big, big, "sigma^2");
    }
    w.finalize();
  }
  // One copy of each (h; msd step, time, value, error), not twenty.
  EXPECT_LT(fs::file_size(path), 5u * 800000u + 200000u);
  H5mdReader r(path);
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/h"), big));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/msd/error"), big));
}

TEST_F(H5mdTest, SeriesReplacesAppendedObservable) {
  const std::string path = file("mixed.h5");
  {
    H5mdWriter w(path, false, "shaker", "test");
    for (int i = 0; i < 5; ++i) w.append_observable("T", i, 2.0 * i, "1");
    w.write_observable_series("T", std::vector<double>{0, 1}, std::vector<double>{5, 6}, {}, "1");
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/value"), {5, 6}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/time"), {0, 1}));
}

TEST_F(H5mdTest, ParametersAndSceneToml) {
  const std::string path = file("param.h5");
  const std::string toml =
      "# canonical scene\nname = \"quench A3 -> A1\"\n\n[driving]\namplitude = 0.05\n"
      "omega = 50.0\n\n[box]\nLx = 100.0  # σ, UTF-8 survives\n";
  const std::vector<std::pair<std::string, std::string>> flat = {
      {"name", "quench A3 -> A1"},   {"driving.amplitude", "0.05"},
      {"driving.omega", "50.0"},     {"protocol.snapshots", "[0.0, 10.0, 20.0]"},
      {"soft.spring.kind", "hertz"}, {"output.empty", ""}};
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.write_parameters(toml, flat);
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_EQ(r.read_string("/parameters/scene_toml"), toml);
  EXPECT_EQ(r.read_string_attribute("/parameters", "name"), "quench A3 -> A1");
  EXPECT_EQ(r.read_string_attribute("/parameters/driving", "amplitude"), "0.05");
  EXPECT_EQ(r.read_string_attribute("/parameters/driving", "omega"), "50.0");
  EXPECT_EQ(r.read_string_attribute("/parameters/protocol", "snapshots"), "[0.0, 10.0, 20.0]");
  EXPECT_EQ(r.read_string_attribute("/parameters/soft/spring", "kind"), "hertz");
  EXPECT_EQ(r.read_string_attribute("/parameters/output", "empty"), "");
  EXPECT_EQ(r.list_attributes("/parameters/driving"),
            (std::vector<std::string>{"amplitude", "omega"}));
  EXPECT_EQ(r.list("/parameters"),
            (std::vector<std::string>{"driving", "output", "protocol", "scene_toml", "soft"}));

  H5mdWriter w2(file("bad.h5"), false, "shaker", "test");
  EXPECT_THROW(w2.write_parameters("", std::vector<std::pair<std::string, std::string>>{{"a..b", "1"}}),
               std::invalid_argument);
}

TEST_F(H5mdTest, BoxLayout) {
  const std::string path = file("box.h5");
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.write_box("all", BoxSpec{100.0, 400.0, 2.0, true, true});
    w.write_box("slit", BoxSpec{5.0, 400.0, 2.0, false, true});
    const std::vector<double> one = {0.5};
    for (const char* g : {"all", "slit"})
      for (double t : {0.0, 2.5})
        w.append_snapshot(g, shaker::io::step_of(t), t, one, one, one, one, one, one);
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_EQ(r.read_ints_attribute("/particles/all/box", "dimension"),
            (std::vector<std::int64_t>{3}));
  EXPECT_EQ(r.read_double_attribute("/particles/all/box", "dimension"), 3.0);
  EXPECT_EQ(r.read_strings_attribute("/particles/all/box", "boundary"),
            (std::vector<std::string>{"periodic", "periodic", "none"}));
  EXPECT_EQ(r.read_strings_attribute("/particles/slit/box", "boundary"),
            (std::vector<std::string>{"none", "periodic", "none"}));
  // Edges: a time-dependent element beside the frames, the 3 x 3 matrix of box vectors.
  std::vector<std::size_t> shape;
  EXPECT_TRUE(BitEqual(r.read_doubles("/particles/all/box/edges/value", &shape),
                       {100, 0, 0, 0, 400, 0, 0, 0, 2, 100, 0, 0, 0, 400, 0, 0, 0, 2}));
  EXPECT_EQ(shape, (std::vector<std::size_t>{2, 3, 3}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/particles/slit/box/edges/value"),
                       {5, 0, 0, 0, 400, 0, 0, 0, 2, 5, 0, 0, 0, 400, 0, 0, 0, 2}));
  EXPECT_EQ(r.read_ints("/particles/all/box/edges/step"), (std::vector<std::int64_t>{0, 2500000}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/particles/all/box/edges/time"), {0.0, 2.5}));
}

TEST_F(H5mdTest, AttributesOnGroupsAndDatasets) {
  const std::string path = file("attr.h5");
  const double third = 1.0 / 3.0;
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.write_array("/results/rho_z", std::vector<double>{1, 2, 3}, {3}, "sigma-3");
    w.set_attribute("/results/rho_z", "z_min", -1.0);
    w.set_attribute("/results/rho_z", "z_max", third);
    w.set_attribute("/results", "note", "binned in z");
    w.set_attribute("/results", "note", "replaced");  // replacing is allowed
    w.set_attribute("/", "seed", 12345.0);
    w.set_attribute("/results/rho_z", "unit", "1/sigma^3");  // replaces the unit
    EXPECT_THROW(w.set_attribute("/nope", "x", 1.0), std::runtime_error);
    try {
      w.set_attribute("/nope/deeper", "x", "y");
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("/nope/deeper"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("attr.h5.tmp"), std::string::npos) << e.what();
    }
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_EQ(r.read_double_attribute("/results/rho_z", "z_min"), -1.0);
  EXPECT_EQ(std::bit_cast<std::uint64_t>(r.read_double_attribute("/results/rho_z", "z_max")),
            std::bit_cast<std::uint64_t>(third));
  EXPECT_EQ(r.read_string_attribute("/results", "note"), "replaced");
  EXPECT_EQ(r.read_double_attribute("/", "seed"), 12345.0);
  EXPECT_EQ(r.read_string_attribute("/results/rho_z", "unit"), "1/sigma^3");
  EXPECT_TRUE(r.has_attribute("/results/rho_z", "z_min"));
  EXPECT_FALSE(r.has_attribute("/results/rho_z", "nothing"));
  EXPECT_THROW(r.read_double_attribute("/results", "note"), std::runtime_error);
  EXPECT_THROW(r.read_string_attribute("/results", "missing"), std::runtime_error);
}

TEST_F(H5mdTest, ReaderErrorsNameFileAndObject) {
  const std::string missing = file("missing.h5");
  try {
    H5mdReader r(missing);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string not_hdf5 = file("text.h5");
  std::ofstream(not_hdf5) << "not an HDF5 file\n";
  EXPECT_THROW(H5mdReader{not_hdf5}, std::runtime_error);

  const std::string path = file("ok.h5");
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.append_observable("T", 0.0, 1.0, "1");
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_TRUE(r.exists("/"));
  EXPECT_TRUE(r.exists("/results/T/value"));
  EXPECT_TRUE(r.exists("results/T/"));
  EXPECT_FALSE(r.exists("/results/X/value"));
  EXPECT_FALSE(r.exists("/results/T/value/deeper"));
  try {
    (void)r.read_doubles("/results/X/value");
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/results/X/value"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)r.read_string("/results/T/value"), std::runtime_error);
  EXPECT_THROW((void)r.list("/results/T/value"), std::runtime_error);
}

TEST_F(H5mdTest, FinalFileAppearsOnlyAtFinalize) {
  const std::string path = file("out.h5");
  H5mdWriter w(path, false, "shaker", "test");
  EXPECT_EQ(w.path(), path);
  EXPECT_TRUE(fs::exists(path + ".tmp"));
  EXPECT_FALSE(fs::exists(path));
  w.append_observable("T", 0.0, 1.0, "1");
  w.flush();
  EXPECT_FALSE(fs::exists(path));
  w.finalize();
  EXPECT_TRUE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  w.finalize();  // idempotent
  EXPECT_TRUE(fs::exists(path));
  EXPECT_THROW(w.append_observable("T", 1.0, 2.0, "1"), std::logic_error);
  EXPECT_THROW(w.flush(), std::logic_error);
  H5mdReader r(path);
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/value"), {1.0}));
}

TEST_F(H5mdTest, ExistingFileIsNotOverwrittenWithoutOverwrite) {
  const std::string path = file("old.h5");
  {
    H5mdWriter w(path, false, "old", "1");
    w.append_observable("T", 0.0, 1.0, "1");
    w.finalize();
  }
  const std::string before = slurp(path);
  try {
    H5mdWriter w(path, false, "new", "2");
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("--overwrite"), std::string::npos) << msg;
  }
  EXPECT_EQ(slurp(path), before);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  H5mdReader r(path);
  EXPECT_EQ(r.read_string_attribute("/h5md/creator", "name"), "old");
}

TEST_F(H5mdTest, OverwriteReplacesOnlyAtFinalize) {
  const std::string path = file("replace.h5");
  {
    H5mdWriter w(path, false, "old", "1");
    w.append_observable("T", 0.0, 1.0, "1");
    w.finalize();
  }
  const std::string before = slurp(path);
  {
    H5mdWriter w(path, true, "new", "2");
    w.append_observable("T", 0.0, 2.0, "1");
    w.flush();
    EXPECT_EQ(slurp(path), before);  // untouched until finalize
    {
      H5mdReader r(path);
      EXPECT_EQ(r.read_string_attribute("/h5md/creator", "name"), "old");
    }
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_EQ(r.read_string_attribute("/h5md/creator", "name"), "new");
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/value"), {2.0}));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST_F(H5mdTest, OverwriteWithoutFinalizeKeepsOldFile) {
  const std::string path = file("keep.h5");
  {
    H5mdWriter w(path, false, "old", "1");
    w.finalize();
  }
  const std::string before = slurp(path);
  { H5mdWriter w(path, true, "new", "2"); }  // destroyed unfinalized (e.g. an exception)
  EXPECT_EQ(slurp(path), before);
  EXPECT_TRUE(fs::exists(path + ".tmp"));
}

TEST_F(H5mdTest, UnfinalizedWriterLeavesReadableTmp) {
  const std::string path = file("partial.h5");
  constexpr std::size_t N = 1000;
  const auto s0 = make_snapshot(N, 0, 0.0, 1);
  const auto s1 = make_snapshot(N, 10, 1.0, 2);
  {
    H5mdWriter w(path, false, "shaker", "test");
    append(w, "all", s0);
    append(w, "all", s1);
    w.append_observable("T", 0.5, 3.0, "1");
    w.flush();
  }
  EXPECT_FALSE(fs::exists(path));
  ASSERT_TRUE(fs::exists(path + ".tmp"));
  H5mdReader r(path + ".tmp");
  std::vector<std::size_t> shape;
  const auto value = r.read_doubles("/particles/all/position/value", &shape);
  ASSERT_EQ(shape, (std::vector<std::size_t>{2, N, 3}));
  std::vector<double> x1;
  for (std::size_t i = 0; i < N; ++i) x1.push_back(at3(value, N, 1, i, 0));
  EXPECT_TRUE(BitEqual(x1, s1.x));
  EXPECT_EQ(r.read_ints("/particles/all/velocity/step"), (std::vector<std::int64_t>{0, 10}));
  EXPECT_TRUE(BitEqual(r.read_doubles("/results/T/value"), {3.0}));
}

// A process that dies right after flush() (no destructor, no H5Fclose) leaves a .tmp file
// from which everything flushed can be read.
TEST_F(H5mdTest, FlushedDataSurvivesCrash) {
  const std::string path = file("crash.h5");
  constexpr std::size_t N = 1000;
  const auto s0 = make_snapshot(N, 0, 0.0, 3);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int code = 1;
    try {
      auto* w = new H5mdWriter(path, false, "shaker", "test");  // leaked on purpose
      append(*w, "all", s0);
      for (int i = 0; i < 100; ++i) w->append_observable("T", i, i * 0.5, "1");
      w->flush();
      w->append_observable("T", 100.0, -1.0, "1");  // not flushed: may or may not survive
      code = 0;
    } catch (...) {
    }
    ::_exit(code);  // simulated crash: nothing is closed
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  EXPECT_FALSE(fs::exists(path));
  H5mdReader r(path + ".tmp");
  const auto value = r.read_doubles("/particles/all/position/value");
  ASSERT_EQ(value.size(), 3 * N);
  std::vector<double> z;
  for (std::size_t i = 0; i < N; ++i) z.push_back(at3(value, N, 0, i, 2));
  EXPECT_TRUE(BitEqual(z, s0.z));
  const auto T = r.read_doubles("/results/T/value");
  ASSERT_GE(T.size(), 100u);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(T[i], i * 0.5);
  EXPECT_EQ(r.read_string_attribute("/h5md/creator", "name"), "shaker");
}

TEST_F(H5mdTest, StaleTmpIsReplaced) {
  const std::string path = file("stale.h5");
  std::ofstream(path + ".tmp") << "garbage from a crashed run";
  {
    H5mdWriter w(path, false, "shaker", "test");
    w.finalize();
  }
  H5mdReader r(path);
  EXPECT_TRUE(r.exists("/h5md"));
}

TEST_F(H5mdTest, MissingDirectoryThrowsNamingPath) {
  const std::string path = file("no/such/dir/out.h5");
  try {
    H5mdWriter w(path, false, "shaker", "test");
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ".tmp"), std::string::npos) << e.what();
  }
}
