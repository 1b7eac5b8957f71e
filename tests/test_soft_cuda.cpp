// GPU twins of the soft-sphere kernels (kernels/cuda/) against the CPU kernels on the same
// host state: forces, neighbour rows and the drift. Skips (with the reason) in a build
// without -DSHAKER_CUDA=ON or on a machine without a CUDA device.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/engine/initial_state.hpp"
#include "core/soft/soft_engine.hpp"
#ifdef SHAKER_HAS_CUDA
#include "kernels/cuda/soft_cuda.hpp"
#endif

using namespace shaker;

namespace {

[[maybe_unused]] Scene driven_scene(Geometry g, SoftSpring spring) {
  Scene s;
  s.geometry = g;
  s.Lx = g == Geometry::slit ? 12.0 : 30.0;
  s.Ly = 30.0;
  s.N = static_cast<std::size_t>(0.5 * s.Lx * s.Ly);
  s.driving.amplitude = 0.05;
  s.soft.spring = spring;
  s.soft.impact_speed = 4.0;
  s.soft.steps_per_contact = 20;
  return s;
}

}  // namespace

TEST(SoftCuda, GpuKernelsAgreeWithCpu) {
#ifndef SHAKER_HAS_CUDA
  GTEST_SKIP() << "built without CUDA: configure with -DSHAKER_CUDA=ON (nvcc, CUDA 13) to "
                  "compile the GPU kernels and run this comparison";
#else
  if (soft::cuda::device_count() == 0)
    GTEST_SKIP() << "no CUDA device on this machine: the GPU kernels are compiled but cannot run";
  RecordProperty("device", soft::cuda::device_name());
  for (Geometry g : {Geometry::bulk, Geometry::slit})
    for (SoftSpring spring : {SoftSpring::linear, SoftSpring::hertz}) {
      SCOPED_TRACE(std::string(to_string(g)) + (spring == SoftSpring::hertz ? " hertz" : " linear"));
      const Scene s = driven_scene(g, spring);
      soft::SoftSphereEngine eng(s, initial_state(s, 0.0, 1.0, 3), 0.4, 1);
      eng.run_steps(3000);
      soft::State st = eng.state_view();
      soft::cuda::HostSystem sys{st, eng.neighbour_view(), eng.list_entries(), eng.grid_view(),
                                 spring == SoftSpring::hertz, g == Geometry::slit};
      const soft::ForceParams p = eng.force_params_at(eng.steps());
      const std::uint32_t n = st.n;

      // forces (evaluate mode: the engine's state is not touched)
      std::vector<double> cx(n), cy(n), cz(n), gx(n), gy(n), gz(n);
      soft::State cs = st;
      cs.ax = cx.data();
      cs.ay = cy.data();
      cs.az = cz.data();
      int touching = 0;
      for (std::uint32_t i = 0; i < n; ++i) {
        soft::ForceSums acc;
        if (sys.hertz && sys.slit) soft::particle_force<true, true, soft::ForceMode::evaluate>(i, p, cs, sys.list, acc);
        else if (sys.hertz) soft::particle_force<true, false, soft::ForceMode::evaluate>(i, p, cs, sys.list, acc);
        else if (sys.slit) soft::particle_force<false, true, soft::ForceMode::evaluate>(i, p, cs, sys.list, acc);
        else soft::particle_force<false, false, soft::ForceMode::evaluate>(i, p, cs, sys.list, acc);
        touching += std::abs(cz[i] + p.gravity) > 0 || cx[i] != 0;
      }
      EXPECT_GT(touching, 10);
      soft::cuda::forces(sys, p, gx.data(), gy.data(), gz.data());
      for (std::uint32_t i = 0; i < n; ++i) {
        const double tol = 1e-12 * (1.0 + std::abs(cx[i]) + std::abs(cy[i]) + std::abs(cz[i]));
        ASSERT_NEAR(gx[i], cx[i], tol) << i;  // the GPU may contract a*b+c into an FMA
        ASSERT_NEAR(gy[i], cy[i], tol) << i;
        ASSERT_NEAR(gz[i], cz[i], tol) << i;
      }

      // neighbour rows from the same cell ranges and positions
      const double rc = s.diameter + s.soft.skin;
      std::vector<std::uint32_t> goff, gidx;
      soft::cuda::neighbours(sys, p, rc, goff, gidx);
      std::vector<std::uint32_t> row(64);
      for (std::uint32_t i = 0; i < n; ++i) {
        const std::uint32_t c = soft::particle_neighbours<false>(i, p, st, sys.grid, rc * rc, nullptr, 0);
        row.resize(c);
        soft::particle_neighbours<true>(i, p, st, sys.grid, rc * rc, row.data(), c);
        ASSERT_EQ(goff[i + 1] - goff[i], c) << i;
        ASSERT_TRUE(std::equal(row.begin(), row.end(), gidx.begin() + goff[i])) << i;
      }

      // drift on copies
      std::vector<double> pos, vel, pred;
      const double dt = eng.setup().dt;
      const std::uint32_t flagged = soft::cuda::drift(sys, dt, 0.5 * dt, 0.0225, pos, vel, pred);
      std::uint32_t cpu_flagged = 0;
      for (std::uint32_t i = 0; i < n; ++i) {
        double x = st.x[i], v = st.vx[i], q = 0.0;
        soft::verlet_drift(x, v, q, st.ax[i], dt, 0.5 * dt);
        ASSERT_NEAR(pos[i], x, 1e-14 * (1 + std::abs(x))) << i;
        ASSERT_NEAR(vel[i], v, 1e-14 * (1 + std::abs(v))) << i;
        ASSERT_NEAR(pred[i], q, 1e-14 * (1 + std::abs(q))) << i;
        double y = st.y[i], vy = st.vy[i], qy = 0, z = st.z[i], vz = st.vz[i], qz = 0;
        soft::verlet_drift(y, vy, qy, st.ay[i], dt, 0.5 * dt);
        soft::verlet_drift(z, vz, qz, st.az[i], dt, 0.5 * dt);
        const double dx = x - st.x0[i], dy = y - st.y0[i], dz = z - st.z0[i];
        cpu_flagged += !(dx * dx + dy * dy + dz * dz < 0.0225);
      }
      EXPECT_EQ(flagged, cpu_flagged);
    }
#endif
}
