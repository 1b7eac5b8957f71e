#pragma once
/// \file
/// Checks of a run's input that need more than one field or the machine (issue 18, part 4),
/// made by run_scene before the output is opened: the stream numbers, the domain count, time
/// scales the engines cannot resolve, and the memory the requested sampling needs against the
/// memory this process may use. Errors are SceneError naming the field, the value and the
/// allowed range; warnings are returned as text.

#include <cstdint>
#include <string>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker {

/// What a run will hold in memory, by where it goes (bytes), and the scene field that sets
/// the largest part.
struct MemoryEstimate {
  double engines = 0;       ///< the engines' records, lists and calendars (N per engine)
  double time_series = 0;   ///< bins of protocol.sample_interval, per realization and combined
  double correlation = 0;   ///< h(r, t) histograms in bins of observers.correlation_dr
  double total() const { return engines + time_series + correlation; }
  std::string dominant_field;  ///< "particles.N", "protocol.sample_interval", ...
  std::string dominant_text;   ///< "particles.N = 1e+08 (1e+11 bytes ...)"
};
/// `engines`: how many engines run at once (realization threads).
MemoryEstimate estimate_memory(const Scene& scene, int engines);

/// Memory this process may still allocate: the smaller of MemAvailable (/proc/meminfo) and the
/// cgroup's memory.max less memory.current (v2; limit_in_bytes less usage_in_bytes on v1);
/// $SHAKER_MEMORY_AVAILABLE (bytes) replaces the measurement (tests). < 0 when unknown.
double available_memory_bytes();

/// Γ = A ω² / g of the larger amplitude (the reference study: 5 to 125); infinite for g = 0.
double plate_acceleration_ratio(const Scene& scene);

/// Throws SceneError for what cannot run: a stream range first_realization .. first + K - 1
/// beyond 2^31 - 1, domains < 1, a plate acceleration beyond what the engine resolves, a
/// memory estimate beyond the available memory (naming the field that dominates it).
/// Returns the warnings (time scales beyond the studied range, the soft engine's start
/// transient) for the caller to print.
std::vector<std::string> check_run_input(const Scene& scene, std::int64_t first_realization,
                                         int domains, int engines);

}  // namespace shaker
