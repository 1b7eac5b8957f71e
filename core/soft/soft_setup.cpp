#include "core/soft/soft_setup.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "kernels/soft_contact.hpp"

namespace shaker::soft {

const char* to_string(Instability i) {
  switch (i) {
    case Instability::time_step: return "time step too large";
    case Instability::overlap: return "overlap beyond bound";
    case Instability::energy: return "energy growth";
    case Instability::not_finite: return "not a number";
    case Instability::geometry: return "box too small";
  }
  return "?";
}

namespace {

struct KindLaw {
  Law law;
  double alpha = 0.0;
  double contact_time = 0.0;
  double max_overlap = 0.0;
};

KindLaw make_law(SoftSpring spring, double k, double m_eff, double e, double v) {
  KindLaw r;
  r.law.k = k;
  if (spring == SoftSpring::linear) {
    r.law.damp = kernels::linear_damping(k, m_eff, e);
    r.contact_time = kernels::linear_contact_time(k, m_eff, r.law.damp);
    r.max_overlap = kernels::linear_max_overlap(v, k, m_eff, r.law.damp);
  } else {
    r.alpha = kernels::hertz_alpha_for_restitution(e);
    r.law.damp = r.alpha * std::sqrt(m_eff * k);
    const kernels::HertzScaledImpact imp = kernels::hertz_scaled_impact(r.alpha);
    const double d0 = kernels::hertz_overlap_scale(v, k, m_eff);
    r.contact_time = imp.contact_time * d0 / v;
    r.max_overlap = imp.max_overlap * d0;
  }
  return r;
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

}  // namespace

SoftSetup resolve_soft_setup(const Scene& s, double min_steps_per_contact) {
  SoftSetup out;
  const SoftParams& sp = s.soft;
  out.spring = sp.spring;
  out.skin = sp.skin;
  const double m = s.mass;
  const double a_max = std::max(s.driving.amplitude, s.driving.quench_amplitude.value_or(0.0));
  out.impact_speed = sp.impact_speed > 0.0 ? sp.impact_speed
                                           : std::max(1.0, 5.0 * s.driving.omega * a_max);
  const double v = out.impact_speed;
  const Restitution& e = s.restitution;
  const bool slit = s.geometry == Geometry::slit;

  if (sp.stiffness) {
    out.stiffness = *sp.stiffness;
    out.stiffness_given = true;
  } else if (sp.spring == SoftSpring::linear) {
    double k = std::max(kernels::linear_stiffness_for_overlap(sp.max_overlap, v, 0.5 * m, e.pair),
                        kernels::linear_stiffness_for_overlap(sp.max_overlap, v, m, e.plate));
    if (slit)
      k = std::max(k, kernels::linear_stiffness_for_overlap(sp.max_overlap, v, m, e.wall));
    out.stiffness = k;
  } else {
    auto need = [&](double m_eff, double ek) {
      return kernels::hertz_stiffness_for_overlap(sp.max_overlap, v, m_eff,
                                                  kernels::hertz_alpha_for_restitution(ek));
    };
    double k = std::max(need(0.5 * m, e.pair), need(m, e.plate));
    if (slit) k = std::max(k, need(m, e.wall));
    out.stiffness = k;
  }
  const double k = out.stiffness;
  const KindLaw pair = make_law(sp.spring, k, 0.5 * m, e.pair, v);
  const KindLaw plate = make_law(sp.spring, k, m, e.plate, v);
  const KindLaw wall = make_law(sp.spring, k, m, e.wall, v);
  out.pair = pair.law;
  out.plate = plate.law;
  out.wall = wall.law;
  out.alpha_pair = pair.alpha;
  out.alpha_plate = plate.alpha;
  out.alpha_wall = wall.alpha;
  out.contact_time_pair = pair.contact_time;
  out.contact_time_plate = plate.contact_time;
  out.contact_time_wall = wall.contact_time;
  out.contact_time = std::min(pair.contact_time, plate.contact_time);
  if (slit) out.contact_time = std::min(out.contact_time, wall.contact_time);
  out.max_overlap_pair = pair.max_overlap;
  out.max_overlap_plate = plate.max_overlap;

  if (sp.dt) {
    out.dt = *sp.dt;
    out.dt_given = true;
  } else {
    out.dt = out.contact_time / sp.steps_per_contact;
  }
  if (!(out.dt * min_steps_per_contact <= out.contact_time)) {
    const std::string source = out.dt_given
                                   ? "soft.dt = " + fmt(out.dt)
                                   : "soft.steps_per_contact = " + fmt(sp.steps_per_contact);
    throw SoftStabilityError(
        Instability::time_step,
        source + " gives dt = " + fmt(out.dt) + ", more than contact time / " +
            fmt(min_steps_per_contact) + " = " + fmt(out.contact_time / min_steps_per_contact) +
            " (contact time " + fmt(out.contact_time) + " at stiffness " + fmt(k) +
            "): velocity Verlet would not resolve a contact. Lower soft.dt to at most " +
            fmt(out.contact_time / min_steps_per_contact) +
            " (or leave it out and set soft.steps_per_contact >= " + fmt(min_steps_per_contact) +
            "), or soften the spheres (lower soft.stiffness / raise soft.max_overlap)");
  }
  return out;
}

ForceParams base_force_params(const Scene& s, const SoftSetup& setup) {
  ForceParams p{};
  const double inf = std::numeric_limits<double>::infinity();
  p.Lx = s.Lx;
  p.Ly = s.Ly;
  p.half_x = s.periodic_x() ? 0.5 * s.Lx : inf;
  p.half_y = 0.5 * s.Ly;
  p.sigma = s.diameter;
  p.sigma2 = s.diameter * s.diameter;
  p.mass = s.mass;
  p.inv_mass = 1.0 / s.mass;
  p.gravity = s.driving.gravity;
  p.pair = setup.pair;
  p.plate = setup.plate;
  p.wall = setup.wall;
  p.z_lo = -0.5 * s.Lz + 0.5 * s.diameter;
  p.z_hi = 0.5 * s.Lz - 0.5 * s.diameter;
  p.plate_u = 0.0;
  p.x_lo = 0.5 * s.diameter;
  p.x_hi = s.Lx - 0.5 * s.diameter;
  p.half_dt = 0.5 * setup.dt;
  return p;
}

}  // namespace shaker::soft
