#pragma once
/// \file
/// How the studies write the scene overrides of their runs (`--set` syntax) and name them:
/// numbers in 17 significant digits, so that a planned value reaches the scene exactly, and
/// the reference amplitudes as A1, A2, A3.

#include <cstdio>
#include <string>

namespace shaker::study {

inline std::string scene_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// "A1", "A2", "A3" for the amplitude indices 0, 1, 2.
inline std::string amplitude_label(int a) { return "A" + std::to_string(a + 1); }

}  // namespace shaker::study
