#pragma once
/// \file
/// In-place renumbering of per-sphere arrays. Renumbering (sorting spheres by cell, every
/// 50 N events at large N) must not allocate copies of the large arrays: in a long run the
/// freed copies fragment the heap and the process keeps their memory (at L = 400, A3 the
/// peak RSS grew by 30 % over 28 million events before this).

#include <cstdint>
#include <utility>
#include <vector>

namespace shaker::edmd {

/// v_new[k] = v_old[order[k]] for a permutation `order`, cycle by cycle with one element held
/// aside; `done` is scratch (resized to v.size()).
template <class Vector>
void permute_in_place(Vector& v, const std::vector<std::uint32_t>& order,
                      std::vector<std::uint8_t>& done) {
  const std::size_t n = v.size();
  done.assign(n, 0);
  for (std::size_t start = 0; start < n; ++start) {
    if (done[start]) continue;
    auto held = std::move(v[start]);
    std::size_t k = start;
    for (std::size_t from = order[k]; from != start; from = order[k]) {
      v[k] = std::move(v[from]);
      done[k] = 1;
      k = from;
    }
    v[k] = std::move(held);
    done[k] = 1;
  }
}

}  // namespace shaker::edmd
