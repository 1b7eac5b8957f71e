#pragma once
/// \file
/// The parallel exact event-driven engine (issue 5; design and argument in docs/parallel.md).
///
/// The box is cut into strips of cell columns, one per domain (domain.hpp); each domain also
/// simulates a halo of its neighbours' columns. Time advances in windows [T, T + dt): every
/// domain runs its own calendar through the window with no communication at all, cross-
/// boundary collisions and crossings included (both sides compute them). At the barrier the
/// two simulations of every boundary's zone columns are compared event by event; they agree
/// up to time t_c only if both are the serial dynamics up to t_c. If they disagree (an error
/// from the outer halo edge reached the boundary) every domain is rolled back to T and re-run
/// to t_c. Then each domain refreshes its halo from the owners and the next window starts.
/// Strip boundaries move to equalise events per domain.
///
/// With exact arithmetic replicated from the serial engine, the executed events are those of
/// the serial engine (tests/test_parallel_edmd.cpp compares event logs). With threads == 1 the
/// factory returns the serial engine itself.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "core/edmd/edmd_engine.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/engine.hpp"
#include "core/pedmd/domain.hpp"
#include "core/pedmd/tile_partition.hpp"
#include "core/pedmd/worker_team.hpp"
#include "core/scene/scene.hpp"

namespace shaker::pedmd {

struct ParallelOptions {
  int threads = 2;
  int domains = 0;                 ///< domains; 0 = one per thread. Results depend on the grid only.
  /// The grid of tiles, columns x rows (both > 0: that grid, e.g. 2 x 2; else the grid the
  /// scaling model prefers for `domains`, choose_tile_grid: strips up to a few domains).
  int tiles_x = 0, tiles_y = 0;
  int halo = 4;                    ///< halo cells on each side of a tile
  double window_events = 16000;    ///< target events per domain per window, at most ...
  double window_events_per_sphere = 0.4;  ///< ... this many per sphere of the domain: the error
                                          ///< from the halo edge spreads with events per sphere
  int rebalance_every = 32;        ///< windows between load checks; 0 = fixed strips
  /// Events between renumberings of the spheres by strip and cell (cache locality, as the
  /// serial engine does); 0 = the serial engine's default (50 N for N >= 10^4, else never).
  std::uint64_t renumber_every = 0;
  double rebalance_threshold = 0.02;  ///< relative imbalance of events that triggers a move
  bool event_log = false;          ///< keep every executed event (tests)
  /// Shared cores (docs/parallel.md, "Shared cores"): when the threads spend less than 3/4
  /// of their time executing events and get fewer events done per second than one thread
  /// alone did, run every strip on the calling thread for a while (the same strips, so the
  /// same events and results: only the speed changes), then try the threads again; the hold
  /// doubles from `solo_hold_s` while the threads keep losing, up to 16 times that; while they
  /// keep winning with less than 3/4, one thread's rate is measured again after a time that
  /// doubles the same way.
  bool adaptive = true;
  double solo_hold_s = 2.0;
  bool start_solo = false;  ///< tests: every strip on the calling thread from the start, for good
  int alternate_every = 0;  ///< tests: switch between the team and one thread every n windows
};

/// Where the time goes and what the scheme did. The phase times are summed over threads; each
/// thread passes through every phase of every window (barriers between them), so their means
/// over threads add up to the time inside the window loop, and with `other_s` (starting and
/// stopping the team, clock rebases) to `wall_s`, the engine's wall-clock time in advance_to.
struct ParallelStats {
  std::uint64_t windows = 0, failed_windows = 0, rebalances = 0, renumberings = 0;
  /// Times a thread stopped spinning at a barrier and slept (its partner was late by more
  /// than the spin time: imbalance, or a core lost to other work).
  std::uint64_t barrier_sleeps = 0;
  /// Sum over windows of (events of the busiest strip - mean events per strip): the imbalance
  /// in events that the barrier after each window waits for.
  double excess_events = 0;
  double run_s = 0, run_cpu_s = 0, imbalance_wait_s = 0, check_s = 0, rerun_s = 0, sync_s = 0,
         rebalance_s = 0, renumber_s = 0;
  double wall_s = 0;   ///< wall-clock time in advance_to (not summed over threads)
  double solo_s = 0;   ///< of which with every strip on one thread (shared cores); its phase
                       ///< times are in the sums above as if every thread had spent them
  std::uint64_t solo_switches = 0;  ///< times the engine went over to one thread
  double other_s = 0;  ///< wall_s minus the mean over threads of the phase times above
  /// run_cpu_s / (threads x wall_s): the share of the threads' time spent executing events on
  /// a core. Near 1 when the threads have their cores; low when they wait or are descheduled.
  double efficiency() const;
  DomainWork work;  ///< summed over domains
  std::vector<double> thread_run_s, thread_wait_s;  ///< per thread: run phase, wait after it
};

class ParallelEventDrivenEngine final : public Engine {
 public:
  ParallelEventDrivenEngine(const Scene& scene, const ParticleSnapshot& initial, double phase,
                            ParallelOptions options = {});
  ~ParallelEventDrivenEngine() override;

  std::string name() const override { return "event-driven"; }
  std::size_t size() const override { return owner_.size(); }
  double time() const override { return origin_ + now_; }
  void advance_to(double t) override;
  void snapshot(ParticleSnapshot& out) const override;
  Tally take_tally() override;
  void set_amplitude(double amplitude) override;
  double plate_phase() const override;
  double max_overlap() const override;
  /// Each domain collects its owned collisions (restored by rollbacks like the tallies);
  /// take_tally() adds them into *bins.
  void collect_collisional_stress(CollisionalStressBins* bins) override;
  int threads() const override { return threads_; }
  int domains() const override { return static_cast<int>(domains_.size()); }
  std::vector<std::pair<std::string, double>> extra_stats() const override;

  /// Counters and per-phase times so far (times summed over threads).
  const ParallelStats& stats() const;
  const TilePartition& partition() const { return partition_; }
  /// Every owned event executed so far, sorted by (time, sphere, partner, kind); needs
  /// options.event_log.
  std::vector<edmd::EventRecord> event_log() const;
  /// Events (pair, plate, wall, cell) executed so far, all windows.
  Tally totals() const { return totals_; }

 private:
  struct ThreadClock;
  /// A failure in each phase of a window, each read only after the barrier that ends its phase
  /// (window_loop): a thread that is ahead may already be in the next window's run phase, and
  /// its failure there must not make a late thread leave this window, which would leave the
  /// first one waiting at a barrier for good.
  struct PhaseFailures {
    std::atomic<bool> run{false}, rerun{false}, decide{false};
  };
  /// advance_to for a stop at most rebase_interval ahead (the serial engine's slices).
  void advance_within(double t_abs);
  template <class Guard>
  void window_loop(int tid, int nthreads, double t_stop, Guard& guarded, PhaseFailures& failed_in,
                   Barrier& barrier, ThreadClock& clk);
  /// Team or every strip on one thread from the next window on (ParallelOptions::adaptive),
  /// from the events per second each mode achieved lately; sets mode_changed_ (thread 0).
  void judge_mode(bool solo);
  bool adaptive() const;
  double run_cpu_total() const;
  void gather_halo(int d);
  void apply_halo(int d);
  void decide_next_window(double t_stop, double t_commit, bool failed);
  void gather_cells(int d, const TilePartition& next);
  void prune_cells(int d, const TilePartition& next);
  void plan_renumbering();
  /// f(d) for every domain, spread over the team (exceptions rethrown on the caller).
  void for_each_domain(const std::function<void(int)>& f);

  Scene scene_;
  ParallelOptions options_;
  int threads_;
  /// The serial engine's clock: absolute time = origin_ + local time; every rebase_interval of
  /// local time the origin moves forward (same moments as the serial engine, so same roundoff).
  static constexpr double rebase_interval = edmd::EventDrivenEngine<edmd::CalendarQueue>::rebase_interval;
  double origin_;
  double now_;
  TilePartition partition_, next_partition_;
  std::vector<std::vector<int>> neighbours_;  ///< distinct neighbours of each domain
  std::vector<std::unique_ptr<Domain>> domains_;
  std::vector<std::uint16_t> owner_;  ///< domain that owns each sphere (authoritative copy)
  std::vector<std::uint32_t> id_;     ///< original number of each (internal) sphere
  std::vector<std::uint32_t> order_, new_of_old_;  ///< the pending renumbering
  std::uint64_t renumber_every_ = 0, events_since_renumber_ = 0;
  bool renumber_due_ = false;
  /// Per domain, scratch of the halo refresh: per-slot marks, the candidate slots, the
  /// claimed candidates in the order of the claimers' entries, and the candidates without a
  /// slot here.
  std::vector<std::vector<std::uint32_t>> slot_candidates_;
  std::vector<std::vector<std::uint16_t>> mark_;
  struct ClaimedCandidate {
    std::uint32_t slot;   ///< this domain's slot
    std::uint16_t claim;  ///< the claiming domain
    std::uint32_t copy;   ///< its owned copy (Domain::owned_sphere)
  };
  std::vector<std::vector<ClaimedCandidate>> claimed_;
  struct OtherCandidate {
    std::uint32_t index;  ///< global number
    std::uint16_t claim;  ///< claiming domain, or none (0xffff)
    std::uint32_t copy;   ///< the claimer's owned copy, if it claims
  };
  std::vector<std::vector<OtherCandidate>> candidates_;

  // Window decisions, written by thread 0 between barriers.
  double window_start_ = 0, window_end_ = 0, dt_ = 1e-4, target_events_ = 0, max_target_events_ = 0;
  struct Refresh {
    edmd::Sphere sphere;
    edmd::Plan plan;
    std::int32_t image_x, image_y;
    std::uint32_t index;  ///< global number; the plan's partners too (Domain::portable_plan)
    bool keep;  ///< false: forget the sphere
  };
  std::vector<std::vector<Refresh>> staged_;
  bool rebalance_due_ = false, failed_ = false;
  std::vector<double> load_since_check_;
  int windows_since_check_ = 0;

  int stuck_ = 0;
  double last_imbalance_ = 0;

  ParallelStats stats_;
  mutable ParallelStats stats_cache_;
  std::vector<ThreadClock> clocks_;
  double wall_s_ = 0;  ///< wall-clock time in advance_within
  std::unique_ptr<WorkerTeam> team_;
  Barrier solo_barrier_{1};
  // Adaptive mode: accumulated wall and run-phase CPU of the current spell, the useful rate
  // one thread alone reached last, when the solo spell ends, its current length.
  bool solo_ = false, mode_changed_ = false;
  double window_clock_ = 0;  ///< wall clock at the end of the last window (or the loop's start)
  double spell_wall_ = 0, spell_cpu_ = 0, solo_rate_ = -1, solo_rate_at_ = 0, solo_until_ = 0,
         solo_hold_ = 0;
  double probe_after_ = 0;  ///< seconds after a one-thread measurement that it is taken again
  std::uint64_t events_done_ = 0, spell_events_ = 0;  ///< events of all windows so far
  std::uint64_t windows_judged_ = 0;
  double solo_s_ = 0;
  std::uint64_t solo_switches_ = 0;
  Tally totals_;
  CollisionalStressBins* stress_ = nullptr;
};

/// The engine for `threads` threads: the serial engine for threads <= 1 (bit-identical by
/// construction), the parallel engine otherwise, on `tiles_x` x `tiles_y` tiles if both are
/// given, else on the grid the model prefers for one domain per thread. A box too small for
/// that many domains (each needs 2 halo + 2 cells along a split axis) gets fewer; if only one
/// fits, the serial engine.
std::unique_ptr<Engine> make_parallel_event_driven_engine(const Scene& scene, const ParticleSnapshot& initial,
                                                          double phase, int threads, int tiles_x = 0,
                                                          int tiles_y = 0);

}  // namespace shaker::pedmd
