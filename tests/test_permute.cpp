// In-place renumbering (core/edmd/permute.hpp) against the copying definition
// v_new[k] = v_old[order[k]], for random permutations including fixed points, one long cycle
// and many short ones.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include "core/edmd/permute.hpp"

TEST(PermuteInPlace, EqualsTheCopyingPermutation) {
  std::mt19937_64 rng(3);
  std::vector<std::uint8_t> done;
  for (const std::size_t n : {0u, 1u, 2u, 3u, 17u, 1000u, 65537u}) {
    for (int kind = 0; kind < 3; ++kind) {
      std::vector<std::uint32_t> order(n);
      std::iota(order.begin(), order.end(), 0u);
      if (kind == 0) std::shuffle(order.begin(), order.end(), rng);  // random cycles
      if (kind == 1 && n > 1)
        std::rotate(order.begin(), order.begin() + 1, order.end());  // one cycle
      if (kind == 2)  // pairs swapped: n/2 cycles of two, a fixed point if n is odd
        for (std::size_t k = 0; k + 1 < n; k += 2) std::swap(order[k], order[k + 1]);
      std::vector<double> v(n);
      for (double& x : v) x = std::uniform_real_distribution<double>(-1.0, 1.0)(rng);
      std::vector<double> expected(n);
      for (std::size_t k = 0; k < n; ++k) expected[k] = v[order[k]];
      shaker::edmd::permute_in_place(v, order, done);
      EXPECT_EQ(v, expected) << "n = " << n << ", kind " << kind;
    }
  }
}
