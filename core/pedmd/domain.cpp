#include "core/pedmd/domain.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/edmd/permute.hpp"
#include "core/edmd/plan_rules.hpp"
#include "core/edmd/stress_deposit.hpp"

namespace shaker::pedmd {

using edmd::CellGrid;
using edmd::EventKind;
using edmd::Plan;
using edmd::Sphere;

namespace {
constexpr double inf = std::numeric_limits<double>::infinity();
/// As in the serial engine: this many consecutive events at one instant means a stall.
constexpr std::uint64_t stall_limit = 50'000'000;

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }
bool same_sphere(const Sphere& a, const Sphere& b) {
  return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z) && same_bits(a.vx, b.vx) &&
         same_bits(a.vy, b.vy) && same_bits(a.vz, b.vz) && same_bits(a.t, b.t) && a.count == b.count &&
         a.cell == b.cell;
}
bool same_plan(const Plan& a, const Plan& b) {
  return same_bits(a.t_plate, b.t_plate) && same_bits(a.t_wall, b.t_wall) && same_bits(a.t_cell, b.t_cell) &&
         same_bits(a.t_pair, b.t_pair) && same_bits(a.t_pair2, b.t_pair2) &&
         same_bits(a.last_collision, b.last_collision) && a.partner == b.partner &&
         a.partner_count == b.partner_count && a.partner2 == b.partner2 &&
         a.partner2_count == b.partner2_count && a.second_known == b.second_known && a.plate_side == b.plate_side &&
         a.wall_side == b.wall_side && a.cell_dir == b.cell_dir && a.next == b.next;
}
}  // namespace

Domain::Domain(const Scene& scene, double phase, double origin, int index, std::size_t /*n*/)
    : scene_(scene), index_(index) {
  // The serial engine's local clock: times relative to `origin`, phase reduced likewise.
  k_ = edmd::EventConstants::of(scene, phase, origin);
  // The grid spans the box (cell numbers are global), but only the rows of the known cells
  // are ever written, so only their pages become resident.
  grid_ = CellGrid(scene.Lx, scene.Ly, k_.sigma, !k_.slit, 0);
  grid_.release_rows();
  set_capacity(64);
  column_events_.assign(grid_.nx(), 0);
  row_events_.assign(grid_.ny(), 0);
}

namespace {
/// resize() to exactly n: libstdc++'s resize beyond the capacity allocates max(2 size, n),
/// which would turn the slots' growth by an eighth (reserve_slots) into a doubling of every
/// array.
template <class V, class... Fill>
void resize_exact(V& v, std::size_t n, const Fill&... fill) {
  if (n > v.capacity()) v.reserve(n);
  v.resize(n, fill...);
}
}  // namespace

void Domain::set_capacity(std::uint32_t cap) {
  capacity_ = cap;
  resize_exact(spheres_, cap);
  resize_exact(plans_, cap);
  resize_exact(image_x_, cap, 0);
  resize_exact(image_y_, cap, 0);
  resize_exact(known_, cap, std::uint8_t{0});
  resize_exact(epoch_, cap, std::uint8_t{0});
  resize_exact(band_stamp_, cap, std::uint8_t{0});
  resize_exact(gid_, cap, npos);
  grid_.reserve_spheres(cap);
  // The calendar has one node per slot: refiled with every known sphere.
  queue_.reset(cap);
  queue_.set_keys(gid_.data());
  for (std::uint32_t k = 0; k < n_slots_; ++k)
    if (known_[k]) schedule(k);
}

void Domain::reserve_slots(std::uint32_t n) {
  if (n <= capacity_) return;
  std::uint32_t cap = std::max<std::uint32_t>(64, capacity_);
  while (cap < n) cap = cap + cap / 8;
  set_capacity(cap);
}

std::uint32_t Domain::slot_or_ghost(std::uint32_t i) {
  const std::uint32_t found = find(i);
  if (found != npos) return found;
  reserve_slots(n_slots_ + 1);
  const std::uint32_t k = n_slots_++;
  ++appended_;
  gid_[k] = i;
  known_[k] = 0;
  epoch_[k] = 0;
  band_stamp_[k] = 0;
  spheres_[k] = {};
  plans_[k] = {};
  plans_[k].last_collision = -inf;
  image_x_[k] = image_y_[k] = 0;
  queue_.update(k, inf);
  map_.insert(i, k, gid_.data());
  return k;
}

void Domain::set_roles(const AxisRoles& roles) {
  roles_ = roles;
  column_zone_.resize(roles_.column.size());
  row_zone_.resize(roles_.row.size());
  for (std::size_t c = 0; c < roles_.column.size(); ++c) column_zone_[c] = column_zone_span(axis_zone_sides(roles_.column[c]));
  for (std::size_t r = 0; r < roles_.row.size(); ++r) row_zone_[r] = row_zone_span(axis_zone_sides(roles_.row[r]));
  column_reach_.resize(roles_.column.size());
  row_reach_.resize(roles_.row.size());
  for (std::size_t c = 0; c < roles_.column.size(); ++c)
    column_reach_[c] = column_zone_span(axis_reach_sides(roles_.column[c]));
  for (std::size_t r = 0; r < roles_.row.size(); ++r) row_reach_[r] = row_zone_span(axis_reach_sides(roles_.row[r]));
}

void Domain::load(const ParticleSnapshot& initial, double now, const AxisRoles& roles) {
  set_roles(roles);
  const std::size_t n = initial.size();
  const int nx = grid_.nx(), ny = grid_.ny();
  // The known spheres, and those in the cells around the known ones (the partners their
  // plans may name), in global order: the serial engine's construction, in its order (cells
  // list their members in insertion order, so the same order gives the same cells).
  auto near_known = [&](std::uint32_t cell) {
    const int cx = grid_.cx(cell), cy = grid_.cy(cell);
    for (int oy = -1; oy <= 1; ++oy)
      for (int ox = -1; ox <= 1; ++ox) {
        const int x = (cx + ox + nx) % nx, y = (cy + oy + ny) % ny;
        if (cell_role(grid_.index(x, y)) & cell_known) return true;
      }
    return false;
  };
  std::vector<std::uint32_t> cells(n);
  std::uint32_t count = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    cells[i] = grid_.locate(initial.x[i], initial.y[i]);
    if (near_known(cells[i])) ++count;
  }
  reserve_slots(count);
  prefetch_partner_ = count >= 10000;  // the serial engine's rule, on this domain's share
  map_.clear(count);
  for (std::uint32_t i = 0; i < n; ++i) {
    if (!near_known(cells[i])) continue;
    const std::uint32_t k = slot_or_ghost(i);
    Sphere& s = spheres_[k];
    s = {initial.x[i], initial.y[i], initial.z[i], initial.vx[i], initial.vy[i], initial.vz[i], now, 0, 0};
    s.cell = cells[i];
    grid_.insert(s.cell, k);
    image_x_[k] = initial.image_x[i];
    image_y_[k] = initial.image_y[i];
    known_[k] = (cell_role(s.cell) & cell_known) ? 1 : 0;
  }
  for (std::uint32_t k = 0; k < n_slots_; ++k)
    if (known_[k]) predict_all(k, now);
  for (std::uint32_t k = 0; k < n_slots_; ++k)
    if (!known_[k]) grid_.remove(spheres_[k].cell, k);
  compact(true);  // the ring of unknown neighbours no plan names goes
}

// ---- the dynamics, shared with the serial engine (core/edmd/collision_rules.hpp) ---------

void Domain::advance_sphere(Sphere& s, double t) const { edmd::advance_flight(s, t, k_.g); }

void Domain::schedule(std::uint32_t i) {
  queue_.update(i, edmd::next_event(plans_[i], spheres_[i], k_.g, k_.gap, k_.drive));
}

void Domain::collide_pair(std::uint32_t i, std::uint32_t j, double t) {
  advance_sphere(spheres_[i], t);
  advance_sphere(spheres_[j], t);
  const double vx0 = spheres_[i].vx, vy0 = spheres_[i].vy;  // for the stress deposit
  if (!edmd::collide_pair_at_contact(spheres_[i], spheres_[j], plans_[i], plans_[j], t, k_.rules,
                                     *sink_)) {
    predictor().predict_pairs(i, t);
    schedule(i);
    return;
  }
  // Owned events only, as the tally (a rollback restores both).
  if (stress_on_ && sink_ == &tally_) [[unlikely]]
    edmd::deposit_pair_stress(spheres_[i], spheres_[j], vx0, vy0, k_.rules, stress_);
  predictor().predict_after_pair_collision(i, j, t);
  schedule(i);
  schedule(j);
}

void Domain::collide_plate(std::uint32_t i, double t) {
  advance_sphere(spheres_[i], t);
  edmd::collide_plate_at_contact(spheres_[i], plans_[i], t, k_.drive, k_.rules, *sink_);
  predictor().predict_vertical(i, t);  // vz alone changed: the wall and cell exits stay valid
  schedule(i);
}

bool Domain::collide_wall(std::uint32_t i, double t) {
  if (edmd::is_body_code(plans_[i].wall_side)) [[unlikely]] {  // an immersed body's surface
    if (plans_[i].wall_side == edmd::body_horizon) {  // the serial engine's rule: no event
      predictor().predict_surfaces_from(i, t);
      schedule(i);
      return false;
    }
    advance_sphere(spheres_[i], t);
    edmd::collide_body_at_contact(spheres_[i], plans_[i], t, *k_.bodies, k_.rules, *sink_);
    predict_all(i, t);
    return true;
  }
  advance_sphere(spheres_[i], t);
  if (stress_on_ && sink_ == &tally_) [[unlikely]]  // owned events only, as the tally
    edmd::collide_wall_depositing(spheres_[i], plans_[i], t, k_.rules, *sink_, stress_);
  else
    edmd::collide_wall_at_contact(spheres_[i], plans_[i], t, k_.rules, *sink_);
  predict_all(i, t);
  return true;
}

bool Domain::cross_cell(std::uint32_t i, double t) {
  Sphere& s = spheres_[i];
  const std::uint8_t dir = plans_[i].cell_dir;
  const edmd::CellStep step = edmd::step_into_next_cell(s, grid_, scene_.Lx, scene_.Ly, dir);
  if (step.image_x_step != 0 || step.image_y_step != 0) {
    image_undo_.push_back({i, image_x_[i], image_y_[i]});
    image_x_[i] += step.image_x_step;
    image_y_[i] += step.image_y_step;
  }
  grid_.remove(s.cell, i);
  s.cell = step.cell;
  const std::uint32_t role = cell_role(s.cell);
  if (!(role & cell_known)) {
    // Out of the halo: beyond here the domain knows nothing, so it stops simulating the sphere.
    known_[i] = 0;
    dropped_.push_back(i);
    queue_.update(i, inf);
    ++work_.drops;
    return false;
  }
  grid_.insert(s.cell, i);
  if (role & cell_band) note_band(i);
  ++sink_->cell;
  predictor().predict_after_cell_crossing(i, t, dir);
  schedule(i);
  return true;
}

// ---- window machinery ----------------------------------------------------------------------

void Domain::drop_in_window(std::uint32_t i) {
  touch(i);
  grid_.remove(spheres_[i].cell, i);
  known_[i] = 0;
  dropped_.push_back(i);
  queue_.update(i, inf);
  ++work_.drops;
}

void Domain::log_zone(std::uint32_t roles, double t, std::uint32_t i, std::uint32_t j, EventKind kind) {
  ZoneEvent e{t, gid_[i], gid_[j], kind, spheres_[i], {}};
  if (j != i) e.after_j = spheres_[j];
  // An event at a tile's corner touches up to three zones (two sides and the diagonal).
  for (std::uint32_t z = (roles & zone_mask) >> zone_shift; z != 0; z &= z - 1)
    zone_[std::countr_zero(z)].push_back(e);
  ++work_.zone_events;
}

void Domain::prefetch_next_block(std::uint32_t k) const {
  const std::uint32_t partner = plans_[k].partner;
  if (partner < n_slots_) {
    __builtin_prefetch(&spheres_[partner]);
    __builtin_prefetch(&plans_[partner]);
  }
  // The cell rows of its 3 x 3 block, which its pair scan gathers first (a block row is 48
  // bytes: its first and last cell cover it). Rows outside the known cells are never read.
  const auto nrows = static_cast<std::int64_t>(grid_.nx()) * grid_.ny();
  const auto c = static_cast<std::int64_t>(spheres_[k].cell);
  const edmd::CellGrid::Row* rows = grid_.rows();
  for (int dy = -1; dy <= 1; ++dy) {
    const std::int64_t mid = c + dy * grid_.nx();
    __builtin_prefetch(rows + std::clamp<std::int64_t>(mid - 1, 0, nrows - 1));
    __builtin_prefetch(rows + std::clamp<std::int64_t>(mid + 1, 0, nrows - 1));
  }
}

void Domain::process_next() {
  const std::uint32_t i = queue_.top();
  const double t = queue_.top_time();
  // The serial engine's prefetches (edmd_engine.cpp, docs/benchmarks.md): the probable next
  // event's records now, its partner's and its block's cell rows once they have arrived.
  const std::int32_t hint = queue_.likely_next();
  if (hint >= 0) {
    __builtin_prefetch(&plans_[static_cast<std::uint32_t>(hint)]);
    __builtin_prefetch(&plans_[static_cast<std::uint32_t>(hint)].next);  // a plan may straddle two lines
    __builtin_prefetch(&spheres_[static_cast<std::uint32_t>(hint)]);
  }
  Plan& p = plans_[i];
  const EventKind kind = p.next;
  const std::uint32_t cell_before = spheres_[i].cell;
  std::uint32_t roles = cell_role(cell_before);
  const bool owned = (roles & cell_owned) != 0;
  sink_ = owned ? &tally_ : &halo_tally_;
  ++window_events_;
  ++work_.events;
  if (!owned) ++work_.halo_events;
  if (rerun_) ++work_.rerun_events;
  std::uint32_t j = i;
  switch (kind) {
    case EventKind::pair:
      j = p.partner;
      if (!known_[j]) {
        // The partner is beyond the halo: this sphere's future is not computable here.
        drop_in_window(i);
        return;
      }
      if (spheres_[j].count != p.partner_count) {
        // The serial engine's rule (resolve_stale_pair, plan_rules.hpp).
        ++stale_;
        touch(i);
        if (p.second_known && p.t_pair2 < inf && !known_[p.partner2]) {
          drop_in_window(i);
          return;
        }
        if (!resolve_stale_pair(p, spheres_.data())) predictor().predict_pairs(i, t);
        schedule(i);
        return;
      }
      roles |= cell_role(spheres_[j].cell);
      touch(i);
      touch(j);
      collide_pair(i, j, t);
      break;
    case EventKind::plate:
      touch(i);
      collide_plate(i, t);
      break;
    case EventKind::wall:
      touch(i);
      if (!collide_wall(i, t)) return;  // a cylinder horizon: no event
      break;
    case EventKind::cell:
      touch(i);
      if (!cross_cell(i, t)) return;
      roles |= cell_role(spheres_[i].cell);
      break;
    case EventKind::none: return;
  }
  if (prefetch_partner_ && hint >= 0) prefetch_next_block(static_cast<std::uint32_t>(hint));
  if (roles & zone_mask) log_zone(roles, t, i, j, kind);
  if (owned) {
    if (log_events_) event_log_.push_back({origin_ + t, (*ids_)[gid_[i]], (*ids_)[gid_[j]], kind});
    if ((++sample_ & 7u) == 0) {
      ++column_events_[grid_.cx(cell_before)];
      ++row_events_[grid_.cy(cell_before)];
    }
  }
}

void Domain::next_epoch() {
  if (++epoch_now_ == 0) {  // the 8-bit stamps wrapped: clear them once every 255 windows
    std::fill(epoch_.begin(), epoch_.end(), 0);
    std::fill(band_stamp_.begin(), band_stamp_.end(), 0);
    epoch_now_ = 1;
  }
}

void Domain::clear_window_logs() {
  work_.journal += undo_.size();
  next_epoch();
  undo_.clear();
  dropped_.clear();
  image_undo_.clear();
  band_.clear();
  band_gid_.clear();
  band_reach_.clear();
  for (auto& z : zone_) z.clear();
  window_events_ = 0;
}

void Domain::begin_window() {
  clear_window_logs();
  tally_saved_ = tally_;
  if (stress_on_) stress_saved_ = stress_;
  stale_saved_ = stale_;
  event_log_saved_ = event_log_.size();
  rerun_ = false;
}

void Domain::finish_window() {
  band_owned_.resize(band_.size());
  band_gid_.resize(band_.size());
  // A copy only of an owned sphere that a neighbour's list points to.
  auto copied = [&](std::size_t k) { return band_owned_[k] && band_reach_[k] != 0; };
  std::size_t copies = 0;
  for (std::size_t k = 0; k < band_.size(); ++k) {
    const std::uint32_t i = band_[k];
    band_gid_[k] = gid_[i];
    band_owned_[k] = known_[i] && (cell_role(spheres_[i].cell) & cell_owned) ? 1 : 0;
    if (known_[i]) band_reach_[k] |= reach(spheres_[i].cell);
    copies += copied(k);
  }
  for (auto& list : band_towards_) list.clear();
  // Room for exactly this window's copies (push_back alone would double them: memory).
  clear_copies();
  copy_spheres_.reserve(copies);
  copy_plans_.reserve(copies);
  copy_images_.reserve(copies);
  for (std::size_t k = 0; k < band_.size(); ++k) {
    const std::uint32_t i = band_[k];
    const auto copy = static_cast<std::uint32_t>(copy_spheres_.size());
    if (copied(k)) {
      copy_spheres_.push_back(spheres_[i]);
      copy_plans_.push_back(portable_plan(i));
      copy_images_.push_back({image_x_[i], image_y_[i]});
    }
    const BandEntry e{band_gid_[k], band_owned_[k] ? copy : 0, band_owned_[k]};
    for (std::uint32_t r = band_reach_[k]; r != 0; r &= r - 1) band_towards_[std::countr_zero(r)].push_back(e);
  }
}

void Domain::run_until(double t_end, double origin) {
  origin_ = origin;
  double last = -inf;
  std::uint64_t same = 0;
  for (;;) {
    const double t = queue_.top_time();
    if (!(t < t_end)) break;
    if (t == last) {
      if (++same > stall_limit)
        throw std::runtime_error("parallel event-driven engine stalled: " + std::to_string(same) +
                                 " events at t = " + std::to_string(origin + t) + "; raise collapse.tc");
    } else {
      same = 0;
      last = t;
    }
    process_next();
  }
}

void Domain::restore() {
  _mm_sfence();  // the journal was written with streaming stores
  // Every sphere modified in the window is journalled (once, with its state at the start);
  // spheres dropped in it were known at the start; image counts changed only at wraps.
  for (const UndoEntry& e : undo_) {
    const std::uint32_t i = e.index();
    if (known_[i]) grid_.remove(spheres_[i].cell, i);
  }
  for (const std::uint32_t i : dropped_) known_[i] = 1;
  for (const UndoEntry& e : undo_) {
    const std::uint32_t i = e.index();
    e.read(spheres_[i], plans_[i]);
    if (known_[i]) {
      grid_.insert(spheres_[i].cell, i);
      schedule(i);
    } else {
      queue_.update(i, inf);
    }
  }
  // The restored times lie before the calendar's current bucket (they are the window start's).
  queue_.refile();
  for (auto it = image_undo_.rbegin(); it != image_undo_.rend(); ++it) {
    image_x_[it->index] = it->image_x;
    image_y_[it->index] = it->image_y;
  }
  clear_window_logs();
  tally_ = tally_saved_;
  if (stress_on_) stress_ = stress_saved_;
  stale_ = stale_saved_;
  event_log_.resize(event_log_saved_);
}

void Domain::set_amplitude(double amplitude, double now) {
  const double phase = k_.drive.omega * now + k_.drive.phase;
  const double delta = (amplitude - k_.drive.amplitude) * std::sin(phase);
  k_.drive.amplitude = amplitude;
  const std::size_t n = n_slots_;
  for (std::uint32_t i = 0; i < n; ++i)
    if (known_[i]) spheres_[i].z += delta;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (!known_[i]) continue;
    const Sphere& s = spheres_[i];
    const kernels::PlateContact pc = kernels::predict_plate_contact(s.t, s.z, s.vz, k_.g, now, k_.gap, k_.drive);
    plans_[i].t_plate = pc.time;
    plans_[i].plate_side = static_cast<std::uint8_t>(pc.side);
    schedule(i);
  }
}

void Domain::rebase(double delta) {
  k_.drive.phase = std::remainder(k_.drive.phase + k_.drive.omega * delta, 2.0 * M_PI);
  const std::size_t n = n_slots_;
  queue_.reset(capacity_);  // every key moves back by delta (as in the serial engine)
  for (std::uint32_t i = 0; i < n; ++i) {
    if (!known_[i]) continue;
    spheres_[i].t -= delta;
    Plan& p = plans_[i];
    p.t_plate -= delta;
    p.t_wall -= delta;
    p.t_cell -= delta;
    p.t_pair -= delta;
    p.t_pair2 -= delta;
    p.last_collision -= delta;
    schedule(i);
  }
}

bool Domain::adopt(std::uint32_t gi, const Sphere& s, const Plan& portable, std::int32_t image_x,
                   std::int32_t image_y) {
  // The partners by slot: an unknown partner that the plan may still need keeps a slot.
  Plan p = portable;
  const std::uint32_t partner = p.t_pair < inf ? slot_or_ghost(p.partner) : find(p.partner);
  const std::uint32_t partner2 = p.t_pair2 < inf ? slot_or_ghost(p.partner2) : find(p.partner2);
  const std::uint32_t i = slot_or_ghost(gi);
  p.partner = partner != npos ? partner : i;
  p.partner2 = partner2 != npos ? partner2 : i;
  if (known_[i]) {
    if (same_sphere(spheres_[i], s) && same_plan(plans_[i], p) && image_x_[i] == image_x &&
        image_y_[i] == image_y)
      return false;
    if (spheres_[i].cell != s.cell) {
      grid_.remove(spheres_[i].cell, i);
      grid_.insert(s.cell, i);
    }
  } else {
    grid_.insert(s.cell, i);
  }
  spheres_[i] = s;
  plans_[i] = p;
  image_x_[i] = image_x;
  image_y_[i] = image_y;
  known_[i] = 1;
  schedule(i);
  ++work_.adopted;
  return true;
}

bool Domain::holds(std::uint32_t k, const Sphere& s, const Plan& portable, std::int32_t image_x,
                   std::int32_t image_y) const {
  // The record first: a copy that differs almost always differs there; the plan last (its
  // partners by global number: two more reads).
  return known_[k] && same_sphere(spheres_[k], s) && image_x_[k] == image_x && image_y_[k] == image_y &&
         same_plan(portable_plan(k), portable);
}

void Domain::forget(std::uint32_t gi) {
  const std::uint32_t i = find(gi);
  if (i == npos || !known_[i]) return;
  grid_.remove(spheres_[i].cell, i);
  known_[i] = 0;
  queue_.update(i, inf);
}

void Domain::compact(bool force) {
  std::uint32_t known = 0;
  for (std::uint32_t k = 0; k < n_slots_; ++k) known += known_[k];
  // Compacted when a fifth of the slots is dead, or an eighth was appended since the last time
  // (appended slots sit out of spatial order). An eighth, not a 32nd: compacting refiles the
  // calendar and was 12 % of the halo refresh of 4 x 4 tiles (docs/parallel.md).
  if (!force && n_slots_ <= known + known / 4 + 64 && appended_ <= known / 8 + 64) return;
  appended_ = 0;
  ++work_.compactions;
  // Kept: the known spheres and the partners of their pending pair predictions.
  std::vector<std::uint8_t> keep(n_slots_, 0);
  for (std::uint32_t k = 0; k < n_slots_; ++k) {
    if (!known_[k]) continue;
    keep[k] = 1;
    if (plans_[k].t_pair < inf) keep[plans_[k].partner] = 1;
    if (plans_[k].t_pair2 < inf) keep[plans_[k].partner2] = 1;
  }
  std::vector<std::uint32_t> order;
  order.reserve(n_slots_);
  for (std::uint32_t k = 0; k < n_slots_; ++k)
    if (keep[k]) order.push_back(k);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return gid_[a] < gid_[b]; });
  std::vector<std::uint32_t> new_of_old(n_slots_, npos);
  for (std::uint32_t k = 0; k < order.size(); ++k) new_of_old[order[k]] = k;
  for (std::uint32_t k = 0; k < n_slots_; ++k)
    if (known_[k]) grid_.remove(spheres_[k].cell, k);
  const std::uint32_t m = static_cast<std::uint32_t>(order.size());
  // In place (no second set of arrays, which would fragment the heap): the kept slots in
  // global order, then the dropped ones, then the free tail, as one permutation.
  std::vector<std::uint32_t> full = order;
  full.reserve(capacity_);
  for (std::uint32_t k = 0; k < n_slots_; ++k)
    if (!keep[k]) full.push_back(k);
  for (std::uint32_t k = n_slots_; k < capacity_; ++k) full.push_back(k);
  std::vector<std::uint8_t> done;
  edmd::permute_in_place(spheres_, full, done);
  edmd::permute_in_place(plans_, full, done);
  edmd::permute_in_place(image_x_, full, done);
  edmd::permute_in_place(image_y_, full, done);
  edmd::permute_in_place(known_, full, done);
  edmd::permute_in_place(gid_, full, done);
  for (std::uint32_t k = 0; k < m; ++k) {
    Plan& p = plans_[k];
    // A partner without a pending prediction is never read; it names the sphere itself.
    p.partner = p.partner < n_slots_ && new_of_old[p.partner] != npos ? new_of_old[p.partner] : k;
    p.partner2 = p.partner2 < n_slots_ && new_of_old[p.partner2] != npos ? new_of_old[p.partner2] : k;
  }
  for (std::uint32_t k = m; k < capacity_; ++k) {
    known_[k] = 0;
    gid_[k] = npos;
  }
  n_slots_ = m;
  std::fill(epoch_.begin(), epoch_.end(), 0);
  std::fill(band_stamp_.begin(), band_stamp_.end(), 0);
  // Shrink the arrays (a reallocation) once an eighth of them or more would stay unused: the
  // slots grow by an eighth, so capacity beyond that is slack from an earlier peak.
  std::uint32_t cap = capacity_;
  if (capacity_ > m + m / 8 + 64) {
    cap = m + m / 16 + 64;
    auto shrink = [cap](auto& v) {
      v.resize(cap);
      v.shrink_to_fit();
    };
    shrink(spheres_);
    shrink(plans_);
    shrink(image_x_);
    shrink(image_y_);
    shrink(known_);
    shrink(gid_);
    shrink(epoch_);
    shrink(band_stamp_);
  }
  map_.clear(m);
  for (std::uint32_t k = 0; k < m; ++k) map_.insert(gid_[k], k, gid_.data());
  // As the serial engine's renumbering: cell lists in slot (= global) order, calendar rebuilt.
  for (std::uint32_t k = 0; k < m; ++k)
    if (known_[k]) grid_.insert(spheres_[k].cell, k);
  epoch_now_ = 1;
  undo_.clear();
  dropped_.clear();
  image_undo_.clear();
  band_.clear();
  band_gid_.clear();
  band_owned_.clear();
  band_reach_.clear();
  for (auto& list : band_towards_) list.clear();
  clear_copies();
  set_capacity(cap);  // resizes to cap and refiles the calendar
}

void Domain::renumber(const std::vector<std::uint32_t>& new_of_old) {
  for (std::uint32_t k = 0; k < n_slots_; ++k) gid_[k] = new_of_old[gid_[k]];
  compact(true);
}

Tally Domain::take_tally() {
  Tally t = tally_;
  tally_ = {};
  tally_saved_ = {};
  return t;
}

void Domain::collect_collisional_stress(const CollisionalStressBins* like) {
  if (!like) {
    stress_on_ = nullptr;
    return;
  }
  stress_ = stress_saved_ = *like;
  stress_.clear();
  stress_saved_.clear();
  stress_on_ = &stress_;
}

void Domain::take_collisional_stress(CollisionalStressBins& out) {
  if (!stress_on_) return;
  out += stress_;
  stress_.clear();
  stress_saved_.clear();
}

std::vector<std::uint64_t> Domain::take_column_profile() {
  std::vector<std::uint64_t> out(column_events_.size(), 0);
  out.swap(column_events_);
  return out;
}

std::vector<std::uint64_t> Domain::take_row_profile() {
  std::vector<std::uint64_t> out(row_events_.size(), 0);
  out.swap(row_events_);
  return out;
}

}  // namespace shaker::pedmd
