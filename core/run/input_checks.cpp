#include "core/run/input_checks.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/observe/correlation_grid.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/soft/soft_setup.hpp"

namespace shaker {
namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(4);
  os << v;
  return os.str();
}
std::string gb(double bytes) { return fmt(bytes / 1e9) + " GB"; }

/// A number from a file holding one ("max" or missing: none).
double read_number(const std::string& path) {
  std::ifstream in(path);
  std::string word;
  if (!(in >> word) || word == "max") return -1;
  char* end = nullptr;
  const double v = std::strtod(word.c_str(), &end);
  return end != word.c_str() && v >= 0 ? v : -1;
}

/// The cgroup directory of this process under the unified (v2) or memory (v1) hierarchy.
std::vector<std::string> memory_cgroup_dirs() {
  std::vector<std::string> dirs;
  std::ifstream in("/proc/self/cgroup");
  std::string line;
  while (std::getline(in, line)) {
    // "0::/path" (v2) or "N:memory:/path" (v1)
    const auto a = line.find(':'), b = line.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), rel = line.substr(b + 1);
    if (controllers.empty()) {
      dirs.push_back("/sys/fs/cgroup" + rel);
      dirs.push_back("/sys/fs/cgroup");  // inside a container the own cgroup is the root
    } else if (controllers.find("memory") != std::string::npos) {
      dirs.push_back("/sys/fs/cgroup/memory" + rel);
      dirs.push_back("/sys/fs/cgroup/memory");
    }
  }
  return dirs;
}

}  // namespace

double available_memory_bytes() {
  if (const char* env = std::getenv("SHAKER_MEMORY_AVAILABLE")) {
    char* end = nullptr;
    const double v = std::strtod(env, &end);
    if (end != env && v > 0) return v;
  }
  double avail = -1;
  {
    std::ifstream in("/proc/meminfo");
    std::string key;
    double kb = 0;
    std::string unit;
    while (in >> key >> kb) {
      std::getline(in, unit);
      if (key == "MemAvailable:") {
        avail = kb * 1024.0;
        break;
      }
    }
  }
  for (const std::string& d : memory_cgroup_dirs()) {
    double limit = read_number(d + "/memory.max"), used = read_number(d + "/memory.current");
    if (limit < 0) {
      limit = read_number(d + "/memory.limit_in_bytes");
      used = read_number(d + "/memory.usage_in_bytes");
      if (limit >= 0x7ffffffffffff000 / 2) limit = -1;  // v1's "no limit"
    }
    if (limit < 0) continue;
    const double free = std::max(0.0, limit - std::max(0.0, used));
    avail = avail < 0 ? free : std::min(avail, free);
  }
  return avail;
}

MemoryEstimate estimate_memory(const Scene& s, int engines) {
  MemoryEstimate m;
  const double n = static_cast<double>(s.N);
  const double k = std::max(1, s.protocol.realizations);
  const double e = std::max(1, engines);
  // About 0.8 KB per sphere in the event-driven engine at N = 80 000 (README, Performance),
  // a little more in the soft engine's lists; the snapshots and observers' copies of a frame.
  m.engines = e * n * (1024.0 + 160.0);
  // The cell grid: a 16-byte row per cell of at least one diameter.
  const double cells = e * 16.0 * std::floor(s.Lx / s.diameter) * std::floor(s.Ly / s.diameter);
  m.engines += cells;
  // Per bin: T, T_z and a tally in each running realization, the per-realization rows of
  // T, T_z and the events kept for the ensemble, and the combined series.
  const double bins = s.protocol.sample_interval > 0 && s.observers.time_series
                          ? std::floor(s.protocol.time / s.protocol.sample_interval)
                          : 0.0;
  m.time_series = bins * (96.0 * e + 64.0 * k + 256.0);
  if (s.measures_correlation()) {
    // Fine bins of correlation_dr up to r_max (half the periodic length), per time and the
    // baseline, in each running realization and the ensemble's sums.
    const double r_max = s.periodic_x() ? 0.5 * std::min(s.Lx, s.Ly) : 0.5 * s.Ly;
    const double fine = std::floor(r_max / s.observers.correlation_dr);
    double times = static_cast<double>(s.observers.correlation_times.size());
    if (s.observers.correlation_grid == CorrelationGrid::fronts) {
      try {
        times = static_cast<double>(observe::plan_correlation(s).times.size());
      } catch (const std::exception&) {
        times = 100;
      }
    }
    m.correlation = fine * 24.0 * (times + 2.0) * (e + 1.0);
  }
  if (m.engines >= m.time_series && m.engines >= m.correlation && cells > 0.5 * m.engines) {
    m.dominant_field = s.periodic_x() ? "geometry.L" : "geometry.Ly";
    m.dominant_text = m.dominant_field + " = " + fmt(s.periodic_x() ? s.Lx : s.Ly) + " (" +
                      gb(cells) + " of cell grid, 16 bytes per cell of one diameter)";
  } else if (m.engines >= m.time_series && m.engines >= m.correlation) {
    m.dominant_field = "particles.N";
    m.dominant_text = "particles.N = " + fmt(n) + " (" + gb(m.engines) + " for " + fmt(e) +
                      " engine" + (e > 1 ? "s" : "") + " at about 1.2 KB per sphere)";
  } else if (m.time_series >= m.correlation) {
    m.dominant_field = "protocol.sample_interval";
    m.dominant_text = "protocol.sample_interval = " + fmt(s.protocol.sample_interval) + " (" +
                      fmt(bins) + " time bins over protocol.time = " + fmt(s.protocol.time) +
                      ": " + gb(m.time_series) + ")";
  } else {
    m.dominant_field = "observers.correlation_dr";
    m.dominant_text = "observers.correlation_dr = " + fmt(s.observers.correlation_dr) + " (" +
                      gb(m.correlation) + " of h(r, t) histograms)";
  }
  return m;
}

double plate_acceleration_ratio(const Scene& s) {
  const double a = std::max(s.driving.amplitude, s.driving.quench_amplitude.value_or(0.0));
  const double acc = a * s.driving.omega * s.driving.omega;
  if (s.driving.gravity <= 0) return acc > 0 ? std::numeric_limits<double>::infinity() : 0.0;
  return acc / s.driving.gravity;
}

std::vector<std::string> check_run_input(const Scene& s, std::int64_t first, int domains,
                                         int engines) {
  std::vector<std::string> warnings;
  const std::int64_t K = s.protocol.realizations;
  // Streams first .. first + K (one past the last, as loops bound it) stay within int.
  const std::int64_t last_first = std::int64_t{INT_MAX} - K;
  if (first < 0 || first > last_first)
    throw SceneError("--first-realization = " + std::to_string(first) +
                     " is out of range: allowed [0, " + std::to_string(last_first) +
                     "] (first + protocol.realizations, here " +
                     std::to_string(K) + ", must stay below 2^31)");
  if (domains < 1 || domains > 4096)
    throw SceneError("--domains = " + std::to_string(domains) +
                     " is out of range: allowed [1, 4096]");

  // Time scales. The reference study drives at Gamma = A omega^2 / g = 5 to 125; far beyond,
  // the plate's period and the TC contact time collide and T grows without bound.
  const double gamma = plate_acceleration_ratio(s);
  const double a = std::max(s.driving.amplitude, s.driving.quench_amplitude.value_or(0.0));
  if (a > 0 && s.driving.gravity > 0 && gamma > 1e5)
    throw SceneError("driving.omega = " + fmt(s.driving.omega) + " with driving.amplitude = " +
                     fmt(a) + " gives a plate acceleration Gamma = A omega^2 / g = " +
                     fmt(gamma) + ": allowed Gamma <= 1e5 (the reference study spans 5 to 125; "
                     "beyond, the plate injects energy faster than the engine resolves, T grows "
                     "without bound); lower driving.omega or driving.amplitude");
  if (a > 0 && s.driving.gravity > 0 && gamma > 1000)
    warnings.push_back("driving.omega = " + fmt(s.driving.omega) + ", amplitude " + fmt(a) +
                       ": Gamma = A omega^2 / g = " + fmt(gamma) +
                       " is far beyond the studied range 5 to 125; expect very hot layers and "
                       "slow runs");
  const double period = 2 * 3.141592653589793 / s.driving.omega;
  if (a > 0 && s.engine == EngineKind::event_driven && period < 10 * s.collapse.tc)
    warnings.push_back("the plate period 2 pi / driving.omega = " + fmt(period) +
                       " tau0 is less than ten contact times collapse.tc = " + fmt(s.collapse.tc) +
                       ": the TC collapse rule no longer separates from the driving");

  if (s.engine == EngineKind::soft_sphere) {
    // Up front, so that a step too large for the stiffness is refused before the output opens.
    const soft::SoftSetup setup = soft::resolve_soft_setup(s);
    // The start: spheres placed at random with T = 1 meet at relative speeds up to about 4.5
    // (measured: 4.5 % overlap against a 1 % target at A1 with the speed floor 1).
    constexpr double start_speed = 4.5;
    if (s.soft.impact_speed == 0.0 && !s.soft.stiffness && setup.impact_speed < start_speed) {
      const double ratio = start_speed / setup.impact_speed;
      const double expect =
          s.soft.max_overlap * (s.soft.spring == SoftSpring::linear ? ratio : std::pow(ratio, 0.8));
      warnings.push_back("soft engine: the automatic soft.impact_speed = " +
                         fmt(setup.impact_speed) + " (5 x peak plate speed, at least 1) is below "
                         "the start's collision speeds (about " + fmt(start_speed) +
                         "): the start transient overlaps up to about " + fmt(expect) +
                         " sigma against soft.max_overlap = " + fmt(s.soft.max_overlap) +
                         "; set soft.impact_speed = " + fmt(start_speed) + " to bound it");
    }
  }

  // Memory, with a margin of a tenth for the allocator and the libraries.
  const double avail = available_memory_bytes();
  if (avail > 0) {
    const MemoryEstimate m = estimate_memory(s, engines);
    if (m.total() > 0.9 * avail)
      throw SceneError("the run needs about " + gb(m.total()) + " of memory, more than the " +
                       gb(avail) + " available (MemAvailable and the cgroup's memory.max); most "
                       "of it from " + m.dominant_text + "; " +
                       (m.dominant_field.rfind("particles.", 0) == 0 ||
                                m.dominant_field.rfind("geometry.", 0) == 0
                            ? "lower "
                            : "raise ") +
                       m.dominant_field);
  }
  return warnings;
}

}  // namespace shaker
