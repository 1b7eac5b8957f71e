#include "core/analysis/fits.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace shaker::analysis {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

void check_sizes(std::span<const double> x, std::span<const double> y,
                 std::span<const double> sigma, std::size_t min_points, const char* who) {
  if (x.size() != y.size() || (!sigma.empty() && sigma.size() != x.size())) {
    throw std::invalid_argument(std::string(who) + ": x, y and sigma must have equal sizes");
  }
  if (x.size() < min_points) {
    throw std::invalid_argument(std::string(who) + ": too few points");
  }
  for (double s : sigma) {
    if (!(s > 0.0)) throw std::invalid_argument(std::string(who) + ": sigma must be > 0");
  }
}

/// Weighted linear least squares y = X c. Returns c, the covariance (J^T W J)^-1 (scaled by
/// chi2/dof when no sigmas were given, i.e. errors from the scatter) and chi2.
struct LinearSolve {
  Eigen::VectorXd c;
  Eigen::MatrixXd cov;
  double chi2 = 0.0;
  std::size_t dof = 0;
};
LinearSolve solve_weighted(const Eigen::MatrixXd& design, const Eigen::VectorXd& y,
                           std::span<const double> sigma) {
  const auto n = design.rows();
  Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
  for (Eigen::Index i = 0; i < Eigen::Index(sigma.size()); ++i) w(i) = 1.0 / (sigma[i] * sigma[i]);
  const Eigen::MatrixXd a = design.transpose() * w.asDiagonal() * design;
  const Eigen::VectorXd rhs = design.transpose() * (w.asDiagonal() * y);
  // LDLT of the small normal matrix; the columns are centred by the callers, so the normal
  // equations are well conditioned.
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(a);
  LinearSolve out;
  out.c = ldlt.solve(rhs);
  out.cov = ldlt.solve(Eigen::MatrixXd::Identity(a.rows(), a.cols()));
  const Eigen::VectorXd res = y - design * out.c;
  out.chi2 = res.cwiseProduct(res).dot(w);
  out.dof = std::size_t(n) > std::size_t(a.rows()) ? std::size_t(n - a.rows()) : 0;
  if (sigma.empty() && out.dof > 0) out.cov *= out.chi2 / double(out.dof);
  return out;
}

// ---------------------------------------------------------------- Levenberg-Marquardt

/// Model value and gradient with respect to the three parameters.
using ModelFn = double (*)(double t, const Vec3& p, Vec3& grad);

double exponential_model(double t, const Vec3& p, Vec3& grad) {
  const double e = std::exp(-t / p(2));
  grad << 1.0 - e, e, (p(1) - p(0)) * e * t / (p(2) * p(2));
  return p(0) + (p(1) - p(0)) * e;
}

double haff_model(double t, const Vec3& p, Vec3& grad) {
  const double s = 1.0 + t / p(2);
  const double f = 1.0 / (s * s);
  grad << 1.0, f, 2.0 * p(1) * t / (p(2) * p(2) * s * s * s);
  return p(0) + p(1) * f;
}

double chi2_of(std::span<const double> t, std::span<const double> y, std::span<const double> w,
               ModelFn model, const Vec3& p) {
  Vec3 g;
  double c = 0.0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double r = y[i] - model(t[i], p, g);
    c += w[i] * r * r;
  }
  return c;
}

/// Levenberg-Marquardt with Marquardt's diagonal scaling; parameter 2 (a time scale) must stay
/// positive, steps leaving that domain are rejected like uphill steps.
RelaxationFit levenberg_marquardt(std::span<const double> t, std::span<const double> y,
                                  std::span<const double> sigma, ModelFn model, Vec3 p,
                                  RelaxationModel kind) {
  const std::size_t n = t.size();
  std::vector<double> w(n, 1.0);
  for (std::size_t i = 0; i < sigma.size(); ++i) w[i] = 1.0 / (sigma[i] * sigma[i]);
  double lambda = 1e-3;
  double chi2 = chi2_of(t, y, w, model, p);
  bool converged = false;
  Mat3 a;
  for (int iter = 0; iter < 500 && !converged; ++iter) {
    a.setZero();
    Vec3 b = Vec3::Zero(), g;
    for (std::size_t i = 0; i < n; ++i) {
      const double r = y[i] - model(t[i], p, g);
      a.noalias() += w[i] * g * g.transpose();
      b += w[i] * r * g;
    }
    bool accepted = false;
    while (lambda < 1e16) {
      Mat3 damped = a;
      damped.diagonal() *= 1.0 + lambda;
      const Vec3 step = damped.ldlt().solve(b);
      const Vec3 trial = p + step;
      const double c = trial(2) > 0.0 && trial.allFinite()
                           ? chi2_of(t, y, w, model, trial)
                           : std::numeric_limits<double>::infinity();
      if (c <= chi2) {
        const bool tiny = (chi2 - c) <= 1e-14 * (chi2 + 1e-300) ||
                          step.cwiseAbs().maxCoeff() <= 1e-12 * (p.cwiseAbs().maxCoeff() + 1e-300);
        p = trial;
        chi2 = c;
        lambda = std::max(lambda * 0.1, 1e-12);
        accepted = true;
        converged = tiny;
        break;
      }
      lambda *= 10.0;
    }
    if (!accepted) converged = true;  // no downhill step left at any damping: a minimum
  }
  RelaxationFit fit;
  fit.model = kind;
  fit.chi2 = chi2;
  fit.dof = n > 3 ? n - 3 : 0;
  fit.aic = chi2 + 2.0 * 3.0;
  fit.converged = converged && p.allFinite();
  // Covariance at the optimum: (J^T W J)^-1, scaled by chi2/dof without given errors.
  a.setZero();
  Vec3 g;
  for (std::size_t i = 0; i < n; ++i) {
    model(t[i], p, g);
    a.noalias() += w[i] * g * g.transpose();
  }
  Mat3 cov = a.completeOrthogonalDecomposition().pseudoInverse();
  if (sigma.empty() && fit.dof > 0) cov *= chi2 / double(fit.dof);
  for (int i = 0; i < 3; ++i) {
    fit.p[i] = p(i);
    fit.p_error[i] = std::sqrt(std::max(0.0, cov(i, i)));
    for (int j = 0; j < 3; ++j) fit.covariance[i][j] = cov(i, j);
  }
  return fit;
}

/// Data-driven starting values: Y_inf from the last 10 %, the amplitude from the first point,
/// the time scale from the first time the deviation falls below `fraction` of its start.
Vec3 starting_values(std::span<const double> t, std::span<const double> y, double fraction) {
  const std::size_t n = t.size();
  const std::size_t tail = std::max<std::size_t>(1, n / 10);
  double y_inf = 0.0;
  for (std::size_t i = n - tail; i < n; ++i) y_inf += y[i];
  y_inf /= double(tail);
  const double amp = y[0] - y_inf;
  double scale = (t[n - 1] - t[0]) / 3.0;
  for (std::size_t i = 1; i < n; ++i) {
    if (std::abs(y[i] - y_inf) <= fraction * std::abs(amp)) {
      scale = std::max(t[i] - t[0], 1e-12 * std::abs(t[n - 1] - t[0]) + 1e-300);
      break;
    }
  }
  return {y_inf, amp, scale};
}

RelaxationFit best_of_starts(std::span<const double> t, std::span<const double> y,
                             std::span<const double> sigma, ModelFn model, RelaxationModel kind,
                             Vec3 start) {
  RelaxationFit best;
  best.chi2 = std::numeric_limits<double>::infinity();
  for (double m : {1.0, 0.3, 3.0, 0.1, 10.0}) {
    Vec3 p0 = start;
    p0(2) *= m;
    const RelaxationFit f = levenberg_marquardt(t, y, sigma, model, p0, kind);
    if (f.converged && f.chi2 < best.chi2) best = f;
  }
  if (!std::isfinite(best.chi2)) best = levenberg_marquardt(t, y, sigma, model, start, kind);
  return best;
}

double interpolate(std::span<const double> t, std::span<const double> y, double x) {
  if (x <= t.front()) return y.front();
  if (x >= t.back()) return y.back();
  const auto it = std::upper_bound(t.begin(), t.end(), x);
  const std::size_t j = std::size_t(it - t.begin());
  const double f = (x - t[j - 1]) / (t[j] - t[j - 1]);
  return y[j - 1] + f * (y[j] - y[j - 1]);
}

/// Trapezoid time averages <u> and <u^2> of u(t) = Y(t/s_t, L)/Y(t, inf) over [0, t_F].
struct Moments {
  double m1 = 0.0, m2 = 0.0;
};
Moments collapse_moments(std::span<const double> t_l, std::span<const double> y_l,
                         std::span<const double> t_inf, std::span<const double> y_inf,
                         double t_final, double s_t, std::size_t n_time) {
  Moments m;
  const std::size_t n = std::max<std::size_t>(n_time, 2);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = t_final * double(k) / double(n - 1);
    const double u = interpolate(t_l, y_l, t / s_t) / interpolate(t_inf, y_inf, t);
    const double wk = (k == 0 || k == n - 1) ? 0.5 : 1.0;
    m.m1 += wk * u;
    m.m2 += wk * u * u;
  }
  m.m1 /= double(n - 1);
  m.m2 /= double(n - 1);
  return m;
}

}  // namespace

LinearFit fit_linear(std::span<const double> x, std::span<const double> y,
                     std::span<const double> sigma) {
  check_sizes(x, y, sigma, 2, "fit_linear");
  // Centre x at its mean so that the normal equations are well conditioned, then shift back.
  double xm = 0.0;
  for (double v : x) xm += v;
  xm /= double(x.size());
  Eigen::MatrixXd design(x.size(), 2);
  Eigen::VectorXd yy(y.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    design(i, 0) = 1.0;
    design(i, 1) = x[i] - xm;
    yy(i) = y[i];
  }
  const LinearSolve s = solve_weighted(design, yy, sigma);
  LinearFit fit;
  // a = c0 - xm c1: propagate the centred covariance with the Jacobian [[1, -xm], [0, 1]].
  Eigen::Matrix2d jac;
  jac << 1.0, -xm, 0.0, 1.0;
  const Eigen::Matrix2d cov = jac * s.cov * jac.transpose();
  fit.a = s.c(0) - xm * s.c(1);
  fit.b = s.c(1);
  fit.a_error = std::sqrt(std::max(0.0, cov(0, 0)));
  fit.b_error = std::sqrt(std::max(0.0, cov(1, 1)));
  fit.cov_ab = cov(0, 1);
  fit.chi2 = s.chi2;
  fit.dof = s.dof;
  return fit;
}

FiniteSizeFit fit_finite_size(std::span<const double> lx, std::span<const double> y,
                              std::span<const double> sigma_y, double sigma_d) {
  check_sizes(lx, y, sigma_y, 2, "fit_finite_size");
  std::vector<double> u(lx.size());
  for (std::size_t i = 0; i < lx.size(); ++i) u[i] = sigma_d / lx[i];
  const LinearFit lin = fit_linear(u, y, sigma_y);
  FiniteSizeFit fit;
  fit.y_bulk = lin.a;
  fit.y_bulk_error = lin.a_error;
  fit.a = lin.b / lin.a;
  // a_Y = B/A: gradient (-B/A^2, 1/A) with respect to (A, B).
  const double ga = -lin.b / (lin.a * lin.a), gb = 1.0 / lin.a;
  const double var = ga * ga * lin.a_error * lin.a_error + gb * gb * lin.b_error * lin.b_error +
                     2.0 * ga * gb * lin.cov_ab;
  fit.a_error = std::sqrt(std::max(0.0, var));
  // cov(A, B/A) = ga var(A) + gb cov(A, B).
  fit.cov = ga * lin.a_error * lin.a_error + gb * lin.cov_ab;
  fit.chi2 = lin.chi2;
  fit.dof = lin.dof;
  return fit;
}

double relaxation_value(const RelaxationFit& fit, double t) {
  const Vec3 p(fit.p[0], fit.p[1], fit.p[2]);
  Vec3 g;
  return fit.model == RelaxationModel::exponential ? exponential_model(t, p, g)
                                                   : haff_model(t, p, g);
}

RelaxationFit fit_exponential(std::span<const double> t, std::span<const double> y,
                              std::span<const double> sigma) {
  check_sizes(t, y, sigma, 4, "fit_exponential");
  Vec3 s = starting_values(t, y, 1.0 / std::numbers::e);
  s(1) += s(0);  // the exponential law is parametrised by Y_0, not by the amplitude
  return best_of_starts(t, y, sigma, exponential_model, RelaxationModel::exponential, s);
}

RelaxationFit fit_haff(std::span<const double> t, std::span<const double> y,
                       std::span<const double> sigma) {
  check_sizes(t, y, sigma, 4, "fit_haff");
  // Haff's law falls to 1/4 of its amplitude at t = t0: (1 + t/t0)^2 = 4.
  return best_of_starts(t, y, sigma, haff_model, RelaxationModel::haff,
                        starting_values(t, y, 0.25));
}

RelaxationChoice classify_relaxation(std::span<const double> t, std::span<const double> y,
                                     std::span<const double> sigma) {
  RelaxationChoice c;
  c.exponential = fit_exponential(t, y, sigma);
  c.haff = fit_haff(t, y, sigma);
  const bool exp_better = c.exponential.aic <= c.haff.aic;
  c.best = exp_better ? RelaxationModel::exponential : RelaxationModel::haff;
  c.delta_aic = std::abs(c.exponential.aic - c.haff.aic);
  return c;
}

Extremum rightmost_extremum(std::span<const double> r, std::span<const double> h,
                            std::span<const double> h_error, double r_min, double half_width,
                            double n_sigma) {
  check_sizes(r, h, h_error, 3, "rightmost_extremum");
  const std::size_t n = r.size();
  // Running mean over |r_j - r_i| <= half_width and its error (independent bins).
  std::vector<double> s(n), se(n);
  std::vector<std::size_t> lo(n), hi(n);
  for (std::size_t i = 0, a = 0, b = 0; i < n; ++i) {
    while (r[a] < r[i] - half_width) ++a;
    while (b + 1 < n && r[b + 1] <= r[i] + half_width) ++b;
    lo[i] = a;
    hi[i] = b;
    double sum = 0.0, var = 0.0;
    for (std::size_t j = a; j <= b; ++j) {
      sum += h[j];
      if (!h_error.empty()) var += h_error[j] * h_error[j];
    }
    const double m = double(b - a + 1);
    s[i] = sum / m;
    se[i] = std::sqrt(var) / m;
  }
  Extremum out;
  std::size_t cand = n;
  for (std::size_t i = n; i-- > 0 && r[i] > r_min;) {
    // The window must reach at least half_width/2 to both sides: at the ends of the data a
    // running mean of a few points is too noisy to be a candidate (and cannot be fitted).
    if (r[i] - r[lo[i]] < 0.5 * half_width || r[hi[i]] - r[i] < 0.5 * half_width) continue;
    bool is_max = s[i] > n_sigma * se[i], is_min = s[i] < -n_sigma * se[i];
    for (std::size_t j = lo[i]; j <= hi[i] && (is_max || is_min); ++j) {
      is_max = is_max && s[i] >= s[j];
      is_min = is_min && s[i] <= s[j];
    }
    if (is_max || is_min) {
      cand = i;
      out.is_maximum = is_max;
      break;
    }
  }
  if (cand == n) return out;
  // Local quadratic h = c0 + c1 u + c2 u^2, u = r - centre; vertex u* = -c1/(2 c2). Re-centre
  // the window on the vertex so the fit is symmetric about the extremum (removes the cubic bias).
  double centre = r[cand];
  for (int pass = 0; pass < 4; ++pass) {
    std::vector<std::size_t> idx;
    for (std::size_t j = 0; j < n; ++j) {
      if (std::abs(r[j] - centre) <= half_width) idx.push_back(j);
    }
    if (idx.size() < 4) return out;
    Eigen::MatrixXd design(idx.size(), 3);
    Eigen::VectorXd yy(idx.size());
    std::vector<double> sg;
    for (std::size_t k = 0; k < idx.size(); ++k) {
      const double u = r[idx[k]] - centre;
      design.row(k) << 1.0, u, u * u;
      yy(k) = h[idx[k]];
      if (!h_error.empty()) sg.push_back(h_error[idx[k]]);
    }
    const LinearSolve f = solve_weighted(design, yy, sg);
    const double c0 = f.c(0), c1 = f.c(1), c2 = f.c(2);
    if ((out.is_maximum && !(c2 < 0.0)) || (!out.is_maximum && !(c2 > 0.0))) return out;
    const double u_star = -c1 / (2.0 * c2);
    if (std::abs(u_star) > half_width) return out;
    const Eigen::Vector3d gr(0.0, -1.0 / (2.0 * c2), c1 / (2.0 * c2 * c2));
    const Eigen::Vector3d gh(1.0, -c1 / (2.0 * c2), c1 * c1 / (4.0 * c2 * c2));
    out.r = centre + u_star;
    out.h = c0 - c1 * c1 / (4.0 * c2);
    out.r_error = std::sqrt(std::max(0.0, double(gr.transpose() * f.cov * gr)));
    out.h_error = std::sqrt(std::max(0.0, double(gh.transpose() * f.cov * gh)));
    out.found = true;
    const double spacing = (r[n - 1] - r[0]) / double(n - 1);
    if (std::abs(u_star) < 0.5 * spacing) break;
    centre = out.r;
  }
  return out;
}

PowerLawFit fit_power_law(std::span<const double> x, std::span<const double> y,
                          std::span<const double> sigma_y, double x_min, double x_max) {
  check_sizes(x, y, sigma_y, 0, "fit_power_law");
  std::vector<double> lx, ly, ls;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] < x_min || x[i] > x_max) continue;
    if (!(x[i] > 0.0) || !(y[i] > 0.0)) {
      throw std::invalid_argument("fit_power_law: x and y must be > 0 in the window");
    }
    lx.push_back(std::log(x[i]));
    ly.push_back(std::log(y[i]));
    if (!sigma_y.empty()) ls.push_back(sigma_y[i] / y[i]);
  }
  const LinearFit lin = fit_linear(lx, ly, ls);
  PowerLawFit fit;
  fit.exponent = lin.b;
  fit.exponent_error = lin.b_error;
  fit.prefactor = std::exp(lin.a);
  fit.prefactor_error = fit.prefactor * lin.a_error;
  fit.chi2 = lin.chi2;
  fit.dof = lin.dof;
  return fit;
}

double collapse_error(std::span<const double> t_l, std::span<const double> y_l,
                      std::span<const double> t_inf, std::span<const double> y_inf, double t_final,
                      double s_t, double s_y, std::size_t n_time) {
  // E = <(u/s_Y - 1)^2> = <u^2>/s_Y^2 - 2 <u>/s_Y + 1 with the trapezoid time average.
  const Moments m = collapse_moments(t_l, y_l, t_inf, y_inf, t_final, s_t, n_time);
  return m.m2 / (s_y * s_y) - 2.0 * m.m1 / s_y + 1.0;
}

CollapseFit fit_scaling_collapse(std::span<const double> t_l, std::span<const double> y_l,
                                 std::span<const double> t_inf, std::span<const double> y_inf,
                                 const CollapseOptions& o) {
  if (t_l.size() != y_l.size() || t_inf.size() != y_inf.size() || t_l.size() < 2 ||
      t_inf.size() < 2 || !(o.t_final > 0.0) || !(o.s_t_min > 0.0) || !(o.s_t_max > o.s_t_min)) {
    throw std::invalid_argument("fit_scaling_collapse: bad series or options");
  }
  // Profile over s_Y in closed form: E_min(s_t) = 1 - <u>^2/<u^2> at s_Y = <u^2>/<u>.
  auto profile = [&](double s_t) {
    const Moments m = collapse_moments(t_l, y_l, t_inf, y_inf, o.t_final, s_t, o.n_time);
    return 1.0 - m.m1 * m.m1 / m.m2;
  };
  const std::size_t n = std::max<std::size_t>(o.n_scan, 3);
  const double l0 = std::log(o.s_t_min), l1 = std::log(o.s_t_max);
  std::size_t best = 0;
  double e_best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    const double e = profile(std::exp(l0 + (l1 - l0) * double(i) / double(n - 1)));
    if (e < e_best) {
      e_best = e;
      best = i;
    }
  }
  // Golden-section refinement in ln s_t between the grid neighbours of the best node.
  double a = l0 + (l1 - l0) * double(best > 0 ? best - 1 : 0) / double(n - 1);
  double b = l0 + (l1 - l0) * double(std::min(best + 1, n - 1)) / double(n - 1);
  const double gr = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 60; ++it) {
    const double c = b - gr * (b - a), d = a + gr * (b - a);
    if (profile(std::exp(c)) < profile(std::exp(d)))
      b = d;
    else
      a = c;
  }
  CollapseFit fit;
  fit.s_t = std::exp(0.5 * (a + b));
  const Moments m = collapse_moments(t_l, y_l, t_inf, y_inf, o.t_final, fit.s_t, o.n_time);
  fit.s_y = m.m2 / m.m1;
  fit.e_min = std::max(0.0, 1.0 - m.m1 * m.m1 / m.m2);
  if (fit.e_min == 0.0) return fit;
  // sigma_s_Y: E(1/x) = m2 x^2 - 2 m1 x + 1 = 2 E_min has roots x = (m1 +- sqrt(m2 E_min))/m2.
  const double root = std::sqrt(m.m2 * fit.e_min);
  fit.s_y_error = 0.5 * std::abs(m.m2 / (m.m1 - root) - m.m2 / (m.m1 + root));
  // sigma_s_t: bracket and bisect E(s_t +- delta, s_Y*) = 2 E_min on each side.
  const double target = 2.0 * fit.e_min;
  auto e_at = [&](double s_t) {
    return collapse_error(t_l, y_l, t_inf, y_inf, o.t_final, s_t, fit.s_y, o.n_time);
  };
  double sum = 0.0;
  for (double dir : {1.0, -1.0}) {
    double inner = 0.0, outer = 1e-3 * fit.s_t;
    while (e_at(fit.s_t + dir * outer) < target && outer < 0.99 * fit.s_t) {
      inner = outer;
      outer = std::min(2.0 * outer, 0.99 * fit.s_t);
    }
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (inner + outer);
      (e_at(fit.s_t + dir * mid) < target ? inner : outer) = mid;
    }
    sum += 0.5 * (inner + outer);
  }
  fit.s_t_error = 0.5 * sum;
  return fit;
}

double brownian_r_d(double d_f, double t) {
  return std::sqrt(4.0 * d_f * t);
}

double brownian_h(double r, double t, double s_i, double s_f, double rho, double d_f) {
  const double rd2 = 4.0 * d_f * t;
  // (2 pi r_D^2)^{d/2} with d = 2.
  return (s_i - s_f) / rho * std::exp(-r * r / (2.0 * rd2)) / (2.0 * std::numbers::pi * rd2);
}

double brownian_h_at_r_d(double t, double s_i, double s_f, double rho, double d_f) {
  const double rd2 = 4.0 * d_f * t;
  return (s_i - s_f) / (rho * std::sqrt(std::numbers::e) * 2.0 * std::numbers::pi * rd2);
}

}  // namespace shaker::analysis
