#include "core/run/resources.hpp"

#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

namespace shaker {

namespace {

namespace fs = std::filesystem;

std::string read_first_line(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  return line;
}

/// Quota in cores of one cgroup directory; 0 when it sets none.
double quota_in(const fs::path& dir) {
  // cgroup v2: cpu.max = "max 100000" or "<quota> <period>" (microseconds).
  std::istringstream v2(read_first_line(dir / "cpu.max"));
  std::string q;
  double period = 0;
  if (v2 >> q >> period && q != "max" && period > 0) return std::stod(q) / period;
  // cgroup v1: cpu.cfs_quota_us = -1 (none) or microseconds per cpu.cfs_period_us.
  const std::string q1 = read_first_line(dir / "cpu.cfs_quota_us");
  const std::string p1 = read_first_line(dir / "cpu.cfs_period_us");
  if (!q1.empty() && !p1.empty()) {
    const double quota = std::stod(q1), per = std::stod(p1);
    if (quota > 0 && per > 0) return quota / per;
  }
  return 0;
}

/// The smallest quota on the way from this process's cgroup up to the root.
double cgroup_quota() {
  std::ifstream in("/proc/self/cgroup");
  std::string line;
  double best = 0;
  auto consider = [&](const fs::path& mount, std::string rel) {
    std::error_code ec;
    if (!fs::exists(mount, ec)) return;
    while (!rel.empty() && rel.front() == '/') rel.erase(rel.begin());
    for (fs::path p = rel;; p = p.parent_path()) {
      // The path as the host names it, and (in a container, where the cgroup is mounted at
      // its own root) the mount itself.
      for (const fs::path& dir : {mount / p, mount}) {
        try {
          const double q = quota_in(dir);
          if (q > 0) best = best > 0 ? std::min(best, q) : q;
        } catch (...) {  // unreadable or malformed: no quota from here
        }
      }
      if (p.empty() || p == p.parent_path()) break;
    }
  };
  while (std::getline(in, line)) {
    // "hierarchy:controllers:path"
    const auto a = line.find(':'), b = line.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), rel = line.substr(b + 1);
    if (controllers.empty()) {
      consider("/sys/fs/cgroup", rel);
    } else {
      std::istringstream cs(controllers);
      std::string c;
      bool cpu = false;
      while (std::getline(cs, c, ',')) cpu |= c == "cpu";
      if (cpu) {
        consider("/sys/fs/cgroup/" + controllers, rel);
        consider("/sys/fs/cgroup/cpu", rel);
      }
    }
  }
  return best;
}

struct CpuTimes {
  std::vector<unsigned long long> idle, total;  // per CPU number
};

CpuTimes read_proc_stat() {
  CpuTimes t;
  std::ifstream in("/proc/stat");
  std::string line;
  while (std::getline(in, line)) {
    if (line.compare(0, 3, "cpu") != 0 || line.size() < 4 || line[3] < '0' || line[3] > '9') continue;
    std::istringstream ls(line.substr(3));
    std::size_t cpu = 0;
    ls >> cpu;
    unsigned long long v[8] = {};
    for (auto& x : v) ls >> x;  // user nice system idle iowait irq softirq steal
    if (t.idle.size() <= cpu) {
      t.idle.resize(cpu + 1, 0);
      t.total.resize(cpu + 1, 0);
    }
    t.idle[cpu] = v[3] + v[4];
    for (auto x : v) t.total[cpu] += x;
  }
  return t;
}

}  // namespace

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double CoreLimit::cores() const {
  double c = affinity;
  if (quota > 0) c = std::min(c, quota);
  return std::max(1.0, c);
}

std::string CoreLimit::describe() const {
  char buf[96];
  if (quota > 0 && quota < affinity)
    std::snprintf(buf, sizeof buf, "%.3g core%s (cgroup CPU quota)", quota, quota == 1 ? "" : "s");
  else
    std::snprintf(buf, sizeof buf, "%d core%s (affinity mask)", affinity, affinity == 1 ? "" : "s");
  return buf;
}

CoreLimit core_limit() {
  CoreLimit l;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0)
    l.affinity = std::max(1, CPU_COUNT(&set));
  else
    l.affinity = std::max(1u, std::thread::hardware_concurrency());
  l.quota = cgroup_quota();
  return l;
}

double idle_cores(std::chrono::milliseconds sample) {
  cpu_set_t set;
  CPU_ZERO(&set);
  const bool masked = sched_getaffinity(0, sizeof set, &set) == 0;
  const CpuTimes a = read_proc_stat();
  if (a.total.empty()) return -1;
  std::this_thread::sleep_for(sample);
  const CpuTimes b = read_proc_stat();
  double idle = 0;
  for (std::size_t c = 0; c < a.total.size() && c < b.total.size(); ++c) {
    if (masked && !CPU_ISSET(static_cast<int>(c), &set)) continue;
    const double dt = static_cast<double>(b.total[c] - a.total[c]);
    if (dt > 0) idle += static_cast<double>(b.idle[c] - a.idle[c]) / dt;
  }
  return std::min(idle, core_limit().cores());
}

}  // namespace shaker
