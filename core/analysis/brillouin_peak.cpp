#include "core/analysis/brillouin_peak.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "core/analysis/structure_factor.hpp"

namespace shaker::analysis {
namespace {

constexpr double kMinPeakBins = 4.0;  ///< a resolved peak lies >= 4 frequency bins above 0

/// Running mean of c over +-m bins (shorter at the ends).
std::vector<double> running_mean(const std::vector<double>& c, std::size_t m) {
  const std::size_t n = c.size();
  std::vector<double> sm(n);
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t lo = j >= m ? j - m : 0, hi = std::min(n - 1, j + m);
    double sum = 0;
    for (std::size_t i = lo; i <= hi; ++i) sum += c[i];
    sm[j] = sum / double(hi - lo + 1);
  }
  return sm;
}

/// Index of the largest value of sm in [lo, hi] (interior bins only), 0 if none is > 0.
std::size_t argmax(const std::vector<double>& sm, std::size_t lo, std::size_t hi) {
  lo = std::max<std::size_t>(lo, 1);
  hi = std::min(hi, sm.size() - 2);
  std::size_t best = 0;
  for (std::size_t j = lo; j <= hi; ++j)
    if (best == 0 || sm[j] > sm[best]) best = j;
  return best != 0 && sm[best] > 0 ? best : 0;
}

/// Damped-oscillator current spectrum C = A w^2 / ((w0^2 - w^2)^2 + w^2 G^2), p = (A, w0, G).
double oscillator(double w, const Eigen::Vector3d& p, Eigen::Vector3d* grad) {
  const double w2 = w * w, d0 = p(1) * p(1) - w2, den = d0 * d0 + w2 * p(2) * p(2);
  const double c = p(0) * w2 / den;
  if (grad) *grad << w2 / den, -c / den * 4 * d0 * p(1), -c / den * 2 * w2 * p(2);
  return c;
}

struct OscillatorFit {
  bool ok = false;
  Eigen::Vector3d p;
};

/// Unweighted Levenberg-Marquardt fit of the oscillator to (omega_j, c_j) for j in [lo, hi],
/// from p0; ok when converged with omega_0 inside the window.
OscillatorFit fit_oscillator(const std::vector<double>& omega, const std::vector<double>& c,
                             std::size_t lo, std::size_t hi, Eigen::Vector3d p) {
  std::vector<std::size_t> use;
  for (std::size_t j = std::max<std::size_t>(lo, 1); j <= hi && j < omega.size(); ++j)
    use.push_back(j);
  OscillatorFit out;
  if (use.size() < 6) return out;
  auto chi2 = [&](const Eigen::Vector3d& q) {
    double sum = 0;
    for (std::size_t j : use) {
      const double r = c[j] - oscillator(omega[j], q, nullptr);
      sum += r * r;
    }
    return sum;
  };
  double lambda = 1e-3, best = chi2(p);
  bool converged = false;
  for (int iter = 0; iter < 200 && !converged; ++iter) {
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero(), g;
    for (std::size_t j : use) {
      const double r = c[j] - oscillator(omega[j], p, &g);
      a.noalias() += g * g.transpose();
      b += r * g;
    }
    bool accepted = false;
    while (lambda < 1e16) {
      Eigen::Matrix3d damped = a;
      damped.diagonal() *= 1.0 + lambda;
      const Eigen::Vector3d trial = (p + damped.ldlt().solve(b)).cwiseAbs();  // w0, G enter squared
      const double x = trial.allFinite() ? chi2(trial) : std::numeric_limits<double>::infinity();
      if (x <= best) {
        converged = best - x <= 1e-12 * (best + 1e-300) ||
                    (trial - p).cwiseAbs().maxCoeff() <= 1e-10 * p.cwiseAbs().maxCoeff();
        p = trial;
        best = x;
        lambda = std::max(lambda * 0.1, 1e-12);
        accepted = true;
        break;
      }
      lambda *= 10.0;
    }
    if (!accepted) converged = true;
  }
  out.p = p;
  out.ok = converged && p.allFinite() && p(1) > omega[use.front()] && p(1) < omega[use.back()] &&
           p(2) > 0;
  return out;
}

std::vector<double> current_spectrum(const std::vector<double>& omega,
                                     const std::vector<double>& s) {
  std::vector<double> c(s.size());
  for (std::size_t j = 0; j < s.size(); ++j) c[j] = omega[j] * omega[j] * s[j];
  return c;
}

}  // namespace

double current_peak(std::span<const double> omega, std::span<const double> s) {
  const std::size_t n = omega.size();
  if (n < 4 || s.size() != n) return 0.0;
  // C_L = omega^2 S(k, omega) (up to 1/k^2).
  std::vector<double> c(n);
  for (std::size_t j = 0; j < n; ++j) c[j] = omega[j] * omega[j] * s[j];
  const std::size_t m1 = std::max<std::size_t>(1, n / 100);
  const std::size_t coarse = argmax(running_mean(c, m1), 1, n - 2);
  if (coarse == 0) return 0.0;
  // Second pass: a window proportional to the peak frequency keeps the relative resolution
  // the same at every k (a fixed n/100 bins would flatten a peak sitting 10 bins from 0).
  const std::size_t m2 = std::max<std::size_t>(1, coarse / 10);
  const std::vector<double> sm = running_mean(c, m2);
  const std::size_t best = argmax(sm, coarse > m1 ? coarse - m1 : 1, coarse + m1);
  if (best == 0) return 0.0;
  const double y0 = sm[best - 1], y1 = sm[best], y2 = sm[best + 1], den = y0 - 2 * y1 + y2;
  const double shift = den < 0 ? std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5) : 0.0;
  const double d_omega = omega[1] - omega[0];
  return (double(best) + shift) * d_omega + omega[0];
}

BrillouinPeak brillouin_peak(std::span<const std::complex<double>> rho_k, std::size_t n_t,
                             const BrillouinPeakOptions& o) {
  if (n_t < 8 || rho_k.empty() || rho_k.size() % n_t != 0 || !(o.dt > 0) || !(o.k > 0) ||
      o.n_particles == 0)
    throw std::invalid_argument("brillouin_peak: need n_t >= 8, whole series, dt > 0, k > 0, N > 0");
  BrillouinPeak out;
  out.series = rho_k.size() / n_t;
  out.groups = out.series >= 2 ? std::clamp<std::size_t>(o.groups, 2, out.series) : 1;
  DynamicStructureFactorOptions d;
  d.dt = o.dt;
  d.k = o.k;
  d.n_particles = o.n_particles;
  // One spectrum per series (Hann window over the whole series, mean removed); the spectrum
  // of a set of series is the mean of theirs, so group sums give every leave-out spectrum.
  std::vector<std::vector<double>> group_sum(out.groups);
  std::vector<std::size_t> group_count(out.groups, 0);
  for (std::size_t i = 0; i < out.series; ++i) {
    const DynamicStructureFactor one = dynamic_structure_factor(rho_k.subspan(i * n_t, n_t), n_t, d);
    if (out.omega_grid.empty()) out.omega_grid = one.omega;
    std::vector<double>& g = group_sum[i % out.groups];
    g.resize(one.s.size(), 0.0);
    for (std::size_t j = 0; j < one.s.size(); ++j) g[j] += one.s[j];
    ++group_count[i % out.groups];
  }
  const std::size_t nb = out.omega_grid.size();
  std::vector<double> total(nb, 0.0);
  for (const auto& g : group_sum)
    for (std::size_t j = 0; j < nb; ++j) total[j] += g[j];
  out.s.resize(nb);
  for (std::size_t j = 0; j < nb; ++j) out.s[j] = total[j] / double(out.series);
  const double d_omega = out.omega_grid.size() > 1 ? out.omega_grid[1] - out.omega_grid[0] : 0.0;
  out.resolution_error = d_omega / std::sqrt(12.0);
  const double coarse = current_peak(out.omega_grid, out.s);
  if (!(coarse > 0)) return out;
  // The fit window: the bins around the maximum where C_L, smoothed over +-10 % of omega_c
  // as in current_peak, exceeds half its maximum (at least 3 bins either side). Start:
  // omega_0 there, Gamma the window's width.
  const std::vector<double> c = current_spectrum(out.omega_grid, out.s);
  const auto top = std::size_t(std::lround((coarse - out.omega_grid[0]) / d_omega));
  const std::vector<double> sm = running_mean(c, std::max<std::size_t>(1, top / 10));
  std::size_t lo = top, hi = top;
  while (lo > 1 && (sm[lo] > 0.5 * sm[top] || top - lo < 3)) --lo;
  while (hi + 2 < nb && (sm[hi] > 0.5 * sm[top] || hi - top < 3)) ++hi;
  const double width = double(hi - lo) * d_omega;
  const Eigen::Vector3d start(sm[top] * width * width, coarse, width);
  const OscillatorFit full = fit_oscillator(out.omega_grid, c, lo, hi, start);
  // A peak fewer than 4 bins from omega = 0 (fewer than 4 sound periods in the series) is not
  // resolved: the Hann window spreads each line over +-2 bins.
  if (!full.ok || full.p(1) < kMinPeakBins * d_omega) return out;
  out.found = true;
  out.omega = full.p(1);
  out.width = full.p(2);
  if (out.groups >= 2) {
    std::vector<double> leave(out.groups), spectrum(nb);
    double mean = 0;
    for (std::size_t g = 0; g < out.groups; ++g) {
      const double rest = double(out.series - group_count[g]);
      for (std::size_t j = 0; j < nb; ++j) spectrum[j] = (total[j] - group_sum[g][j]) / rest;
      const OscillatorFit f =
          fit_oscillator(out.omega_grid, current_spectrum(out.omega_grid, spectrum), lo, hi, full.p);
      if (!f.ok) out.found = false;  // a peak that some subsets do not have
      leave[g] = f.p(1);
      mean += leave[g] / double(out.groups);
    }
    double var = 0;
    for (double x : leave) var += (x - mean) * (x - mean);
    out.jackknife_error = std::sqrt(var * double(out.groups - 1) / double(out.groups));
  }
  out.omega_error = std::hypot(out.jackknife_error, out.resolution_error);
  out.c = out.omega / o.k;
  out.c_error = out.omega_error / o.k;
  return out;
}

}  // namespace shaker::analysis
