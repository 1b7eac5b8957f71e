#include "core/analysis/profile_extremum.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <stdexcept>

namespace shaker::analysis {

namespace {

struct Vertex {
  double r, r_error, h, h_error, curvature, curvature_error, chi2;
  std::size_t points, left, right;  ///< bins in the window, and on each side of the vertex
};

/// Weighted quadratic over |r - centre| <= w with the sandwich covariance (file comment).
std::optional<Vertex> fit_vertex(std::span<const double> r, std::span<const double> y,
                                 std::span<const double> cov, double centre, double w,
                                 int bootstrap) {
  const std::size_t n = r.size();
  std::vector<std::size_t> idx;
  for (std::size_t j = 0; j < n; ++j)
    if (std::abs(r[j] - centre) <= w) idx.push_back(j);
  const std::size_t m = idx.size();
  if (m < 4) return std::nullopt;
  Eigen::MatrixXd x(m, 3), c(m, m);
  Eigen::VectorXd yy(m), wt(m);
  for (std::size_t a = 0; a < m; ++a) {
    const double u = r[idx[a]] - centre;
    x.row(a) << 1.0, u, u * u;
    yy(a) = y[idx[a]];
    for (std::size_t b = 0; b < m; ++b) c(a, b) = cov[idx[a] * n + idx[b]];
    // Weights proportional to the bin's extent in r: the fit is then the continuous least
    // squares over the window, symmetric about its centre, so the vertex of a symmetric peak
    // is unbiased however the bins widen and whatever their errors (inverse-variance weights
    // grow with r on wide bins and pull the vertex outward). The errors still come from the
    // full covariance.
    const std::size_t j = idx[a];
    const double lo = j > 0 ? r[j - 1] : r[j] - (r[j + 1] - r[j]);
    const double hi = j + 1 < n ? r[j + 1] : r[j] + (r[j] - r[j - 1]);
    wt(a) = 0.5 * (hi - lo);
  }
  const Eigen::MatrixXd xtw = x.transpose() * wt.asDiagonal();
  const Eigen::Matrix3d normal = xtw * x;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(normal);
  if (!lu.isInvertible()) return std::nullopt;
  const Eigen::MatrixXd map = lu.inverse() * xtw;  // 3 x m: theta = map y
  const Eigen::Vector3d th = map * yy;
  const Eigen::Matrix3d cth = map * c * map.transpose();
  const double a0 = th(0), b = th(1), c2 = th(2);
  if (c2 == 0.0) return std::nullopt;
  const double u = -b / (2.0 * c2);
  const Eigen::Vector3d gr(0.0, -1.0 / (2.0 * c2), b / (2.0 * c2 * c2));
  const Eigen::Vector3d gh(1.0, -b / (2.0 * c2), b * b / (4.0 * c2 * c2));
  Vertex v;
  v.r = centre + u;
  v.h = a0 - b * b / (4.0 * c2);
  v.r_error = std::sqrt(std::max(0.0, double(gr.transpose() * cth * gr)));
  v.h_error = std::sqrt(std::max(0.0, double(gh.transpose() * cth * gh)));
  if (bootstrap > 0) {
    // The vertex is a ratio of fitted coefficients: where the curvature is known to a few
    // errors only, its distribution has heavy tails that first-order propagation misses.
    // Parametric bootstrap: coefficient draws from N(theta, Cov theta) (exact for a fit that
    // is linear in the data), vertices clamped to the window (a draw without an extremum
    // there says the extremum could be anywhere in it), errors = half the 16-84 % range.
    Eigen::LLT<Eigen::Matrix3d> llt(cth);
    if (llt.info() == Eigen::Success) {
      const Eigen::Matrix3d l = llt.matrixL();
      std::mt19937_64 rng(0x5eed5eedULL ^ static_cast<std::uint64_t>(m));
      std::normal_distribution<double> g;
      std::vector<double> rs, hs;
      for (int k = 0; k < bootstrap; ++k) {
        const Eigen::Vector3d z(g(rng), g(rng), g(rng));
        const Eigen::Vector3d d = th + l * z;
        const bool same_sign = d(2) * c2 > 0;
        const double uu = same_sign ? std::clamp(-d(1) / (2.0 * d(2)), -w, w) : (g(rng) > 0 ? w : -w);
        rs.push_back(centre + uu);
        hs.push_back(d(0) + d(1) * uu + d(2) * uu * uu);
      }
      auto half_range = [](std::vector<double>& x) {
        std::sort(x.begin(), x.end());
        const std::size_t n = x.size();
        return 0.5 * (x[static_cast<std::size_t>(0.84 * (n - 1))] -
                      x[static_cast<std::size_t>(0.16 * (n - 1))]);
      };
      v.r_error = std::max(v.r_error, half_range(rs));
      v.h_error = std::max(v.h_error, half_range(hs));
    }
  }
  v.curvature = c2;
  v.curvature_error = std::sqrt(std::max(0.0, cth(2, 2)));
  const Eigen::VectorXd res = yy - x * th;
  // chi^2 of the fit against the bins' own errors (diagonal).
  v.chi2 = res.cwiseProduct(res).cwiseQuotient(c.diagonal()).sum();
  v.points = m;
  v.left = v.right = 0;
  for (std::size_t j : idx) (r[j] < v.r ? v.left : v.right)++;
  return v;
}

/// Where the smoothed profile s falls to half of s[i] (or changes sign), walking from i in
/// direction dir; linear interpolation between bins, the profile's end if it never does.
double half_height(std::span<const double> r, const std::vector<double>& s, std::size_t i, int dir) {
  const double half = 0.5 * s[i];
  std::size_t j = i;
  while (true) {
    const bool at_end = dir < 0 ? j == 0 : j + 1 == s.size();
    if (at_end) return r[j];
    const std::size_t k = dir < 0 ? j - 1 : j + 1;
    const bool inside = half > 0 ? s[k] > half : s[k] < half;
    if (!inside) {
      const double f = (s[j] - half) / (s[j] - s[k]);
      return r[j] + std::clamp(f, 0.0, 1.0) * (r[k] - r[j]);
    }
    j = k;
  }
}

}  // namespace

std::vector<ProfileExtremum> significant_extrema(std::span<const double> r,
                                                 std::span<const double> y,
                                                 std::span<const double> covariance,
                                                 const ExtremumSearch& o) {
  const std::size_t n = r.size();
  if (y.size() != n || covariance.size() != n * n)
    throw std::invalid_argument("significant_extrema: r, y and covariance sizes differ");
  std::vector<ProfileExtremum> out;
  if (n < 5) return out;
  for (std::size_t i = 0; i < n; ++i)
    if (!(covariance[i * n + i] > 0))
      throw std::invalid_argument("significant_extrema: covariance diagonal must be > 0");
  std::vector<double> s(n);
  const std::size_t m = o.smooth_bins;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i >= m ? i - m : 0, b = std::min(n - 1, i + m);
    double sum = 0;
    for (std::size_t j = a; j <= b; ++j) sum += y[j];
    s[i] = sum / double(b - a + 1);
  }
  for (std::size_t i = n - 1; i-- > 1;) {
    if (!(r[i] > o.r_min)) break;
    const bool is_max = s[i] > 0 && s[i] >= s[i - 1] && s[i] >= s[i + 1];
    const bool is_min = s[i] < 0 && s[i] <= s[i - 1] && s[i] <= s[i + 1];
    if (!is_max && !is_min) continue;
    bool covered = false;
    for (const auto& e : out) covered = covered || std::abs(r[i] - e.r) <= e.half_window;
    if (covered) continue;
    // Fit half window from the extremum's own width, at least min_points bins.
    const double hw = 0.5 * (half_height(r, s, i, +1) - half_height(r, s, i, -1));
    const std::size_t k = (o.min_points + 1) / 2;
    const double span_min = 0.5 * (r[std::min(n - 1, i + k)] - r[i >= k ? i - k : 0]);
    const double w = std::max(o.width_factor * hw, span_min);
    double centre = r[i];
    std::optional<Vertex> v;
    for (int pass = 0; pass < 4; ++pass) {
      v = fit_vertex(r, y, covariance, centre, w, 0);
      if (!v || std::abs(v->r - centre) > w) break;
      if (std::abs(v->r - centre) < 0.05 * w) break;
      centre = v->r;
    }
    if (v && std::abs(v->r - centre) <= w) v = fit_vertex(r, y, covariance, centre, w, o.bootstrap);
    if (!v || std::abs(v->r - centre) > w || v->left < 2 || v->right < 2) continue;
    if (!(v->r > o.r_min)) continue;
    const bool curvature_ok = is_max ? v->curvature < -o.curvature_sigma * v->curvature_error
                                     : v->curvature > o.curvature_sigma * v->curvature_error;
    const bool value_ok = is_max ? v->h > o.n_sigma * v->h_error : v->h < -o.n_sigma * v->h_error;
    if (!curvature_ok || !value_ok || !(v->h_error > 0)) continue;
    ProfileExtremum e;
    e.is_maximum = is_max;
    e.r = v->r;
    e.r_error = v->r_error;
    e.h = v->h;
    e.h_error = v->h_error;
    e.significance = std::abs(v->h) / v->h_error;
    e.half_window = w;
    e.chi2 = v->chi2;
    e.points = v->points;
    out.push_back(e);
  }
  std::sort(out.begin(), out.end(),
            [](const ProfileExtremum& a, const ProfileExtremum& b) { return a.r > b.r; });
  return out;
}

}  // namespace shaker::analysis
