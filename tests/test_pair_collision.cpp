// Two-sphere collisions against the analytic result (docs/model.md "The model").
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <random>

#include "kernels/pair_collision.hpp"
#include "kernels/rounding.hpp"
#include "kernels/wall_contact.hpp"

using namespace shaker::kernels;

TEST(PairCollision, HeadOnTimeAndOutcome) {
  // Spheres 3 sigma apart (centres), closing at speed 2: contact when the gap of 2 closes.
  const double s = predict_pair_collision(-3, 0, 0, 2, 0, 0, 1.0);
  EXPECT_NEAR(s, 1.0, 1e-15);
  for (double e : {1.0, 0.95, 0.5}) {
    // At contact dr = (-1, 0, 0); velocities +1 and -1.
    const PairImpulse dv = pair_collision_impulse(-1, 0, 0, 2, 0, 0, e);
    const double v1 = 1 + dv.dvx, v2 = -1 - dv.dvx;
    EXPECT_NEAR(v1 + v2, 0.0, 1e-15);               // momentum
    EXPECT_NEAR(v2 - v1, e * 2.0, 1e-15);           // normal relative velocity reversed x e
    const double loss = 0.5 * (1 + 1) - 0.5 * (v1 * v1 + v2 * v2);
    EXPECT_NEAR(loss, (1 - e * e) * 0.5 * 0.5 * 4.0, 1e-14);  // (1-e^2) mu u_n^2 / 2, mu = 1/2
  }
}

TEST(PairCollision, MissesAndReceding) {
  EXPECT_EQ(predict_pair_collision(-3, 0, 0, -1, 0, 0, 1.0), never);   // receding
  EXPECT_EQ(predict_pair_collision(-3, 1.01, 0, 1, 0, 0, 1.0), never); // passes by
  EXPECT_NEAR(predict_pair_collision(-3, 0.99, 0, 1, 0, 0, 1.0), 3 - std::sqrt(1 - 0.99 * 0.99), 1e-12);
  EXPECT_EQ(predict_pair_collision(-0.999, 0, 0, 1, 0, 0, 1.0), 0.0);  // overlapping by roundoff
}

TEST(PairCollision, ObliqueRandomConservation) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 10000; ++k) {
    double nx = u(rng), ny = u(rng), nz = u(rng);
    const double r = std::sqrt(nx * nx + ny * ny + nz * nz);
    nx /= r; ny /= r; nz /= r;
    const double v1[3] = {u(rng), u(rng), u(rng)}, v2[3] = {u(rng), u(rng), u(rng)};
    const double uvec[3] = {v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]};
    const double un = uvec[0] * nx + uvec[1] * ny + uvec[2] * nz;
    if (un >= 0) continue;
    const double e = 0.5 + 0.5 * (k % 2);
    const PairImpulse dv = pair_collision_impulse(nx, ny, nz, uvec[0], uvec[1], uvec[2], e);
    double a[3] = {v1[0] + dv.dvx, v1[1] + dv.dvy, v1[2] + dv.dvz};
    double b[3] = {v2[0] - dv.dvx, v2[1] - dv.dvy, v2[2] - dv.dvz};
    double un_after = 0, e_before = 0, e_after = 0;
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(a[c] + b[c], v1[c] + v2[c], 1e-14);
      un_after += (a[c] - b[c]) * (c == 0 ? nx : c == 1 ? ny : nz);
      e_before += 0.5 * (v1[c] * v1[c] + v2[c] * v2[c]);
      e_after += 0.5 * (a[c] * a[c] + b[c] * b[c]);
    }
    EXPECT_NEAR(un_after, -e * un, 1e-13);
    EXPECT_NEAR(e_before - e_after, (1 - e * e) * 0.25 * un * un, 1e-13);
    // Tangential relative velocity unchanged.
    for (int c = 0; c < 3; ++c) {
      const double n[3] = {nx, ny, nz};
      EXPECT_NEAR((a[c] - b[c]) - un_after * n[c], uvec[c] - un * n[c], 1e-13);
    }
  }
}

TEST(PairCollision, WithGravityRelativeMotionIsStraight) {
  // Two spheres under gravity g = 1: positions r_i(t) = r_i + v_i t - t^2/2 e_z. The predicted
  // contact time from relative coordinates must match a direct check of |r1(t) - r2(t)| = 1.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2, 2);
  int hits = 0;
  for (int k = 0; k < 2000; ++k) {
    const double r1[3] = {0, 0, 0}, r2[3] = {u(rng) + 2.5, u(rng), u(rng)};
    const double v1[3] = {u(rng), u(rng), u(rng)}, v2[3] = {u(rng), u(rng), u(rng)};
    if (r2[0] * r2[0] + r2[1] * r2[1] + r2[2] * r2[2] <= 1.0) continue;  // start apart
    const double s = predict_pair_collision(r1[0] - r2[0], r1[1] - r2[1], r1[2] - r2[2],
                                            v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2], 1.0);
    if (s == never) continue;
    ++hits;
    double d2 = 0;
    for (int c = 0; c < 3; ++c) {
      const double g = c == 2 ? 0.5 * s * s : 0.0;
      const double a = r1[c] + v1[c] * s - g, b = r2[c] + v2[c] * s - g;
      d2 += (a - b) * (a - b);
    }
    EXPECT_NEAR(std::sqrt(d2), 1.0, 1e-10);
  }
  EXPECT_GT(hits, 50);
}

TEST(PairCollision, TwoStepPredictionIsTheOneStepOneToTheBit) {
  // The pair scans test every candidate with pair_approach / pair_can_touch and take the root
  // of those that can touch: that must be predict_pair_collision exactly, `never` where it
  // says none and the same bits elsewhere, for receding, passing, grazing, touching and
  // roundoff-overlapping pairs.
  using namespace shaker::kernels;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int touching = 0, overlapping = 0, missing = 0;
  for (int k = 0; k < 200000; ++k) {
    double dx = 3.0 * u(rng), dy = 3.0 * u(rng), dz = u(rng);
    if (k % 7 == 0) {  // on contact, or overlapping by roundoff
      const double r = std::sqrt(dx * dx + dy * dy + dz * dz) / (1.0 + 1e-15 * u(rng));
      dx /= r, dy /= r, dz /= r;
    }
    double ux = 5.0 * u(rng), uy = 5.0 * u(rng), uz = 5.0 * u(rng);
    if (k % 11 == 0) {  // grazing: velocity nearly perpendicular to the separation
      const double b = (dx * ux + dy * uy + dz * uz) / (dx * dx + dy * dy + dz * dz);
      ux -= b * dx * (1.0 + 1e-13 * u(rng)), uy -= b * dy, uz -= b * dz;
    }
    const double one = predict_pair_collision(dx, dy, dz, ux, uy, uz, 1.0);
    const PairApproach q = pair_approach(dx, dy, dz, ux, uy, uz, 1.0);
    ASSERT_EQ(pair_can_touch(q), one != never) << k;
    if (one == never) {
      ++missing;
      continue;
    }
    ASSERT_EQ(std::bit_cast<std::uint64_t>(pair_touch_time(q)), std::bit_cast<std::uint64_t>(one))
        << k;
    (one == 0.0 ? overlapping : touching) += 1;
  }
  EXPECT_GT(touching, 10000);
  EXPECT_GT(overlapping, 1000);
  EXPECT_GT(missing, 10000);
}

TEST(IntervalExit, TimeAndSideOfLinearExitsFromAnInterval) {
  using shaker::kernels::predict_interval_exit;
  std::uint8_t side = 9;
  EXPECT_DOUBLE_EQ(predict_interval_exit(0.25, 2.0, 0.0, 1.0, side), 0.375);
  EXPECT_EQ(side, 1);
  EXPECT_DOUBLE_EQ(predict_interval_exit(0.25, -0.5, 0.0, 1.0, side), 0.5);
  EXPECT_EQ(side, 0);
  EXPECT_EQ(predict_interval_exit(0.25, 0.0, 0.0, 1.0, side), shaker::kernels::never);
  EXPECT_EQ(side, 0);
  // On (or by roundoff past) the face it is heading for: exit now, never a negative time.
  EXPECT_EQ(predict_interval_exit(1.0 + 1e-15, 1.0, 0.0, 1.0, side), 0.0);
  EXPECT_EQ(predict_interval_exit(-1e-15, -1.0, 0.0, 1.0, side), 0.0);
  // ... and past the face behind it: the face ahead, as from inside.
  EXPECT_DOUBLE_EQ(predict_interval_exit(-1e-15, 2.0, 0.0, 1.0, side), (1.0 + 1e-15) / 2.0);
  EXPECT_EQ(side, 1);
  EXPECT_DOUBLE_EQ(predict_interval_exit(1.0 + 1e-15, -2.0, 0.0, 1.0, side), (1.0 + 1e-15) / 2.0);
  EXPECT_EQ(side, 0);
  // A slit's outermost cell has no face towards the wall (an infinite bound): never through it.
  EXPECT_EQ(predict_interval_exit(0.5, -1.0, -shaker::kernels::never, 1.0, side), shaker::kernels::never);
  EXPECT_EQ(predict_interval_exit(0.5, 1.0, 0.0, shaker::kernels::never, side), shaker::kernels::never);
  EXPECT_EQ(side, 1);
  EXPECT_DOUBLE_EQ(predict_interval_exit(0.5, 2.0, -shaker::kernels::never, 1.0, side), 0.25);
  EXPECT_DOUBLE_EQ(predict_interval_exit(0.5, -2.0, 0.0, shaker::kernels::never, side), 0.25);
}

TEST(IntervalExit, IsTheFaceAheadsTimeBitForBit) {
  // The kernel takes the larger of the two faces' times instead of selecting the face by the
  // sign of v (no branch on it): it must be (face ahead - x) / v to the bit, for x anywhere in
  // the interval and up to roundoff beyond it.
  using shaker::kernels::predict_interval_exit;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int k = 0; k < 100000; ++k) {
    const double lo = 10.0 * u(rng) - 5.0, hi = lo + 0.5 + 2.0 * u(rng);
    double x = lo + (hi - lo) * u(rng);
    if (k % 10 == 0) x = k % 20 == 0 ? lo - 1e-14 * u(rng) : hi + 1e-14 * u(rng);
    const double v = (u(rng) - 0.5) * std::pow(10.0, 6.0 * u(rng) - 3.0);
    std::uint8_t side = 9;
    const double s = predict_interval_exit(x, v, lo, hi, side);
    const double ahead = ((v > 0.0 ? hi : lo) - x) / v;
    const double expected = ahead > 0.0 ? ahead : 0.0;
    ASSERT_EQ(std::bit_cast<std::uint64_t>(s), std::bit_cast<std::uint64_t>(expected))
        << x << " " << v << " in [" << lo << ", " << hi << "]";
    ASSERT_EQ(side, v > 0.0 ? 1 : 0);
  }
}

TEST(Rounding, RoundNearestIsNearbyintAndTheMinimumImageIsTheNearest) {
  // The engines round without libm (kernels/rounding.hpp): it must be std::nearbyint's value
  // (ties to even) bit for bit over the range they use, and the minimum image must be the
  // image of d nearest to 0 (|image| <= L / 2).
  using shaker::kernels::minimum_image;
  using shaker::kernels::round_nearest;
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const double x : {0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49999999999999994, -0.49999999999999994,
                         1e15 + 0.5, -1e15 - 0.5, 2251799813685247.5, 0.0, -0.0})
    EXPECT_EQ(std::bit_cast<std::uint64_t>(round_nearest(x) + 0.0),
              std::bit_cast<std::uint64_t>(std::nearbyint(x) + 0.0))
        << x;
  for (int k = 0; k < 200000; ++k) {
    const double x = u(rng) * std::pow(10.0, 15.0 * std::abs(u(rng)));
    ASSERT_EQ(round_nearest(x), std::nearbyint(x)) << x;
    const double L = 1.0 + 400.0 * std::abs(u(rng));
    const double d = 1.5 * L * u(rng);
    const double image = minimum_image(d, L);
    ASSERT_LE(std::abs(image), 0.5 * L * (1.0 + 1e-15)) << d << " " << L;
    ASSERT_NEAR(std::nearbyint((d - image) / L) * L, d - image, 1e-12 * L) << d << " " << L;
    ASSERT_EQ(image, d - L * std::nearbyint(d / L)) << d << " " << L;
  }
}
