#include "core/run/progress.hpp"

#include <cstdio>

namespace shaker {

void Progress::begin(std::string stage, double t_begin, double t_end) {
  stage_ = std::move(stage);
  t_begin_ = t_begin;
  t_end_ = t_end;
  start_ = last_ = clock::now();
}

void Progress::update(double t, std::uint64_t events) {
  if (!enabled_) return;
  const auto now = clock::now();
  if (drawn_ && now - last_ < std::chrono::milliseconds(250)) return;
  last_ = now;
  drawn_ = true;
  const double wall = std::chrono::duration<double>(now - start_).count();
  const double frac = (t - t_begin_) / std::max(1e-300, t_end_ - t_begin_);
  const double eta = frac > 0 ? wall * (1 - frac) / frac : 0.0;
  const int width = 24, filled = static_cast<int>(frac * width + 0.5);
  std::string bar(filled, '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%-12s [%s] t = %10.3f / %.3f  %9.3g events/s  ETA %6.0f s ",
               stage_.c_str(), bar.c_str(), t, t_end_, wall > 0 ? events / wall : 0.0, eta);
  std::fflush(stderr);
}

void Progress::finish() {
  if (enabled_ && drawn_) std::fprintf(stderr, "\n");
  drawn_ = false;
}

}  // namespace shaker
