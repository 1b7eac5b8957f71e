#pragma once
/// \file
/// The time-stepped soft-sphere engine (docs/model.md "The two engines"): the scene's hard
/// spheres replaced by a normal contact law (kernels/soft_contact.hpp) against each other, the
/// plates (moving as A sin(omega t + phi), quench included) and the slit's side walls, and
/// integrated by velocity Verlet with a fixed step (core/soft/soft_kernels.hpp).
///
/// Data: struct of arrays, spheres re-sorted by cell at every neighbour-list build so that a
/// sphere's neighbours are near it in memory. Neighbours: a full Verlet list with skin
/// (core/soft/neighbour_list.hpp), rebuilt only when some sphere has moved more than skin/2
/// since the last build. Threads: OpenMP over fixed blocks of spheres; every sphere sums its
/// own forces in a fixed order and block sums are added in block order, so results are
/// bit-identical for any thread count.
///
/// Guards (SoftStabilityError, naming the guard and what to change): time step > contact time
/// / 5 (at construction); a pair overlap or plate/wall penetration beyond options.overlap_bound
/// (every step); energy growth beyond the plates' work (every energy_check_interval steps);
/// a position that is not a finite number (every step).

#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/engine/engine.hpp"
#include "core/scene/scene.hpp"
#include "core/soft/neighbour_list.hpp"
#include "core/soft/soft_kernels.hpp"
#include "core/soft/soft_setup.hpp"

namespace shaker::soft {

struct SoftOptions {
  double overlap_bound = 0.3;         ///< sigma; a larger overlap stops the run
  double min_steps_per_contact = 5;   ///< dt > contact time / this stops the run
  int energy_check_interval = 256;    ///< steps between energy-balance checks (0 = never)
  /// Energy balance: E(t2) - E(t1) - W_plates(t1, t2) may not exceed
  /// energy_tolerance (K(t1) + V_elastic(t1) + |W| + 0.01 N m g sigma); dissipation only
  /// lowers it.
  double energy_tolerance = 0.05;
  std::uint32_t block = 512;          ///< spheres per block of the deterministic partition
};

class SoftSphereEngine final : public Engine {
 public:
  /// Starts from `initial` at time initial.time, plate phase `phase`, amplitude
  /// scene.driving.amplitude (A_I). Throws SceneError / SoftStabilityError.
  SoftSphereEngine(const Scene& scene, const ParticleSnapshot& initial, double phase, int threads,
                   SoftOptions options = {});

  std::string name() const override { return "soft"; }
  std::size_t size() const override { return n_; }
  double time() const override { return t0_ + static_cast<double>(step_) * setup_.dt; }
  void advance_to(double t) override;
  void snapshot(ParticleSnapshot& out) const override;
  Tally take_tally() override;
  void set_amplitude(double amplitude) override;
  double plate_phase() const override { return omega_ * time() + phase_; }
  double max_overlap() const override { return std::max(now_max_pair_, now_max_boundary_); }
  std::vector<std::pair<std::string, double>> extra_stats() const override;
  int threads() const override { return threads_; }

  /// Runs exactly `steps` steps.
  void run_steps(std::uint64_t steps);
  const SoftSetup& setup() const { return setup_; }
  std::uint64_t steps() const { return step_; }
  std::uint64_t rebuilds() const { return rebuilds_; }
  double rebuild_seconds() const { return rebuild_seconds_; }
  double max_overlap_seen() const { return std::max(seen_max_pair_, seen_max_boundary_); }
  /// Total energy: kinetic + m g z + elastic (pairs, plates, walls) at time().
  double energy();
  /// Work done on the spheres by the plates since construction (trapezoidal in time).
  double plate_work() const { return plate_work_total_; }
  /// Forces (per unit mass, gravity included) at time() from a fresh evaluation at the current
  /// positions with the dashpot using the current velocities, in the snapshot's sphere order.
  void current_forces(std::vector<double>& ax, std::vector<double>& ay,
                      std::vector<double>& az) const;
  /// Force parameters at step `step` (plate band and velocity then).
  ForceParams force_params_at(std::uint64_t step) const;
  /// Plate offset A sin(omega t + phi) and velocity at time t.
  double plate_offset(double t) const;
  double plate_velocity(double t) const;
  /// Read access for the GPU test: the current state, list and grid (storage order).
  State state_view() { return view(); }
  Neighbours neighbour_view() { return list_.view(); }
  CellGrid grid_view() const { return list_.grid(); }
  std::uint32_t list_entries() const { return list_.entries(); }

 private:
  State view();
  void rebuild_in_team();      ///< called by every thread of a team (or serially)
  void force_pass_serial(ForceMode mode);
  ForceSums dispatch_force(std::uint32_t b, const ForceParams& p, ForceMode mode);
  void dispatch_energy(std::uint32_t b, const ForceParams& p);
  std::uint32_t block_begin(std::uint32_t b) const { return b * opt_.block; }
  std::uint32_t block_end(std::uint32_t b) const { return std::min(n_, (b + 1) * opt_.block); }
  void after_force(std::uint64_t new_step);  ///< reduce block sums, guards (one thread)
  void energy_check();                       ///< after the energy pass (one thread)
  void reset_energy_reference();             ///< serial energy pass, new window
  void fail(Instability which, const std::string& message);
  std::uint32_t blocks() const { return static_cast<std::uint32_t>(block_sums_.size()); }

  Scene scene_;
  SoftSetup setup_;
  SoftOptions opt_;
  ForceParams base_;
  int threads_;
  std::uint32_t n_;
  bool slit_, hertz_;
  double amplitude_, omega_, phase_;
  double t0_;
  std::uint64_t step_ = 0;

  // sphere arrays (storage order; id_ maps storage slot -> snapshot index)
  std::vector<double> x_, y_, z_, vx_, vy_, vz_, px_, py_, pz_, ax_, ay_, az_, x0_, y0_, z0_;
  std::vector<std::uint8_t> boundary_;
  std::vector<std::int32_t> image_x_, image_y_;
  std::vector<std::uint32_t> id_;
  std::vector<std::uint32_t> cell_;
  // reorder buffers (swapped with the arrays above at each build)
  std::vector<double> alt_[12];
  std::vector<std::uint8_t> boundary_alt_;
  std::vector<std::int32_t> image_x_alt_, image_y_alt_;
  std::vector<std::uint32_t> id_alt_;
  NeighbourList list_;

  // per-block partial results of the current pass
  std::vector<ForceSums> block_sums_;
  std::vector<double> scratch_[4];          ///< per-sphere pair sums of the force pass
  std::vector<double> block_energy_;        ///< (total, kinetic, elastic) per block
  std::vector<std::uint32_t> drift_flag_;   ///< per block: rebuild needed / not finite
  std::vector<std::uint32_t> build_flag_;   ///< per block: not finite at a build

  // accumulated results
  Tally tally_, totals_;
  double now_max_pair_ = 0, now_max_boundary_ = 0, seen_max_pair_ = 0, seen_max_boundary_ = 0;
  double plate_power_prev_ = 0;  ///< plate power at the last force pass (trapezoid)
  double plate_work_total_ = 0, plate_work_window_ = 0;
  double energy_ref_ = 0, kinetic_ref_ = 0;  ///< E and K + V_elastic at the window start
  bool energy_ref_valid_ = false;
  std::uint64_t rebuilds_ = 0;
  double step_seconds_ = 0, rebuild_seconds_ = 0;

  // error raised inside a parallel region, thrown after it
  bool failed_ = false;
  Instability failure_ = Instability::not_finite;
  std::string failure_message_;
};

}  // namespace shaker::soft

namespace shaker {
/// The soft-sphere engine behind the Engine interface (scene.soft selects the parameters).
std::unique_ptr<Engine> make_soft_engine(const Scene& scene, const ParticleSnapshot& initial,
                                         double phase, int threads);
}  // namespace shaker
