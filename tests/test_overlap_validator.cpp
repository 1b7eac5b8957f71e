// The overlap validator (core/edmd/overlap_validator.hpp) that checks every event-driven run:
// planted overlaps and penetrations are found with their depth, pairs across the periodic
// seams count in a bulk box and not across a slit's walls, and on random configurations the
// cell-binned result equals an all-pairs reference.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/edmd/overlap_validator.hpp"
#include "core/scene/scene_toml.hpp"

using namespace shaker;

namespace {

Scene scene(const std::string& geometry_toml) {
  return parse_scene("[geometry]\n" + geometry_toml + "\n[particles]\nN = 2\n", "test", {});
}

ParticleSnapshot spheres(std::initializer_list<std::array<double, 3>> xyz) {
  ParticleSnapshot p;
  p.resize(xyz.size());
  std::size_t k = 0;
  for (const auto& r : xyz) {
    p.x[k] = r[0];
    p.y[k] = r[1];
    p.z[k] = r[2];
    ++k;
  }
  return p;
}

/// All pairs, minimum image in the periodic directions: the obviously correct definition.
double all_pairs_overlap(const ParticleSnapshot& p, const Scene& s, double off) {
  const bool slit = s.geometry == Geometry::slit;
  const double sigma = s.diameter;
  double worst = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    worst = std::max({worst, (-0.5 * s.Lz + 0.5 * sigma + off) - p.z[i],
                      p.z[i] - (0.5 * s.Lz - 0.5 * sigma + off)});
    if (slit) worst = std::max({worst, 0.5 * sigma - p.x[i], p.x[i] - (s.Lx - 0.5 * sigma)});
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j];
      if (!slit) dx -= s.Lx * std::nearbyint(dx / s.Lx);
      dy -= s.Ly * std::nearbyint(dy / s.Ly);
      const double dz = p.z[i] - p.z[j];
      worst = std::max(worst, sigma - std::sqrt(dx * dx + dy * dy + dz * dz));
    }
  }
  return worst;
}

}  // namespace

TEST(OverlapValidator, FindsAPairOverlapAcrossThePeriodicSeams) {
  const Scene bulk = scene("kind = \"bulk\"\nL = 10.0");
  // 0.9 sigma apart through the x = 0 seam, and (separately) through the y = 0 seam.
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(spheres({{0.2, 5.0, 0.0}, {9.3, 5.0, 0.0}}), bulk, 0.0),
              0.1, 1e-12);
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(spheres({{5.0, 9.9, 0.0}, {5.0, 0.6, 0.1}}), bulk, 0.0),
              1.0 - std::sqrt(0.7 * 0.7 + 0.01), 1e-12);
  // Touching exactly is no overlap; apart is none either.
  EXPECT_LE(edmd::max_hard_sphere_overlap(spheres({{3.0, 3.0, 0.0}, {4.0, 3.0, 0.0}}), bulk, 0.0),
            1e-15);
  EXPECT_EQ(edmd::max_hard_sphere_overlap(spheres({{3.0, 3.0, 0.0}, {5.0, 3.0, 0.0}}), bulk, 0.0),
            0.0);
}

TEST(OverlapValidator, ASlitHasNoSeamInXButWalls) {
  const Scene slit = scene("kind = \"slit\"\nLx = 10.0\nLy = 10.0");
  // The same two spheres as across the bulk seam: 9.1 sigma apart in a slit, no pair overlap,
  // but the first one is 0.3 sigma into the wall at x = 0 (its centre must stay >= 0.5).
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(spheres({{0.2, 5.0, 0.0}, {9.3, 5.0, 0.0}}), slit, 0.0),
              0.3, 1e-12);
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(spheres({{0.5, 5.0, 0.0}, {9.6, 5.0, 0.0}}), slit, 0.0),
              0.1, 1e-12);  // the far wall
}

TEST(OverlapValidator, MeasuresPlatePenetrationAtThePlatesOffset) {
  const Scene bulk = scene("kind = \"bulk\"\nL = 10.0\nLz = 2.0");
  // Centres may range over [-0.5, 0.5] + offset.
  const ParticleSnapshot p = spheres({{2.0, 2.0, -0.45}, {6.0, 6.0, 0.2}});
  EXPECT_EQ(edmd::max_hard_sphere_overlap(p, bulk, 0.0), 0.0);
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(p, bulk, 0.04), 0.0, 1e-15);   // plates up: still in
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(p, bulk, 0.07), 0.02, 1e-12);  // the bottom plate reaches it
  EXPECT_NEAR(edmd::max_hard_sphere_overlap(p, bulk, -0.4), 0.1, 1e-12);   // the top plate comes down
}

TEST(OverlapValidator, EqualsTheAllPairsReferenceOnRandomConfigurations) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (const std::string g : {"kind = \"bulk\"\nL = 12.0", "kind = \"slit\"\nLx = 7.5\nLy = 13.0",
                              "kind = \"bulk\"\nL = 3.0"}) {
    const Scene s = scene(g);
    for (int trial = 0; trial < 20; ++trial) {
      ParticleSnapshot p;
      p.resize(120);
      for (std::size_t i = 0; i < p.size(); ++i) {
        p.x[i] = s.Lx * u(rng);
        p.y[i] = s.Ly * u(rng);
        p.z[i] = 1.1 * (u(rng) - 0.5);  // some slightly through a plate
      }
      const double off = 0.05 * (u(rng) - 0.5);
      EXPECT_EQ(edmd::max_hard_sphere_overlap(p, s, off), all_pairs_overlap(p, s, off)) << g;
    }
  }
}
