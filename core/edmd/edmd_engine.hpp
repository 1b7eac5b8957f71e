#pragma once
/// \file
/// The exact event-driven engine (EDMD) for inelastic hard spheres under gravity between two
/// vibrated plates (docs/model.md "The model"), bulk or slit.
///
/// Scheme: every sphere holds one pending event, its earliest prediction among pair
/// collision, plate contact, side-wall contact and cell crossing (sphere.hpp, Plan). A
/// calendar per domain orders the spheres by that time. A pair prediction is checked against
/// the partner's collision count when it comes due; if the partner collided meanwhile the
/// sphere only re-predicts its pairs (its plate, wall and cell times are still valid). This is
/// the one-event-per-sphere scheme of Lubachevsky (1991): the partner's own re-prediction
/// after its collision covers every pair it takes part in, so nothing is missed.
///
/// Domains: the cell columns are split into strips, each strip owning its spheres and its own
/// calendar. The serial engine takes the earliest event over the strips; the parallel engine
/// (issue: OpenMP domains) runs strips concurrently. One strip is the default.

#include <cstdint>
#include <memory>
#include <vector>

#include "core/edmd/calendar_queue.hpp"
#include "core/edmd/cell_grid.hpp"
#include "core/edmd/event_constants.hpp"
#include "core/edmd/event_queue.hpp"
#include "core/edmd/plan_predictor.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/engine.hpp"
#include "core/memory/huge_pages.hpp"
#include "core/scene/scene.hpp"
#include "kernels/plate_contact.hpp"

namespace shaker::edmd {

struct EdmdOptions {
  int domains = 1;                                ///< strips of cell columns
  std::vector<EventRecord>* event_log = nullptr;  ///< if set, every executed event is appended
  /// Renumber spheres by cell every this many events (0: automatic, 50 N for N >= 10^4, else
  /// never).
  std::uint64_t renumber_every = 0;
};

template <class Queue>
class EventDrivenEngine final : public Engine {
 public:
  /// Starts from `initial` at time initial.time with plate phase `phase` and amplitude
  /// scene.driving.amplitude (A_I).
  EventDrivenEngine(const Scene& scene, const ParticleSnapshot& initial, double phase,
                    EdmdOptions options = {});

  /// Internally times run from an origin (absolute time = origin + local time), and the clock
  /// is moved forward every `rebase_interval` (rebase(), at the start of a slice of advance_to,
  /// whose slices are at most that long): local times stay small, so their resolution and the
  /// plate phase omega t stay as accurate at t = 1e6 as at t = 0.
  static constexpr double rebase_interval = 100.0;

  std::string name() const override { return "event-driven"; }
  std::size_t size() const override { return spheres_.size(); }
  double time() const override { return origin_ + now_; }
  void advance_to(double t) override;
  void snapshot(ParticleSnapshot& out) const override;
  Tally take_tally() override;
  void set_amplitude(double amplitude) override;
  double plate_phase() const override { return k_.drive.omega * now_ + k_.drive.phase; }
  double max_overlap() const override;
  void collect_collisional_stress(CollisionalStressBins* bins) override { stress_ = bins; }
  int domains() const override { return static_cast<int>(queues_.size()); }
  std::vector<std::pair<std::string, double>> extra_stats() const override;

  /// Processes the one next calendar entry, whatever its time, and leaves the clock at it
  /// (nothing if none is pending): an event, or a stale pair prediction, which is re-predicted
  /// and logs no event. The unit of work of benchmarks that drive engines entry by entry
  /// (benchmarks/bench_edmd_interleave.cpp); the same events as advance_to.
  void step();

  /// Total events executed, by kind (pair, plate, wall, cell, stale pair predictions).
  const Tally& totals() const { return totals_; }
  std::uint64_t stale_events() const { return stale_; }
  const kernels::PlateDrive& drive() const { return k_.drive; }
  /// Internal state, for tests and diagnostics (times local: absolute minus origin()).
  double origin() const { return origin_; }
  const Sphere& sphere(std::uint32_t i) const { return spheres_[i]; }
  const Plan& plan(std::uint32_t i) const { return plans_[i]; }

 private:
  /// advance_to for a stop at most rebase_interval ahead (or one the clock has passed: an error).
  void advance_within(double t_abs);
  void process_next();
  double next_entry_time();  ///< earliest entry of all calendars (they settle lazily)
  void advance_sphere(Sphere& s, double t) const;
  /// The shared prediction rules over this engine's records (core/edmd/plan_predictor.hpp).
  edmd::PlanPredictor predictor() { return k_.predictor(spheres_.data(), plans_.data(), grid_); }
  /// Re-predicts sphere i's plan after any change of its velocity, and schedules it.
  void predict_all(std::uint32_t i, double t) {
    predictor().predict_all(i, t);
    schedule(i);
  }
  void schedule(std::uint32_t i);
  void collide_pair(std::uint32_t i, std::uint32_t j, double t);
  void collide_plate(std::uint32_t i, double t);
  /// False for a cylinder horizon (immersed_bodies.hpp), which is no event.
  bool collide_wall(std::uint32_t i, double t);
  void cross_cell(std::uint32_t i, double t);
  int domain_of_cell(std::uint32_t cell) const { return column_owner_[grid_.cx(cell)]; }
  void rebase();
  void renumber();

  Scene scene_;
  EdmdOptions options_;
  EventConstants k_;  ///< the scene's constants of the event rules
  double origin_;
  double now_;
  memory::huge_vector<Sphere> spheres_;  ///< huge pages at large N (core/memory/huge_pages.hpp)
  memory::huge_vector<Plan> plans_;
  std::vector<std::int32_t> image_x_, image_y_;
  std::vector<std::uint32_t> id_;  ///< caller's index of each internal sphere
  std::uint64_t events_since_renumber_ = 0, renumber_every_ = 0;
  bool prefetch_partner_ = false;  ///< prefetch the probable next event's partner too
  struct RenumberScratch {
    std::vector<std::uint32_t> start, order, new_of_old;
    std::vector<std::uint8_t> done;
  } renumber_;
  std::vector<std::uint16_t> owner_;         ///< domain of each sphere
  std::vector<std::uint16_t> column_owner_;  ///< domain of each cell column
  CellGrid grid_;
  std::vector<Queue> queues_;
  std::uint64_t stale_ = 0;
  CollisionalStressBins* stress_ = nullptr;  ///< the attached stress profile deposit, if any
  Tally tally_, totals_;  ///< last: their body impulses are cold in scenes without bodies
};

extern template class EventDrivenEngine<CalendarQueue>;
extern template class EventDrivenEngine<MinHeapQueue>;
extern template class EventDrivenEngine<ReferenceQueue>;

}  // namespace shaker::edmd
