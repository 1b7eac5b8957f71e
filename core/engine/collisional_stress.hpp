#pragma once
/// \file
/// The collisional part of the pressure tensor in bins of x, by the Irving-Kirkwood rule
/// (Irving & Kirkwood 1950, for impulsive forces): a collision that gives sphere i the
/// impulse dp_i, with r_ij the separation of the two points between which that impulse is
/// transmitted, carries x-momentum dp_ix r_ijx (and y-momentum dp_iy r_ijy) across every
/// plane the segment from r_j to r_i crosses. Bin b of width h receives the fraction f_b of
/// the segment's x-extent that lies in it (all in one bin when r_ijx = 0):
///
///   P^c_aa(bin b) = (1 / (A_bin dt)) sum_collisions dp_ia r_ija f_b,   A_bin = Ly h, a = x, y,
///
/// and sum_b f_b = 1, so the bins add up to the collisional virial sum_PP dp_i . r_ij of P_int.
/// Pairs: r_ij = r_i - r_j between the centres (minimum image in a periodic box). Side walls:
/// the wall's impulse acts at the contact point on its surface (x = 0 or Lx) and reaches the
/// centre (x = sigma/2 or Lx - sigma/2) along the segment between them, so it is deposited on
/// that segment with r_x = x_i - x_wall; this fills the strips next to the walls that no centre
/// reaches, and with it momentum balance makes the total P_xx(x) uniform up to the walls
/// (docs/analysis.md, "Stress profile").
///
/// Engines add into one of these when an observer attaches it (Engine::collect_collisional_
/// stress); the hot collision rules only test a null pointer when none is attached.

#include <vector>

namespace shaker {

class CollisionalStressBins {
 public:
  CollisionalStressBins() = default;
  /// `bins` equal bins over [0, Lx); `periodic`: a segment that leaves [0, Lx) re-enters on
  /// the other side (bulk); otherwise positions are clamped to the first / last bin (slit).
  CollisionalStressBins(int bins, double Lx, bool periodic);

  /// Deposits the weights (w_xx, w_yy) = (dp_ix r_ijx, dp_iy r_ijy) on the segment from
  /// x_from to x_from + r_x, split over the bins in proportion to its x-extent in each.
  void add_segment(double x_from, double r_x, double w_xx, double w_yy);

  void clear();
  /// Adds another deposit of the same binning (throws std::invalid_argument otherwise).
  CollisionalStressBins& operator+=(const CollisionalStressBins& other);

  int bins() const { return static_cast<int>(xx_.size()); }
  double length() const { return lx_; }
  bool periodic() const { return periodic_; }
  /// Sums of w_xx f_b and w_yy f_b per bin (momentum times length; divide by A_bin dt).
  const std::vector<double>& xx() const { return xx_; }
  const std::vector<double>& yy() const { return yy_; }

 private:
  double lx_ = 0.0, inv_h_ = 0.0;
  bool periodic_ = false;
  std::vector<double> xx_, yy_;
};

}  // namespace shaker
