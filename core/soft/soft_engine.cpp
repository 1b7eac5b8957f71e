#include "core/soft/soft_engine.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace shaker::soft {

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

/// Wraps a coordinate into [0, L), counting the wraps in `image`.
inline double wrap(double x, double L, std::int32_t& image) {
  if (x >= 0.0 && x < L) return x;
  const double s = std::floor(x / L);
  x -= s * L;
  if (x >= L) x -= L;  // roundoff of a value just below 0
  if (x < 0.0) x = 0.0;
  image += static_cast<std::int32_t>(s);
  return x;
}

}  // namespace

SoftSphereEngine::SoftSphereEngine(const Scene& scene, const ParticleSnapshot& initial,
                                   double phase, int threads, SoftOptions options)
    : scene_(scene), opt_(options) {
  setup_ = resolve_soft_setup(scene, opt_.min_steps_per_contact);
  base_ = base_force_params(scene, setup_);
  threads_ = std::max(1, threads);
  if (initial.size() >= (std::size_t{1} << 31))
    throw SceneError("soft-sphere engine: at most 2^31 spheres");
  n_ = static_cast<std::uint32_t>(initial.size());
  slit_ = scene.geometry == Geometry::slit;
  hertz_ = setup_.spring == SoftSpring::hertz;
  amplitude_ = scene.driving.amplitude;
  omega_ = scene.driving.omega;
  phase_ = phase;
  t0_ = initial.time;
  if (opt_.block == 0) opt_.block = 512;
  list_.configure(scene.Lx, scene.Ly, scene.diameter + setup_.skin, scene.periodic_x());

  for (auto* v : {&x_, &y_, &z_, &vx_, &vy_, &vz_, &px_, &py_, &pz_, &ax_, &ay_, &az_, &x0_,
                  &y0_, &z0_})
    v->assign(n_, 0.0);
  for (auto& v : alt_) v.assign(n_, 0.0);
  boundary_.assign(n_, 0);
  boundary_alt_.assign(n_, 0);
  image_x_.assign(n_, 0);
  image_y_.assign(n_, 0);
  image_x_alt_.assign(n_, 0);
  image_y_alt_.assign(n_, 0);
  id_.resize(n_);
  id_alt_.resize(n_);
  cell_.resize(n_);
  std::iota(id_.begin(), id_.end(), 0u);
  for (std::uint32_t i = 0; i < n_; ++i) {
    const double vals[6] = {initial.x[i], initial.y[i], initial.z[i],
                            initial.vx[i], initial.vy[i], initial.vz[i]};
    for (double v : vals)
      if (!std::isfinite(v))
        throw SoftStabilityError(Instability::not_finite,
                                 "sphere " + std::to_string(i) +
                                     " of the initial state has a position or velocity that is "
                                     "not a finite number; fix the initial state");
    x_[i] = initial.x[i];
    y_[i] = initial.y[i];
    z_[i] = initial.z[i];
    vx_[i] = px_[i] = initial.vx[i];
    vy_[i] = py_[i] = initial.vy[i];
    vz_[i] = pz_[i] = initial.vz[i];
    if (initial.image_x.size() == n_) image_x_[i] = initial.image_x[i];
    if (initial.image_y.size() == n_) image_y_[i] = initial.image_y[i];
  }
  const std::uint32_t nb = std::max<std::uint32_t>(1, (n_ + opt_.block - 1) / opt_.block);
  block_sums_.assign(nb, ForceSums{});
  for (auto& v : scratch_) v.assign(n_, 0.0);
  block_energy_.assign(3 * static_cast<std::size_t>(nb), 0.0);
  drift_flag_.assign(nb, 0);
  build_flag_.assign(nb, 0);

  rebuild_in_team();
  if (failed_) {
    failed_ = false;
    throw SoftStabilityError(failure_, failure_message_);
  }
  force_pass_serial(ForceMode::init);
  after_force(0);
  tally_ = {};
  plate_work_total_ = plate_work_window_ = 0.0;
  if (failed_) {
    failed_ = false;
    throw SoftStabilityError(failure_, "in the initial state: " + failure_message_);
  }
  reset_energy_reference();
}

State SoftSphereEngine::view() {
  return {x_.data(),  y_.data(),  z_.data(),  vx_.data(), vy_.data(), vz_.data(),
          px_.data(), py_.data(), pz_.data(), ax_.data(), ay_.data(), az_.data(),
          x0_.data(), y0_.data(), z0_.data(), boundary_.data(), n_};
}

double SoftSphereEngine::plate_offset(double t) const {
  return amplitude_ * std::sin(omega_ * t + phase_);
}
double SoftSphereEngine::plate_velocity(double t) const {
  return amplitude_ * omega_ * std::cos(omega_ * t + phase_);
}

ForceParams SoftSphereEngine::force_params_at(std::uint64_t step) const {
  ForceParams p = base_;
  const double t = t0_ + static_cast<double>(step) * setup_.dt;
  const double off = plate_offset(t);
  p.z_lo += off;
  p.z_hi += off;
  p.plate_u = plate_velocity(t);
  return p;
}

void SoftSphereEngine::fail(Instability which, const std::string& message) {
  if (failed_) return;
  failed_ = true;
  failure_ = which;
  failure_message_ = message;
}

// ---------------------------------------------------------------------------------------------
// Neighbour-list build. Called by every thread of a team (worksharing constructs inside) or
// outside any parallel region (they then run serially).

void SoftSphereEngine::rebuild_in_team() {
  const auto start = std::chrono::steady_clock::now();  // read by the thread that adds it up
  const std::uint32_t nb = blocks();
  const double Lx = scene_.Lx, Ly = scene_.Ly;
  const bool px = scene_.periodic_x();
  // 1. wrap into the box, finite check, cell of every sphere
#pragma omp for schedule(static)
  for (std::uint32_t b = 0; b < nb; ++b) {
    const CellGrid g = list_.grid();
    std::uint32_t bad = 0;
    for (std::uint32_t i = block_begin(b); i < block_end(b); ++i) {
      const bool finite = std::isfinite(x_[i]) && std::isfinite(y_[i]) && std::isfinite(z_[i]);
      if (!finite) {
        bad = 1;
        cell_[i] = 0;
        continue;
      }
      if (px) x_[i] = wrap(x_[i], Lx, image_x_[i]);
      y_[i] = wrap(y_[i], Ly, image_y_[i]);
      cell_[i] = cell_of(x_[i], y_[i], g);
    }
    build_flag_[b] = bad;
  }
#pragma omp single
  {
    if (std::any_of(build_flag_.begin(), build_flag_.end(), [](std::uint32_t f) { return f; }))
      fail(Instability::not_finite,
           "a sphere position is not a finite number at t = " + fmt(time()) +
               ": the integration blew up. Lower soft.dt (now " + fmt(setup_.dt) +
               ") or raise soft.steps_per_contact, or stiffen the spheres if overlaps are large");
    else {
      list_.sort_by_cell(cell_.data(), n_);
      list_.begin_build(n_);
    }
  }
  if (failed_) return;
  // 2. reorder every array by cell
  const std::uint32_t* perm = list_.permutation();
  std::vector<double>* arrays[12] = {&x_,  &y_,  &z_,  &vx_, &vy_, &vz_,
                                     &px_, &py_, &pz_, &ax_, &ay_, &az_};
#pragma omp for schedule(static)
  for (std::uint32_t b = 0; b < nb; ++b) {
    const std::uint32_t lo = block_begin(b), hi = block_end(b);
    for (int a = 0; a < 12; ++a) {
      const double* src = arrays[a]->data();
      double* dst = alt_[a].data();
      for (std::uint32_t i = lo; i < hi; ++i) dst[i] = src[perm[i]];
    }
    for (std::uint32_t i = lo; i < hi; ++i) {
      boundary_alt_[i] = boundary_[perm[i]];
      image_x_alt_[i] = image_x_[perm[i]];
      image_y_alt_[i] = image_y_[perm[i]];
      id_alt_[i] = id_[perm[i]];
    }
  }
#pragma omp single
  {
    for (int a = 0; a < 12; ++a) std::swap(*arrays[a], alt_[a]);
    std::swap(boundary_, boundary_alt_);
    std::swap(image_x_, image_x_alt_);
    std::swap(image_y_, image_y_alt_);
    std::swap(id_, id_alt_);
  }
  // 3. reference positions and row lengths
#pragma omp for schedule(static)
  for (std::uint32_t b = 0; b < nb; ++b) {
    const State s = view();
    for (std::uint32_t i = block_begin(b); i < block_end(b); ++i) {
      x0_[i] = x_[i];
      y0_[i] = y_[i];
      z0_[i] = z_[i];
      list_.count_row(i, base_, s);
    }
  }
#pragma omp single
  {
    list_.finish_counts(n_);
    ++rebuilds_;
  }
  // 4. rows and carried-over contact flags
#pragma omp for schedule(static)
  for (std::uint32_t b = 0; b < nb; ++b) {
    const State s = view();
    for (std::uint32_t i = block_begin(b); i < block_end(b); ++i) list_.fill_row(i, base_, s);
  }
#pragma omp master
  rebuild_seconds_ +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// ---------------------------------------------------------------------------------------------
// Force and energy passes.

ForceSums SoftSphereEngine::dispatch_force(std::uint32_t b, const ForceParams& p,
                                           ForceMode mode) {
  const State s = view();
  const Neighbours nb = list_.view();
  const std::uint32_t lo = block_begin(b), hi = block_end(b);
  const PairScratch w{scratch_[0].data(), scratch_[1].data(), scratch_[2].data(), scratch_[3].data()};
  const int key = (hertz_ ? 1 : 0) + (slit_ ? 2 : 0);
  switch (mode) {
    case ForceMode::step:
      switch (key) {
        case 0: return force_range<false, false, ForceMode::step>(lo, hi, p, s, nb, w);
        case 1: return force_range<true, false, ForceMode::step>(lo, hi, p, s, nb, w);
        case 2: return force_range<false, true, ForceMode::step>(lo, hi, p, s, nb, w);
        default: return force_range<true, true, ForceMode::step>(lo, hi, p, s, nb, w);
      }
    case ForceMode::init:
      switch (key) {
        case 0: return force_range<false, false, ForceMode::init>(lo, hi, p, s, nb, w);
        case 1: return force_range<true, false, ForceMode::init>(lo, hi, p, s, nb, w);
        case 2: return force_range<false, true, ForceMode::init>(lo, hi, p, s, nb, w);
        default: return force_range<true, true, ForceMode::init>(lo, hi, p, s, nb, w);
      }
    case ForceMode::evaluate:
      switch (key) {
        case 0: return force_range<false, false, ForceMode::evaluate>(lo, hi, p, s, nb, w);
        case 1: return force_range<true, false, ForceMode::evaluate>(lo, hi, p, s, nb, w);
        case 2: return force_range<false, true, ForceMode::evaluate>(lo, hi, p, s, nb, w);
        default: return force_range<true, true, ForceMode::evaluate>(lo, hi, p, s, nb, w);
      }
  }
  return {};
}

void SoftSphereEngine::force_pass_serial(ForceMode mode) {
  const ForceParams p = force_params_at(step_);
  for (std::uint32_t b = 0; b < blocks(); ++b) block_sums_[b] = dispatch_force(b, p, mode);
}

void SoftSphereEngine::dispatch_energy(std::uint32_t b, const ForceParams& p) {
  const State s = view();
  const Neighbours nb = list_.view();
  double total = 0.0, kinetic = 0.0, gravity = 0.0;
  for (std::uint32_t i = block_begin(b); i < block_end(b); ++i) {
    switch ((hertz_ ? 1 : 0) + (slit_ ? 2 : 0)) {
      case 0: total += particle_energy<false, false>(i, p, s, nb); break;
      case 1: total += particle_energy<true, false>(i, p, s, nb); break;
      case 2: total += particle_energy<false, true>(i, p, s, nb); break;
      default: total += particle_energy<true, true>(i, p, s, nb); break;
    }
    kinetic += 0.5 * p.mass * (vx_[i] * vx_[i] + vy_[i] * vy_[i] + vz_[i] * vz_[i]);
    gravity += p.mass * p.gravity * z_[i];
  }
  block_energy_[3 * b] = total;
  block_energy_[3 * b + 1] = kinetic;
  block_energy_[3 * b + 2] = total - kinetic - gravity;  // elastic
}

double SoftSphereEngine::energy() {
  const ForceParams p = force_params_at(step_);
  double e = 0.0;
  for (std::uint32_t b = 0; b < blocks(); ++b) {
    dispatch_energy(b, p);
    e += block_energy_[3 * b];
  }
  return e;
}

void SoftSphereEngine::after_force(std::uint64_t new_step) {
  ForceSums t;
  for (const ForceSums& b : block_sums_) {
    t.virial += b.virial;
    t.wall_force += b.wall_force;
    t.plate_power += b.plate_power;
    t.max_pair = std::max(t.max_pair, b.max_pair);
    t.max_boundary = std::max(t.max_boundary, b.max_boundary);
    t.pair_begun += b.pair_begun;
    t.plate_begun += b.plate_begun;
    t.wall_begun += b.wall_begun;
  }
  const double dt = setup_.dt;
  step_ = new_step;
  // Time integrals as sums over steps of dt x (value at the step): the impulse velocity Verlet
  // applies per step. The full list holds every pair twice.
  tally_.virial += dt * 0.5 * t.virial;
  tally_.wall_impulse += dt * t.wall_force;
  tally_.pair += t.pair_begun / 2;
  tally_.plate += t.plate_begun;
  tally_.wall += t.wall_begun;
  const double work = 0.5 * dt * (plate_power_prev_ + t.plate_power);
  plate_work_window_ += work;
  plate_work_total_ += work;
  plate_power_prev_ = t.plate_power;
  now_max_pair_ = t.max_pair;
  now_max_boundary_ = t.max_boundary;
  seen_max_pair_ = std::max(seen_max_pair_, t.max_pair);
  seen_max_boundary_ = std::max(seen_max_boundary_, t.max_boundary);
  const double worst = std::max(t.max_pair, t.max_boundary);
  if (!(worst <= opt_.overlap_bound)) {
    const bool pair = t.max_pair >= t.max_boundary;
    fail(Instability::overlap,
         std::string(pair ? "a pair overlap" : "a plate/wall penetration") + " of " +
             fmt(worst) + " sigma exceeds the bound " + fmt(opt_.overlap_bound) +
             " sigma at t = " + fmt(time()) + ": the spheres are too soft for the impacts in "
             "this run (stiffness " + fmt(setup_.stiffness) + ", designed for overlap " +
             fmt(setup_.max_overlap_plate) + " at impact speed " + fmt(setup_.impact_speed) +
             "). Raise soft.stiffness, or lower soft.max_overlap, or raise soft.impact_speed");
  }
}

void SoftSphereEngine::reset_energy_reference() {
  const ForceParams p = force_params_at(step_);
  double e = 0.0, k = 0.0;
  for (std::uint32_t b = 0; b < blocks(); ++b) {
    dispatch_energy(b, p);
    e += block_energy_[3 * b];
    k += block_energy_[3 * b + 1] + block_energy_[3 * b + 2];
  }
  energy_ref_ = e;
  kinetic_ref_ = k;
  plate_work_window_ = 0.0;
  energy_ref_valid_ = std::isfinite(e);
}

void SoftSphereEngine::energy_check() {
  double e = 0.0, k = 0.0;
  for (std::uint32_t b = 0; b < blocks(); ++b) {
    e += block_energy_[3 * b];
    k += block_energy_[3 * b + 1] + block_energy_[3 * b + 2];
  }
  if (!std::isfinite(e)) {
    fail(Instability::not_finite,
         "the total energy is not a finite number at t = " + fmt(time()) +
             ": the integration blew up. Lower soft.dt (now " + fmt(setup_.dt) +
             ") or raise soft.steps_per_contact");
    return;
  }
  if (energy_ref_valid_) {
    const double excess = e - energy_ref_ - plate_work_window_;
    const double scale = kinetic_ref_ + std::abs(plate_work_window_) +
                         0.01 * n_ * scene_.mass * scene_.driving.gravity * scene_.diameter;
    if (excess > opt_.energy_tolerance * scale)
      fail(Instability::energy,
           "the total energy grew by " + fmt(excess) + " more than the plates' work " +
               fmt(plate_work_window_) + " in the " + std::to_string(opt_.energy_check_interval) +
               " steps before t = " + fmt(time()) + " (tolerance " +
               fmt(opt_.energy_tolerance * scale) +
               "): the integration is unstable. Lower soft.dt (now " + fmt(setup_.dt) +
               ", contact time " + fmt(setup_.contact_time) +
               ") or raise soft.steps_per_contact");
  }
  energy_ref_ = e;
  kinetic_ref_ = k;
  plate_work_window_ = 0.0;
  energy_ref_valid_ = true;
}

// ---------------------------------------------------------------------------------------------
// Stepping.

void SoftSphereEngine::run_steps(std::uint64_t steps) {
  if (steps == 0) return;
  const auto start = std::chrono::steady_clock::now();
  const std::uint32_t nb = blocks();
  const double dt = setup_.dt, half_dt = 0.5 * setup_.dt;
  const double limit2 = 0.25 * setup_.skin * setup_.skin;
  const std::uint64_t interval =
      opt_.energy_check_interval > 0 ? static_cast<std::uint64_t>(opt_.energy_check_interval) : 0;
  failed_ = false;
  // No more threads than blocks: a thread without a block would only wait at the barriers.
  const int team = static_cast<int>(std::min<std::uint32_t>(static_cast<std::uint32_t>(threads_), nb));
  const std::uint64_t first = step_;
  const double bound = opt_.overlap_bound;
  // Two barriers per step (after the drift, after the forces). The bookkeeping after the
  // forces is the master's alone (no barrier): nothing it reads is written again before the
  // next step's drift barrier, and the overlap guard, which every thread must obey alike, is
  // decided by every thread from the same block sums.
#pragma omp parallel num_threads(team) if (team > 1)
  {
    for (std::uint64_t s = 0; s < steps; ++s) {
#pragma omp for schedule(static)
      for (std::uint32_t b = 0; b < nb; ++b)
        drift_flag_[b] = drift_range(block_begin(b), block_end(b), view(), dt, half_dt, limit2);
      bool rebuild = false;
      for (std::uint32_t b = 0; b < nb; ++b) rebuild |= drift_flag_[b] != 0;
      if (rebuild) {
        rebuild_in_team();
        if (failed_) break;
      }
      const std::uint64_t next = first + s + 1;
      const ForceParams fp = force_params_at(next);
#pragma omp for schedule(static)
      for (std::uint32_t b = 0; b < nb; ++b) block_sums_[b] = dispatch_force(b, fp, ForceMode::step);
      bool too_deep = false;
      for (std::uint32_t b = 0; b < nb; ++b)
        too_deep |= !(block_sums_[b].max_pair <= bound && block_sums_[b].max_boundary <= bound);
#pragma omp master
      after_force(next);
      if (too_deep) break;  // after_force (master) records which and where
      if (interval != 0 && next % interval == 0) {
#pragma omp for schedule(static)
        for (std::uint32_t b = 0; b < nb; ++b) dispatch_energy(b, fp);
#pragma omp single
        energy_check();
        if (failed_) break;
      }
    }
  }
  step_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (failed_) {
    failed_ = false;
    throw SoftStabilityError(failure_, failure_message_);
  }
}

void SoftSphereEngine::advance_to(double t) {
  const double target = std::llround((t - t0_) / setup_.dt);
  if (target > static_cast<double>(step_))
    run_steps(static_cast<std::uint64_t>(target) - step_);
}

// ---------------------------------------------------------------------------------------------
// Engine interface.

void SoftSphereEngine::snapshot(ParticleSnapshot& out) const {
  out.resize(n_);
  out.time = time();
  const bool px = scene_.periodic_x();
  for (std::uint32_t i = 0; i < n_; ++i) {
    const std::uint32_t k = id_[i];
    std::int32_t ix = image_x_[i], iy = image_y_[i];
    out.x[k] = px ? wrap(x_[i], scene_.Lx, ix) : x_[i];
    out.y[k] = wrap(y_[i], scene_.Ly, iy);
    out.z[k] = z_[i];
    out.vx[k] = vx_[i];
    out.vy[k] = vy_[i];
    out.vz[k] = vz_[i];
    out.image_x[k] = ix;
    out.image_y[k] = iy;
  }
}

Tally SoftSphereEngine::take_tally() {
  Tally t = tally_;
  totals_ += tally_;
  tally_ = {};
  return t;
}

void SoftSphereEngine::set_amplitude(double amplitude) {
  // The quench rule (same as the event-driven engine): the plates jump by
  // delta = (A_F - A_I) sin(omega t + phi) and carry every sphere with them, velocities
  // unchanged, so no overlap or penetration changes.
  const double t = time();
  const double delta = (amplitude - amplitude_) * std::sin(omega_ * t + phase_);
  amplitude_ = amplitude;
  for (std::uint32_t i = 0; i < n_; ++i) {
    z_[i] += delta;
    z0_[i] += delta;
  }
  // The plate velocity changed: forces (dashpot) again, at the same positions.
  force_pass_serial(ForceMode::evaluate);
  double power = 0.0;
  for (const ForceSums& b : block_sums_) power += b.plate_power;
  plate_power_prev_ = power;
  reset_energy_reference();
}

void SoftSphereEngine::current_forces(std::vector<double>& ax, std::vector<double>& ay,
                                      std::vector<double>& az) const {
  std::vector<double> bx(n_), by(n_), bz(n_);
  auto* self = const_cast<SoftSphereEngine*>(this);  // evaluate mode writes only bx, by, bz
  State s = self->view();
  s.px = s.vx;
  s.py = s.vy;
  s.pz = s.vz;
  s.ax = bx.data();
  s.ay = by.data();
  s.az = bz.data();
  const ForceParams p = force_params_at(step_);
  const Neighbours nb = self->list_.view();
  for (std::uint32_t i = 0; i < n_; ++i) {
    ForceSums acc;
    switch ((hertz_ ? 1 : 0) + (slit_ ? 2 : 0)) {
      case 0: particle_force<false, false, ForceMode::evaluate>(i, p, s, nb, acc); break;
      case 1: particle_force<true, false, ForceMode::evaluate>(i, p, s, nb, acc); break;
      case 2: particle_force<false, true, ForceMode::evaluate>(i, p, s, nb, acc); break;
      default: particle_force<true, true, ForceMode::evaluate>(i, p, s, nb, acc); break;
    }
  }
  ax.assign(n_, 0.0);
  ay.assign(n_, 0.0);
  az.assign(n_, 0.0);
  for (std::uint32_t i = 0; i < n_; ++i) {
    ax[id_[i]] = bx[i];
    ay[id_[i]] = by[i];
    az[id_[i]] = bz[i];
  }
}

std::vector<std::pair<std::string, double>> SoftSphereEngine::extra_stats() const {
  const double particle_steps = static_cast<double>(step_) * n_;
  return {
      {"steps", static_cast<double>(step_)},
      {"particle_steps", particle_steps},
      {"step_seconds", step_seconds_},
      {"particle_steps_per_second", step_seconds_ > 0 ? particle_steps / step_seconds_ : 0.0},
      {"stiffness", setup_.stiffness},
      {"dt", setup_.dt},
      {"contact_time", setup_.contact_time},
      {"contact_time_pair", setup_.contact_time_pair},
      {"contact_time_plate", setup_.contact_time_plate},
      {"damping_pair", setup_.pair.damp},
      {"damping_plate", setup_.plate.damp},
      {"damping_wall", setup_.wall.damp},
      {"impact_speed", setup_.impact_speed},
      {"max_overlap", max_overlap_seen()},
      {"max_overlap_seen", max_overlap_seen()},
      {"max_pair_overlap_seen", seen_max_pair_},
      {"max_plate_overlap_seen", seen_max_boundary_},
      {"neighbour_rebuilds", static_cast<double>(rebuilds_)},
      {"rebuild_seconds", rebuild_seconds_},
      {"neighbours_per_sphere", n_ ? static_cast<double>(list_.entries()) / n_ : 0.0},
      {"plate_work", plate_work_total_},
  };
}

}  // namespace shaker::soft

namespace shaker {
std::unique_ptr<Engine> make_soft_engine(const Scene& scene, const ParticleSnapshot& initial,
                                         double phase, int threads) {
  return std::make_unique<soft::SoftSphereEngine>(scene, initial, phase, threads);
}
}  // namespace shaker
