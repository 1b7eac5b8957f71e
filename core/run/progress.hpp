#pragma once
/// \file
/// One-line progress report on stderr (simulated time, events/s, ETA), redrawn at most four
/// times a second, only when stderr is a terminal and the user did not ask for --quiet.

#include <chrono>
#include <cstdint>
#include <string>

namespace shaker {

class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled) {}
  void begin(std::string stage, double t_begin, double t_end);
  void update(double t, std::uint64_t events);
  void finish();

 private:
  using clock = std::chrono::steady_clock;
  bool enabled_;
  std::string stage_;
  double t_begin_ = 0, t_end_ = 1;
  clock::time_point start_, last_;
  bool drawn_ = false;
};

}  // namespace shaker
