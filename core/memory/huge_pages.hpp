#pragma once
/// \file
/// Memory for the large per-sphere and per-cell arrays, backed by transparent huge pages
/// where the kernel allows them (Linux THP in "madvise" mode, Debian's default).
///
/// Why: an event touches a dozen records spread over all of an 80 000-sphere box's arrays
/// (~17 MB): with 4 kB pages that is ~4 000 pages, far more than the TLB holds, and in a VM
/// every TLB miss walks two page tables. 2 MB pages cover the arrays with a few entries: 0.97x
/// the time at L = 400, A3 in alternating runs (docs/benchmarks.md). Fresh memory of that size
/// also takes one page fault per 2 MB instead of per 4 kB on first touch.

#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

namespace shaker::memory {

inline constexpr std::size_t kHugePage = std::size_t{2} << 20;
/// Blocks from this size on get huge pages (rounded up to whole 2 MB pages, which leaves less
/// than 2 MB, and no more than the block itself, unused); smaller ones come from operator new.
inline constexpr std::size_t kHugeThreshold = std::size_t{1} << 20;

/// `bytes` rounded up to whole huge pages, 2 MB-aligned, advised for huge pages (advisory:
/// without THP it is ordinary memory). Release with std::free.
inline void* allocate_huge(std::size_t bytes) {
  // A request that cannot be rounded up (beyond the largest object) is refused, as new would.
  if (bytes > static_cast<std::size_t>(std::numeric_limits<std::ptrdiff_t>::max()) - kHugePage)
    throw std::bad_alloc();
  const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, rounded, MADV_HUGEPAGE);
#endif
  return p;
}

/// std::allocator's contract, with allocate_huge for blocks of kHugeThreshold or more.
template <class T>
struct HugePageAllocator {
  using value_type = T;
  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}

  T* allocate(std::size_t n) {
    if (n > std::numeric_limits<std::size_t>::max() / sizeof(T)) throw std::bad_array_new_length();
    const std::size_t bytes = n * sizeof(T);
    if (bytes >= kHugeThreshold) return static_cast<T*>(allocate_huge(bytes));
    return static_cast<T*>(::operator new(bytes, std::align_val_t{alignof(T)}));
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) >= kHugeThreshold)
      std::free(p);
    else
      ::operator delete(p, std::align_val_t{alignof(T)});
  }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const noexcept {
    return true;
  }
};

/// A std::vector on huge pages once it holds 1 MB or more.
template <class T>
using huge_vector = std::vector<T, HugePageAllocator<T>>;

}  // namespace shaker::memory
