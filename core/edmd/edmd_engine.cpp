#include "core/edmd/edmd_engine.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/edmd/collision_rules.hpp"
#include "core/edmd/overlap_validator.hpp"
#include "core/edmd/permute.hpp"
#include "core/edmd/plan_rules.hpp"
#include "core/edmd/stress_deposit.hpp"

namespace shaker::edmd {

namespace {
constexpr double inf = std::numeric_limits<double>::infinity();
/// A run that executes this many consecutive events at one instant is stuck (no physical
/// cascade is that long; the TC model prevents collapse). Fail loudly instead of hanging.
constexpr std::uint64_t stall_limit = 50'000'000;
}  // namespace

template <class Queue>
EventDrivenEngine<Queue>::EventDrivenEngine(const Scene& scene, const ParticleSnapshot& initial,
                                            double phase, EdmdOptions options)
    : scene_(scene), options_(options) {
  // Local clock: absolute time = origin_ + local; the plate phase absorbs omega * origin_.
  origin_ = initial.time;
  k_ = EventConstants::of(scene, phase, origin_);
  now_ = 0.0;

  const std::size_t n = initial.size();
  if (n >= std::numeric_limits<std::uint32_t>::max())
    throw std::invalid_argument("event-driven engine: too many spheres");
  grid_ = CellGrid(scene.Lx, scene.Ly, k_.sigma, !k_.slit, n);
  const int nd = std::max(1, std::min(options.domains, grid_.nx()));
  column_owner_.resize(grid_.nx());
  for (int c = 0; c < grid_.nx(); ++c)
    column_owner_[c] = static_cast<std::uint16_t>(static_cast<long>(c) * nd / grid_.nx());
  queues_.resize(nd);
  for (auto& q : queues_) q.reset(n);

  spheres_.resize(n);
  plans_.resize(n);
  owner_.resize(n);
  image_x_ = initial.image_x;
  image_y_ = initial.image_y;
  id_.resize(n);
  for (std::uint32_t i = 0; i < n; ++i) id_[i] = i;
  // Renumbering pays off once the sphere records outgrow the caches (~10^4 spheres).
  renumber_every_ = options.renumber_every ? options.renumber_every
                  : n >= 10000 ? 50 * static_cast<std::uint64_t>(n) : ~std::uint64_t{0};
  // So does prefetching the next event's partner (at L = 100 the records are in L2 and the
  // prefetches are only extra work).
  prefetch_partner_ = n >= 10000;
  for (std::uint32_t i = 0; i < n; ++i) {
    Sphere& s = spheres_[i];
    s = {initial.x[i], initial.y[i], initial.z[i], initial.vx[i], initial.vy[i], initial.vz[i],
         now_, 0, 0};
    s.cell = grid_.locate(s.x, s.y);
    grid_.insert(s.cell, i);
    owner_[i] = static_cast<std::uint16_t>(domain_of_cell(s.cell));
    plans_[i] = {};
    plans_[i].last_collision = -inf;
  }
  for (std::uint32_t i = 0; i < n; ++i) predict_all(i, now_);
}

template <class Queue>
void EventDrivenEngine<Queue>::advance_sphere(Sphere& s, double t) const {
  advance_flight(s, t, k_.g);
}

template <class Queue>
void EventDrivenEngine<Queue>::schedule(std::uint32_t i) {
  queues_[owner_[i]].update(i, next_event(plans_[i], spheres_[i], k_.g, k_.gap, k_.drive));
}

template <class Queue>
void EventDrivenEngine<Queue>::collide_pair(std::uint32_t i, std::uint32_t j, double t) {
  advance_sphere(spheres_[i], t);
  advance_sphere(spheres_[j], t);
  const double vx0 = spheres_[i].vx, vy0 = spheres_[i].vy;  // for the stress deposit
  if (!collide_pair_at_contact(spheres_[i], spheres_[j], plans_[i], plans_[j], t, k_.rules, tally_)) {
    predictor().predict_pairs(i, t);  // grazing, already receding: no impulse, re-predict
    schedule(i);
    return;
  }
  if (stress_) [[unlikely]]
    deposit_pair_stress(spheres_[i], spheres_[j], vx0, vy0, k_.rules, *stress_);
  predictor().predict_after_pair_collision(i, j, t);
  schedule(i);
  schedule(j);
}

template <class Queue>
void EventDrivenEngine<Queue>::collide_plate(std::uint32_t i, double t) {
  advance_sphere(spheres_[i], t);
  collide_plate_at_contact(spheres_[i], plans_[i], t, k_.drive, k_.rules, tally_);
  predictor().predict_vertical(i, t);  // vz alone changed: the wall and cell exits stay valid
  schedule(i);
}

template <class Queue>
bool EventDrivenEngine<Queue>::collide_wall(std::uint32_t i, double t) {
  if (is_body_code(plans_[i].wall_side)) [[unlikely]] {  // an immersed body's surface
    if (plans_[i].wall_side == body_horizon) {
      // No contact: the sphere reached its cylinder horizon. Its surfaces from here (not an
      // event: nothing changes but this prediction, like a stale pair's).
      predictor().predict_surfaces_from(i, t);
      schedule(i);
      return false;
    }
    advance_sphere(spheres_[i], t);
    collide_body_at_contact(spheres_[i], plans_[i], t, *k_.bodies, k_.rules, tally_);
    predict_all(i, t);
    return true;
  }
  advance_sphere(spheres_[i], t);
  const double vx0 = spheres_[i].vx;  // for the stress deposit
  collide_wall_at_contact(spheres_[i], plans_[i], t, k_.rules, tally_);
  predict_all(i, t);
  if (stress_) [[unlikely]] deposit_wall_stress(spheres_[i], vx0, k_.rules, *stress_);
  return true;
}

template <class Queue>
void EventDrivenEngine<Queue>::cross_cell(std::uint32_t i, double t) {
  Sphere& s = spheres_[i];
  const std::uint8_t dir = plans_[i].cell_dir;
  const CellStep step = step_into_next_cell(s, grid_, scene_.Lx, scene_.Ly, dir);
  image_x_[i] += step.image_x_step;
  image_y_[i] += step.image_y_step;
  grid_.remove(s.cell, i);
  s.cell = step.cell;
  grid_.insert(s.cell, i);
  const auto d = static_cast<std::uint16_t>(domain_of_cell(s.cell));
  if (d != owner_[i]) {  // migrate to the neighbouring strip's calendar
    queues_[owner_[i]].update(i, inf);
    owner_[i] = d;
  }
  ++tally_.cell;
  predictor().predict_after_cell_crossing(i, t, dir);
  schedule(i);
}

template <class Queue>
void EventDrivenEngine<Queue>::process_next() {
  std::size_t d = 0;
  for (std::size_t k = 1; k < queues_.size(); ++k)
    if (event_before(queues_[k].top_time(), queues_[k].top(), queues_[d].top_time(),
                     queues_[d].top()))
      d = k;
  const std::uint32_t i = queues_[d].top();
  const double t = queues_[d].top_time();
  std::int32_t hint = -1;
  if constexpr (requires { queues_[d].likely_next(); }) {
    // Start loading the records of the probable next event while this one is processed: at
    // large N they are cache misses on the critical path of the next event.
    if (const std::int32_t k = queues_[d].likely_next(); k >= 0) {
      __builtin_prefetch(&plans_[k]);
      __builtin_prefetch(&plans_[k].next);  // a plan may straddle two cache lines
      __builtin_prefetch(&spheres_[k]);
      hint = k;
    }
  }
  Plan& p = plans_[i];
  const EventKind kind = p.next;
  std::uint32_t j = i;
  switch (kind) {
    case EventKind::pair:
      j = p.partner;
      if (spheres_[j].count != p.partner_count) {
        // The partner collided since this prediction: the runner-up of the last full scan,
        // or no pair at all, if that is known (plan_rules.hpp); else re-predict all pairs.
        ++stale_;
        if (!resolve_stale_pair(p, spheres_.data())) predictor().predict_pairs(i, t);
        schedule(i);
        return;
      }
      collide_pair(i, j, t);
      break;
    case EventKind::plate: collide_plate(i, t); break;
    case EventKind::wall:
      if (!collide_wall(i, t)) return;  // a cylinder horizon: no event
      break;
    case EventKind::cell: cross_cell(i, t); break;
    case EventKind::none: return;
  }
  if (prefetch_partner_ && hint >= 0) {
    // The probable next event's plan has arrived by now: start loading its partner's records,
    // which the next event reads first (whether its prediction is stale).
    const std::uint32_t partner = plans_[static_cast<std::uint32_t>(hint)].partner;
    if (partner < spheres_.size()) {
      __builtin_prefetch(&spheres_[partner]);
      __builtin_prefetch(&plans_[partner]);
    }
    // So has its record: start loading the cell rows of its 3 x 3 block, which its pair
    // scan gathers first (each block row is 48 bytes: its first and last cell cover it).
    const auto nrows = static_cast<std::int64_t>(grid_.nx()) * grid_.ny();
    const auto c = static_cast<std::int64_t>(spheres_[static_cast<std::uint32_t>(hint)].cell);
    const CellGrid::Row* rows = grid_.rows();
    for (int dy = -1; dy <= 1; ++dy) {
      const std::int64_t mid = c + dy * grid_.nx();
      __builtin_prefetch(rows + std::clamp<std::int64_t>(mid - 1, 0, nrows - 1));
      __builtin_prefetch(rows + std::clamp<std::int64_t>(mid + 1, 0, nrows - 1));
    }
  }
  if (options_.event_log) options_.event_log->push_back({origin_ + t, id_[i], id_[j], kind});
  if (++events_since_renumber_ >= renumber_every_) renumber();
}

template <class Queue>
void EventDrivenEngine<Queue>::renumber() {
  // Sort the internal sphere numbering by cell (counting sort), so that spheres that meet
  // sit next to each other in memory: the records of a neighbourhood share cache lines and
  // pages. Partners in the plans are remapped; the event order is unchanged except for exact
  // time ties, which the new numbering breaks (deterministically).
  events_since_renumber_ = 0;
  const std::uint32_t n = static_cast<std::uint32_t>(spheres_.size());
  const std::size_t ncell = static_cast<std::size_t>(grid_.nx()) * grid_.ny();
  // Scratch kept between renumberings (allocating it afresh each time fragments the heap).
  std::vector<std::uint32_t>& start = renumber_.start;
  std::vector<std::uint32_t>& order = renumber_.order;
  std::vector<std::uint32_t>& new_of_old = renumber_.new_of_old;
  start.assign(ncell + 1, 0);
  order.resize(n);
  new_of_old.resize(n);
  for (const Sphere& sp : spheres_) ++start[sp.cell + 1];
  for (std::size_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
  for (std::uint32_t i = 0; i < n; ++i) order[start[spheres_[i].cell]++] = i;
  for (std::uint32_t k = 0; k < n; ++k) new_of_old[order[k]] = k;
  permute_in_place(spheres_, order, renumber_.done);
  permute_in_place(plans_, order, renumber_.done);
  permute_in_place(image_x_, order, renumber_.done);
  permute_in_place(image_y_, order, renumber_.done);
  permute_in_place(owner_, order, renumber_.done);
  permute_in_place(id_, order, renumber_.done);
  for (Plan& p : plans_) {
    p.partner = new_of_old[p.partner];
    p.partner2 = new_of_old[p.partner2];
  }
  grid_.clear();
  for (std::uint32_t k = 0; k < n; ++k) grid_.insert(spheres_[k].cell, k);  // cells in index order
  for (auto& q : queues_) q.reset(n);
  for (std::uint32_t k = 0; k < n; ++k) schedule(k);
}

template <class Queue>
void EventDrivenEngine<Queue>::rebase() {
  const double delta = now_;
  origin_ += delta;
  now_ = 0.0;
  k_.drive.phase = std::remainder(k_.drive.phase + k_.drive.omega * delta, 2.0 * M_PI);
  for (auto& s : spheres_) s.t -= delta;
  // Every key moves back by delta: the calendars are refilled (a calendar queue files times
  // by absolute bucket and accepts no time before its current bucket).
  for (auto& q : queues_) q.reset(spheres_.size());
  for (std::uint32_t i = 0; i < plans_.size(); ++i) {
    Plan& p = plans_[i];
    p.t_plate -= delta;  // infinities stay infinite
    p.t_wall -= delta;
    p.t_cell -= delta;
    p.t_pair -= delta;
    p.t_pair2 -= delta;
    p.last_collision -= delta;
    schedule(i);
  }
}

template <class Queue>
void EventDrivenEngine<Queue>::advance_to(double t_abs) {
  // rebase() runs only where a slice starts: a stop further ahead than rebase_interval is
  // reached in slices, so local times stay below 2 rebase_interval whatever the caller's stops
  // (a run with no sampling stops only at its end).
  while (t_abs - time() > rebase_interval) advance_within(time() + rebase_interval);
  advance_within(t_abs);
}

template <class Queue>
void EventDrivenEngine<Queue>::advance_within(double t_abs) {
  if (now_ > rebase_interval) rebase();
  const double t_stop = t_abs - origin_;
  if (t_stop < now_) throw std::invalid_argument("advance_to: time runs forward only");
  double last = -inf;
  std::uint64_t same = 0;
  for (;;) {
    const double t_next = next_entry_time();
    if (!(t_next < t_stop)) break;
    if (t_next == last) {
      if (++same > stall_limit)
        throw std::runtime_error("event-driven engine stalled: " + std::to_string(same) +
                                 " events at t = " + std::to_string(origin_ + t_next) +
                                 "; raise collapse.tc");
    } else {
      same = 0;
      last = t_next;
    }
    now_ = t_next;
    process_next();
  }
  now_ = t_stop;
}

template <class Queue>
double EventDrivenEngine<Queue>::next_entry_time() {
  double t = inf;
  for (auto& q : queues_) t = std::min(t, q.top_time());
  return t;
}

template <class Queue>
void EventDrivenEngine<Queue>::step() {
  if (now_ > rebase_interval) rebase();
  const double t_next = next_entry_time();
  if (!(t_next < inf)) return;
  now_ = t_next;
  process_next();
}

template <class Queue>
void EventDrivenEngine<Queue>::snapshot(ParticleSnapshot& out) const {
  const std::size_t n = spheres_.size();
  out.resize(n);
  out.time = origin_ + now_;
  for (std::size_t i = 0; i < n; ++i) {
    Sphere s = spheres_[i];
    advance_sphere(s, now_);
    int ix = image_x_[i], iy = image_y_[i];
    if (!k_.slit) {
      if (s.x < 0.0) { s.x += scene_.Lx; --ix; }
      else if (s.x >= scene_.Lx) { s.x -= scene_.Lx; ++ix; }
    }
    if (s.y < 0.0) { s.y += scene_.Ly; --iy; }
    else if (s.y >= scene_.Ly) { s.y -= scene_.Ly; ++iy; }
    const std::uint32_t k = id_[i];  // the caller's numbering, stable across renumber()
    out.x[k] = s.x; out.y[k] = s.y; out.z[k] = s.z;
    out.vx[k] = s.vx; out.vy[k] = s.vy; out.vz[k] = s.vz;
    out.image_x[k] = ix;
    out.image_y[k] = iy;
  }
}

template <class Queue>
Tally EventDrivenEngine<Queue>::take_tally() {
  Tally t = tally_;
  totals_ += tally_;
  tally_ = {};
  return t;
}

template <class Queue>
void EventDrivenEngine<Queue>::set_amplitude(double amplitude) {
  // The quench rule: the plates jump by delta = (A_F - A_I) sin(omega t + phi) and carry the
  // whole layer with them, velocities unchanged. Every sphere keeps its position relative to
  // both plates and to every other sphere, so the jump can put no sphere inside a plate and
  // create no overlap (see docs/physics.md, "Quench").
  const double phase = k_.drive.omega * now_ + k_.drive.phase;
  const double delta = (amplitude - k_.drive.amplitude) * std::sin(phase);
  k_.drive.amplitude = amplitude;
  for (auto& s : spheres_) s.z += delta;
  for (std::uint32_t i = 0; i < spheres_.size(); ++i) {
    const Sphere& s = spheres_[i];
    const kernels::PlateContact pc =
        kernels::predict_plate_contact(s.t, s.z, s.vz, k_.g, now_, k_.gap, k_.drive);
    plans_[i].t_plate = pc.time;
    plans_[i].plate_side = static_cast<std::uint8_t>(pc.side);
    schedule(i);
  }
}

template <class Queue>
double EventDrivenEngine<Queue>::max_overlap() const {
  ParticleSnapshot p;
  snapshot(p);
  return max_hard_sphere_overlap(p, scene_, kernels::plate_offset(k_.drive, now_));
}

template <class Queue>
std::vector<std::pair<std::string, double>> EventDrivenEngine<Queue>::extra_stats() const {
  return {{"stale_predictions", static_cast<double>(stale_)},
          {"cells_x", static_cast<double>(grid_.nx())},
          {"cells_y", static_cast<double>(grid_.ny())}};
}

template class EventDrivenEngine<CalendarQueue>;
template class EventDrivenEngine<MinHeapQueue>;
template class EventDrivenEngine<ReferenceQueue>;

}  // namespace shaker::edmd
