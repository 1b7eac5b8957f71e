#include "core/analysis/msd.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "core/analysis/fft_support.hpp"

namespace shaker::analysis {
namespace {

struct Setup {
  std::size_t frames, particles, max_lag;
};

Setup make_setup(std::span<const double> x, std::span<const double> y, std::size_t n_frames,
                 const MsdOptions& o) {
  if (n_frames < 2 || x.size() != y.size() || x.empty() || x.size() % n_frames != 0 ||
      !(o.dt > 0.0)) {
    throw std::invalid_argument("msd: need >= 2 frames of equal size and dt > 0");
  }
  Setup s{n_frames, x.size() / n_frames, o.max_lag > 0 ? o.max_lag : (n_frames - 1) / 2};
  if (s.max_lag >= n_frames) throw std::invalid_argument("msd: max_lag >= frames");
  return s;
}

/// Sums over particles of MSD_i(m) and MSD_i(m)^2, and of D_i and D_i^2 (see header).
class Accumulator {
 public:
  Accumulator(const Setup& s, const MsdOptions& o)
      : s_(s), sum_(s.max_lag + 1, 0.0), sum2_(s.max_lag + 1, 0.0), weight_(s.max_lag + 1, 0.0) {
    // Unweighted least squares slope b = sum_m (t_m - tbar) y_m / Sxx: linear weights on y_m.
    std::vector<std::size_t> lags;
    for (std::size_t m = 0; m <= s.max_lag; ++m) {
      const double t = double(m) * o.dt;
      if (o.fit_t_max > o.fit_t_min && t >= o.fit_t_min && t <= o.fit_t_max) lags.push_back(m);
    }
    if (lags.size() >= 2) {
      double tbar = 0.0;
      for (auto m : lags) tbar += double(m) * o.dt;
      tbar /= double(lags.size());
      double sxx = 0.0;
      for (auto m : lags) sxx += (double(m) * o.dt - tbar) * (double(m) * o.dt - tbar);
      for (auto m : lags) weight_[m] = (double(m) * o.dt - tbar) / sxx;
      fit_lags_ = lags;
      tbar_ = tbar;
    }
  }

  void add_particle(const std::vector<double>& msd_i) {
    double slope = 0.0;
    for (std::size_t m = 0; m <= s_.max_lag; ++m) {
      sum_[m] += msd_i[m];
      sum2_[m] += msd_i[m] * msd_i[m];
      slope += weight_[m] * msd_i[m];
    }
    d_sum_ += 0.25 * slope;
    d_sum2_ += 0.0625 * slope * slope;
  }

  Msd finish(const MsdOptions& o) const {
    const double n = double(s_.particles);
    Msd out;
    for (std::size_t m = 0; m <= s_.max_lag; ++m) {
      const double mean = sum_[m] / n;
      const double var =
          s_.particles > 1 ? std::max(0.0, (sum2_[m] - n * mean * mean) / (n - 1.0)) : 0.0;
      out.t.push_back(double(m) * o.dt);
      out.msd.push_back(mean);
      out.msd_error.push_back(std::sqrt(var / n));
    }
    if (!fit_lags_.empty()) {
      out.fit_points = fit_lags_.size();
      out.d = d_sum_ / n;
      const double var =
          s_.particles > 1 ? std::max(0.0, (d_sum2_ - n * out.d * out.d) / (n - 1.0)) : 0.0;
      out.d_error = std::sqrt(var / n);
      double ybar = 0.0;
      for (auto m : fit_lags_) ybar += out.msd[m];
      ybar /= double(fit_lags_.size());
      out.intercept = ybar - 4.0 * out.d * tbar_;
    }
    return out;
  }

 private:
  Setup s_;
  std::vector<double> sum_, sum2_, weight_;
  std::vector<std::size_t> fit_lags_;
  double tbar_ = 0.0, d_sum_ = 0.0, d_sum2_ = 0.0;
};

struct FftwFree {
  void operator()(fftw_complex* p) const { fftw_free(p); }
};

}  // namespace

Msd mean_squared_displacement(std::span<const double> x, std::span<const double> y,
                              std::size_t n_frames, const MsdOptions& o) {
  const Setup s = make_setup(x, y, n_frames, o);
  const std::size_t f = s.frames, n = s.particles;
  // Zero padding to len >= F + max_lag makes the circular autocorrelation linear for every lag
  // m <= max_lag (a wrapped term needs t < F and t + m >= len).
  const std::size_t len = detail::fast_1d_fft_size(f + s.max_lag), half = len / 2 + 1;
  std::unique_ptr<fftw_complex, FftwFree> buf(
      static_cast<fftw_complex*>(fftw_malloc((len + half) * sizeof(fftw_complex))));
  if (!buf) throw std::bad_alloc();
  fftw_complex* z = buf.get();
  fftw_complex* p = z + len;                 // the even power spectrum, k = 0 .. len/2
  double* c = reinterpret_cast<double*>(z);  // the autocorrelation, written over z
  fftw_plan fwd, bwd;
  {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    fwd = fftw_plan_dft_1d(int(len), z, z, FFTW_FORWARD, FFTW_ESTIMATE);
    bwd = fftw_plan_dft_c2r_1d(int(len), p, c, FFTW_ESTIMATE);
  }
  Accumulator acc(s, o);
  std::vector<double> d2(f), msd_i(s.max_lag + 1), inv_count(s.max_lag + 1);
  for (std::size_t m = 0; m <= s.max_lag; ++m) inv_count[m] = 1.0 / double(f - m);
  const double inv_len = 1.0 / double(len);
  // Frames are frame-major: particles are read in blocks of kBlock, one cache line of each
  // frame for the whole block, into particle-major scratch.
  constexpr std::size_t kBlock = 8;
  std::vector<double> bx(kBlock * f), by(kBlock * f);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t b = i % kBlock;
    if (b == 0) {
      const std::size_t nb = std::min(kBlock, n - i);
      for (std::size_t t = 0; t < f; ++t) {
        for (std::size_t q = 0; q < nb; ++q) {
          bx[q * f + t] = x[t * n + i + q];
          by[q * f + t] = y[t * n + i + q];
        }
      }
    }
    const double* xi = bx.data() + b * f;
    const double* yi = by.data() + b * f;
    // The mean position is subtracted: MSD is shift invariant and S1 - 2 S2 then cancels less.
    double mx = 0.0, my = 0.0;
    for (std::size_t t = 0; t < f; ++t) {
      z[t][0] = xi[t];
      z[t][1] = yi[t];
      mx += z[t][0];
      my += z[t][1];
    }
    mx /= double(f);
    my /= double(f);
    for (std::size_t t = 0; t < f; ++t) {
      z[t][0] -= mx;
      z[t][1] -= my;
      d2[t] = z[t][0] * z[t][0] + z[t][1] * z[t][1];
    }
    for (std::size_t t = f; t < len; ++t) z[t][0] = z[t][1] = 0.0;
    fftw_execute(fwd);
    // sum_t r(t).r(t+m) = Re sum_t z*(t) z(t+m) = (1/len) sum_k |Z_k|^2 cos(2 pi k m / len): only
    // the even part P_k = (|Z_k|^2 + |Z_{-k}|^2)/2 = |X_k|^2 + |Y_k|^2 contributes, a real even
    // spectrum, so the inverse is a half-length complex-to-real transform.
    for (std::size_t k = 0; k < half; ++k) {
      const std::size_t mk = k == 0 ? 0 : len - k;
      p[k][0] =
          0.5 * (z[k][0] * z[k][0] + z[k][1] * z[k][1] + z[mk][0] * z[mk][0] + z[mk][1] * z[mk][1]);
      p[k][1] = 0.0;
    }
    fftw_execute(bwd);  // c[m] = len * sum_t r(t).r(t+m)
    // S1(m) = (1/(F-m)) sum_{t=0}^{F-1-m} [r^2(t) + r^2(t+m)], by the recursion of Calandrini:
    // Q(m) = Q(m-1) - r^2(m-1) - r^2(F-m), Q(0) = 2 sum r^2.
    double q = 0.0;
    for (double v : d2) q += 2.0 * v;
    for (std::size_t m = 0; m <= s.max_lag; ++m) {
      if (m > 0) q -= d2[m - 1] + d2[f - m];
      const double s1 = q * inv_count[m];
      const double s2 = c[m] * inv_len * inv_count[m];
      msd_i[m] = std::max(0.0, s1 - 2.0 * s2);
    }
    msd_i[0] = 0.0;
    acc.add_particle(msd_i);
  }
  {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    fftw_destroy_plan(fwd);
    fftw_destroy_plan(bwd);
  }
  return acc.finish(o);
}

Msd mean_squared_displacement_reference(std::span<const double> x, std::span<const double> y,
                                        std::size_t n_frames, const MsdOptions& o) {
  const Setup s = make_setup(x, y, n_frames, o);
  const std::size_t f = s.frames, n = s.particles;
  Accumulator acc(s, o);
  std::vector<double> msd_i(s.max_lag + 1);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t m = 0; m <= s.max_lag; ++m) {
      double sum = 0.0;
      for (std::size_t t = 0; t + m < f; ++t) {
        const double dx = x[(t + m) * n + i] - x[t * n + i];
        const double dy = y[(t + m) * n + i] - y[t * n + i];
        sum += dx * dx + dy * dy;
      }
      msd_i[m] = sum / double(f - m);
    }
    acc.add_particle(msd_i);
  }
  return acc.finish(o);
}

}  // namespace shaker::analysis
