#include "core/analysis/block_profile.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

namespace shaker::analysis {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

std::size_t columns(const std::vector<std::vector<double>>& s) { return s.empty() ? 0 : s[0].size(); }

/// The bins merged into `groups` contiguous groups of near-equal size, each the mean of its
/// bins (equal bin widths: the mean is the profile over the wider bin).
Eigen::MatrixXd grouped(const std::vector<std::vector<double>>& s, std::size_t groups) {
  const std::size_t n = s.size(), p = columns(s);
  Eigen::MatrixXd y = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n),
                                            static_cast<Eigen::Index>(groups));
  for (std::size_t g = 0; g < groups; ++g) {
    const std::size_t lo = g * p / groups, hi = (g + 1) * p / groups;
    for (std::size_t k = 0; k < n; ++k) {
      double sum = 0;
      for (std::size_t b = lo; b < hi; ++b) sum += s[k][b];
      y(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(g)) = sum / double(hi - lo);
    }
  }
  return y;
}

std::size_t group_count(std::size_t n, std::size_t p, std::size_t max_groups) {
  const std::size_t by_blocks = n >= 4 ? (n - 4) / 2 : 0;
  return std::min({p, max_groups, by_blocks});
}

/// Mean of the rows and the covariance of that mean (sample covariance / n).
void moments(const Eigen::MatrixXd& y, Eigen::VectorXd& mean, Eigen::MatrixXd& cov_of_mean) {
  const double n = static_cast<double>(y.rows());
  mean = y.colwise().mean().transpose();
  const Eigen::MatrixXd d = y.rowwise() - mean.transpose();
  cov_of_mean = (d.transpose() * d) / ((n - 1.0) * n);
}

/// Continued fraction of I_x(a, b) (modified Lentz), converging for x < (a + 1)/(a + b + 2).
double beta_fraction(double a, double b, double x) {
  constexpr double tiny = 1e-300, eps = 1e-15;
  double c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
  d = std::abs(d) < tiny ? tiny : d;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 1000; ++m) {
    const double m2 = 2.0 * m;
    double num = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
    for (int step = 0; step < 2; ++step) {
      d = 1.0 + num * d;
      d = std::abs(d) < tiny ? tiny : d;
      c = 1.0 + num / c;
      c = std::abs(c) < tiny ? tiny : c;
      d = 1.0 / d;
      const double del = d * c;
      h *= del;
      if (step == 1 && std::abs(del - 1.0) < eps) return h;
      num = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
    }
  }
  return h;
}

/// The Hotelling p-value of T^2 for q dimensions and n samples.
double hotelling_p_value(double t2, double q, double n) {
  if (!(n > q) || !(q > 0)) return nan;
  return fisher_f_survival(t2 * (n - q) / ((n - 1.0) * q), q, n - q);
}

}  // namespace

double incomplete_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double front =
      std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) +
               b * std::log1p(-x));
  // The fraction converges fast on the side of the mean; use the symmetry on the other.
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_fraction(a, b, x) / a;
  return 1.0 - front * beta_fraction(b, a, 1.0 - x) / b;
}

double fisher_f_survival(double f, double d1, double d2) {
  if (!(f > 0)) return 1.0;
  return incomplete_beta(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * f));
}

BlockProfile block_profile(const std::vector<std::vector<double>>& s) {
  BlockProfile r;
  const std::size_t n = s.size(), p = columns(s);
  r.blocks = n;
  r.mean.assign(p, 0.0);
  r.error.assign(p, 0.0);
  if (n == 0 || p == 0) return r;
  std::vector<double> avg(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t b = 0; b < p; ++b) {
      r.mean[b] += s[k][b] / double(n);
      avg[k] += s[k][b] / double(p);
    }
  }
  double a = 0;
  for (double x : avg) a += x / double(n);
  r.bin_average = a;
  if (n < 2) return r;
  for (std::size_t b = 0; b < p; ++b) {
    double v = 0;
    for (std::size_t k = 0; k < n; ++k) v += (s[k][b] - r.mean[b]) * (s[k][b] - r.mean[b]);
    r.error[b] = std::sqrt(v / (double(n - 1) * double(n)));
  }
  double v = 0;
  for (double x : avg) v += (x - a) * (x - a);
  r.bin_average_error = std::sqrt(v / (double(n - 1) * double(n)));
  return r;
}

ProfileTest test_uniform(const std::vector<std::vector<double>>& s, std::size_t max_groups) {
  ProfileTest t;
  const std::size_t n = s.size(), p = columns(s);
  const BlockProfile bp = block_profile(s);
  // Diagonal chi2 of the weighted mean over all bins (ignores the covariance).
  double w = 0, wy = 0;
  bool weights = p > 0;
  for (std::size_t b = 0; b < p; ++b) weights = weights && bp.error[b] > 0;
  if (weights) {
    for (std::size_t b = 0; b < p; ++b) {
      w += 1 / (bp.error[b] * bp.error[b]);
      wy += bp.mean[b] / (bp.error[b] * bp.error[b]);
    }
    const double c = wy / w;
    for (std::size_t b = 0; b < p; ++b)
      t.chi2_diagonal += (bp.mean[b] - c) * (bp.mean[b] - c) / (bp.error[b] * bp.error[b]);
    t.dof_diagonal = p - 1;
  } else {
    t.chi2_diagonal = nan;
  }
  t.constant = bp.bin_average;
  t.constant_error = bp.bin_average_error;
  const std::size_t groups = group_count(n, p, max_groups);
  if (groups < 2) {
    t.chi2 = t.p_value = nan;
    return t;
  }
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
  moments(grouped(s, groups), mean, cov);
  const auto ldlt = cov.ldlt();
  const Eigen::VectorXd one = Eigen::VectorXd::Ones(static_cast<Eigen::Index>(groups));
  const Eigen::VectorXd ci1 = ldlt.solve(one);
  const double norm = one.dot(ci1);
  t.constant = ci1.dot(mean) / norm;
  t.constant_error = 1.0 / std::sqrt(norm);
  const Eigen::VectorXd r = mean - t.constant * one;
  const double q = static_cast<double>(groups - 1);
  const double t2 = r.dot(ldlt.solve(r));  // Hotelling's T^2 of the q contrasts
  t.chi2 = t2 * (double(n) - q - 2.0) / (double(n) - 1.0);
  t.p_value = hotelling_p_value(t2, q, double(n));
  t.dof = groups - 1;
  t.groups = groups;
  return t;
}

ProfileTest test_zero(const std::vector<std::vector<double>>& s, std::size_t max_groups) {
  ProfileTest t;
  const std::size_t n = s.size(), p = columns(s);
  const BlockProfile bp = block_profile(s);
  bool weights = p > 0;
  for (std::size_t b = 0; b < p; ++b) weights = weights && bp.error[b] > 0;
  if (weights) {
    for (std::size_t b = 0; b < p; ++b)
      t.chi2_diagonal += bp.mean[b] * bp.mean[b] / (bp.error[b] * bp.error[b]);
    t.dof_diagonal = p;
  } else {
    t.chi2_diagonal = nan;
  }
  t.constant = bp.bin_average;
  t.constant_error = bp.bin_average_error;
  const std::size_t groups = group_count(n, p, max_groups);
  if (groups < 1) {
    t.chi2 = t.p_value = nan;
    return t;
  }
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
  moments(grouped(s, groups), mean, cov);
  const double q = static_cast<double>(groups);
  const double t2 = mean.dot(cov.ldlt().solve(mean));
  t.chi2 = t2 * (double(n) - q - 2.0) / (double(n) - 1.0);
  t.p_value = hotelling_p_value(t2, q, double(n));
  t.dof = groups;
  t.groups = groups;
  return t;
}

}  // namespace shaker::analysis
