#pragma once
/// \file
/// Helpers shared by the FFT-based estimators (h(r), S(k), MSD): FFT-friendly sizes, the
/// zeroed, huge-page-backed grid buffers and the one lock of the FFTW planner.

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <new>

#include "core/memory/huge_pages.hpp"

namespace shaker::analysis::detail {

/// Smallest 2^a 3^b 5^c 7^d >= n (sizes FFTW transforms fastest).
inline std::size_t good_fft_size(std::size_t n) {
  for (std::size_t m = std::max<std::size_t>(n, 1);; ++m) {
    std::size_t k = m;
    for (std::size_t f : {2, 3, 5, 7}) {
      while (k % f == 0) k /= f;
    }
    if (k == 1) return m;
  }
}

/// Smallest even 2^a 3^b 5^c >= n: for 1-D transforms, where FFTW's codelets for a factor 7
/// or an odd complex-to-real length run 2-3 times slower per point (measured at n ~ 1000).
inline std::size_t fast_1d_fft_size(std::size_t n) {
  for (std::size_t m = std::max<std::size_t>(n, 2);; ++m) {
    if (m % 2 != 0) continue;
    std::size_t k = m;
    for (std::size_t f : {2, 3, 5}) {
      while (k % f == 0) k /= f;
    }
    if (k == 1) return m;
  }
}

struct AlignedFree {
  void operator()(double* p) const { std::free(p); }
};

/// Zeroed buffer of n doubles for an FFT grid (up to ~128 MB). Fresh memory of that size comes
/// from mmap and costs one page fault per 4 kB page on first touch, which in a VM was half of
/// the run time; huge pages (memory::allocate_huge) cut the faults 512-fold.
inline std::unique_ptr<double, AlignedFree> grid_buffer(std::size_t n) {
  std::unique_ptr<double, AlignedFree> buf(
      static_cast<double*>(memory::allocate_huge(n * sizeof(double))));
  std::fill(buf.get(), buf.get() + n, 0.0);
  return buf;
}

/// FFTW's planner (fftw_plan_* and fftw_destroy_plan) is not re-entrant, while fftw_execute
/// of an existing plan is thread-safe. Every planner call in shaker holds this lock, so the
/// estimators may run in several threads at once (one workspace per thread).
inline std::mutex& fftw_planner_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace shaker::analysis::detail
