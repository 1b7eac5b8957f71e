#pragma once
/// \file
/// The soft-sphere kernels of core/soft/soft_kernels.hpp compiled for an NVIDIA GPU (one
/// thread per sphere). Plain C++ interface (no CUDA types), built only with -DSHAKER_CUDA=ON,
/// which also defines SHAKER_HAS_CUDA for shaker_core and everything that links it.
///
/// Each call copies the given host arrays to the device, runs one kernel and copies the
/// result back: a correctness twin of the CPU passes (tests/test_soft_cuda.cpp), the building
/// block of a device-resident stepping loop.

#include <cstdint>
#include <string>
#include <vector>

#include "core/soft/soft_kernels.hpp"

namespace shaker::soft::cuda {

/// Usable CUDA devices; 0 when there is no driver or no device (never throws).
int device_count();
/// Name of device 0 ("" if none).
std::string device_name();

/// A host-side system: sphere arrays, the neighbour list and the cell grid (host pointers).
struct HostSystem {
  State state;
  Neighbours list;
  std::uint32_t entries = 0;  ///< list length (list.offset[n])
  CellGrid grid;
  bool hertz = false, slit = false;
};

/// particle_force in evaluate mode for every sphere: accelerations into ax, ay, az (n each).
void forces(const HostSystem& sys, const ForceParams& p, double* ax, double* ay, double* az);

/// particle_neighbours for every sphere (count pass, prefix sum on the host, fill pass): the
/// GPU's list rows in CSR form.
void neighbours(const HostSystem& sys, const ForceParams& p, double rc,
                std::vector<std::uint32_t>& offset, std::vector<std::uint32_t>& index);

/// particle_drift for every sphere on copies of x, v, p (3n each, x then y then z); returns
/// the number of spheres flagged for a rebuild.
std::uint32_t drift(const HostSystem& sys, double dt, double half_dt, double limit2,
                    std::vector<double>& pos, std::vector<double>& vel,
                    std::vector<double>& pred);

}  // namespace shaker::soft::cuda
