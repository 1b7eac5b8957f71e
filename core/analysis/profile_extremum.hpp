#pragma once
/// \file
/// Significant extrema of a noisy profile y(r) whose bins carry correlated errors (h(r, t) on
/// wide bins, with the covariance of its ensemble mean): the correlation length r_E and
/// magnitude h_E of a front are the vertex of a local quadratic fit at the rightmost
/// significant extremum beyond the liquid structure.
///
/// Method, for every local extremum of y smoothed over +-`smooth_bins` bins at r > r_min, from
/// the right:
///  1. its width: the half-height points of the smoothed profile on both sides (where it falls
///     to half the extremum's value, or changes sign); the fit half window w is
///     width_factor times the mean half width at half height, and spans >= min_points bins;
///  2. a least-squares quadratic y = a + b u + c u^2 (u = r - centre) over |u| <= w with
///     weights proportional to each bin's extent in r (the continuous fit over the window,
///     symmetric about its centre: inverse-variance weights, which grow with r on widening
///     bins, would pull the vertex of a symmetric peak outward), re-centred on its vertex up
///     to three times; like every quadratic fit of a skewed peak its vertex is biased by
///     about -(y'''/y'') w^2 / 10 toward the side that falls more slowly;
///  3. errors of the vertex r_E = centre - b/(2c) and h_E = a - b^2/(4c) from the whole
///     covariance C of the window's bins propagated through the linear fit (the "sandwich"
///     Cov(a, b, c) = A C A^T with A the fit's linear map): neighbouring bins of a fluid's
///     h(r) share noise, which the diagonal weights alone would count as independent; the
///     vertex, a ratio of coefficients, gets the larger of the first-order error and half the
///     16-84 % range of a parametric bootstrap of (a, b, c) (heavy tails where the
///     curvature is known to a few errors only);
///  4. it is significant when the curvature has the extremum's sign by >= curvature_sigma
///     errors, the vertex lies inside the window, and h_E differs from 0 by >= n_sigma errors
///     with the sign of the extremum (a maximum above 0, a minimum below: the extrema of a
///     change such as h(r, t) - h_I(r), which vanishes without a quench).
/// Candidates inside an accepted extremum's window are skipped. A pure-noise profile gives
/// an extremum with probability of about (number of candidates) x P(|z| > n_sigma): below
/// 1 % at the default 4 (tests/test_profile_extremum.cpp plants fronts in correlated noise).

#include <cstddef>
#include <span>
#include <vector>

namespace shaker::analysis {

struct ExtremumSearch {
  double r_min = 5.0;           ///< only beyond the liquid structure (units of r)
  double n_sigma = 4.0;         ///< significance of h_E
  double curvature_sigma = 1.0;  ///< significance of the curvature's sign
  double width_factor = 1.0;    ///< fit half window / half width at half height
  std::size_t min_points = 5;   ///< bins in a fit window, at least
  std::size_t smooth_bins = 1;  ///< running mean over +-smooth_bins bins to find candidates
  int bootstrap = 400;          ///< parametric bootstrap draws for the vertex errors (0: none)
};

struct ProfileExtremum {
  bool is_maximum = false;
  double r = 0.0, r_error = 0.0;  ///< vertex r_E and its error
  double h = 0.0, h_error = 0.0;  ///< h_E at the vertex and its error
  double significance = 0.0;      ///< |h_E| / its error
  double half_window = 0.0;       ///< half width of the fit window (units of r)
  double chi2 = 0.0;              ///< of the fit with the diagonal weights
  std::size_t points = 0;         ///< bins in the fit window
};

/// Every significant extremum, rightmost first. `covariance` is row-major n x n (n =
/// r.size()), positive on the diagonal; `r` ascending.
std::vector<ProfileExtremum> significant_extrema(std::span<const double> r,
                                                 std::span<const double> y,
                                                 std::span<const double> covariance,
                                                 const ExtremumSearch& search = {});

}  // namespace shaker::analysis
