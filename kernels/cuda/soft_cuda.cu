// GPU twins of the soft-sphere passes: the same inline kernels as the CPU engine
// (core/soft/soft_kernels.hpp), one thread per sphere.

#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "kernels/cuda/soft_cuda.hpp"

namespace shaker::soft::cuda {

namespace {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess)
    throw std::runtime_error(std::string("CUDA ") + what + ": " + cudaGetErrorString(e));
}

/// A device copy of a host array, copied back on request, freed on scope exit.
template <class T>
class DeviceArray {
 public:
  DeviceArray(const T* host, std::size_t n) : n_(n) {
    check(cudaMalloc(&ptr_, (n ? n : 1) * sizeof(T)), "cudaMalloc");
    if (host && n) check(cudaMemcpy(ptr_, host, n * sizeof(T), cudaMemcpyHostToDevice), "copy in");
  }
  explicit DeviceArray(std::size_t n) : DeviceArray(nullptr, n) {
    check(cudaMemset(ptr_, 0, (n ? n : 1) * sizeof(T)), "cudaMemset");
  }
  ~DeviceArray() { cudaFree(ptr_); }
  DeviceArray(const DeviceArray&) = delete;
  DeviceArray& operator=(const DeviceArray&) = delete;
  T* get() const { return ptr_; }
  void copy_out(T* host) const {
    if (n_) check(cudaMemcpy(host, ptr_, n_ * sizeof(T), cudaMemcpyDeviceToHost), "copy out");
  }

 private:
  T* ptr_ = nullptr;
  std::size_t n_;
};

/// Device copies of every sphere array of a State.
struct DeviceState {
  explicit DeviceState(const State& s)
      : n(s.n), x(s.x, n), y(s.y, n), z(s.z, n), vx(s.vx, n), vy(s.vy, n), vz(s.vz, n),
        px(s.px, n), py(s.py, n), pz(s.pz, n), ax(s.ax, n), ay(s.ay, n), az(s.az, n),
        x0(s.x0, n), y0(s.y0, n), z0(s.z0, n), boundary(s.boundary, n) {}
  State view() const {
    return {x.get(),  y.get(),  z.get(),  vx.get(), vy.get(), vz.get(),
            px.get(), py.get(), pz.get(), ax.get(), ay.get(), az.get(),
            x0.get(), y0.get(), z0.get(), boundary.get(), n};
  }
  std::uint32_t n;
  DeviceArray<double> x, y, z, vx, vy, vz, px, py, pz, ax, ay, az, x0, y0, z0;
  DeviceArray<std::uint8_t> boundary;
};

constexpr int block_size = 128;
unsigned grid_for(std::uint32_t n) { return (n + block_size - 1) / block_size; }

template <bool Hertz, bool Slit>
__global__ void force_kernel(ForceParams p, State s, Neighbours nb) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= s.n) return;
  ForceSums acc;
  particle_force<Hertz, Slit, ForceMode::evaluate>(i, p, s, nb, acc);
}

template <bool Fill>
__global__ void neighbour_kernel(ForceParams p, State s, CellGrid g, double rc2,
                                 const std::uint32_t* offset, std::uint32_t* counts,
                                 std::uint32_t* index) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= s.n) return;
  if constexpr (Fill)
    particle_neighbours<true>(i, p, s, g, rc2, index + offset[i], offset[i + 1] - offset[i]);
  else
    counts[i] = particle_neighbours<false>(i, p, s, g, rc2, nullptr, 0);
}

__global__ void drift_kernel(State s, double dt, double half_dt, double limit2,
                             std::uint32_t* flags) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= s.n) return;
  flags[i] = particle_drift(i, s, dt, half_dt, limit2);
}

}  // namespace

int device_count() {
  int n = 0;
  if (cudaGetDeviceCount(&n) != cudaSuccess) {
    cudaGetLastError();  // clear the sticky error
    return 0;
  }
  return n;
}

std::string device_name() {
  if (device_count() == 0) return "";
  cudaDeviceProp prop{};
  if (cudaGetDeviceProperties(&prop, 0) != cudaSuccess) return "";
  return prop.name;
}

void forces(const HostSystem& sys, const ForceParams& p, double* ax, double* ay, double* az) {
  const std::uint32_t n = sys.state.n;
  DeviceState d(sys.state);
  DeviceArray<std::uint32_t> off(sys.list.offset, n + 1), idx(sys.list.index, sys.entries),
      own(sys.list.owner, sys.entries);
  DeviceArray<std::uint8_t> con(sys.list.contact, sys.entries);
  const Neighbours nb{off.get(), idx.get(), con.get(), own.get()};
  const State s = d.view();
  const int key = (sys.hertz ? 1 : 0) + (sys.slit ? 2 : 0);
  switch (key) {
    case 0: force_kernel<false, false><<<grid_for(n), block_size>>>(p, s, nb); break;
    case 1: force_kernel<true, false><<<grid_for(n), block_size>>>(p, s, nb); break;
    case 2: force_kernel<false, true><<<grid_for(n), block_size>>>(p, s, nb); break;
    default: force_kernel<true, true><<<grid_for(n), block_size>>>(p, s, nb); break;
  }
  check(cudaGetLastError(), "force kernel launch");
  check(cudaDeviceSynchronize(), "force kernel");
  d.ax.copy_out(ax);
  d.ay.copy_out(ay);
  d.az.copy_out(az);
}

void neighbours(const HostSystem& sys, const ForceParams& p, double rc,
                std::vector<std::uint32_t>& offset, std::vector<std::uint32_t>& index) {
  const std::uint32_t n = sys.state.n;
  const std::size_t cells = static_cast<std::size_t>(sys.grid.nx) * sys.grid.ny;
  DeviceState d(sys.state);
  DeviceArray<std::uint32_t> start(sys.grid.start, cells + 1);
  CellGrid g = sys.grid;
  g.start = start.get();
  DeviceArray<std::uint32_t> counts(n), dummy(1);
  neighbour_kernel<false><<<grid_for(n), block_size>>>(p, d.view(), g, rc * rc, nullptr,
                                                       counts.get(), nullptr);
  check(cudaGetLastError(), "count kernel launch");
  check(cudaDeviceSynchronize(), "count kernel");
  std::vector<std::uint32_t> c(n);
  counts.copy_out(c.data());
  offset.assign(n + 1, 0);
  for (std::uint32_t i = 0; i < n; ++i) offset[i + 1] = offset[i] + c[i];
  DeviceArray<std::uint32_t> off(offset.data(), n + 1), idx(offset[n]);
  neighbour_kernel<true><<<grid_for(n), block_size>>>(p, d.view(), g, rc * rc, off.get(), nullptr,
                                                      idx.get());
  check(cudaGetLastError(), "fill kernel launch");
  check(cudaDeviceSynchronize(), "fill kernel");
  index.resize(offset[n]);
  idx.copy_out(index.data());
}

std::uint32_t drift(const HostSystem& sys, double dt, double half_dt, double limit2,
                    std::vector<double>& pos, std::vector<double>& vel,
                    std::vector<double>& pred) {
  const std::uint32_t n = sys.state.n;
  DeviceState d(sys.state);
  DeviceArray<std::uint32_t> flags(n);
  drift_kernel<<<grid_for(n), block_size>>>(d.view(), dt, half_dt, limit2, flags.get());
  check(cudaGetLastError(), "drift kernel launch");
  check(cudaDeviceSynchronize(), "drift kernel");
  pos.resize(3 * std::size_t{n});
  vel.resize(3 * std::size_t{n});
  pred.resize(3 * std::size_t{n});
  d.x.copy_out(pos.data());
  d.y.copy_out(pos.data() + n);
  d.z.copy_out(pos.data() + 2 * n);
  d.vx.copy_out(vel.data());
  d.vy.copy_out(vel.data() + n);
  d.vz.copy_out(vel.data() + 2 * n);
  d.px.copy_out(pred.data());
  d.py.copy_out(pred.data() + n);
  d.pz.copy_out(pred.data() + 2 * n);
  std::vector<std::uint32_t> f(n);
  flags.copy_out(f.data());
  std::uint32_t flagged = 0;
  for (std::uint32_t v : f) flagged += v;
  return flagged;
}

}  // namespace shaker::soft::cuda
