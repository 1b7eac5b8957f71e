// Soft-sphere engine throughput: particle-steps per second on the bulk scenes L = 100 sigma
// (N = 5 000) and L = 400 sigma (N = 80 000) at density 0.5, amplitude 0.05 (A3), omega 50,
// e = 0.95, stiffness from a 0.01 sigma maximum overlap at the automatic impact speed
// (5 A omega = 12.5), dt = contact time / 50, skin 0.3; 1 and 2 threads.
//
//   build-soft/benchmarks/bench_soft --benchmark_counters_tabular=true
//
// With SHAKER_BENCH_LAMMPS_DATA=path the L = 100 state after the warm-up is written as a
// LAMMPS data file, and the matching parameters to path.in.vars, for
// benchmarks/lammps/compare.sh (the same scene, state, k, gamma, dt in LAMMPS).

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>

#include "core/engine/initial_state.hpp"
#include "core/soft/soft_engine.hpp"

using namespace shaker;

namespace {

Scene bench_scene(double L) {
  Scene s;
  s.geometry = Geometry::bulk;
  s.Lx = s.Ly = L;
  s.Lz = 2.0;
  s.N = static_cast<std::size_t>(0.5 * L * L);
  s.driving.amplitude = 0.05;
  s.driving.omega = 50.0;
  s.restitution = {0.95, 0.95, 0.95};
  s.engine = EngineKind::soft_sphere;
  s.soft.max_overlap = 0.01;
  s.soft.steps_per_contact = 50;
  s.soft.skin = 0.3;
  return s;
}

/// Warm-up: two plate periods from the lattice (the gas heats up and the lattice melts), so
/// the timed steps see a driven gas and the plates are back at phase 0, where LAMMPS' wiggle
/// starts. Done once per L (2 threads) and shared by the 1- and 2-thread cases.
const ParticleSnapshot& warmed_state(const Scene& s) {
  static std::map<int, ParticleSnapshot> cache;
  auto it = cache.find(static_cast<int>(s.Lx));
  if (it != cache.end()) return it->second;
  soft::SoftSphereEngine eng(s, initial_state(s, 0.0, 1.0, 42), 0.0, 2);
  const double period = 2 * M_PI / s.driving.omega;
  eng.run_steps(static_cast<std::uint64_t>(std::llround(2 * period / eng.setup().dt)));
  ParticleSnapshot p;
  eng.snapshot(p);
  return cache[static_cast<int>(s.Lx)] = p;
}

void write_lammps(const std::string& path, const Scene& s, soft::SoftSphereEngine& e) {
  ParticleSnapshot p;
  e.snapshot(p);
  std::ofstream d(path);
  d.precision(17);
  d << "shaker bench_soft state, L = " << s.Lx << ", t = " << p.time << "\n\n"
    << p.size() << " atoms\n1 atom types\n\n"
    << "0 " << s.Lx << " xlo xhi\n0 " << s.Ly << " ylo yhi\n"
    << -0.5 * s.Lz - 0.2 << " " << 0.5 * s.Lz + 0.2 << " zlo zhi\n\nAtoms # sphere\n\n";
  // atom-ID atom-type diameter density x y z ; density = m / (pi/6 d^3)
  const double density = s.mass / (M_PI / 6.0 * s.diameter * s.diameter * s.diameter);
  for (std::size_t i = 0; i < p.size(); ++i)
    d << i + 1 << " 1 " << s.diameter << " " << density << " " << p.x[i] << " " << p.y[i] << " "
      << p.z[i] << "\n";
  d << "\nVelocities\n\n";
  for (std::size_t i = 0; i < p.size(); ++i)
    d << i + 1 << " " << p.vx[i] << " " << p.vy[i] << " " << p.vz[i] << " 0 0 0\n";
  // LAMMPS gran/hooke: F = kn delta - m_eff gamma_n v_n, so gamma_n = gamma / m_eff; its
  // wall/gran uses m_eff = m. The state is taken after whole plate periods (offset 0, plate
  // moving up), which is where LAMMPS' wiggle starts.
  const soft::SoftSetup& su = e.setup();
  std::ofstream v(path + ".in.vars");
  v.precision(17);
  v << "variable kn equal " << su.stiffness << "\n"
    << "variable gamma_pair equal " << su.pair.damp / (0.5 * s.mass) << "\n"
    << "variable gamma_wall equal " << su.plate.damp / s.mass << "\n"
    << "variable dt equal " << su.dt << "\n"
    << "variable amplitude equal " << s.driving.amplitude << "\n"
    << "variable period equal " << 2 * M_PI / s.driving.omega << "\n"
    << "variable zlo equal " << -0.5 * s.Lz << "\n"
    << "variable zhi equal " << 0.5 * s.Lz << "\n"
    << "variable natoms equal " << p.size() << "\n";
}

void BM_SoftSphere(benchmark::State& state) {
  const double L = static_cast<double>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const Scene s = bench_scene(L);
  soft::SoftSphereEngine eng(s, warmed_state(s), 0.0, threads);
  if (const char* path = std::getenv("SHAKER_BENCH_LAMMPS_DATA"); path && L == 100 && threads == 1)
    write_lammps(path, s, eng);
  const std::uint64_t chunk = L > 200 ? 100 : 1000;
  const std::uint64_t rebuilds0 = eng.rebuilds();
  std::uint64_t steps = 0;
  for (auto _ : state) {
    eng.run_steps(chunk);
    steps += chunk;
  }
  const double ps = static_cast<double>(steps) * static_cast<double>(s.N);
  state.counters["particle_steps_per_s"] = benchmark::Counter(ps, benchmark::Counter::kIsRate);
  state.counters["N"] = static_cast<double>(s.N);
  state.counters["dt"] = eng.setup().dt;
  state.counters["k"] = eng.setup().stiffness;
  state.counters["steps_per_rebuild"] =
      static_cast<double>(steps) / static_cast<double>(std::max<std::uint64_t>(1, eng.rebuilds() - rebuilds0));
  state.counters["neighbours"] = static_cast<double>(eng.list_entries()) / static_cast<double>(s.N);
}

}  // namespace

BENCHMARK(BM_SoftSphere)
    ->ArgNames({"L", "threads"})
    ->Args({100, 1})
    ->Args({100, 2})
    ->Args({400, 1})
    ->Args({400, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);

BENCHMARK_MAIN();
