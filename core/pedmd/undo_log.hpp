#pragma once
/// \file
/// Copy-on-first-write journal of one window: the record and plan of every sphere a domain
/// modifies, as they were at the start of the window. Restoring it puts the domain back at the
/// window start (the rare rollback after a failed exactness check, docs/parallel.md). The two
/// rarer changes (a sphere dropped at the halo edge, a periodic image count) go to side logs,
/// so the common entry is just the two records, written with streaming stores: a window's
/// journal is megabytes that are almost never read back, and should not evict the sphere data.

#include <emmintrin.h>

#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "core/edmd/sphere.hpp"

namespace shaker::pedmd {

struct alignas(16) UndoEntry {
  static constexpr std::size_t plan_bytes = sizeof(edmd::Plan);
  static constexpr std::size_t chunks = (sizeof(edmd::Sphere) + plan_bytes + sizeof(std::uint32_t) + 15) / 16;
  unsigned char bytes[16 * chunks];

  std::uint32_t index() const {
    std::uint32_t i;
    std::memcpy(&i, bytes + sizeof(edmd::Sphere) + plan_bytes, sizeof i);
    return i;
  }
  void read(edmd::Sphere& s, edmd::Plan& p) const {
    std::memcpy(&s, bytes, sizeof s);
    std::memcpy(&p, bytes + sizeof s, plan_bytes);
  }
};

/// The journal of one window: entries appended with streaming stores into storage that is
/// never value-initialised (a std::vector would zero each entry first, through the cache).
class Journal {
 public:
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  void clear() { size_ = 0; }
  const UndoEntry* begin() const { return data_.get(); }
  const UndoEntry* end() const { return data_.get() + size_; }

  void append(const edmd::Sphere& s, const edmd::Plan& p, std::uint32_t i) {
    if (size_ == capacity_) grow();
    auto* dst = reinterpret_cast<__m128i*>(data_[size_++].bytes);
    if constexpr (sizeof(edmd::Plan) == 72 && UndoEntry::chunks == 9) {
      // The usual layout: 4 aligned chunks of the sphere, 4 of the plan, then its last 8 bytes
      // with the index, straight from the records (which the event is about to modify).
      const auto* sp = reinterpret_cast<const __m128i*>(&s);
      const auto* pp = reinterpret_cast<const unsigned char*>(&p);
      for (int k = 0; k < 4; ++k) _mm_stream_si128(dst + k, _mm_load_si128(sp + k));
      for (int k = 0; k < 4; ++k)
        _mm_stream_si128(dst + 4 + k, _mm_loadu_si128(reinterpret_cast<const __m128i*>(pp + 16 * k)));
      std::uint64_t tail;
      std::memcpy(&tail, pp + 64, sizeof tail);
      _mm_stream_si128(dst + 8, _mm_set_epi64x(static_cast<long long>(i), static_cast<long long>(tail)));
    } else {
      alignas(16) unsigned char tmp[16 * UndoEntry::chunks] = {};
      std::memcpy(tmp, &s, sizeof s);
      std::memcpy(tmp + sizeof s, &p, UndoEntry::plan_bytes);
      std::memcpy(tmp + sizeof s + UndoEntry::plan_bytes, &i, sizeof i);
      for (std::size_t k = 0; k < UndoEntry::chunks; ++k)
        _mm_stream_si128(dst + k, _mm_load_si128(reinterpret_cast<const __m128i*>(tmp + 16 * k)));
    }
  }

 private:
  void grow() {
    const std::size_t cap = capacity_ ? 2 * capacity_ : 4096;
    std::unique_ptr<UndoEntry[]> bigger(new UndoEntry[cap]);  // default-initialised: no writes
    _mm_sfence();
    if (size_) std::memcpy(bigger.get(), data_.get(), size_ * sizeof(UndoEntry));
    data_ = std::move(bigger);
    capacity_ = cap;
  }
  std::unique_ptr<UndoEntry[]> data_;
  std::size_t size_ = 0, capacity_ = 0;
};

/// A periodic wrap changed a sphere's image counts; their values before it.
struct ImageUndo {
  std::uint32_t index;
  std::int32_t image_x, image_y;
};

}  // namespace shaker::pedmd
