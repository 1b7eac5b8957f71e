#pragma once
/// \file
/// The validated, immutable description of one simulation: geometry, particles, driving,
/// contact laws, protocol and output. Parsed once from TOML (scene_toml.hpp); every engine,
/// observer and writer reads only this. Units: sigma = m = g = 1 (docs/model.md "Units").

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace shaker {

enum class Geometry : std::uint8_t { bulk, slit };
enum class EngineKind : std::uint8_t { event_driven, soft_sphere };
enum class CollapseRule : std::uint8_t { tc_model };
enum class SoftSpring : std::uint8_t { linear, hertz };
enum class CorrelationGrid : std::uint8_t { explicit_times, fronts };

/// Plate drive z_plate(t) = +-Lz/2 + A sin(omega t + phi) (docs/model.md "The model").
struct Driving {
  double gravity = 1.0;
  double omega = 50.0;
  double amplitude = 0.05;                 ///< A_I: amplitude before t = 0 (sigma)
  std::optional<double> quench_amplitude;  ///< A_F: amplitude from t = 0 on, if a quench
  std::optional<double> phase;             ///< phi in [0, 2pi); empty = uniform per realization
};

struct Restitution {
  double pair = 0.95;
  double plate = 0.95;
  double wall = 0.95;
};

/// Inelastic-collapse rule. TC model (Luding & McNamara 1998): a collision of a sphere whose
/// previous collision (any partner) was less than tc ago is elastic. tc is the physical
/// contact duration; it bounds the event rate per sphere by 1/(e tc).
struct Collapse {
  CollapseRule rule = CollapseRule::tc_model;
  double tc = 1e-4;
};

/// Time protocol. Equilibration runs at A_I for t in [-equilibrate, 0); production for
/// t in [0, time]. The quench (if any) switches A_I -> A_F at t = 0.
struct Protocol {
  double equilibrate = 100.0;
  double time = 100.0;
  double sample_interval = 0.5;       ///< time-series bin width (tau0); 0 = no time series
  std::vector<double> snapshots;      ///< production times at which positions are stored
  int realizations = 1;
  /// Initial states of the realizations. 0: each realization equilibrates from its own random
  /// start for `equilibrate`. > 0: `branch_chains` long runs each equilibrate once and hand on
  /// their state every branch_interval (plus a uniform fraction of one plate period, so that
  /// quenches are not in sync with the plates); realization s is branch s / chains of chain
  /// s mod chains (core/run/protocol.cpp). The interval must exceed the steady state's
  /// correlation time for the realizations to be independent.
  double branch_interval = 0.0;
  int branch_chains = 16;
};

/// Time-stepped soft-sphere parameters (engine = "soft"). Stiffness is given either directly
/// (k_n) or as a target maximum overlap at impact speed v_impact; the time step directly (dt)
/// or as steps per binary contact time.
struct SoftParams {
  SoftSpring spring = SoftSpring::linear;
  std::optional<double> stiffness;         ///< k_n (m g / sigma); empty = from max_overlap
  double max_overlap = 0.01;               ///< target maximum overlap (sigma) at v_impact
  double impact_speed = 0.0;               ///< 0 = 5 x peak plate speed max(A_I, A_F) omega, min 1
  std::optional<double> dt;                ///< time step; empty = contact time / steps_per_contact
  double steps_per_contact = 50.0;
  double skin = 0.3;                       ///< Verlet-list skin (sigma)
};

/// Which measurements run (issue: measurements; core/observe/). Off costs nothing: an observer
/// that is off is never constructed and adds no stop to the run.
struct Observers {
  bool time_series = true;     ///< T, T_z, P_int, P_wall, event counts per bin
  int density_profile_bins = 0;    ///< rho_z(z) bins; 0 = off
  /// h(r, t) times: the explicit list correlation_times, or "fronts": planned from the
  /// physics (core/observe/correlation_grid.hpp): log-spaced from three collision times after
  /// the quench to the time a front at correlation_front_speed reaches r_max, plus
  /// correlation_late_points log-spaced up to protocol.time.
  CorrelationGrid correlation_grid = CorrelationGrid::explicit_times;
  std::vector<double> correlation_times;  ///< h(r,t) at these production times (explicit grid)
  double correlation_front_speed = 0.0;   ///< fronts grid: sigma/tau0; 0 = estimated from A_F
  /// fronts grid: t_i = t_first 10^(i / points_per_decade) up to the front's exit (boxes of
  /// different size share their times, so their h(r, t) combine time by time)
  double correlation_points_per_decade = 20.0;
  int correlation_late_points = 0;        ///< fronts grid: further times up to protocol.time
  double correlation_window_fraction = 0.1;  ///< fronts grid: time bin width / t
  double correlation_dr = 0.1;
  double correlation_window = 0.0;  ///< explicit grid: width of the time bin around each t (tau0)
  int correlation_samples = 1;      ///< h(r,t): snapshots per time bin, evenly spread
  /// Wide radial bins beyond the liquid structure: from correlation_wide_from on, each bin is
  /// correlation_relative_width times its inner radius wide (rounded to whole dr bins).
  double correlation_wide_from = 4.0;
  double correlation_relative_width = 0.05;
  /// Baseline h_I(r): snapshots of the steady state at A_I before the quench, spread over
  /// [-correlation_baseline_window, 0); h(r, t) - h_I(r) is formed per realization.
  /// -1 = automatic (8 for a quench, 0 otherwise); 0 = none.
  int correlation_baseline_samples = -1;
  double correlation_baseline_window = 0.0;  ///< tau0; 0 = ten collision times at A_I
  bool structure_factor = false;    ///< S(k), S(k -> 0) (periodic box only)
  double structure_factor_interval = 1.0;  ///< tau0 between S(k) snapshots
  double structure_factor_k_max = 6.283185307179586;  ///< largest |k| (1/sigma)
  bool dynamic_structure_factor = false;  ///< S(k, omega), c_s (periodic box only)
  double dynamic_interval = 0.1;  ///< sampling interval of rho_k(t) (tau0)
  int dynamic_shells = 3;         ///< number of smallest |k| shells sampled
  bool msd = false;
  double msd_interval = 0.5;      ///< tau0 between MSD frames
  int msd_particles = 10000;      ///< MSD of spheres 0 .. msd_particles-1 (all if fewer)
  bool collisions = true;         ///< r_c and s with errors (free: from the tallies)
  /// Pressure tensor P_xx(x), P_yy(x) (kinetic and collisional parts) in this many bins of x
  /// across the box; 0 = off (event-driven engine only).
  int stress_profile_bins = 0;
  double stress_profile_interval = 0.5;  ///< tau0 between samples of the kinetic part
  bool voronoi = false;        ///< Voronoi local density with every snapshot
};

/// Rigid bodies immersed in the layer (docs/immersed.md), fixed and smooth, spanning the gap
/// between the plates: thin plates normal to x that span y (each with a face towards -x and
/// one towards +x), and vertical cylinders (discs in the xy projection).
inline constexpr int max_immersed_bodies = 8;  ///< plates and cylinders together
struct ImmersedCylinder {
  double x = 0, y = 0;  ///< axis (sigma)
  double radius = 1.0;  ///< sigma
};
struct Bodies {
  std::vector<double> plate_x;   ///< mid-planes of the plates (sigma), increasing
  double plate_thickness = 1.0;  ///< sigma
  double plate_restitution = 0.95;
  std::vector<ImmersedCylinder> cylinders;
  double cylinder_restitution = 0.95;
  std::size_t count() const { return plate_x.size() + cylinders.size(); }
  bool any() const { return count() > 0; }
  /// Area of the xy projection the bodies take from the fluid (plates Ly wide).
  double area(double Ly) const;
};

struct Scene {
  Geometry geometry = Geometry::bulk;
  double Lx = 100.0, Ly = 100.0, Lz = 2.0;
  std::size_t N = 5000;
  double diameter = 1.0;
  double mass = 1.0;
  Driving driving;
  Restitution restitution;
  Collapse collapse;
  Protocol protocol;
  EngineKind engine = EngineKind::event_driven;
  SoftParams soft;
  Observers observers;
  Bodies bodies;
  std::uint64_t seed = 1;
  int threads = 1;
  std::string output = "shaker.h5";
  std::string name = "scene";
  /// Checkpoints (docs/cluster.md "Checkpoints"): the engine is rebuilt from its own state at
  /// every protocol time k * checkpoint_every (tau0; 0 = never), whether or not a checkpoint
  /// is written there, so that a resumed run follows the same events as an uninterrupted one;
  /// one is written there at most every checkpoint_wall seconds (0 = at every such time), and
  /// at realization ends.
  double checkpoint_every = 0.0;
  double checkpoint_wall = 0.0;
  bool checkpoints() const { return checkpoint_every > 0 || checkpoint_wall > 0; }

  /// Area open to the spheres' centres' projections: the box, less any immersed bodies (a
  /// slit's Lx is its wall separation, a plate's area its thickness times Ly).
  double area() const { return Lx * Ly - bodies.area(Ly); }
  double density() const { return static_cast<double>(N) / area(); }
  /// Amplitude in force at protocol time t (t < 0: A_I; t >= 0: A_F if a quench).
  double amplitude_at(double t) const {
    return (t >= 0.0 && driving.quench_amplitude) ? *driving.quench_amplitude : driving.amplitude;
  }
  bool periodic_x() const { return geometry == Geometry::bulk; }
  bool is_quench() const { return driving.quench_amplitude.has_value(); }
  /// Whether h(r, t) is measured (an explicit time list or the fronts grid).
  bool measures_correlation() const {
    return !observers.correlation_times.empty() ||
           observers.correlation_grid == CorrelationGrid::fronts;
  }
};

/// Plates that span y cut the box into regions no sphere can leave: between consecutive
/// plates, and (periodic) outside the first and the last, or (slit) between a wall and the
/// nearest plate. Each region is filled at the scene's density, its area counted from face
/// to face (a slit's convention) less the cylinders whose axis lies in it, so that the fluid
/// on both sides of a plate is at the same density (docs/immersed.md). Without plates: one
/// region, the whole box.
struct FluidRegion {
  double x_lo, x_hi;   ///< faces (or walls) bounding it; x_hi > Lx where it wraps
  double area;         ///< open area (sigma^2)
  std::size_t N;       ///< spheres placed in it (sum over regions = scene.N)
};
std::vector<FluidRegion> fluid_regions(const Scene& scene);
/// Index of the region holding a centre at x (in the box).
std::size_t region_of(const Scene& scene, double x);

const char* to_string(Geometry g);
const char* to_string(EngineKind e);

}  // namespace shaker
