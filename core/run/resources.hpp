#pragma once
#include <cstdint>
#include <sys/resource.h>

namespace shaker {
/// Peak resident memory of this process (bytes), from getrusage (Linux reports KiB).
inline std::uint64_t peak_memory_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::uint64_t>(u.ru_maxrss) * 1024u;
}
}  // namespace shaker
