#pragma once
/// \file
/// What this process may use of the machine: peak memory, and the cores it may run on
/// (affinity mask, cgroup CPU quota) or that other processes leave idle.
#include <chrono>
#include <cstdint>
#include <string>
#include <sys/resource.h>

namespace shaker {
/// Peak resident memory of this process (bytes), from getrusage (Linux reports KiB).
inline std::uint64_t peak_memory_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::uint64_t>(u.ru_maxrss) * 1024u;
}

/// CPU time of this process so far (user + system, all threads), seconds.
double process_cpu_seconds();

/// The cores this process may use at most: the CPUs of its affinity mask (sched_getaffinity:
/// taskset, numactl, mpirun's binding, Slurm's cpuset) and its cgroup's CPU quota (cgroup v2
/// cpu.max, v1 cpu.cfs_quota_us / cpu.cfs_period_us: docker --cpus, Kubernetes limits).
struct CoreLimit {
  int affinity = 1;           ///< CPUs in the affinity mask
  double quota = 0;           ///< cgroup quota in cores; 0 = none
  double cores() const;       ///< min(affinity, quota), at least 1
  std::string describe() const;  ///< "1 core (affinity mask)", "1.5 cores (cgroup quota)"
};
CoreLimit core_limit();

/// Cores left idle by all other work, from the kernel's idle counters (/proc/stat) over
/// `sample`, at most core_limit().cores(); negative when unknown (no /proc/stat).
double idle_cores(std::chrono::milliseconds sample = std::chrono::milliseconds(200));

}  // namespace shaker
