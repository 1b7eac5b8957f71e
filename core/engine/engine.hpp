#pragma once
/// \file
/// What the protocol runner needs from an engine, event-driven or soft-sphere. Called a few
/// times per sampling interval, never per event, so a virtual interface costs nothing here.

#include <cstdint>
#include <string>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker {

class CollisionalStressBins;

/// Positions and velocities of every sphere at one instant, struct of arrays. Positions are
/// wrapped into the box; image_x/image_y count periodic wraps so that x + image_x * Lx is the
/// unwrapped coordinate (for displacements).
struct ParticleSnapshot {
  double time = 0.0;
  std::vector<double> x, y, z, vx, vy, vz;
  std::vector<std::int32_t> image_x, image_y;
  void resize(std::size_t n) {
    x.resize(n); y.resize(n); z.resize(n);
    vx.resize(n); vy.resize(n); vz.resize(n);
    image_x.resize(n); image_y.resize(n);
  }
  std::size_t size() const { return x.size(); }
};

/// What happened since the last take_tally(): counts of events by kind and the sums that the
/// pressures are made of (docs/model.md "Measurements"):
///   virial = sum over pair collisions of dp_i . r_ij (xy projections), for P_int;
///   wall_impulse = sum over side-wall collisions of dp . n_w (n_w the inward normal), P_wall;
///   body_impulse = the impulse on each immersed body (plate faces, cylinders).
/// For a soft-sphere engine the same sums are the time integrals of F_ij . r_ij and of the
/// wall forces; pair/plate/wall then count contacts begun.
struct Tally {
  std::uint64_t pair = 0, plate = 0, wall = 0, cell = 0, collapse = 0;
  double virial = 0.0;
  double wall_impulse = 0.0;
  double contact_distance = 0.0;  ///< sum over pair collisions of |r_ij| projected on xy (-> s)
  /// Immersed bodies (scenes with bodies only; zero elsewhere): contacts, and for body b the
  /// impulse the spheres gave it: a plate's two faces (b, 0) at its -x face, (b, 1) at its +x
  /// face, each the magnitude dp . n of the pushes it took there; a cylinder's vector (x, y).
  std::uint64_t body = 0;
  double body_impulse[max_immersed_bodies][2] = {};
  Tally& operator+=(const Tally& o) {
    pair += o.pair; plate += o.plate; wall += o.wall; cell += o.cell; collapse += o.collapse;
    virial += o.virial; wall_impulse += o.wall_impulse; contact_distance += o.contact_distance;
    body += o.body;
    for (int b = 0; b < max_immersed_bodies; ++b) {
      body_impulse[b][0] += o.body_impulse[b][0];
      body_impulse[b][1] += o.body_impulse[b][1];
    }
    return *this;
  }
};

class Engine {
 public:
  virtual ~Engine() = default;
  virtual std::string name() const = 0;
  virtual std::size_t size() const = 0;
  virtual double time() const = 0;
  /// Runs the dynamics up to time t >= time(), exactly (event-driven) or to the nearest step.
  virtual void advance_to(double t) = 0;
  /// Every sphere's state at time() (does not disturb the dynamics).
  virtual void snapshot(ParticleSnapshot& out) const = 0;
  /// Counts and impulse sums since the previous call, then resets them.
  virtual Tally take_tally() = 0;
  /// Amplitude jump at the current time (the quench, docs/model.md "Protocols").
  virtual void set_amplitude(double amplitude) = 0;
  /// Plate phase at time(): the argument psi of the plate offset A sin(psi) exactly as the
  /// engine evaluates it now. An engine started from snapshot() at time 0 with phase psi
  /// continues the same plate motion (realizations branched from one long run).
  virtual double plate_phase() const = 0;
  /// Largest pair overlap or plate/wall penetration (sigma) at time(); 0 when none.
  virtual double max_overlap() const = 0;
  /// Engine-specific figures for the run summary (name, value) (e.g. steps, max overlap seen).
  virtual std::vector<std::pair<std::string, double>> extra_stats() const { return {}; }
  /// From now on, every pair and side-wall collision also adds its Irving-Kirkwood deposit
  /// (core/engine/collisional_stress.hpp) to *bins, which the caller keeps alive; nullptr
  /// stops it. The deposit is complete up to time() after each take_tally(). Event-driven
  /// engines only: the default refuses (the scene validation refuses first).
  virtual void collect_collisional_stress(CollisionalStressBins* bins);
  /// Number of threads / domains in use.
  virtual int threads() const { return 1; }
  virtual int domains() const { return 1; }
};

}  // namespace shaker
