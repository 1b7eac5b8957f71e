// The huge-page allocator of the engines' large arrays (core/memory/huge_pages.hpp).
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <new>
#include <numeric>

#include "core/edmd/sphere.hpp"
#include "core/memory/huge_pages.hpp"

using namespace shaker;

TEST(HugePages, LargeBlocksAreHugePageAligned) {
  // 80 000 sphere records (5 MB): the serial engine's array at L = 400.
  memory::huge_vector<edmd::Sphere> spheres(80000);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(spheres.data()) % memory::kHugePage, 0u);
  memory::huge_vector<std::uint32_t> heads(std::size_t{1} << 18);  // exactly 1 MB
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(heads.data()) % memory::kHugePage, 0u);
}

TEST(HugePages, SmallBlocksKeepTheirTypesAlignment) {
  memory::huge_vector<edmd::Sphere> few(3);  // alignas(64): one cache line per record
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(few.data()) % alignof(edmd::Sphere), 0u);
}

TEST(HugePages, VectorsKeepTheirValuesAcrossGrowthAndCopies) {
  // Growth crosses the threshold (small block -> huge block), and a copy allocates anew.
  memory::huge_vector<std::uint32_t> v;
  for (std::uint32_t k = 0; k < 600000; ++k) v.push_back(k);
  memory::huge_vector<std::uint32_t> w = v;
  std::uint64_t expected = 0;
  for (std::uint32_t k = 0; k < 600000; ++k) expected += k;
  EXPECT_EQ(std::accumulate(w.begin(), w.end(), std::uint64_t{0}), expected);
  w.resize(10);
  w.shrink_to_fit();  // back below the threshold: released through the matching path
  EXPECT_EQ(w[9], 9u);
}

TEST(HugePages, RequestsBeyondTheLargestObjectAreRefused) {
  // Rounding such a request up to whole huge pages would wrap around to a small block.
  memory::HugePageAllocator<double> doubles;
  EXPECT_THROW(static_cast<void>(doubles.allocate(std::numeric_limits<std::size_t>::max() / 4)),
               std::bad_array_new_length);
  EXPECT_THROW(memory::allocate_huge(std::numeric_limits<std::size_t>::max() - 1), std::bad_alloc);
}
