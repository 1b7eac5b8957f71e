#pragma once
/// \file
/// One strip of the parallel event-driven engine: a complete event-driven simulation of the
/// spheres in the columns the strip *knows* (its own columns plus a halo on each side), run by
/// one thread through a time window without any communication (docs/parallel.md).
///
/// The event rules are those of the serial engine (core/edmd/edmd_engine.cpp), statement for
/// statement, so that a domain computes bit for bit what the serial engine computes from the
/// same state. What a domain adds:
///   - cells outside its known columns are empty; a sphere that flies out of them, or whose
///     pair partner is not known, is dropped (its simulation there would be guesswork; the
///     halo is wide enough that such guesses never reach the owned columns unnoticed);
///   - a copy-on-first-write journal, so a window can be undone (undo_log.hpp);
///   - zone logs, for the exactness check at the boundaries (zone_log.hpp);
///   - a list of the spheres it touched near a boundary, for the halo refresh;
///   - tallies only for events whose sphere it owns, so every event is counted once.

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "core/edmd/calendar_queue.hpp"
#include "core/edmd/cell_grid.hpp"
#include "core/edmd/event_constants.hpp"
#include "core/edmd/event_queue.hpp"
#include "core/edmd/plan_predictor.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/collisional_stress.hpp"
#include "core/engine/engine.hpp"
#include "core/memory/huge_pages.hpp"
#include "core/pedmd/tile_partition.hpp"
#include "core/pedmd/undo_log.hpp"
#include "core/pedmd/zone_log.hpp"
#include "core/scene/scene.hpp"
#include "kernels/plate_contact.hpp"

namespace shaker::pedmd {

/// Cumulative work of one domain, first runs and re-runs alike (diagnostics; never undone).
struct DomainWork {
  std::uint64_t events = 0;        ///< events popped from the calendar (stale ones included)
  std::uint64_t halo_events = 0;   ///< of which the sphere was not owned (redundant work)
  std::uint64_t zone_events = 0;   ///< events logged for the exactness check
  std::uint64_t journal = 0;       ///< spheres journalled (first writes in a window)
  std::uint64_t drops = 0;         ///< spheres dropped at the outer halo edge
  std::uint64_t adopted = 0;       ///< halo spheres refreshed from their owner
  std::uint64_t rerun_events = 0;  ///< events executed again after a rollback
  std::uint64_t compactions = 0;   ///< slot compactions (compact storage; renumberings too)
};

class Domain {
 public:
  /// `origin`: the absolute time of local time 0 (the serial engine's local clock).
  Domain(const Scene& scene, double phase, double origin, int index, std::size_t n);

  /// Starts from `initial` at time `now`: every sphere is binned, the known ones are predicted
  /// against all others (so their plans are those of the serial engine), the rest are dropped.
  void load(const ParticleSnapshot& initial, double now, const AxisRoles& roles);
  /// New column and row roles (after a repartition). Spheres are not added or dropped here.
  void set_roles(const AxisRoles& roles);

  /// Window protocol: begin, run, and (rarely) restore to the beginning.
  void begin_window();
  /// Executes every event with local time < t_end, in (time, sphere) order; `origin` only
  /// labels the event log and error messages.
  void run_until(double t_end, double origin);
  void restore();
  bool rerunning() const { return rerun_; }
  void set_rerun(bool r) { rerun_ = r; }

  /// Moves local time 0 forward by delta (the serial engine's rebase).
  void rebase(double delta);
  /// The quench rule of the serial engine, applied to every known sphere.
  void set_amplitude(double amplitude, double now);

  /// Makes sphere i (global number) known with exactly this state (halo refresh, repartition);
  /// `p` is a portable plan (partners named by global numbers, portable_plan()). Returns
  /// whether anything changed. Outside a window.
  bool adopt(std::uint32_t i, const edmd::Sphere& s, const edmd::Plan& p, std::int32_t image_x,
             std::int32_t image_y);
  /// Room for `more` slots beyond those in use (one growth before many adoptions).
  void reserve_more(std::uint32_t more) { reserve_slots(n_slots_ + more); }
  /// Forgets sphere i (global number; outside a window).
  void forget(std::uint32_t i);
  /// Drops the slots no known sphere needs (forgotten spheres no plan names) and numbers the
  /// rest in global order, if they are many (`force`: always). Outside a window.
  void compact(bool force = false);

  // Compact storage: the domain holds its known spheres (and the unknown partners their plans
  // name) in local slots; slot k holds global sphere gid(k). Ties in time are broken by the
  // global number (the serial engine's order), whatever the slots.
  static constexpr std::uint32_t npos = 0xffffffffu;
  /// Slot of global sphere i, or npos.
  std::uint32_t find(std::uint32_t i) const { return map_.find(i, gid_.data()); }
  /// Starts loading slot k's record and plan.
  void prefetch_records(std::uint32_t k) const {
    __builtin_prefetch(&spheres_[k]);
    __builtin_prefetch(&plans_[k]);
    __builtin_prefetch(reinterpret_cast<const char*>(&plans_[k]) + sizeof(edmd::Plan) - 1);  // 72 B: two lines
  }
  std::uint32_t slots() const { return n_slots_; }
  std::uint32_t gid(std::uint32_t k) const { return gid_[k]; }
  bool known_slot(std::uint32_t k) const { return known_[k] != 0; }
  /// Whether global sphere i is known.
  bool known(std::uint32_t i) const {
    const std::uint32_t k = find(i);
    return k != npos && known_[k] != 0;
  }
  int index() const { return index_; }
  const edmd::Sphere& sphere(std::uint32_t k) const { return spheres_[k]; }
  /// Slot k's plan with its partners named by global numbers (for adopt in another domain).
  edmd::Plan portable_plan(std::uint32_t k) const {
    edmd::Plan p = plans_[k];
    p.partner = p.partner < n_slots_ ? gid_[p.partner] : 0;
    p.partner2 = p.partner2 < n_slots_ ? gid_[p.partner2] : 0;
    return p;
  }
  /// Whether known slot k holds exactly this state (a portable plan): adopting it would
  /// change nothing.
  bool holds(std::uint32_t k, const edmd::Sphere& s, const edmd::Plan& portable, std::int32_t image_x,
             std::int32_t image_y) const;
  std::int32_t image_x(std::uint32_t k) const { return image_x_[k]; }
  std::int32_t image_y(std::uint32_t k) const { return image_y_[k]; }
  /// Combined role of a cell (CellRoleBit): its column's and its row's roles.
  std::uint32_t cell_role(std::uint32_t cell) const {
    const int cy = grid_.cy(cell);
    const int cx = static_cast<int>(cell - static_cast<std::uint32_t>(cy) * static_cast<std::uint32_t>(grid_.nx()));
    return combine_roles(roles_.column[cx], roles_.row[cy], column_zone_[cx], row_zone_[cy]);
  }
  const AxisRoles& roles() const { return roles_; }
  const edmd::CellGrid& grid() const { return grid_; }
  const kernels::PlateDrive& drive() const { return k_.drive; }

  /// Spheres touched this window while in (or on entering) a band column, and for each
  /// whether it ends the window in an owned column (set by finish_window()).
  /// Global numbers (band_ holds slots).
  const std::vector<std::uint32_t>& band_touched() const { return band_gid_; }
  /// The same spheres by this domain's slots (valid until the domain changes: the refresh).
  const std::vector<std::uint32_t>& band_slots() const { return band_; }
  const std::vector<std::uint8_t>& band_owned() const { return band_owned_; }
  /// A band entry as a neighbour reads it: the sphere's global number, whether it ends the
  /// window in a cell the lister owns, and then the index of the lister's copy of it among
  /// the owned copies. Packed, so that a neighbour streams through its entries.
  struct BandEntry {
    std::uint32_t gid;
    std::uint32_t copy : 31;
    std::uint32_t owned : 1;
  };
  /// The final state of the band spheres this domain owns (the truth, once the window is
  /// checked), in band order: record, portable plan, image counts. Written by finish_window()
  /// while the records are in this domain's cache, so that the neighbours that refresh from
  /// them read a stream instead of this domain's arrays at scattered slots.
  const edmd::Sphere& owned_sphere(std::uint32_t c) const { return copy_spheres_[c]; }
  const edmd::Plan& owned_plan(std::uint32_t c) const { return copy_plans_[c]; }
  std::int32_t owned_image_x(std::uint32_t c) const { return copy_images_[c][0]; }
  std::int32_t owned_image_y(std::uint32_t c) const { return copy_images_[c][1]; }
  /// The band entries meant for the neighbour in direction k (tile_partition.hpp): those of
  /// the spheres that were, when listed (their start cell, if that is in the band) or at the
  /// end of the window, in a cell that neighbour knows. A neighbour so reads only its own
  /// entries, without looking up its spheres. Set by finish_window().
  const std::vector<BandEntry>& band_towards(int k) const { return band_towards_[k]; }
  /// Marks which band spheres end the window owned (after run_until, before the barrier).
  void finish_window();
  /// Events that touched the zone shared with the neighbour in direction k (tile_partition.hpp).
  const std::vector<ZoneEvent>& zone(int k) const { return zone_[k]; }

  /// Counts of owned events since the last take (restored by a rollback).
  Tally take_tally();
  /// Collects the Irving-Kirkwood deposit of owned pair and wall collisions in bins like
  /// `*like` (zeroed), restored by a rollback like the tally; null stops. Outside a window.
  void collect_collisional_stress(const CollisionalStressBins* like);
  /// Adds the deposit since the last take to `out`, then resets it (if collecting).
  void take_collisional_stress(CollisionalStressBins& out);
  std::uint64_t stale_events() const { return stale_; }
  const DomainWork& work() const { return work_; }
  /// Owned events per column and per row, sampled 1 in 8 (load balancing); reset by take.
  std::vector<std::uint64_t> take_column_profile();
  std::vector<std::uint64_t> take_row_profile();
  /// Events popped in the current window (first run or re-run).
  std::uint64_t window_events() const { return window_events_; }

  /// Renumbers the spheres globally (global sphere i becomes new_of_old[i]); the slots are
  /// put in the new global order, cell lists and calendar rebuilt. Outside a window.
  void renumber(const std::vector<std::uint32_t>& new_of_old);
  /// Original sphere numbers (for the event log), owned by the engine.
  void set_ids(const std::vector<std::uint32_t>* ids) { ids_ = ids; }

  void set_event_log(bool on) { log_events_ = on; }
  std::vector<edmd::EventRecord>& event_log() { return event_log_; }

 private:
  void process_next();
  /// Prefetches the partner records and the block's cell rows of slot k's next event.
  void prefetch_next_block(std::uint32_t k) const;
  void advance_sphere(edmd::Sphere& s, double t) const;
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
  bool collide_wall(std::uint32_t i, double t);  ///< false: a cylinder horizon, no event
  /// Returns false if the sphere left the known columns (and was dropped).
  bool cross_cell(std::uint32_t i, double t);
  void drop_in_window(std::uint32_t i);
  void log_zone(std::uint32_t roles, double t, std::uint32_t i, std::uint32_t j,
                edmd::EventKind kind);

  /// Slot of global sphere i, made (unknown, a "ghost") if it has none: an unknown partner
  /// keeps its identity, so that it becomes the partner again if it is adopted later.
  std::uint32_t slot_or_ghost(std::uint32_t i);
  /// Room for one more slot (arrays, cell positions, calendar rebuilt when they grow).
  void reserve_slots(std::uint32_t n);
  void set_capacity(std::uint32_t cap);

  void touch(std::uint32_t i) {
    if (epoch_[i] == epoch_now_) return;
    epoch_[i] = epoch_now_;
    undo_.append(spheres_[i], plans_[i], i);
    if (cell_role(spheres_[i].cell) & cell_band) note_band(i);
  }
  void next_epoch();
  /// Empties the per-window journal and logs (start of a window, end of a rollback).
  void clear_window_logs();
  void note_band(std::uint32_t i) {
    if (band_stamp_[i] == epoch_now_) return;
    band_stamp_[i] = epoch_now_;
    band_.push_back(i);
    band_reach_.push_back(reach(spheres_[i].cell));
  }

  Scene scene_;
  int index_;
  edmd::EventConstants k_;  ///< the scene's constants of the event rules
  /// Open-addressing map from global number to slot (no erase: slots go only in compact()).
  /// It stores slots alone; a slot's key is its global number, gid[slot].
  class SlotMap {
   public:
    std::uint32_t find(std::uint32_t key, const std::uint32_t* gid) const {
      if (slots_.empty()) return npos;
      for (std::size_t h = hash(key);; h = (h + 1) & mask_) {
        const std::uint32_t k = slots_[h];
        if (k == npos || gid[k] == key) return k;
      }
    }
    /// Slot `slot`, whose gid[slot] == key is not in the map yet.
    void insert(std::uint32_t key, std::uint32_t slot, const std::uint32_t* gid) {
      if (4 * (size_ + 1) > 3 * slots_.size()) rehash(std::max<std::size_t>(64, 2 * slots_.size()), gid);
      std::size_t h = hash(key);
      while (slots_[h] != npos) h = (h + 1) & mask_;
      slots_[h] = slot;
      ++size_;
    }
    void clear(std::size_t expect) {
      std::size_t cap = 64;
      while (3 * cap < 4 * expect + 4) cap *= 2;
      slots_.assign(cap, npos);
      mask_ = cap - 1;
      size_ = 0;
    }

   private:
    std::size_t hash(std::uint32_t key) const {
      return static_cast<std::size_t>((static_cast<std::uint64_t>(key) * 0x9E3779B97F4A7C15ull) >> 20) & mask_;
    }
    void rehash(std::size_t cap, const std::uint32_t* gid) {
      std::vector<std::uint32_t> old = std::move(slots_);
      clear(0);
      slots_.assign(cap, npos);
      mask_ = cap - 1;
      for (const std::uint32_t k : old)
        if (k != npos) insert(gid[k], k, gid);
    }
    std::vector<std::uint32_t> slots_;
    std::size_t mask_ = 0, size_ = 0;
  };
  SlotMap map_;
  std::vector<std::uint32_t> gid_;  ///< global number of each slot (the calendar's tie key)
  std::uint32_t n_slots_ = 0, capacity_ = 0;
  std::uint32_t appended_ = 0;  ///< slots made since the last compaction (they sit at the end)
  memory::huge_vector<edmd::Sphere> spheres_;
  memory::huge_vector<edmd::Plan> plans_;
  std::vector<std::int32_t> image_x_, image_y_;
  std::vector<std::uint8_t> known_;
  /// Roles per column and per row (two tables that stay in L1 where a per-cell one would
  /// not), and the zone bits each spans (tile_partition.hpp).
  AxisRoles roles_;
  std::vector<std::uint16_t> column_zone_, row_zone_;
  edmd::CellGrid grid_;
  edmd::CalendarQueue queue_;

  // Window state.
  std::uint8_t epoch_now_ = 1;  ///< small stamps: the per-sphere arrays stay cache-resident
  std::vector<std::uint8_t> epoch_, band_stamp_;
  Journal undo_;
  std::vector<std::uint32_t> dropped_;  ///< spheres dropped this window (known at its start)
  std::vector<ImageUndo> image_undo_;
  std::vector<std::uint32_t> band_, band_gid_;
  std::vector<std::uint8_t> band_owned_;
  std::vector<std::uint16_t> band_reach_;
  std::array<std::vector<BandEntry>, direction_count> band_towards_;
  std::vector<edmd::Sphere> copy_spheres_;
  std::vector<edmd::Plan> copy_plans_;
  std::vector<std::array<std::int32_t, 2>> copy_images_;
  void clear_copies() {
    copy_spheres_.clear();
    copy_plans_.clear();
    copy_images_.clear();
  }
  std::vector<std::uint16_t> column_reach_, row_reach_;  ///< spans of axis_reach_sides
  std::uint16_t reach(std::uint32_t cell) const {
    const int cy = grid_.cy(cell);
    const int cx = static_cast<int>(cell - static_cast<std::uint32_t>(cy) * static_cast<std::uint32_t>(grid_.nx()));
    return static_cast<std::uint16_t>(column_reach_[cx] & row_reach_[cy] & ~(1u << self_direction));
  }
  std::array<std::vector<ZoneEvent>, direction_count> zone_;
  Tally tally_, halo_tally_, tally_saved_;
  Tally* sink_ = &tally_;
  /// Stress profile deposit of owned collisions (stress_on_ = &stress_ when collecting, else
  /// null), and its copy at the window start.
  CollisionalStressBins stress_, stress_saved_;
  CollisionalStressBins* stress_on_ = nullptr;
  std::uint64_t stale_ = 0, stale_saved_ = 0;
  std::size_t event_log_saved_ = 0;
  std::uint64_t window_events_ = 0;
  bool rerun_ = false;

  bool prefetch_partner_ = false;  ///< at 10^4 known spheres and more, as the serial engine
  bool log_events_ = false;
  const std::vector<std::uint32_t>* ids_ = nullptr;
  std::vector<edmd::EventRecord> event_log_;
  std::vector<std::uint64_t> column_events_, row_events_;
  std::uint32_t sample_ = 0;
  double origin_ = 0;  ///< for the event log only
  DomainWork work_;
};

}  // namespace shaker::pedmd
