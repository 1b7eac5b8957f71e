#include "core/analysis/structure_factor.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <numbers>
#include <stdexcept>

#include "core/analysis/fft_support.hpp"
#include "core/analysis/fits.hpp"

namespace shaker::analysis {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr std::size_t kMinSampleSd = 10;  ///< samples from which a bin's sample sd is used
using cplx = std::complex<double>;

struct Setup {
  double lx, ly, k_max, dk;
  std::size_t n_bins;
  long nx_max, ny_max;
};

Setup make_setup(const StructureFactorOptions& o) {
  if (!(o.lx > 0.0) || !(o.ly > 0.0) || !(o.k_max > 0.0) || o.dk < 0.0) {
    throw std::invalid_argument("structure_factor: lx, ly, k_max must be > 0, dk >= 0");
  }
  Setup s{o.lx, o.ly, o.k_max, o.dk > 0.0 ? o.dk : kTwoPi / std::max(o.lx, o.ly), 0, 0, 0};
  s.n_bins = std::size_t(std::ceil(s.k_max / s.dk)) + 1;
  s.nx_max = long(std::floor(s.k_max * s.lx / kTwoPi));
  s.ny_max = long(std::floor(s.k_max * s.ly / kTwoPi));
  return s;
}

/// Calls f(nx, ny, |k|) for the half plane (nx > 0, or nx = 0 and ny > 0) with |k| < k_max.
template <class F>
void for_each_mode(const Setup& s, F&& f) {
  for (long nx = 0; nx <= s.nx_max; ++nx) {
    const double kx = kTwoPi * double(nx) / s.lx;
    for (long ny = nx == 0 ? 1 : -s.ny_max; ny <= s.ny_max; ++ny) {
      const double ky = kTwoPi * double(ny) / s.ly;
      const double k = std::sqrt(kx * kx + ky * ky);
      if (k < s.k_max) f(nx, ny, k);
    }
  }
}

void add_mode(StructureFactorSums& sums, const Setup& s, double k, double value) {
  const auto b = std::size_t(k / s.dk);
  if (b >= sums.modes.size()) return;
  sums.sum_s[b] += value;
  sums.sum_s2[b] += value * value;
  sums.sum_k[b] += k;
  ++sums.modes[b];
}

void check_points(std::span<const double> x, std::span<const double> y) {
  if (x.size() != y.size() || x.empty()) {
    throw std::invalid_argument("structure_factor: x and y must be non-empty, equal sizes");
  }
}

/// sinc(u) = sin(u)/u; the 1-D Fourier window of the cubic B-spline (PCS) is sinc(k a/2)^4.
double sinc(double u) {
  return std::abs(u) < 1e-8 ? 1.0 : std::sin(u) / u;
}

using detail::good_fft_size;

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};

using detail::AlignedFree;
using detail::grid_buffer;

/// Cubic B-spline weights of the 4 nodes floor(u)-1 .. floor(u)+2 for t = u - floor(u).
inline void pcs_weights(double t, double w[4]) {
  const double t2 = t * t, t3 = t2 * t;
  w[0] = (1.0 - t) * (1.0 - t) * (1.0 - t) / 6.0;
  w[1] = (4.0 - 6.0 * t2 + 3.0 * t3) / 6.0;
  w[2] = (1.0 + 3.0 * t + 3.0 * t2 - 3.0 * t3) / 6.0;
  w[3] = t3 / 6.0;
}

}  // namespace

StructureFactorSums make_structure_factor_sums(const StructureFactorOptions& options) {
  const Setup s = make_setup(options);
  StructureFactorSums sums;
  sums.sum_s.assign(s.n_bins, 0.0);
  sums.sum_s2.assign(s.n_bins, 0.0);
  sums.sum_k.assign(s.n_bins, 0.0);
  sums.modes.assign(s.n_bins, 0);
  return sums;
}

std::complex<double> density_mode(std::span<const double> x, std::span<const double> y, double lx,
                                  double ly, int nx, int ny) {
  check_points(x, y);
  const double kx = kTwoPi * nx / lx, ky = kTwoPi * ny / ly;
  cplx rho = 0.0;
  for (std::size_t j = 0; j < x.size(); ++j) rho += std::polar(1.0, -(kx * x[j] + ky * y[j]));
  return rho;
}

void accumulate_structure_factor_direct(std::span<const double> x, std::span<const double> y,
                                        const StructureFactorOptions& o,
                                        StructureFactorSums& sums) {
  check_points(x, y);
  const Setup s = make_setup(o);
  const std::size_t n = x.size();
  // For each nx, z_j = exp(-i (kx x_j + ky y_j)) is stepped through ny by multiplying with
  // exp(-i 2pi y_j/ly): O(N) memory, one complex product per (mode, particle). It is re-seeded
  // from exact exponentials for every nx, which bounds the accumulated rounding (~ny_max eps).
  std::vector<cplx> z(n), step(n);
  for (std::size_t j = 0; j < n; ++j) step[j] = std::polar(1.0, -kTwoPi * y[j] / s.ly);
  for (long nx = 0; nx <= s.nx_max; ++nx) {
    const double kx = kTwoPi * double(nx) / s.lx;
    const double ky_room = s.k_max * s.k_max - kx * kx;
    if (ky_room <= 0.0) break;
    const long ny_hi = std::min(s.ny_max, long(std::floor(std::sqrt(ky_room) * s.ly / kTwoPi)));
    const long ny_lo = nx == 0 ? 1 : -ny_hi;
    for (std::size_t j = 0; j < n; ++j) {
      z[j] = std::polar(1.0, -(kx * x[j] + kTwoPi * double(ny_lo) * y[j] / s.ly));
    }
    for (long ny = ny_lo; ny <= ny_hi; ++ny) {
      cplx rho = 0.0;
      for (std::size_t j = 0; j < n; ++j) {
        rho += z[j];
        z[j] *= step[j];
      }
      const double ky = kTwoPi * double(ny) / s.ly;
      const double k = std::sqrt(kx * kx + ky * ky);
      if (k < s.k_max) add_mode(sums, s, k, std::norm(rho) / double(n));
    }
  }
  ++sums.snapshots;
}

struct StructureFactorFft::Impl {
  Setup s;
  double ax = 0.0, ay = 0.0;
  std::size_t mx = 0, my = 0, nyc = 0, stride = 0;
  // Made at the first snapshot: the density grid, mx rows of my values padded to `stride`,
  // transformed in place into mx rows of nyc complex values.
  std::unique_ptr<double, AlignedFree> grid;
  // The 2-D transform as 1-D ones, pruned: r2c of every row, then c2c of only the columns
  // |ny| <= ny_max that hold modes (FFTW plans these much faster than a 2-D r2c, too).
  fftw_plan row_plan = nullptr, col_plan = nullptr;
  struct Mode {
    std::size_t index;  // into the transformed rows
    double w2;          // squared PCS window
    double k;
  };
  std::vector<Mode> modes;

  explicit Impl(const StructureFactorOptions& o) : s(make_setup(o)) {
    const double a = o.grid_spacing > 0.0 ? o.grid_spacing : std::numbers::pi / (4.0 * s.k_max);
    mx = good_fft_size(std::size_t(std::ceil(s.lx / a)));
    my = good_fft_size(std::size_t(std::ceil(s.ly / a)));
    ax = s.lx / double(mx);
    ay = s.ly / double(my);
    if (2 * s.nx_max >= long(mx) || 2 * s.ny_max >= long(my)) {
      throw std::invalid_argument("structure_factor: grid too coarse for k_max");
    }
    nyc = my / 2 + 1;
    stride = 2 * nyc;
  }
  ~Impl() {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    if (row_plan) fftw_destroy_plan(row_plan);
    if (col_plan) fftw_destroy_plan(col_plan);
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void prepare() {
    grid = grid_buffer(mx * stride);
    auto* c = reinterpret_cast<fftw_complex*>(grid.get());
    {
      std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
      const int n_row[1] = {int(my)}, n_col[1] = {int(mx)};
      row_plan = fftw_plan_many_dft_r2c(1, n_row, int(mx), grid.get(), nullptr, 1, int(stride), c,
                                        nullptr, 1, int(nyc), FFTW_ESTIMATE);
      col_plan = fftw_plan_many_dft(1, n_col, int(s.ny_max) + 1, c, nullptr, int(nyc), 1, c,
                                    nullptr, int(nyc), 1, FFTW_FORWARD, FFTW_ESTIMATE);
    }
    if (!row_plan || !col_plan) throw std::runtime_error("structure_factor: FFTW planning failed");
    for_each_mode(s, [&](long nx, long ny, double k) {
      const double kx = kTwoPi * double(nx) / s.lx, ky = kTwoPi * double(ny) / s.ly;
      const double wx = sinc(0.5 * kx * ax), wy = sinc(0.5 * ky * ay);
      const double window = wx * wx * wx * wx * wy * wy * wy * wy;
      // r2c stores ny >= 0; rho_{(nx, ny)} = conj(rho_{(-nx, -ny)}) for ny < 0.
      const long rx = ny >= 0 ? nx : -nx;
      const std::size_t row = std::size_t((rx + long(mx)) % long(mx));
      const std::size_t col = std::size_t(std::labs(ny));
      modes.push_back({row * nyc + col, window * window, k});
    });
  }
};

StructureFactorFft::StructureFactorFft(const StructureFactorOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}
StructureFactorFft::~StructureFactorFft() = default;
StructureFactorFft::StructureFactorFft(StructureFactorFft&&) noexcept = default;
StructureFactorFft& StructureFactorFft::operator=(StructureFactorFft&&) noexcept = default;

void StructureFactorFft::accumulate(std::span<const double> x, std::span<const double> y,
                                    StructureFactorSums& sums) {
  check_points(x, y);
  Impl& m = *impl_;
  if (!m.grid) m.prepare();
  const std::size_t mx = m.mx, my = m.my, stride = m.stride;
  const double ax = m.ax, ay = m.ay;
  double* g = m.grid.get();
  std::memset(g, 0, mx * stride * sizeof(double));
  for (std::size_t j = 0; j < x.size(); ++j) {
    const double ux = x[j] / ax, uy = y[j] / ay;
    const double fx = std::floor(ux), fy = std::floor(uy);
    double wx[4], wy[4];
    pcs_weights(ux - fx, wx);
    pcs_weights(uy - fy, wy);
    // Nodes wrap periodically; ((i % m) + m) % m handles any real coordinate, once per axis.
    const long ix0 = ((long(fx) - 1) % long(mx) + long(mx)) % long(mx);
    const long iy0 = ((long(fy) - 1) % long(my) + long(my)) % long(my);
    std::size_t iy[4];
    for (int q = 0; q < 4; ++q) {
      const long v = iy0 + q;
      iy[q] = std::size_t(v >= long(my) ? v - long(my) : v);
    }
    for (int p = 0; p < 4; ++p) {
      const long v = ix0 + p;
      double* rowp = g + std::size_t(v >= long(mx) ? v - long(mx) : v) * stride;
      for (int q = 0; q < 4; ++q) rowp[iy[q]] += wx[p] * wy[q];
    }
  }
  fftw_execute(m.row_plan);
  fftw_execute(m.col_plan);
  // FFTW's forward sign gives sum_nodes w e^{-i k . x_node} = window(k) rho_k + aliases.
  const auto* c = reinterpret_cast<const fftw_complex*>(g);
  const double inv_n = 1.0 / double(x.size());
  for (const auto& mode : m.modes) {
    const fftw_complex& v = c[mode.index];
    add_mode(sums, m.s, mode.k, (v[0] * v[0] + v[1] * v[1]) / mode.w2 * inv_n);
  }
  ++sums.snapshots;
}

void accumulate_structure_factor(std::span<const double> x, std::span<const double> y,
                                 const StructureFactorOptions& o, StructureFactorSums& sums) {
  StructureFactorFft(o).accumulate(x, y, sums);
}

StructureFactor finish_structure_factor(const StructureFactorSums& sums,
                                        const StructureFactorOptions& options) {
  make_setup(options);
  StructureFactor out;
  for (std::size_t b = 0; b < sums.modes.size(); ++b) {
    const std::size_t m = sums.modes[b];
    if (m == 0) continue;
    const double mean = sums.sum_s[b] / double(m);
    // A Gaussian mode has an exponentially distributed S (sd = mean): with few samples that is
    // a better error than the sample sd, which is itself too noisy to use.
    double err = mean / std::sqrt(double(m));
    if (m >= kMinSampleSd) {
      const double var = std::max(0.0, (sums.sum_s2[b] - double(m) * mean * mean) / double(m - 1));
      err = std::sqrt(var / double(m));
    }
    out.k.push_back(sums.sum_k[b] / double(m));
    out.s.push_back(mean);
    out.s_error.push_back(err);
    out.modes.push_back(m);
  }
  const std::size_t nb = std::min(options.s0_bins, out.k.size());
  if (nb == 1) {
    out.s0 = out.s[0];
    out.s0_error = out.s_error[0];
  } else if (nb >= 2) {
    // Weights from the model, not from the data: sigma_b = S_fit(k_b)/sqrt(samples_b) (Gaussian
    // modes). Weighting by each bin's own value would favour bins that fluctuated low and bias
    // S(0) downwards. Iteratively reweighted, starting from the mean S of the bins.
    std::vector<double> k2(nb), sv(out.s.begin(), out.s.begin() + long(nb)), se(nb);
    double level = 0.0;
    for (std::size_t i = 0; i < nb; ++i) {
      k2[i] = out.k[i] * out.k[i];
      level += sv[i] / double(nb);
    }
    LinearFit fit;
    for (int pass = 0; pass < 4; ++pass) {
      for (std::size_t i = 0; i < nb; ++i) {
        const double model = pass == 0 ? level : fit.a + fit.b * k2[i];
        se[i] = std::max(model, 1e-3 * std::abs(level) + 1e-300) / std::sqrt(double(out.modes[i]));
      }
      fit = fit_linear(k2, sv, se);
    }
    out.s0 = fit.a;
    out.s0_error = fit.a_error;
  }
  return out;
}

StructureFactor structure_factor_direct(std::span<const double> x, std::span<const double> y,
                                        const StructureFactorOptions& options) {
  StructureFactorSums sums = make_structure_factor_sums(options);
  accumulate_structure_factor_direct(x, y, options, sums);
  return finish_structure_factor(sums, options);
}

StructureFactor structure_factor(std::span<const double> x, std::span<const double> y,
                                 const StructureFactorOptions& options) {
  StructureFactorSums sums = make_structure_factor_sums(options);
  accumulate_structure_factor(x, y, options, sums);
  return finish_structure_factor(sums, options);
}

DynamicStructureFactor dynamic_structure_factor(std::span<const std::complex<double>> rho_k,
                                                std::size_t n_t,
                                                const DynamicStructureFactorOptions& o) {
  if (n_t < 8 || rho_k.size() % n_t != 0 || rho_k.empty() || !(o.dt > 0.0) || !(o.k > 0.0) ||
      o.n_particles == 0) {
    throw std::invalid_argument("dynamic_structure_factor: bad series or options");
  }
  const std::size_t len = o.segment_length > 0 ? std::min(o.segment_length, n_t) : n_t;
  const std::size_t hop = std::max<std::size_t>(1, len / 2);
  const std::size_t n_series = rho_k.size() / n_t;
  // Periodic Hann window; <w^2> = 3/8 restores the power it removes.
  std::vector<double> w(len);
  double w2 = 0.0;
  for (std::size_t j = 0; j < len; ++j) {
    w[j] = 0.5 * (1.0 - std::cos(kTwoPi * double(j) / double(len)));
    w2 += w[j] * w[j];
  }
  w2 /= double(len);
  std::unique_ptr<fftw_complex, FftwFree> buf(
      static_cast<fftw_complex*>(fftw_malloc(len * sizeof(fftw_complex))));
  if (!buf) throw std::bad_alloc();
  fftw_complex* f = buf.get();
  // FFTW_BACKWARD has the e^{+i omega t} sign of the definition.
  fftw_plan plan;
  {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    plan = fftw_plan_dft_1d(int(len), f, f, FFTW_BACKWARD, FFTW_ESTIMATE);
  }
  std::vector<double> power(len, 0.0);
  std::size_t n_seg = 0;
  for (std::size_t s = 0; s < n_series; ++s) {
    const cplx* series = rho_k.data() + s * n_t;
    for (std::size_t start = 0; start + len <= n_t; start += hop) {
      cplx mean = 0.0;
      for (std::size_t j = 0; j < len; ++j) mean += series[start + j];
      mean /= double(len);
      for (std::size_t j = 0; j < len; ++j) {
        const cplx v = (series[start + j] - mean) * w[j];
        f[j][0] = v.real();
        f[j][1] = v.imag();
      }
      fftw_execute(plan);
      for (std::size_t m = 0; m < len; ++m) power[m] += f[m][0] * f[m][0] + f[m][1] * f[m][1];
      ++n_seg;
    }
  }
  {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    fftw_destroy_plan(plan);
  }
  const double norm = o.dt / (double(o.n_particles) * double(len) * w2 * double(n_seg));
  DynamicStructureFactor out;
  out.omega_resolution = kTwoPi / (double(len) * o.dt);
  for (std::size_t m = 0; m <= len / 2; ++m) {
    const std::size_t mirror = (len - m) % len;
    out.omega.push_back(double(m) * out.omega_resolution);
    out.s.push_back(0.5 * (power[m] + power[mirror]) * norm);
  }
  // Smoothed copy for the peak search (centred running mean).
  const std::size_t nb = out.s.size();
  const std::size_t half = o.smooth_bins / 2;
  std::vector<double> sm(nb);
  for (std::size_t m = 0; m < nb; ++m) {
    const std::size_t lo = m >= half ? m - half : 0, hi = std::min(nb - 1, m + half);
    double sum = 0.0;
    for (std::size_t j = lo; j <= hi; ++j) sum += out.s[j];
    sm[m] = sum / double(hi - lo + 1);
  }
  std::size_t best = 0;
  for (std::size_t m = 1; m + 1 < nb; ++m) {
    if (out.omega[m] <= o.omega_min) continue;
    if (sm[m] > sm[m - 1] && sm[m] >= sm[m + 1] && (best == 0 || sm[m] > sm[best])) best = m;
  }
  if (best == 0) return out;
  // Parabola through the three bins around the maximum.
  const double y0 = sm[best - 1], y1 = sm[best], y2 = sm[best + 1];
  const double den = y0 - 2.0 * y1 + y2;
  const double shift = den < 0.0 ? std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5) : 0.0;
  out.found = true;
  out.omega_peak = (double(best) + shift) * out.omega_resolution;
  out.c_s = out.omega_peak / o.k;
  return out;
}

}  // namespace shaker::analysis
