#pragma once
/// \file
/// An engine rebuilt from another engine's state at protocol time t_c (a checkpoint time,
/// core/run/checkpoint.hpp): every prediction is made afresh from the spheres' positions and
/// velocities at t_c. The fresh engine starts at its own time 0 with the plate phase psi the
/// old one had at t_c (Engine::plate_phase), exactly as a branched realization starts from its
/// chain, so the plates continue their motion bit for bit; this wrapper adds t_c back, so the
/// protocol sees its own times. A run and its resumed copy rebuild from the same state at the
/// same times, hence follow the same events.

#include <memory>
#include <utility>

#include "core/engine/engine.hpp"

namespace shaker {

class RestartedEngine final : public Engine {
 public:
  RestartedEngine(std::unique_ptr<Engine> fresh, double t_c)
      : in_(std::move(fresh)), offset_(t_c), now_(t_c) {}
  std::string name() const override { return in_->name(); }
  std::size_t size() const override { return in_->size(); }
  double time() const override { return now_; }
  void advance_to(double t) override {
    in_->advance_to(t - offset_);
    // The protocol's own stop time (the inner clock is t - t_c up to rounding).
    now_ = t;
  }
  void snapshot(ParticleSnapshot& out) const override {
    in_->snapshot(out);
    out.time = now_;
  }
  Tally take_tally() override { return in_->take_tally(); }
  void set_amplitude(double amplitude) override { in_->set_amplitude(amplitude); }
  double plate_phase() const override { return in_->plate_phase(); }
  double max_overlap() const override { return in_->max_overlap(); }
  std::vector<std::pair<std::string, double>> extra_stats() const override {
    return in_->extra_stats();
  }
  void collect_collisional_stress(CollisionalStressBins* bins) override {
    in_->collect_collisional_stress(bins);
  }
  int threads() const override { return in_->threads(); }
  int domains() const override { return in_->domains(); }

 private:
  std::unique_ptr<Engine> in_;
  double offset_, now_;
};

}  // namespace shaker
