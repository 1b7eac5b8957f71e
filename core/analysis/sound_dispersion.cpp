#include "core/analysis/sound_dispersion.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace shaker::analysis {

double relaxation_phase_velocity(double k, double c_0, double c_inf, double gamma) {
  c_0 = std::abs(c_0);
  c_inf = std::abs(c_inf);
  const double delta = c_inf * c_inf - c_0 * c_0;
  // f(c) = c^2 - c_0^2 - delta x^2 / (1 + x^2): f(c_0) and f(c_inf) have opposite signs.
  auto f = [&](double c) {
    const double x = c * k / gamma, x2 = x * x;
    return c * c - c_0 * c_0 - delta * x2 / (1.0 + x2);
  };
  double lo = std::min(c_0, c_inf), hi = std::max(c_0, c_inf);
  if (hi - lo <= 1e-15 * hi) return hi;
  // c_0 = 0: c = 0 solves (D) trivially; the sound branch is c^2 (1 + x^2) = delta x^2, i.e.
  // c^2 = c_inf^2 - (gamma/k)^2 (no propagating root where that is negative).
  if (c_0 == 0) return k > 0 ? std::sqrt(std::max(0.0, delta - gamma * gamma / (k * k))) : 0.0;
  double f_lo = f(lo);
  if (f_lo == 0) return lo;
  if (f(hi) == 0) return hi;
  for (int i = 0; i < 100 && hi - lo > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi), fm = f(mid);
    if ((fm < 0) == (f_lo < 0)) {
      lo = mid;
      f_lo = fm;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

namespace {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;

/// Parameters p = (c_0^2, delta), c_inf^2 = c_0^2 + delta, both >= 0. In these the model is
/// nearly linear (Re c^2 is linear in them at fixed omega tau) and its derivatives stay finite
/// at c_0 = 0, so an unconstrained c_0 (a small box, all shells at omega tau >> 1) shows as a
/// large error of c_0^2 instead of a singular covariance. delta >= 0 is the stability of the
/// steady state (c_inf < c_0 would make Im c^2 > 0, a growing wave).
double c_0_of(const Vec2& p) { return std::sqrt(p(0)); }
double c_inf_of(const Vec2& p) { return std::sqrt(p(0) + p(1)); }

struct Problem {
  std::span<const double> k, c, s;
  double gamma;
  double model(double kk, const Vec2& p) const {
    return relaxation_phase_velocity(kk, c_0_of(p), c_inf_of(p), gamma);
  }
  double chi2(const Vec2& p) const {
    double sum = 0;
    for (std::size_t i = 0; i < k.size(); ++i) {
      const double r = (c[i] - model(k[i], p)) / s[i];
      sum += r * r;
    }
    return sum;
  }
  /// J^T W J and J^T W r by central differences of the model (it is smooth in c_0, c_inf).
  void normal(const Vec2& p, Mat2& a, Vec2& b) const {
    a.setZero();
    b.setZero();
    for (std::size_t i = 0; i < k.size(); ++i) {
      Vec2 g;
      for (int j = 0; j < 2; ++j) {
        // One-sided at the boundary p_j = 0 (the model is not defined below it).
        const double h = 1e-6 * std::max(std::abs(p(j)), 1e-3 * (p(0) + p(1)) + 1e-12);
        Vec2 pp = p, pm = p;
        pp(j) += h;
        pm(j) = std::max(0.0, pm(j) - h);
        g(j) = (model(k[i], pp) - model(k[i], pm)) / (pp(j) - pm(j));
      }
      const double w = 1.0 / (s[i] * s[i]);
      const double r = c[i] - model(k[i], p);
      a.noalias() += w * g * g.transpose();
      b += w * r * g;
    }
  }
};

struct Solution {
  Vec2 p;
  Mat2 cov;
  double chi2 = 0;
  bool converged = false;
};

Solution levenberg_marquardt(const Problem& pr, Vec2 p) {
  double lambda = 1e-3, chi2 = pr.chi2(p);
  bool converged = false;
  Mat2 a;
  Vec2 b;
  for (int iter = 0; iter < 300 && !converged; ++iter) {
    pr.normal(p, a, b);
    bool accepted = false;
    while (lambda < 1e16) {
      Mat2 damped = a;
      damped.diagonal() *= 1.0 + lambda;
      Vec2 step = damped.ldlt().solve(b);
      // Active set: a parameter at its bound (0) that the step would push below it stays
      // there, and the other one takes the one-dimensional step.
      for (int j = 0; j < 2; ++j)
        if (p(j) == 0 && step(j) < 0) {
          const int o = 1 - j;
          step(j) = 0;
          step(o) = b(o) / damped(o, o);
        }
      const Vec2 trial = (p + step).cwiseMax(0.0);  // c_0^2 >= 0, delta >= 0
      const double c = trial.allFinite() ? pr.chi2(trial) : std::numeric_limits<double>::infinity();
      if (c <= chi2) {
        // The move actually made (a step into c_0^2 < 0 is cut at the bound, where a best
        // fit with c_0^2 = 0 then stays).
        converged = chi2 - c <= 1e-12 * (chi2 + 1e-300) ||
                    (trial - p).cwiseAbs().maxCoeff() <= 1e-10 * p.cwiseAbs().maxCoeff();
        p = trial;
        chi2 = c;
        lambda = std::max(lambda * 0.1, 1e-12);
        accepted = true;
        break;
      }
      lambda *= 10.0;
    }
    if (!accepted) converged = true;
  }
  Solution out;
  out.p = p;
  out.chi2 = chi2;
  out.converged = converged && p.allFinite();
  pr.normal(p, a, b);
  out.cov = a.completeOrthogonalDecomposition().pseudoInverse();
  return out;
}

/// Best of a few starts: c_inf from the fastest shells, c_0 a fraction of it.
Solution best_fit(const Problem& pr) {
  std::vector<double> sorted(pr.c.begin(), pr.c.end());
  std::sort(sorted.begin(), sorted.end());
  const double top = sorted[sorted.size() * 3 / 4];
  Solution best;
  best.chi2 = std::numeric_limits<double>::infinity();
  for (double f0 : {0.8, 0.5, 0.95, 0.3})
    for (double fi : {1.0, 1.2}) {
      const double ci = fi * top, c0 = f0 * top;
      const Solution s = levenberg_marquardt(pr, Vec2(c0 * c0, ci * ci - c0 * c0));
      if (s.converged && s.chi2 < best.chi2) best = s;
    }
  return best;
}

}  // namespace

SoundDispersionFit fit_sound_dispersion(std::span<const double> k, std::span<const double> c,
                                        std::span<const double> c_error, double gamma,
                                        double gamma_error) {
  if (k.size() != c.size() || c.size() != c_error.size())
    throw std::invalid_argument("fit_sound_dispersion: k, c and c_error must have equal sizes");
  if (!(gamma > 0) || !(gamma_error >= 0))
    throw std::invalid_argument("fit_sound_dispersion: gamma must be > 0, gamma_error >= 0");
  for (double s : c_error)
    if (!(s > 0)) throw std::invalid_argument("fit_sound_dispersion: c_error must be > 0");
  SoundDispersionFit out;
  out.gamma = gamma;
  out.gamma_error = gamma_error;
  if (k.size() < 3) return out;
  const Solution s = best_fit({k, c, c_error, gamma});
  if (!s.converged) return out;
  out.chi2 = s.chi2;
  out.dof = k.size() - 2;
  // Covariance of (c_0^2, c_inf^2) = (p0, p0 + p1), scaled when chi2/dof > 1.
  Mat2 jac;
  jac << 1.0, 0.0, 1.0, 1.0;
  const Mat2 cov = jac * s.cov * jac.transpose() * std::max(1.0, out.chi2_per_dof());
  const double c0_2 = s.p(0), ci_2 = s.p(0) + s.p(1);
  out.c_0_squared = c0_2;
  out.c_0_squared_error_fit = std::sqrt(std::max(0.0, cov(0, 0)));
  const double ci_2_error_fit = std::sqrt(std::max(0.0, cov(1, 1)));
  double c0_2_error_gamma = 0, ci_2_error_gamma = 0;
  if (gamma_error > 0 && gamma_error < gamma) {
    const Solution hi = levenberg_marquardt({k, c, c_error, gamma + gamma_error}, s.p);
    const Solution lo = levenberg_marquardt({k, c, c_error, gamma - gamma_error}, s.p);
    if (hi.converged && lo.converged) {
      c0_2_error_gamma = 0.5 * std::abs(hi.p(0) - lo.p(0));
      ci_2_error_gamma = 0.5 * std::abs(hi.p(0) + hi.p(1) - lo.p(0) - lo.p(1));
    }
  }
  out.c_0_squared_error_gamma = c0_2_error_gamma;
  out.c_0_squared_error = std::hypot(out.c_0_squared_error_fit, c0_2_error_gamma);
  // c = sqrt(c^2), sigma_c = sigma_{c^2} / (2 c): meaningful while c^2 is well away from 0.
  out.c_0 = std::sqrt(c0_2);
  out.c_inf = std::sqrt(ci_2);
  out.c_0_determined = c0_2 > 2 * out.c_0_squared_error;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto half = [](double e, double c) { return c > 0 ? e / (2 * c) : std::numeric_limits<double>::infinity(); };
  out.c_0_error_fit = out.c_0_determined ? half(out.c_0_squared_error_fit, out.c_0) : nan;
  out.c_0_error_gamma = out.c_0_determined ? half(c0_2_error_gamma, out.c_0) : nan;
  out.c_0_error = out.c_0_determined ? half(out.c_0_squared_error, out.c_0) : nan;
  out.c_inf_error_fit = half(ci_2_error_fit, out.c_inf);
  out.c_inf_error_gamma = half(ci_2_error_gamma, out.c_inf);
  out.c_inf_error = std::hypot(out.c_inf_error_fit, out.c_inf_error_gamma);
  out.covariance = cov(0, 1);
  out.ok = std::isfinite(out.c_0_squared_error) && std::isfinite(out.c_inf_error);
  return out;
}

}  // namespace shaker::analysis
