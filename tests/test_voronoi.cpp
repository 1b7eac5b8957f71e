// Voronoi areas tile the box; lattices give 1/rho for every cell, periodic and slit.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "core/analysis/voronoi_density.hpp"

namespace sa = shaker::analysis;

TEST(Voronoi, RandomAreasSumToBoxArea) {
  for (bool periodic : {true, false}) {
    const double lx = 37.0, ly = 53.0;
    std::mt19937_64 rng(periodic ? 1 : 2);
    std::uniform_real_distribution<double> ux(0.0, lx), uy(0.0, ly);
    std::vector<double> x, y;
    for (int i = 0; i < 1000; ++i) {
      x.push_back(ux(rng));
      y.push_back(uy(rng));
    }
    if (!periodic) {  // points on the walls are inside the slit
      x[0] = 0.0;
      x[1] = lx;
    }
    const auto a = sa::voronoi_areas(x, y, {.lx = lx, .ly = ly, .periodic_x = periodic});
    ASSERT_EQ(a.size(), x.size());
    const double sum = std::accumulate(a.begin(), a.end(), 0.0);
    EXPECT_NEAR(sum, lx * ly, 1e-9 * lx * ly) << "periodic = " << periodic;
  }
}

TEST(Voronoi, SquareLatticeCellsHaveAreaOneOverRho) {
  // Periodic rectangular lattice (spacings 1.25 x 0.8, rho = 1) shifted off the box edges and
  // by whole periods (positions outside the box are wrapped).
  std::vector<double> x, y;
  for (int i = 0; i < 16; ++i) {
    for (int j = 0; j < 25; ++j) {
      x.push_back(1.25 * i + 0.3 + (j % 3 == 0 ? 20.0 : 0.0));
      y.push_back(0.8 * j + 0.1 - (i % 2 == 0 ? 20.0 : 0.0));
    }
  }
  const auto d = sa::voronoi_density(x, y, {.lx = 20.0, .ly = 20.0});
  for (double v : d) EXPECT_NEAR(v, 1.0, 1e-9);
  // Slit: a lattice at half a spacing from the walls has every cell of area 1/rho too.
  x.clear();
  y.clear();
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 20; ++j) {
      x.push_back(i + 0.5);
      y.push_back(j + 0.5);
    }
  }
  const auto a = sa::voronoi_areas(x, y, {.lx = 8.0, .ly = 20.0, .periodic_x = false});
  for (double v : a) EXPECT_NEAR(v, 1.0, 1e-9);
}

TEST(Voronoi, TriangularLatticeCellsAreHexagons) {
  const int nx = 20, ny = 24;  // ny even: the staggered rows close periodically
  const double a = 1.1, h = a * std::sqrt(3.0) / 2.0;
  std::vector<double> x, y;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      x.push_back(a * (i + 0.5 * (j % 2)));
      y.push_back(h * j);
    }
  }
  const auto areas = sa::voronoi_areas(x, y, {.lx = a * nx, .ly = h * ny});
  for (double v : areas) EXPECT_NEAR(v, a * h, 1e-9);
}

TEST(Voronoi, RejectsPointsOutsideTheSlit) {
  std::vector<double> x{1.0, 2.0, 11.0}, y{1.0, 2.0, 3.0};
  EXPECT_THROW(sa::voronoi_areas(x, y, {.lx = 10.0, .ly = 10.0, .periodic_x = false}),
               std::invalid_argument);
}
