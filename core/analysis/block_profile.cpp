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

}  // namespace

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
    t.chi2 = nan;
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
  t.chi2 = r.dot(ldlt.solve(r)) * (double(n) - q - 2.0) / (double(n) - 1.0);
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
    t.chi2 = nan;
    return t;
  }
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
  moments(grouped(s, groups), mean, cov);
  const double q = static_cast<double>(groups);
  t.chi2 = mean.dot(cov.ldlt().solve(mean)) * (double(n) - q - 2.0) / (double(n) - 1.0);
  t.dof = groups;
  t.groups = groups;
  return t;
}

}  // namespace shaker::analysis
