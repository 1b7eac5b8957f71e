#include "core/analysis/step_relaxation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace shaker::analysis {
namespace {

/// Mean over the realizations r with keep(r) of the signal rows.
template <class Keep>
std::vector<double> mean_of(const std::vector<std::vector<double>>& rows, Keep keep) {
  std::vector<double> m(rows.front().size(), 0.0);
  double n = 0;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    if (!keep(r)) continue;
    for (std::size_t j = 0; j < m.size(); ++j) m[j] += rows[r][j];
    n += 1;
  }
  for (double& x : m) x /= n;
  return m;
}

bool usable(const RelaxationFit& f, double window) {
  return f.converged && std::isfinite(f.p[2]) && f.p[2] > 0 && f.p[2] < 10 * window;
}

}  // namespace

StepRelaxationFit fit_step_relaxation(std::span<const double> t,
                                      const std::vector<std::vector<double>>& up,
                                      const std::vector<std::vector<double>>& down,
                                      std::size_t max_groups) {
  if (up.empty() || (!down.empty() && down.size() != up.size()))
    throw std::invalid_argument("fit_step_relaxation: need >= 1 up row and as many down rows");
  for (const auto& rows : {&up, &down})
    for (const auto& row : *rows)
      if (row.size() != t.size())
        throw std::invalid_argument("fit_step_relaxation: every row needs one value per time");
  StepRelaxationFit out;
  const std::size_t K = up.size(), nb = t.size();
  out.realizations = K;
  std::vector<std::vector<double>> d(K, std::vector<double>(nb));
  for (std::size_t r = 0; r < K; ++r)
    for (std::size_t j = 0; j < nb; ++j)
      d[r][j] = down.empty() ? up[r][j] : 0.5 * (up[r][j] - down[r][j]);
  out.t.assign(t.begin(), t.end());
  out.signal = mean_of(d, [](std::size_t) { return true; });
  if (K < 4 || nb < 6) return out;  // no jackknife error from fewer pairs
  out.signal_error.assign(nb, 0.0);
  double mean_error = 0;
  for (std::size_t j = 0; j < nb; ++j) {
    double v = 0;
    for (std::size_t r = 0; r < K; ++r) v += (d[r][j] - out.signal[j]) * (d[r][j] - out.signal[j]);
    out.signal_error[j] = std::sqrt(v / double(K - 1) / double(K));
    mean_error += out.signal_error[j] / double(nb);
  }
  // The first bins of paired steps can be nearly identical (zero scatter): floor the errors.
  if (!(mean_error > 0)) return out;
  std::vector<double> sigma(out.signal_error);
  for (double& s : sigma) s = std::max(s, 0.1 * mean_error);
  const double window = t.back() - t.front();
  out.fit = fit_exponential(t, out.signal, sigma);
  if (!usable(out.fit, window)) return out;
  const double tau = out.fit.p[2];
  out.rate = 1.0 / tau;
  out.rate_error_fit = out.fit.p_error[2] / (tau * tau);
  out.jump = out.fit.p[0];
  out.chi2_per_dof = out.fit.chi2_per_dof();
  out.groups = std::min(K, std::max<std::size_t>(max_groups, 2));
  std::vector<double> rates(out.groups), jumps(out.groups);
  double rate_mean = 0, jump_mean = 0;
  for (std::size_t g = 0; g < out.groups; ++g) {
    const std::vector<double> m = mean_of(d, [&](std::size_t r) { return r % out.groups != g; });
    const RelaxationFit f = fit_exponential(t, m, sigma);
    if (!usable(f, window)) return out;  // ok stays false: the rate is not robust
    rates[g] = 1.0 / f.p[2];
    jumps[g] = f.p[0];
    rate_mean += rates[g] / double(out.groups);
    jump_mean += jumps[g] / double(out.groups);
  }
  double vr = 0, vj = 0;
  for (std::size_t g = 0; g < out.groups; ++g) {
    vr += (rates[g] - rate_mean) * (rates[g] - rate_mean);
    vj += (jumps[g] - jump_mean) * (jumps[g] - jump_mean);
  }
  const double f = double(out.groups - 1) / double(out.groups);
  out.rate_error = std::sqrt(f * vr);
  out.jump_error = std::sqrt(f * vj);
  out.ok = std::isfinite(out.rate_error) && out.rate_error > 0;
  // The late rate: the same fit after the onset (t >= t_0 + 0.25/gamma).
  std::vector<double> tl, yl, sl;
  for (std::size_t j = 0; j < nb; ++j)
    if (t[j] >= t.front() + 0.25 * tau) {
      tl.push_back(t[j]);
      yl.push_back(out.signal[j]);
      sl.push_back(sigma[j]);
    }
  if (tl.size() >= 6) {
    const RelaxationFit late = fit_exponential(tl, yl, sl);
    if (usable(late, window)) {
      out.rate_late = 1.0 / late.p[2];
      out.chi2_per_dof_late = late.chi2_per_dof();
    }
  }
  return out;
}

}  // namespace shaker::analysis
