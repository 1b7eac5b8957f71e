// Cost of one sphere-plate contact prediction (kernels/plate_contact.hpp), the engine's hottest
// transcendental kernel. Inputs are pre-generated, so only the kernel is timed; the counter
// "time_per_call" is the mean over the whole array (random order: branch prediction does not
// learn one case).
//   free:         sphere anywhere between the plates (z0 uniform in the band), vz ~ N(0, 1)
//   after_bottom: right after a bottom-plate collision, outgoing relative speed log-uniform in
//                 [1e-3, 1] (the most frequent call in a shaken bed)
// Typical inputs: Lz = 2 (z_lo = -0.5, z_hi = 0.5), omega = 50, g = 1, A in {0.002, 0.05}.
#include "kernels/plate_contact.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

namespace {

using namespace shaker::kernels;

struct Input {
  double t0, z0, vz;
  PlateDrive drive;
};

constexpr PlateGap kGap{-0.5, 0.5};
constexpr double kOmega = 50.0;
constexpr double kTwoPi = 6.283185307179586;
constexpr int kInputs = 1 << 16;

std::vector<Input> make_inputs(double A, bool after_bottom) {
  std::mt19937_64 rng(after_bottom ? 2 : 1);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  std::vector<Input> in;
  in.reserve(kInputs);
  while (static_cast<int>(in.size()) < kInputs) {
    Input x;
    x.drive = {A, kOmega, kTwoPi * U(rng)};
    x.t0 = 100.0 * U(rng);
    const double off = plate_offset(x.drive, x.t0);
    if (after_bottom) {
      x.z0 = kGap.z_lo + off;
      x.vz = plate_velocity(x.drive, x.t0) + std::pow(10.0, -3.0 * U(rng));
    } else {
      x.z0 = kGap.z_lo + off + 1e-6 + (kGap.z_hi - kGap.z_lo - 2e-6) * U(rng);
      x.vz = N(rng);
    }
    in.push_back(x);
  }
  return in;
}

void run(benchmark::State& state, double A, bool after_bottom) {
  const std::vector<Input> in = make_inputs(A, after_bottom);
  double sink = 0.0;
  for (auto _ : state) {
    for (const Input& x : in) {
      const PlateContact c = predict_plate_contact(x.t0, x.z0, x.vz, 1.0, x.t0, kGap, x.drive);
      sink += c.time;
    }
    benchmark::DoNotOptimize(sink);
  }
  // Mean iterations (safe steps) per call, for the record.
  long iterations = 0;
  for (const Input& x : in) {
    int it = 0;
    detail::predict_plate_contact_impl(x.t0, x.z0, x.vz, 1.0, x.t0, kGap, x.drive, it);
    iterations += it;
  }
  const double calls = static_cast<double>(state.iterations()) * in.size();
  state.SetItemsProcessed(static_cast<int64_t>(calls));
  // Seconds per call, printed with an SI prefix ("72.1n" = 72.1 ns per call).
  state.counters["time_per_call"] =
      benchmark::Counter(calls, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["iterations_per_call"] = static_cast<double>(iterations) / in.size();
}

void BM_PlateContact_Free_A0p002(benchmark::State& s) { run(s, 0.002, false); }
void BM_PlateContact_Free_A0p05(benchmark::State& s) { run(s, 0.05, false); }
void BM_PlateContact_AfterBottom_A0p002(benchmark::State& s) { run(s, 0.002, true); }
void BM_PlateContact_AfterBottom_A0p05(benchmark::State& s) { run(s, 0.05, true); }
BENCHMARK(BM_PlateContact_Free_A0p002);
BENCHMARK(BM_PlateContact_Free_A0p05);
BENCHMARK(BM_PlateContact_AfterBottom_A0p002);
BENCHMARK(BM_PlateContact_AfterBottom_A0p05);

}  // namespace

BENCHMARK_MAIN();
