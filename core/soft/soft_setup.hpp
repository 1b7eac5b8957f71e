#pragma once
/// \file
/// From a scene's soft-sphere parameters to the numbers the engine runs with: stiffness,
/// per-contact-kind damping, contact times and the time step (kernels/soft_contact.hpp has the
/// formulas), and the error that stops an unstable soft-sphere run.

#include <string>

#include "core/scene/scene.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/soft/soft_kernels.hpp"

namespace shaker::soft {

/// Which stability guard stopped a soft-sphere run.
enum class Instability : std::uint8_t { time_step, overlap, energy, not_finite, geometry };
const char* to_string(Instability i);

/// A soft-sphere run that cannot go on with these parameters. A SceneError (the user changes
/// the scene to fix it); what() says which guard fired, the numbers, and what to change.
class SoftStabilityError : public SceneError {
 public:
  SoftStabilityError(Instability which, const std::string& message)
      : SceneError("soft-sphere engine, " + std::string(to_string(which)) + ": " + message),
        which_(which) {}
  Instability which() const { return which_; }

 private:
  Instability which_;
};

/// The resolved contact model. Pair contacts have m_eff = m/2, plate and wall contacts m_eff = m.
struct SoftSetup {
  SoftSpring spring = SoftSpring::linear;
  double impact_speed = 1.0;   ///< reference normal impact speed v (sigma/tau0)
  double stiffness = 0.0;      ///< k: linear m g/sigma; Hertz m g/sigma^{3/2}
  bool stiffness_given = false;
  Law pair, plate, wall;       ///< k and damping per contact kind
  double alpha_pair = 0, alpha_plate = 0, alpha_wall = 0;  ///< Hertz-Tsuji alpha(e) (0: linear)
  /// Contact durations (tau0); Hertz: of an impact at impact_speed (they scale as v^{-1/5}).
  double contact_time_pair = 0, contact_time_plate = 0, contact_time_wall = 0;
  double contact_time = 0;     ///< the shortest of those that occur in the geometry
  /// Largest overlap of an impact at impact_speed (sigma), pair and plate.
  double max_overlap_pair = 0, max_overlap_plate = 0;
  double dt = 0;               ///< time step
  bool dt_given = false;
  double skin = 0.3;
};

/// Resolves scene.soft against the scene's restitutions, masses and driving:
///  * impact speed: soft.impact_speed, or (0) max(1, 5 omega max(A_I, A_F));
///  * stiffness: soft.stiffness, or the smallest k for which neither a pair impact at relative
///    normal speed v (m_eff = m/2) nor a plate impact at speed v (m_eff = m) overlaps more than
///    soft.max_overlap (the plate one binds: it has the larger m_eff);
///  * damping per kind from its restitution (exact for the model, soft_contact.hpp);
///  * dt: soft.dt, or the shortest contact time / soft.steps_per_contact.
/// Throws SoftStabilityError(time_step) if dt > contact_time / min_steps_per_contact.
SoftSetup resolve_soft_setup(const Scene& scene, double min_steps_per_contact = 5.0);

/// The ForceParams of a scene and setup, with the plate band at offset 0 and at rest.
ForceParams base_force_params(const Scene& scene, const SoftSetup& setup);

}  // namespace shaker::soft
