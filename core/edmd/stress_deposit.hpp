#pragma once
/// \file
/// The Irving-Kirkwood deposit (core/engine/collisional_stress.hpp) of a pair or side-wall
/// collision that the collision rules (collision_rules.hpp) have just executed, from the
/// velocity it changed: dp = m (v_after - v_before). Shared by the serial engine and the
/// domains of the parallel engine, which call these only when a stress profile is attached;
/// the collision rules themselves are untouched. Defined in their own translation unit, so the
/// engines' units gain a test and a call, not the deposit's code (code added to the engine's
/// unit changes how GCC compiles the pair scans inlined there).

#include "core/edmd/collision_rules.hpp"
#include "core/edmd/sphere.hpp"
#include "core/engine/collisional_stress.hpp"

namespace shaker::edmd {

/// Pair a-b at contact, a's projected velocity before the collision (vx0, vy0): dp_a (x) r_ab
/// (xx and yy) on the segment from b's centre to a's (minimum image in a periodic box).
void deposit_pair_stress(const Sphere& a, const Sphere& b, double vx0, double vy0,
                         const CollisionRules& r, CollisionalStressBins& bins);

/// Side-wall contact of s, its x velocity before it vx0: the wall pushes at its surface and
/// the centre is sigma/2 inside, so the impulse dp_x = m (v_x - vx0) goes on the segment from
/// the contact point (x = 0 for a push towards +x, else Lx) to the centre, with
/// r_x = x - x_wall: dp_x r_x > 0 on both walls (nothing if the rule found s moving away).
void deposit_wall_stress(const Sphere& s, double vx0, const CollisionRules& r,
                         CollisionalStressBins& bins);

/// collide_wall_at_contact followed by its deposit: the engines call this instead of the
/// rule when a profile is attached (one test, no extra code around the inlined rule).
void collide_wall_depositing(Sphere& s, Plan& p, double t, const CollisionRules& r, Tally& tally,
                             CollisionalStressBins& bins);

}  // namespace shaker::edmd
