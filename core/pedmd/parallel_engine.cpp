#include "core/pedmd/parallel_engine.hpp"

#include <malloc.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <stdexcept>

#include "core/edmd/edmd_engine.hpp"
#include "core/edmd/overlap_validator.hpp"
#include "core/pedmd/load_balancer.hpp"

namespace shaker::pedmd {

using edmd::CellGrid;
using edmd::Sphere;

namespace {
constexpr double inf = std::numeric_limits<double>::infinity();
/// Windows in a row that end where they began before the engine gives up (see docs: a chain of
/// simultaneous events through the whole halo; never observed).
constexpr int max_stuck_windows = 64;

int columns_of(const Scene& s) { return std::max(1, static_cast<int>(std::floor(s.Lx / s.diameter))); }
int rows_of(const Scene& s) { return std::max(1, static_cast<int>(std::floor(s.Ly / s.diameter))); }

/// The tile grid: as asked (both counts given, each reduced to what fits along its axis), or
/// the model's choice for `wanted` domains (tile_partition.hpp).
std::array<int, 2> grid_that_fits(const Scene& s, int wanted, int tiles_x, int tiles_y, int halo) {
  const int min_w = 2 * halo + 2;
  if (tiles_x > 0 && tiles_y > 0)
    return {std::max(1, std::min(tiles_x, columns_of(s) / min_w)), std::max(1, std::min(tiles_y, rows_of(s) / min_w))};
  return choose_tile_grid(columns_of(s), rows_of(s), halo, wanted);
}
}  // namespace

struct ParallelEventDrivenEngine::ThreadClock {
  alignas(64) double run = 0, wait = 0, check = 0, rerun = 0, sync = 0, rebalance = 0, renumber = 0;
  double run_cpu = 0;  ///< CPU time of this thread in the run phase (robust on a shared machine)
};

namespace {
double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
/// Peak resident set of the process (getrusage: kilobytes on Linux).
double peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return 1024.0 * static_cast<double>(u.ru_maxrss);
}
double thread_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

ParallelEventDrivenEngine::ParallelEventDrivenEngine(const Scene& scene, const ParticleSnapshot& initial,
                                                     double phase, ParallelOptions options)
    : scene_(scene), options_(options), origin_(initial.time), now_(0.0) {
  if (options.halo < 2)
    throw std::invalid_argument("parallel event-driven engine: halo must be >= 2 columns (got " +
                                std::to_string(options.halo) + ")");
  const std::size_t n = initial.size();
  if (n >= std::numeric_limits<std::uint32_t>::max())
    throw std::invalid_argument("parallel event-driven engine: too many spheres");
  const int wanted = options.domains > 0 ? options.domains : std::max(1, options.threads);
  const std::array<int, 2> grid = grid_that_fits(scene, wanted, options.tiles_x, options.tiles_y, options.halo);
  const int D = grid[0] * grid[1];
  if (D > 65534) throw std::invalid_argument("parallel event-driven engine: too many domains");
  threads_ = std::max(1, std::min(options.threads, D));
  partition_ = TilePartition(columns_of(scene), rows_of(scene), scene.geometry == Geometry::bulk, options.halo,
                             grid[0], grid[1]);
  neighbours_.resize(D);
  for (int d = 0; d < D; ++d) neighbours_[d] = partition_.neighbours(d);
  domains_.resize(D);
  id_.resize(n);
  for (std::uint32_t i = 0; i < n; ++i) id_[i] = i;
  renumber_every_ = options.renumber_every ? options.renumber_every
                    : n >= 10000 ? 50 * static_cast<std::uint64_t>(n) : ~std::uint64_t{0};
  for (int d = 0; d < D; ++d) {
    domains_[d] = std::make_unique<Domain>(scene, phase, origin_, d, n);
    domains_[d]->set_ids(&id_);
  }
  team_ = std::make_unique<WorkerTeam>(threads_);
  for_each_domain([&](int d) {
    domains_[d]->load(initial, now_, partition_.roles(d));
    domains_[d]->set_event_log(options.event_log);
  });
  owner_.resize(n);
  const CellGrid& g = domains_[0]->grid();
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t cell = g.locate(initial.x[i], initial.y[i]);
    owner_[i] = static_cast<std::uint16_t>(partition_.owner_of_cell(g.cx(cell), g.cy(cell)));
  }
  candidates_.resize(D);
  slot_candidates_.resize(D);
  mark_.resize(D);
  claimed_.resize(D);
  staged_.resize(D);
  load_since_check_.assign(D, 0.0);
  max_target_events_ = std::max(
      100.0, std::min(options.window_events, options.window_events_per_sphere * static_cast<double>(n) / D));
  target_events_ = max_target_events_;
  clocks_.resize(threads_ + 1);  // the team's threads, then the solo mode's
  solo_hold_ = options.solo_hold_s;
  probe_after_ = options.solo_hold_s;
  if (options.start_solo && threads_ > 1) {
    solo_ = true;
    solo_until_ = inf;
  }
}

ParallelEventDrivenEngine::~ParallelEventDrivenEngine() = default;


void ParallelEventDrivenEngine::advance_to(double t_abs) {
  // In slices as in the serial engine (the same slices, so the same rebases and roundoff).
  while (t_abs - time() > rebase_interval) advance_within(time() + rebase_interval);
  advance_within(t_abs);
}

void ParallelEventDrivenEngine::for_each_domain(const std::function<void(int)>& f) {
  const int D = static_cast<int>(domains_.size());
  std::exception_ptr error;
  std::mutex error_mutex;
  team_->run([&](int tid, int nt) {
    for (int d = tid; d < D; d += nt) {
      try {
        f(d);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  });
  if (error) std::rethrow_exception(error);
}

void ParallelEventDrivenEngine::advance_within(double t_abs) {
  const double start = wall_seconds();
  struct AddWall {
    double& total;
    double start;
    ~AddWall() { total += wall_seconds() - start; }
  } add_wall{wall_s_, start};
  if (now_ > rebase_interval) {
    const double delta = now_;
    for_each_domain([&](int d) { domains_[d]->rebase(delta); });
    origin_ += delta;
    now_ = 0.0;
  }
  const double t_stop = t_abs - origin_;
  if (t_stop < now_) throw std::invalid_argument("advance_to: time runs forward only");
  if (now_ < t_stop) {
    window_start_ = now_;
    window_end_ = std::min(now_ + dt_, t_stop);
    std::exception_ptr error;
    std::mutex error_mutex;
    PhaseFailures failed_in;
    stuck_ = 0;
    // f, with its exception kept for the caller and the phase's flag raised.
    auto guarded = [&](std::atomic<bool>& phase, auto&& f) {
      try {
        f();
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        phase = true;
      }
    };
    // The mode (the team, or every strip on this thread) may change at a window boundary
    // (judge_mode, by thread 0): the loop then returns and goes on in the other mode from the
    // same window, so the windows, and the events, are those of either mode alone.
    for (;;) {
      mode_changed_ = false;
      const double start = wall_seconds();
      window_clock_ = start;
      const bool solo = adaptive() && solo_;
      if (solo) {
        window_loop(0, 1, t_stop, guarded, failed_in, solo_barrier_, clocks_[threads_]);
        solo_s_ += wall_seconds() - start;
      } else {
        team_->run([&](int tid, int nt) {
          window_loop(tid, nt, t_stop, guarded, failed_in, team_->barrier(), clocks_[tid]);
        });
      }
      if (error || window_start_ >= t_stop) break;
    }
    if (error) std::rethrow_exception(error);
  }
  now_ = t_stop;
}

double ParallelEventDrivenEngine::run_cpu_total() const {
  double c = 0;
  for (const auto& k : clocks_) c += k.run_cpu;
  return c;
}

bool ParallelEventDrivenEngine::adaptive() const {
  return (options_.adaptive || options_.start_solo || options_.alternate_every > 0) && threads_ > 1;
}

void ParallelEventDrivenEngine::judge_mode(bool solo) {
  // Called by thread 0 after every window, the other threads' clocks still (barrier).
  const double now = wall_seconds();
  spell_wall_ += now - window_clock_;
  window_clock_ = now;
  if (threads_ < 2) return;
  if (options_.alternate_every > 0) {
    if (++windows_judged_ % static_cast<std::uint64_t>(options_.alternate_every) == 0) {
      solo_ = !solo_;
      mode_changed_ = true;
    }
    return;
  }
  if (!options_.adaptive) return;
  // Judge a spell after a quarter of a second by its events per wall second: both modes run
  // the same strips through the same windows, so that is their speed, whatever the cores do.
  constexpr double judge_after = 0.25;
  if (spell_wall_ < judge_after) return;
  const double cpu = run_cpu_total();
  const double rate = static_cast<double>(events_done_ - spell_events_) / spell_wall_;
  const double efficiency = (cpu - spell_cpu_) / (threads_ * spell_wall_);
  spell_wall_ = 0;
  spell_cpu_ = cpu;
  spell_events_ = events_done_;
  const bool was = solo_;
  if (solo) {
    solo_rate_ = rate;
    solo_rate_at_ = now;
    if (now >= solo_until_) solo_ = false;  // the threads' turn to show what they get now
  } else if (efficiency >= 0.75) {
    // The threads execute events most of the time: they have their cores.
    solo_hold_ = options_.solo_hold_s;
    probe_after_ = options_.solo_hold_s;
  } else if (solo_rate_ < 0 || now - solo_rate_at_ > probe_after_) {
    // See what one thread gets now, for one spell. While the threads keep executing events
    // less than 3/4 of the time, one thread's rate is measured again after 2, 4, ... 32 s
    // (solo_hold_s doubling): a single probe in a noisy second must not keep the threads on
    // for good when the load changes.
    if (solo_rate_ >= 0) probe_after_ = std::min(2 * probe_after_, 16 * options_.solo_hold_s);
    solo_ = true;
    solo_until_ = now;
  } else if (rate < solo_rate_) {
    // One thread alone did better: the cores are shared. Hold on to it, longer each time.
    solo_ = true;
    solo_until_ = now + solo_hold_;
    solo_hold_ = std::min(2 * solo_hold_, 16 * options_.solo_hold_s);
    ++solo_switches_;
  } else {
    solo_hold_ = options_.solo_hold_s;
  }
  mode_changed_ = solo_ != was;
}

template <class Guard>
void ParallelEventDrivenEngine::window_loop(int tid, int nt, double t_stop, Guard& guarded,
                                            PhaseFailures& failed_in, Barrier& barrier,
                                            ThreadClock& clk) {
  const int D = static_cast<int>(domains_.size());
  auto mine = [&](auto&& f) {
    for (int d = tid; d < D; d += nt) f(d);
  };
  // Two barriers per window: after the run, and between reading the neighbours (halo refresh,
  // gather) and writing one's own halo (apply).
  for (;;) {
    const double T_end = window_end_;
    const double w0 = wall_seconds(), c0 = thread_cpu_seconds();
    double finish = 0, finish_cpu = 0;
    mine([&](int d) {
      guarded(failed_in.run, [&] {
        domains_[d]->begin_window();
        domains_[d]->run_until(T_end, origin_);
        // The refresh's first step (the band lists, the copies of the owned band spheres),
        // done while the domain's records are in cache, and timed with the refresh.
        const double f0 = wall_seconds(), fc0 = thread_cpu_seconds();
        domains_[d]->finish_window();
        finish += wall_seconds() - f0;
        finish_cpu += thread_cpu_seconds() - fc0;
      });
    });
    const double w1 = wall_seconds();
    clk.run += w1 - w0 - finish;
    clk.run_cpu += thread_cpu_seconds() - c0 - finish_cpu;
    clk.sync += finish;
    barrier.arrive_and_wait();
    const double w2 = wall_seconds();
    clk.wait += w2 - w1;
    if (failed_in.run) break;
    // Exactness check: the zone of every pair of adjacent domains, sides and corners, compared
    // once (domain d's zone towards the four directions east, north, north-east and south-east
    // against the neighbour's zone back towards d). Every thread checks every zone (cheap:
    // zone events are a few percent) so no barrier is needed after it.
    double t_commit = T_end;
    for (int d = 0; d < D; ++d)
      for (int k = self_direction + 1; k < direction_count; ++k) {
        const int e = partition_.neighbour(d, k);
        if (e >= 0)
          t_commit = std::min(t_commit, first_disagreement(domains_[d]->zone(k), domains_[e]->zone(opposite(k))));
      }
    const bool failed = t_commit < T_end;
    const double w3 = wall_seconds();
    clk.check += w3 - w2;
    if (failed) {
      // Roll back to the window start and re-run to the first disagreement (exact by the
      // argument in docs/parallel.md; deterministic, so the re-run repeats the first run there).
      // The barrier first: other threads may still be reading the zone logs a restore clears.
      barrier.arrive_and_wait();
      mine([&](int d) {
        guarded(failed_in.rerun, [&] {
          domains_[d]->restore();
          domains_[d]->set_rerun(true);
          domains_[d]->run_until(t_commit, origin_);
          domains_[d]->finish_window();
        });
      });
      barrier.arrive_and_wait();
      if (failed_in.rerun) break;
    }
    const double w4 = wall_seconds();
    clk.rerun += w4 - w3;
    if (tid == 0)
      guarded(failed_in.decide, [&] {
        decide_next_window(t_stop, t_commit, failed);
        judge_mode(nt == 1);
      });
    mine([&](int d) { gather_halo(d); });
    barrier.arrive_and_wait();
    mine([&](int d) { apply_halo(d); });
    const double w5 = wall_seconds();
    clk.sync += w5 - w4;
    if (failed_in.decide) break;
    if (rebalance_due_) {
      barrier.arrive_and_wait();
      mine([&](int d) { gather_cells(d, next_partition_); });
      barrier.arrive_and_wait();
      mine([&](int d) { prune_cells(d, next_partition_); });
      barrier.arrive_and_wait();
      if (tid == 0) {
        partition_ = next_partition_;  // the same grid, so the same neighbours
        rebalance_due_ = false;
        ++stats_.rebalances;
        // The domains' arrays were rebuilt (compact storage): give the freed heap pages back.
        malloc_trim(0);
      }
      barrier.arrive_and_wait();
    }
    const double w6 = wall_seconds();
    clk.rebalance += w6 - w5;
    if (renumber_due_) {
      barrier.arrive_and_wait();
      if (tid == 0) plan_renumbering();
      barrier.arrive_and_wait();
      mine([&](int d) { domains_[d]->renumber(new_of_old_); });
      barrier.arrive_and_wait();
      if (tid == 0) renumber_due_ = false;
      barrier.arrive_and_wait();
      clk.renumber += wall_seconds() - w6;
    }
    if (window_start_ >= t_stop || mode_changed_) break;
  }
}

void ParallelEventDrivenEngine::decide_next_window(double t_stop, double t_commit, bool failed) {
  const int D = static_cast<int>(domains_.size());
  ++stats_.windows;
  if (failed) ++stats_.failed_windows;
  if (t_commit <= window_start_) {
    if (++stuck_ > max_stuck_windows)
      throw std::runtime_error("parallel event-driven engine: no progress at t = " + std::to_string(origin_ + t_commit) +
                               " (a chain of simultaneous events crosses the halo; use more halo columns)");
  } else {
    stuck_ = 0;
  }
  std::uint64_t events = 0, busiest = 0;
  for (int d = 0; d < D; ++d) {
    events += domains_[d]->window_events();
    busiest = std::max(busiest, domains_[d]->window_events());
    load_since_check_[d] += static_cast<double>(domains_[d]->window_events());
  }
  stats_.excess_events += static_cast<double>(busiest) - static_cast<double>(events) / D;
  events_since_renumber_ += events;
  events_done_ += events;
  if (events_since_renumber_ >= renumber_every_) renumber_due_ = true;
  // Window length: aim at target_events_ per domain, from the event rate just measured (a
  // deterministic function of the dynamics, so runs repeat exactly). A failed check halves the
  // target; it recovers slowly.
  target_events_ = failed ? std::max(0.05 * max_target_events_, 0.5 * target_events_)
                          : std::min(max_target_events_, 1.05 * target_events_);
  const double span = t_commit - window_start_;
  if (events > 0 && span > 0) {
    const double rate = static_cast<double>(events) / (D * span);
    dt_ = std::clamp(target_events_ / rate, 0.25 * dt_, 2.0 * dt_);
  } else if (!failed) {
    dt_ *= 2.0;
  }
  window_start_ = t_commit;
  window_end_ = std::min(t_commit + dt_, t_stop);

  if (options_.rebalance_every > 0 && D > 1 && ++windows_since_check_ >= options_.rebalance_every) {
    windows_since_check_ = 0;
    // Tiles stay a regular grid: the column cuts follow the events per column, the row cuts
    // the events per row (each axis balanced as strips are), so every tile keeps its eight
    // neighbours. A cluster that is small along both axes is balanced only in part.
    std::vector<double> columns(partition_.nx(), 0.0), rows(partition_.ny(), 0.0);
    for (int d = 0; d < D; ++d) {
      const std::vector<std::uint64_t> p = domains_[d]->take_column_profile();
      for (int c = 0; c < partition_.nx(); ++c) columns[c] += static_cast<double>(p[c]);
      const std::vector<std::uint64_t> q = domains_[d]->take_row_profile();
      for (int c = 0; c < partition_.ny(); ++c) rows[c] += static_cast<double>(q[c]);
    }
    const double imb = imbalance(load_since_check_);
    std::fill(load_since_check_.begin(), load_since_check_.end(), 0.0);
    last_imbalance_ = imb;
    if (imb > options_.rebalance_threshold) {
      const StripPartition& px = partition_.x();
      const StripPartition& py = partition_.y();
      const std::vector<int> fx = px.domains() > 1 ? balance_strips(columns, px.domains(), px.min_width()) : px.firsts();
      const std::vector<int> fy = py.domains() > 1 ? balance_strips(rows, py.domains(), py.min_width()) : py.firsts();
      if (fx != px.firsts() || fy != py.firsts()) {
        next_partition_ = TilePartition(StripPartition(px.nx(), px.periodic(), px.halo(), fx),
                                        StripPartition(py.nx(), py.periodic(), py.halo(), fy));
        rebalance_due_ = true;
      }
    }
  }
}

void ParallelEventDrivenEngine::gather_halo(int d) {
  // Every sphere that can differ between this domain's halo and the truth was touched near a
  // boundary this window, here or by a neighbour (docs/parallel.md, "Halo refresh"). For each,
  // the truth is the copy of the one domain whose simulation has it in an owned column (owned
  // columns are exact once the window is checked). Band lists carry that flag, so the owner is
  // found without reading other domains' spheres; the owner's copy comes with its entry (the
  // owned copies the lister wrote at the end of the window). What differs is staged here and
  // applied after the barrier, so no domain writes what another reads. Spheres are named by
  // global numbers between domains (each numbers its slots locally).
  const Domain& me = *domains_[d];
  // Spheres this domain has a slot for are deduplicated by a per-slot mark that is `unseen`
  // between refreshes (reset at the end from the candidate list and from this domain's owned
  // band entries); the few others (beyond its halo, or dropped and forgotten) by sorting them.
  constexpr std::uint16_t nobody = 0xffff;  // a candidate no domain that touched it claims
  constexpr std::uint16_t unseen = 0xfffe;
  constexpr std::uint16_t settled = 0xfffd;  // claimed: compared with the claimer's copy
  std::vector<std::uint16_t>& mark = mark_[d];
  std::vector<std::uint32_t>& cand = slot_candidates_[d];
  std::vector<ClaimedCandidate>& claimed = claimed_[d];
  std::vector<OtherCandidate>& others = candidates_[d];
  if (mark.size() < me.slots()) mark.resize(me.slots(), unseen);
  cand.clear();
  claimed.clear();
  others.clear();
  const std::vector<int>& near = neighbours_[d];
  // This domain's own list (its slots already). A sphere it owns needs nothing (its owned
  // cells are exact): marked, so that the neighbours' entries of it are skipped. The others
  // are candidates, unclaimed until a neighbour's entry claims them.
  {
    const std::vector<std::uint32_t>& slots = me.band_slots();
    const std::vector<std::uint8_t>& owned = me.band_owned();
    for (std::size_t k = 0; k < slots.size(); ++k) {
      const std::uint32_t slot = slots[k];
      if (owned[k]) {
        mark[slot] = static_cast<std::uint16_t>(d);
      } else if (mark[slot] == unseen) {
        mark[slot] = nobody;
        cand.push_back(slot);
      }
    }
  }
  for (const int e : near) {
    const Domain& lister = *domains_[e];
    // The directions in which this domain lies as seen from e (two along an axis of two tiles).
    std::uint16_t towards_me = 0;
    for (int k = 0; k < direction_count; ++k)
      if (k != self_direction && partition_.neighbour(e, k) == d) towards_me |= static_cast<std::uint16_t>(1u << k);
    // A neighbour's entry matters only for a sphere that began in this domain's known cells
    // (so this domain knows it, or dropped it and listed it itself) or that ends in them in
    // the neighbour's simulation. Skipping the rest is safe: a sphere whose true end lies in
    // them is either owned there by the domain that touched it (its entry, with the true
    // cell, passes) or was untouched by its owner, so it began there. The neighbour marked
    // both (band_reach: a start cell this domain knows is in the neighbour's band, so it was
    // marked when first touched). A tile's band lists hold all four sides; a neighbour needs
    // one side or one corner of them, which the lister sorted out per direction. An entry
    // meant for two directions that are both this domain (an axis of two tiles) is read twice;
    // the marks and the sort below keep it once.
    for (std::uint32_t r = towards_me; r != 0; r &= r - 1)
      for (const Domain::BandEntry& entry : lister.band_towards(std::countr_zero(r))) {
        const std::uint16_t claim = entry.owned ? static_cast<std::uint16_t>(e) : nobody;
        const std::uint32_t slot = me.find(entry.gid);
        if (slot == Domain::npos) {
          others.push_back({entry.gid, claim, entry.copy});
          continue;
        }
        const std::uint16_t m = mark[slot];
        if (m == d || m == settled) continue;
        if (m == unseen) cand.push_back(slot);  // (for the reset of its mark)
        if (entry.owned) {
          // At most one domain claims a sphere (owned cells are disjoint and exact).
          mark[slot] = settled;
          claimed.push_back({slot, claim, entry.copy});
        } else {
          mark[slot] = nobody;
        }
      }
  }
  // One claim per sphere at most; nobody sorts last.
  std::sort(others.begin(), others.end(), [](const OtherCandidate& a, const OtherCandidate& b) {
    return a.index != b.index ? a.index < b.index : a.claim < b.claim;
  });
  std::vector<Refresh>& out = staged_[d];
  out.clear();
  // i: global number; mine: this domain's slot of it, or npos; s (null: none), p, image counts:
  // the true copy. Most claimed copies are this domain's own halo simulation, already exact:
  // staged only if not.
  auto settle = [&](std::uint32_t i, std::uint32_t mine, const Sphere* s, const edmd::Plan& p, std::int32_t image_x,
                    std::int32_t image_y) {
    const bool known = mine != Domain::npos && me.known_slot(mine);
    if (s && (me.cell_role(s->cell) & cell_known)) {
      if (!known || !me.holds(mine, *s, p, image_x, image_y)) out.push_back({*s, p, image_x, image_y, i, true});
      return;
    }
    if (known) out.push_back({{}, {}, 0, 0, i, false});  // beyond the halo now
  };
  auto settle_claimed = [&](std::uint32_t i, std::uint32_t mine, int o, std::uint32_t c) {
    const Domain& src = *domains_[o];
    settle(i, mine, &src.owned_sphere(c), src.owned_plan(c), src.owned_image_x(c), src.owned_image_y(c));
  };
  // The slot of sphere i in domain x if x has it known in an owned cell, else npos.
  auto claimed_slot = [&](int x, std::uint32_t i) {
    const Domain& dom = *domains_[x];
    const std::uint32_t k = dom.find(i);
    return k != Domain::npos && dom.known_slot(k) && (dom.cell_role(dom.sphere(k).cell) & cell_owned) ? k
                                                                                                       : Domain::npos;
  };
  auto is_near = [&](int x) { return x == d || std::find(near.begin(), near.end(), x) != near.end(); };
  auto settle_unclaimed = [&](std::uint32_t i, std::uint32_t mine) {
    // Not claimed by a domain that touched it: its owner did not touch it, so the owner is
    // unchanged -- if that owner still has it in an owned column (else it went beyond).
    const int prev = owner_[i];
    const std::uint32_t k = is_near(prev) ? claimed_slot(prev, i) : Domain::npos;
    if (k == Domain::npos) return settle(i, mine, nullptr, {}, 0, 0);
    if (prev == d) return;
    const Domain& src = *domains_[prev];
    settle(i, mine, &src.sphere(k), src.portable_plan(k), src.image_x(k), src.image_y(k));
  };
  // The claimed ones in the order of the claimers' entries, so their copies are read as a
  // stream; this domain's records, at scattered slots, started a few candidates ahead.
  constexpr std::size_t ahead = 8;
  for (std::size_t q = 0; q < std::min(ahead, claimed.size()); ++q) me.prefetch_records(claimed[q].slot);
  for (std::size_t q = 0; q < claimed.size(); ++q) {
    if (q + ahead < claimed.size()) me.prefetch_records(claimed[q + ahead].slot);
    const ClaimedCandidate& c = claimed[q];
    settle_claimed(me.gid(c.slot), c.slot, c.claim, c.copy);
  }
  for (const std::uint32_t slot : cand)
    if (mark[slot] == nobody) settle_unclaimed(me.gid(slot), slot);
  for (const std::uint32_t slot : cand) mark[slot] = unseen;
  {
    const std::vector<std::uint32_t>& slots = me.band_slots();
    const std::vector<std::uint8_t>& owned = me.band_owned();
    for (std::size_t k = 0; k < slots.size(); ++k)
      if (owned[k]) mark[slots[k]] = unseen;
  }
  for (std::size_t a = 0; a < others.size();) {
    const OtherCandidate& c = others[a];  // the smallest claimer, or nobody
    while (a < others.size() && others[a].index == c.index) ++a;
    if (c.claim != nobody)
      settle_claimed(c.index, Domain::npos, c.claim, c.copy);
    else
      settle_unclaimed(c.index, Domain::npos);
  }
}

void ParallelEventDrivenEngine::apply_halo(int d) {
  Domain& me = *domains_[d];
  for (const Refresh& r : staged_[d]) {
    if (r.keep)
      me.adopt(r.index, r.sphere, r.plan, r.image_x, r.image_y);
    else
      me.forget(r.index);
  }
  // Ownership changes happen only in bands: record them (snapshots, the next refresh).
  const std::vector<std::uint32_t>& band = me.band_touched();
  const std::vector<std::uint8_t>& owned = me.band_owned();
  for (std::size_t k = 0; k < band.size(); ++k)
    if (owned[k]) owner_[band[k]] = static_cast<std::uint16_t>(d);
  me.compact();  // when forgotten spheres hold many slots
}

void ParallelEventDrivenEngine::plan_renumbering() {
  // Spheres sorted by tile, then by cell row, then column (counting sort on a cell rank), so
  // that each domain's spheres are contiguous and neighbours share cache lines and pages.
  events_since_renumber_ = 0;
  ++stats_.renumberings;
  const std::uint32_t n = static_cast<std::uint32_t>(owner_.size());
  const CellGrid& g = domains_[0]->grid();
  const std::size_t ncell = static_cast<std::size_t>(g.nx()) * g.ny();
  std::vector<std::uint32_t> rank(ncell);
  std::uint32_t r = 0;
  for (int d = 0; d < partition_.domains(); ++d) {
    const int a = partition_.tile_x(d), b = partition_.tile_y(d);
    for (int cy = partition_.y().first(b); cy < partition_.y().end(b); ++cy)
      for (int cx = partition_.x().first(a); cx < partition_.x().end(a); ++cx) rank[g.index(cx, cy)] = r++;
  }
  std::vector<std::uint32_t> start(ncell + 1, 0), key(n);
  // Each sphere's cell in its owner's copy (the owner knows it).
  for (int d = 0; d < partition_.domains(); ++d) {
    const Domain& dom = *domains_[d];
    for (std::uint32_t k = 0; k < dom.slots(); ++k)
      if (dom.known_slot(k) && owner_[dom.gid(k)] == d) key[dom.gid(k)] = rank[dom.sphere(k).cell];
  }
  for (std::uint32_t i = 0; i < n; ++i) ++start[key[i] + 1];
  for (std::size_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
  order_.resize(n);
  new_of_old_.resize(n);
  for (std::uint32_t i = 0; i < n; ++i) order_[start[key[i]]++] = i;
  for (std::uint32_t k = 0; k < n; ++k) new_of_old_[order_[k]] = k;
  auto permute = [&](auto& v) {
    auto copy = v;
    for (std::uint32_t k = 0; k < n; ++k) v[k] = copy[order_[k]];
  };
  permute(owner_);
  permute(id_);
}

void ParallelEventDrivenEngine::gather_cells(int d, const TilePartition& next) {
  // Cells newly known after the move are copied from their present owners (exact there),
  // staged and adopted after the barrier (prune_cells): adopting may move a domain's arrays.
  const Domain& me = *domains_[d];
  const AxisRoles& now_roles = me.roles();
  const AxisRoles next_roles = next.roles(d);
  const CellGrid& g = me.grid();
  std::vector<Refresh>& out = staged_[d];
  out.clear();
  for (int cy = 0; cy < g.ny(); ++cy)
    for (int cx = 0; cx < g.nx(); ++cx) {
      const bool known_next = next_roles.column[cx] & next_roles.row[cy] & role_known;
      const bool known_now = now_roles.column[cx] & now_roles.row[cy] & role_known;
      if (!known_next || known_now) continue;
      const Domain& src = *domains_[partition_.owner_of_cell(cx, cy)];
      src.grid().for_each(g.index(cx, cy), [&](std::uint32_t k) {
        out.push_back({src.sphere(k), src.portable_plan(k), src.image_x(k), src.image_y(k), src.gid(k), true});
      });
    }
}

void ParallelEventDrivenEngine::prune_cells(int d, const TilePartition& next) {
  Domain& me = *domains_[d];
  me.reserve_more(static_cast<std::uint32_t>(staged_[d].size()));
  for (const Refresh& r : staged_[d]) me.adopt(r.index, r.sphere, r.plan, r.image_x, r.image_y);
  std::vector<Refresh>().swap(staged_[d]);  // whole cells: far more than a refresh stages
  const AxisRoles now_roles = me.roles();
  const AxisRoles next_roles = next.roles(d);
  const CellGrid& g = me.grid();
  std::vector<std::uint32_t> gone;
  for (int cy = 0; cy < g.ny(); ++cy)
    for (int cx = 0; cx < g.nx(); ++cx) {
      const std::uint8_t now = now_roles.column[cx] & now_roles.row[cy];
      const std::uint8_t after = next_roles.column[cx] & next_roles.row[cy];
      const bool lose = (now & role_known) && !(after & role_known);
      const bool gain_owner = (after & role_owned) && !(now & role_owned);
      if (!lose && !gain_owner) continue;
      g.for_each(g.index(cx, cy), [&](std::uint32_t k) {
        const std::uint32_t j = me.gid(k);
        if (lose) gone.push_back(j);
        if (gain_owner) owner_[j] = static_cast<std::uint16_t>(d);
      });
    }
  for (const std::uint32_t i : gone) me.forget(i);
  me.set_roles(next_roles);
  me.compact(true);  // the slots of the cells gained and lost, and their slack
}

void ParallelEventDrivenEngine::snapshot(ParticleSnapshot& out) const {
  const std::size_t n = owner_.size();
  out.resize(n);
  out.time = origin_ + now_;
  const double g = scene_.driving.gravity;
  const bool slit = scene_.geometry == Geometry::slit;
  // Each sphere from its owner's copy (the owner knows it).
  for (int d = 0; d < static_cast<int>(domains_.size()); ++d) {
    const Domain& src = *domains_[d];
    for (std::uint32_t k = 0; k < src.slots(); ++k) {
      if (!src.known_slot(k)) continue;
      const std::uint32_t i = src.gid(k);
      if (owner_[i] != d) continue;
      Sphere s = src.sphere(k);
      // The serial engine's advance_sphere and wrapping, so snapshots agree bit for bit.
      const double dt = now_ - s.t;
      s.x += s.vx * dt;
      s.y += s.vy * dt;
      s.z += (s.vz - 0.5 * g * dt) * dt;
      s.vz -= g * dt;
      int ix = src.image_x(k), iy = src.image_y(k);
      if (!slit) {
        if (s.x < 0.0) { s.x += scene_.Lx; --ix; }
        else if (s.x >= scene_.Lx) { s.x -= scene_.Lx; ++ix; }
      }
      if (s.y < 0.0) { s.y += scene_.Ly; --iy; }
      else if (s.y >= scene_.Ly) { s.y -= scene_.Ly; ++iy; }
      const std::uint32_t o = id_[i];
      out.x[o] = s.x; out.y[o] = s.y; out.z[o] = s.z;
      out.vx[o] = s.vx; out.vy[o] = s.vy; out.vz[o] = s.vz;
      out.image_x[o] = ix;
      out.image_y[o] = iy;
    }
  }
}

Tally ParallelEventDrivenEngine::take_tally() {
  Tally t;
  for (auto& d : domains_) t += d->take_tally();
  totals_ += t;
  if (stress_)
    for (auto& d : domains_) d->take_collisional_stress(*stress_);
  return t;
}

void ParallelEventDrivenEngine::collect_collisional_stress(CollisionalStressBins* bins) {
  stress_ = bins;
  for (auto& d : domains_) d->collect_collisional_stress(bins);
}

void ParallelEventDrivenEngine::set_amplitude(double amplitude) {
  for_each_domain([&](int d) { domains_[d]->set_amplitude(amplitude, now_); });
}

double ParallelEventDrivenEngine::plate_phase() const {
  // Every domain carries the same drive on the same local clock.
  const kernels::PlateDrive& d = domains_.front()->drive();
  return d.omega * now_ + d.phase;
}

double ParallelEventDrivenEngine::max_overlap() const {
  // The serial engine's independent check, on the assembled snapshot.
  ParticleSnapshot p;
  snapshot(p);
  return edmd::max_hard_sphere_overlap(p, scene_, kernels::plate_offset(domains_[0]->drive(), now_));
}

std::vector<edmd::EventRecord> ParallelEventDrivenEngine::event_log() const {
  std::vector<edmd::EventRecord> all;
  for (const auto& d : domains_) all.insert(all.end(), d->event_log().begin(), d->event_log().end());
  std::sort(all.begin(), all.end(), [](const edmd::EventRecord& a, const edmd::EventRecord& b) {
    if (a.time != b.time) return a.time < b.time;
    if (a.i != b.i) return a.i < b.i;
    if (a.j != b.j) return a.j < b.j;
    return a.kind < b.kind;
  });
  return all;
}

const ParallelStats& ParallelEventDrivenEngine::stats() const {
  stats_cache_ = stats_;
  stats_cache_.work = {};
  for (const auto& d : domains_) {
    const DomainWork& w = d->work();
    stats_cache_.work.events += w.events;
    stats_cache_.work.halo_events += w.halo_events;
    stats_cache_.work.zone_events += w.zone_events;
    stats_cache_.work.journal += w.journal;
    stats_cache_.work.drops += w.drops;
    stats_cache_.work.adopted += w.adopted;
    stats_cache_.work.rerun_events += w.rerun_events;
    stats_cache_.work.compactions += w.compactions;
  }
  stats_cache_.barrier_sleeps = team_->sleeps();
  stats_cache_.thread_run_s.clear();
  stats_cache_.thread_wait_s.clear();
  // The team's clocks, then the solo mode's, which counts as if every thread had spent it
  // (so that the means over threads still add up to the wall time).
  const double nt = static_cast<double>(threads_);
  for (std::size_t k = 0; k < clocks_.size(); ++k) {
    const ThreadClock& c = clocks_[k];
    const bool team = k < static_cast<std::size_t>(threads_);
    const double w = team ? 1.0 : nt;
    if (team) {
      stats_cache_.thread_run_s.push_back(c.run);
      stats_cache_.thread_wait_s.push_back(c.wait);
    }
    stats_cache_.run_s += w * c.run;
    stats_cache_.run_cpu_s += c.run_cpu;
    stats_cache_.imbalance_wait_s += w * c.wait;
    stats_cache_.check_s += w * c.check;
    stats_cache_.rerun_s += w * c.rerun;
    stats_cache_.sync_s += w * c.sync;
    stats_cache_.rebalance_s += w * c.rebalance;
    stats_cache_.renumber_s += w * c.renumber;
  }
  const ParallelStats& s = stats_cache_;
  const double phases = s.run_s + s.imbalance_wait_s + s.check_s + s.rerun_s + s.sync_s +
                        s.rebalance_s + s.renumber_s;
  stats_cache_.wall_s = wall_s_;
  stats_cache_.other_s = std::max(0.0, wall_s_ - phases / nt);
  stats_cache_.solo_s = solo_s_;
  stats_cache_.solo_switches = solo_switches_;
  return stats_cache_;
}

double ParallelStats::efficiency() const {
  const double n = static_cast<double>(std::max<std::size_t>(1, thread_run_s.size()));
  // Over the team's threads, also while one thread ran every strip (shared cores).
  return wall_s > 0 ? run_cpu_s / (n * wall_s) : 1.0;
}

std::vector<std::pair<std::string, double>> ParallelEventDrivenEngine::extra_stats() const {
  const ParallelStats& s = stats();
  const double ev = std::max<double>(1.0, static_cast<double>(s.work.events));
  const double nt = static_cast<double>(threads_);
  std::uint64_t stale = 0;
  double slots = 0;
  for (const auto& d : domains_) {
    stale += d->stale_events();
    slots += d->slots();
  }
  return {{"stale_predictions", static_cast<double>(stale)},
          {"cells_x", static_cast<double>(partition_.nx())},
          {"cells_y", static_cast<double>(partition_.ny())},
          {"tiles_x", static_cast<double>(partition_.tiles_x())},
          {"tiles_y", static_cast<double>(partition_.tiles_y())},
          {"halo_columns", static_cast<double>(partition_.halo())},
          // Peak resident memory of the process over the spheres (everything the process
          // holds, the engine's domains included): the memory per sphere.
          {"memory_per_sphere_bytes", peak_rss_bytes() / std::max<double>(1.0, static_cast<double>(size()))},
          // Slots the domains hold (known spheres and the unknown partners their plans
          // name), summed over domains, per sphere: compact storage, about 1 + the halo.
          {"domain_slots_per_sphere", slots / std::max<double>(1.0, static_cast<double>(size()))},
          {"domain_compactions", static_cast<double>(s.work.compactions)},
          {"windows", static_cast<double>(s.windows)},
          {"failed_windows", static_cast<double>(s.failed_windows)},
          {"rebalances", static_cast<double>(s.rebalances)},
          {"renumberings", static_cast<double>(s.renumberings)},
          {"halo_event_fraction", s.work.halo_events / ev},
          {"zone_event_fraction", s.work.zone_events / ev},
          {"rerun_event_fraction", s.work.rerun_events / ev},
          {"imbalance_event_fraction", s.excess_events * domains() / ev},
          {"halo_refreshes", static_cast<double>(s.work.adopted)},
          {"last_imbalance", last_imbalance_},
          // Wall-clock seconds of the engine and of each phase (means over the threads, which
          // pass through every phase together): seconds_engine = seconds_run +
          // seconds_imbalance_wait + seconds_check + seconds_rerun + seconds_sync +
          // seconds_rebalance + seconds_renumber + seconds_other.
          {"seconds_engine", s.wall_s},
          {"seconds_run", s.run_s / nt},
          {"seconds_imbalance_wait", s.imbalance_wait_s / nt},
          {"seconds_check", s.check_s / nt},
          {"seconds_rerun", s.rerun_s / nt},
          {"seconds_sync", s.sync_s / nt},
          {"seconds_rebalance", s.rebalance_s / nt},
          {"seconds_renumber", s.renumber_s / nt},
          {"seconds_other", s.other_s},
          {"cpu_seconds_run", s.run_cpu_s},  // summed over threads
          {"barrier_sleeps", static_cast<double>(s.barrier_sleeps)},
          {"seconds_one_thread", s.solo_s},  // every strip on one thread (shared cores)
          {"one_thread_spells", static_cast<double>(s.solo_switches)},
          {"parallel_efficiency", s.efficiency()}};
}

std::unique_ptr<Engine> make_parallel_event_driven_engine(const Scene& scene, const ParticleSnapshot& initial,
                                                          double phase, int threads, int tiles_x, int tiles_y) {
  ParallelOptions o;
  o.threads = threads;
  o.tiles_x = tiles_x;
  o.tiles_y = tiles_y;
  const std::array<int, 2> grid = grid_that_fits(scene, threads, tiles_x, tiles_y, o.halo);
  if (threads <= 1 || grid[0] * grid[1] <= 1)
    return std::make_unique<edmd::EventDrivenEngine<edmd::CalendarQueue>>(scene, initial, phase);
  return std::make_unique<ParallelEventDrivenEngine>(scene, initial, phase, o);
}

}  // namespace shaker::pedmd
