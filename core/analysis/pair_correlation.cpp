#include "core/analysis/pair_correlation.hpp"

#include "core/analysis/fft_support.hpp"

#if defined(__SSE2__)
#include <immintrin.h>  // SSE2 (x86-64 baseline) and, chosen at run time, AVX2 kernels
#endif
#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <stdexcept>

namespace shaker::analysis {
namespace {

constexpr double kPi = std::numbers::pi;

/// Validated geometry and bins.
struct Setup {
  double lx, ly;
  bool periodic_x;
  double dr, inv_dr;
  std::size_t n_bins;
  double r_max;
};

Setup make_setup(const PairCorrelationOptions& o) {
  if (!(o.lx > 0.0) || !(o.ly > 0.0) || !(o.dr > 0.0)) {
    throw std::invalid_argument("pair_correlation: lx, ly and dr must be > 0");
  }
  const double limit = o.periodic_x ? 0.5 * std::min(o.lx, o.ly) : 0.5 * o.ly;
  const double r_max = o.r_max > 0.0 ? o.r_max : 0.5 * std::min(o.lx, o.ly);
  if (r_max > limit * (1.0 + 1e-12)) {
    // Beyond L/2 an annulus leaves the minimum-image cell and the normalisation is wrong.
    throw std::invalid_argument("pair_correlation: r_max exceeds half the periodic length");
  }
  Setup s{o.lx, o.ly, o.periodic_x, o.dr, 1.0 / o.dr, 0, r_max};
  s.n_bins = std::size_t(std::floor(r_max / o.dr * (1.0 + 1e-12)));
  if (s.n_bins == 0) throw std::invalid_argument("pair_correlation: dr > r_max");
  return s;
}

/// Coordinates wrapped into [0, L) in the periodic directions (the slit's x is checked).
struct Points {
  std::vector<double> x, y;
};

double wrap(double v, double l) {
  double w = v - l * std::floor(v / l);
  return w >= l ? 0.0 : w;  // v slightly below 0 can round up to l
}

void wrap_into(std::span<const double> x, std::span<const double> y, const Setup& s, Points& p) {
  if (x.size() != y.size()) throw std::invalid_argument("pair_correlation: |x| != |y|");
  if (x.size() < 2) throw std::invalid_argument("pair_correlation: need at least 2 points");
  p.x.resize(x.size());
  p.y.resize(y.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (s.periodic_x) {
      p.x[i] = wrap(x[i], s.lx);
    } else {
      if (!(x[i] >= 0.0 && x[i] <= s.lx)) {
        throw std::invalid_argument("pair_correlation: slit point outside [0, lx]");
      }
      p.x[i] = x[i];
    }
    p.y[i] = wrap(y[i], s.ly);
  }
}

Points wrap_points(std::span<const double> x, std::span<const double> y, const Setup& s) {
  Points p;
  wrap_into(x, y, s, p);
  return p;
}

/// Minimum image of a difference of two wrapped coordinates (|d| < l). Symmetric under
/// d -> -d in floating point, so every estimator bins a pair identically whatever its order.
inline double min_image(double d, double l, double half) {
  if (d > half) return d - l;
  if (d < -half) return d + l;
  return d;
}

/// F(r) = int_{|d| < r} (lx - |d_x|)_+ d^2d: the slit's pair-distance weight inside a disc.
/// r <= lx: lx pi r^2 - (4/3) r^3. r > lx: 4 int_0^lx (lx - x) sqrt(r^2 - x^2) dx.
double slit_disc_integral(double r, double lx) {
  if (r <= lx) return lx * kPi * r * r - 4.0 / 3.0 * r * r * r;
  const double s = std::sqrt(r * r - lx * lx);
  return 4.0 *
         (lx * (0.5 * lx * s + 0.5 * r * r * std::asin(lx / r)) - (r * r * r - s * s * s) / 3.0);
}

/// Add one snapshot's counts of bins [b0, b1) to the histogram (binomial variance, see header).
void add_counts(PairHistogram& hist, const std::vector<std::uint64_t>& counts,
                const std::vector<double>& fraction, std::size_t n, std::size_t b0,
                std::size_t b1) {
  const double m = 0.5 * double(n) * double(n - 1);
  for (std::size_t b = b0; b < b1; ++b) {
    const double c = double(counts[b]);
    hist.pairs[b] += c;
    hist.ideal[b] += m * fraction[b];
    hist.variance[b] += std::max(c, 1.0) * (1.0 - fraction[b]);
  }
}

std::vector<double> continuum_fractions(const Setup& s) {
  std::vector<double> f(s.n_bins);
  for (std::size_t b = 0; b < s.n_bins; ++b) {
    f[b] = uniform_pair_fraction(double(b) * s.dr, double(b + 1) * s.dr, s.lx, s.ly, s.periodic_x);
  }
  return f;
}

/// Exact counts of pairs closer than b_lim dr into bins [0, b_lim), with a cell list of side
/// >= b_lim dr: a pair that close lies in the same or adjacent cells. Neighbour cells are
/// de-duplicated so that fewer than three cells per axis (each a neighbour of itself through
/// the periodic boundary) still count each pair once. The plain twin of ExactCounter (used by
/// accumulate_pairs_grid_reference, so the tests compare the two).
void count_cells_reference(const Points& p, const Setup& s, std::size_t b_lim,
                           std::vector<std::uint64_t>& counts) {
  if (b_lim == 0) return;
  const double r_lim = double(b_lim) * s.dr;
  const double r_lim2 = r_lim * r_lim;
  const std::size_t ncx = std::max<std::size_t>(1, std::size_t(s.lx / r_lim));
  const std::size_t ncy = std::max<std::size_t>(1, std::size_t(s.ly / r_lim));
  const double cx_w = s.lx / double(ncx), cy_w = s.ly / double(ncy);
  const std::size_t n = p.x.size(), nc = ncx * ncy;
  // Counting sort by cell: contiguous coordinates per cell for cache locality.
  std::vector<std::size_t> cell(n), start(nc + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t cx = std::min(ncx - 1, std::size_t(p.x[i] / cx_w));
    const std::size_t cy = std::min(ncy - 1, std::size_t(p.y[i] / cy_w));
    cell[i] = cx * ncy + cy;
    ++start[cell[i] + 1];
  }
  for (std::size_t c = 0; c < nc; ++c) start[c + 1] += start[c];
  std::vector<double> xs(n), ys(n);
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t k = fill[cell[i]]++;
      xs[k] = p.x[i];
      ys[k] = p.y[i];
    }
  }
  const double hx = 0.5 * s.lx, hy = 0.5 * s.ly;
  std::vector<std::size_t> neigh;
  for (std::size_t cx = 0; cx < ncx; ++cx) {
    for (std::size_t cy = 0; cy < ncy; ++cy) {
      const std::size_t c = cx * ncy + cy;
      neigh.clear();
      for (long dx = -1; dx <= 1; ++dx) {
        long nx = long(cx) + dx;
        if (s.periodic_x) {
          nx = (nx + long(ncx)) % long(ncx);
        } else if (nx < 0 || nx >= long(ncx)) {
          continue;
        }
        for (long dy = -1; dy <= 1; ++dy) {
          const long ny = (long(cy) + dy + long(ncy)) % long(ncy);
          const std::size_t q = std::size_t(nx) * ncy + std::size_t(ny);
          if (q >= c) neigh.push_back(q);
        }
      }
      std::sort(neigh.begin(), neigh.end());
      neigh.erase(std::unique(neigh.begin(), neigh.end()), neigh.end());
      for (const std::size_t q : neigh) {
        for (std::size_t i = start[c]; i < start[c + 1]; ++i) {
          const std::size_t j0 = q == c ? i + 1 : start[q];
          for (std::size_t j = j0; j < start[q + 1]; ++j) {
            double dx = xs[j] - xs[i];
            if (s.periodic_x) dx = min_image(dx, s.lx, hx);
            const double dy = min_image(ys[j] - ys[i], s.ly, hy);
            const double r2 = dx * dx + dy * dy;
            if (r2 < r_lim2) {
              const auto b = std::size_t(std::sqrt(r2) * s.inv_dr);
              if (b < b_lim) ++counts[b];
            }
          }
        }
      }
    }
  }
}

// ------------------------------------------------------------------------- grid part

using detail::good_fft_size;

/// NGP grid: mx x my cells tile the box exactly (so cell indices of a uniform point are
/// uniform); px >= mx rows in the FFT (zero padding in the slit to stop wrap-around).
struct Grid {
  std::size_t mx, my, px;
  double ax, ay;
  long kx, ky;  ///< largest |m_x|, m_y that can lie within r_max
};

Grid make_grid(const Setup& s, double a) {
  Grid g{};
  g.mx = good_fft_size(std::size_t(std::ceil(s.lx / a)));
  g.my = good_fft_size(std::size_t(std::ceil(s.ly / a)));
  g.ax = s.lx / double(g.mx);
  g.ay = s.ly / double(g.my);
  g.kx = long(std::ceil(s.r_max / g.ax));
  g.ky = long(std::ceil(s.r_max / g.ay));
  if (!s.periodic_x) g.kx = std::min(g.kx, long(g.mx) - 1);
  // Autocorrelation at |m_x| <= kx is free of wrap-around if px >= mx + kx.
  g.px = s.periodic_x ? g.mx : good_fft_size(g.mx + std::size_t(g.kx));
  return g;
}

void grid_cells(const Points& p, const Grid& g, std::vector<std::size_t>& cx,
                std::vector<std::size_t>& cy) {
  const std::size_t n = p.x.size();
  cx.resize(n);
  cy.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    cx[i] = std::min(g.mx - 1, std::size_t(p.x[i] / g.ax));
    cy[i] = std::min(g.my - 1, std::size_t(p.y[i] / g.ay));
  }
}

/// Calls f(mx, my, bin, probability) for every half-plane lattice displacement m (my > 0, or
/// my = 0 and mx > 0) whose grid distance |m| lies in a bin in [b_lo, n_bins). probability is
/// the exact chance that two uniform points occupy cells displaced by +-m.
template <class F>
void for_each_lattice_vector(const Setup& s, const Grid& g, std::size_t b_lo, F&& f) {
  const double g_inv = 1.0 / (double(g.mx) * double(g.my));
  const double slit_norm = 2.0 / (double(g.mx) * double(g.mx) * double(g.my));
  for (long mx = -g.kx; mx <= g.kx; ++mx) {
    // A displacement of half a period equals its own image; it is at least L/2 >= r_max long,
    // so it is never in a bin and is skipped rather than counted twice.
    if (s.periodic_x && 2 * std::labs(mx) >= long(g.mx)) continue;
    const double dx = double(mx) * g.ax;
    const double prob = s.periodic_x ? 2.0 * g_inv : slit_norm * double(long(g.mx) - std::labs(mx));
    for (long my = (mx > 0 ? 0 : 1); my <= g.ky && 2 * my < long(g.my); ++my) {
      const double dy = double(my) * g.ay;
      const double r2 = dx * dx + dy * dy;
      const auto b = std::size_t(std::sqrt(r2) * s.inv_dr);
      if (b >= b_lo && b < s.n_bins) f(mx, my, b, prob);
    }
  }
}

/// Grid distance bin of a cell displacement (dmx, dmy), the same arithmetic as the lattice
/// enumeration so that both assign a displacement to the same bin.
inline std::size_t lattice_bin(long dmx, long dmy, const Setup& s, const Grid& g) {
  const double dx = double(dmx) * g.ax, dy = double(dmy) * g.ay;
  return std::size_t(std::sqrt(dx * dx + dy * dy) * s.inv_dr);
}

/// Brute-force twin of the FFT grid counts: all pairs, their cells' displacement folded to the
/// minimum image on the cell lattice.
void count_grid_direct(const Points& p, const Setup& s, const Grid& g, std::size_t b_lo,
                       std::vector<std::uint64_t>& counts, std::vector<double>& fraction) {
  std::vector<std::size_t> cx, cy;
  grid_cells(p, g, cx, cy);
  const long mx = long(g.mx), my = long(g.my);
  for (std::size_t i = 0; i < cx.size(); ++i) {
    for (std::size_t j = i + 1; j < cx.size(); ++j) {
      long dx = long(cx[j]) - long(cx[i]);
      long dy = long(cy[j]) - long(cy[i]);
      if (s.periodic_x) {
        if (2 * dx > mx)
          dx -= mx;
        else if (2 * dx < -mx)
          dx += mx;
      }
      if (2 * dy > my)
        dy -= my;
      else if (2 * dy < -my)
        dy += my;
      if ((s.periodic_x && 2 * std::labs(dx) == mx) || 2 * std::labs(dy) == my) continue;
      const std::size_t b = lattice_bin(dx, dy, s, g);
      if (b >= b_lo && b < s.n_bins) ++counts[b];
    }
  }
  for_each_lattice_vector(s, g, b_lo,
                          [&](long, long, std::size_t b, double prob) { fraction[b] += prob; });
}

std::size_t cut_bin(const PairCorrelationOptions& o, const Setup& s) {
  return std::min(s.n_bins, std::size_t(std::ceil(o.r_cut / s.dr - 1e-9)));
}

double auto_grid_spacing(const PairCorrelationOptions& o, const Setup& s) {
  return o.grid_spacing > 0.0 ? o.grid_spacing : std::min(std::max(0.5 * s.dr, 0.1), 0.25);
}

// ------------------------------------------------------------------ the reusable workspace

/// What the pair-distance kernels need of the geometry.
struct SpanGeometry {
  double lx, hx, ly, hy, inv_dr, lim2;
  std::int32_t b_lim;
  bool periodic_x;
};

#if defined(__GNUC__) && defined(__x86_64__) && defined(__SSE2__)
#define SHAKER_HAVE_AVX2_KERNEL 1
/// The AVX2 twin of the four-pair loop of ExactCounter::span (same arithmetic and the same
/// single-precision shortcut, see there): eight pairs at a time; returns how many pairs it
/// binned (a multiple of 8, the caller does the rest). Chosen at run time where the CPU has
/// AVX2 (no FMA: r2 stays the rounded dx*dx + dy*dy of the reference).
__attribute__((target("avx2"))) std::size_t span_avx2(double xi, double yi, const double* xs,
                                                      const double* ys, std::size_t n,
                                                      const SpanGeometry& g, std::int32_t* out) {
  const __m256d vxi = _mm256_set1_pd(xi), vyi = _mm256_set1_pd(yi);
  const __m256d vhx = _mm256_set1_pd(g.hx), vnhx = _mm256_set1_pd(-g.hx);
  const __m256d vlx = _mm256_set1_pd(g.lx);
  const __m256d vhy = _mm256_set1_pd(g.hy), vnhy = _mm256_set1_pd(-g.hy);
  const __m256d vly = _mm256_set1_pd(g.ly);
  const __m256d vinv = _mm256_set1_pd(g.inv_dr), vlim2 = _mm256_set1_pd(g.lim2);
  const __m256d vblim = _mm256_set1_pd(double(g.b_lim));
  const __m256 vinvf = _mm256_set1_ps(float(g.inv_dr)), vblimf = _mm256_set1_ps(float(g.b_lim));
  const __m256 vnear = _mm256_set1_ps(1e-3f), vfar = _mm256_set1_ps(1.0f - 1e-3f);
  const __m256i vblimi = _mm256_set1_epi32(g.b_lim);
  const __m256i even = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8) {
    __m256d r2[2], in[2];
    for (int h = 0; h < 2; ++h) {
      __m256d dx = _mm256_sub_pd(_mm256_loadu_pd(xs + k + 4 * h), vxi);
      if (g.periodic_x) {
        dx =
            _mm256_add_pd(_mm256_sub_pd(dx, _mm256_and_pd(_mm256_cmp_pd(dx, vhx, _CMP_GT_OQ), vlx)),
                          _mm256_and_pd(_mm256_cmp_pd(dx, vnhx, _CMP_LT_OQ), vlx));
      }
      __m256d dy = _mm256_sub_pd(_mm256_loadu_pd(ys + k + 4 * h), vyi);
      dy = _mm256_add_pd(_mm256_sub_pd(dy, _mm256_and_pd(_mm256_cmp_pd(dy, vhy, _CMP_GT_OQ), vly)),
                         _mm256_and_pd(_mm256_cmp_pd(dy, vnhy, _CMP_LT_OQ), vly));
      r2[h] = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
      in[h] = _mm256_cmp_pd(r2[h], vlim2, _CMP_LT_OQ);
    }
    const __m256 f = _mm256_set_m128(_mm256_cvtpd_ps(r2[1]), _mm256_cvtpd_ps(r2[0]));
    const __m256 sf = _mm256_min_ps(_mm256_mul_ps(_mm256_sqrt_ps(f), vinvf), vblimf);
    const __m256i t = _mm256_cvttps_epi32(sf);
    const __m256 frac = _mm256_sub_ps(sf, _mm256_cvtepi32_ps(t));
    const __m256 inf = _mm256_set_m128(
        _mm256_castps256_ps128(_mm256_permutevar8x32_ps(_mm256_castpd_ps(in[1]), even)),
        _mm256_castps256_ps128(_mm256_permutevar8x32_ps(_mm256_castpd_ps(in[0]), even)));
    const __m256 near = _mm256_and_ps(inf, _mm256_or_ps(_mm256_cmp_ps(frac, vnear, _CMP_LT_OQ),
                                                        _mm256_cmp_ps(frac, vfar, _CMP_GT_OQ)));
    if (_mm256_movemask_ps(near)) {
      for (int h = 0; h < 2; ++h) {
        __m256d e = _mm256_min_pd(_mm256_mul_pd(_mm256_sqrt_pd(r2[h]), vinv), vblim);
        e = _mm256_blendv_pd(vblim, e, in[h]);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + k + 4 * h), _mm256_cvttpd_epi32(e));
      }
    } else {
      const __m256i b = _mm256_castps_si256(
          _mm256_blendv_ps(_mm256_castsi256_ps(vblimi), _mm256_castsi256_ps(t), inf));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + k), b);
    }
  }
  return k;
}
#endif

/// Exact counts of the pairs closer than b_lim dr, as count_cells_reference (the same pairs,
/// the same floating-point operations, so the same bins), arranged for speed: the points are
/// sorted by cell, and the neighbours of a point in one cell column form one or two contiguous
/// index ranges, so the kernel runs over long spans (SIMD) and writes bins to a scratch array
/// before the (scalar) histogram increments. A pair (i, j) is counted when i < j in the
/// sorted order.
class ExactCounter {
 public:
  ExactCounter(const Setup& s, std::size_t b_lim) : s_(s), b_lim_(b_lim) {
    const double r_lim = double(b_lim) * s.dr;
    r_lim2_ = r_lim * r_lim;
    // Cells of side >= r_lim / m and neighbours within m cells: m = 2 tests 25/36 of the
    // candidate pairs of m = 1 (the area of 5 x 5 half cells against 3 x 3 whole ones), where
    // the box holds at least 5 such cells per axis.
    if (s.lx >= 5.0 * r_lim / 2.0 && s.ly >= 5.0 * r_lim / 2.0) m_ = 2;
    ncx_ = std::max<std::size_t>(1, std::size_t(double(m_) * s.lx / r_lim));
    ncy_ = std::max<std::size_t>(1, std::size_t(double(m_) * s.ly / r_lim));
    cx_w_ = s.lx / double(ncx_);
    cy_w_ = s.ly / double(ncy_);
    start_.assign(ncx_ * ncy_ + 1, 0);
    hist_.assign(4 * (b_lim + 1), 0);  // 4 copies of b_lim + 1 slots; slot b_lim: out of range
#ifdef SHAKER_HAVE_AVX2_KERNEL
    // SHAKER_NO_AVX2 (any value) keeps the SSE2 kernel: the tests run both.
    avx2_ = __builtin_cpu_supports("avx2") && std::getenv("SHAKER_NO_AVX2") == nullptr;
#endif
  }

  /// Adds the counts of bins [0, b_lim) to counts.
  void count(const Points& p, std::vector<std::uint64_t>& counts) {
    if (b_lim_ == 0) return;
    sort(p);
    std::fill(hist_.begin(), hist_.end(), 0);
    const long m = long(m_), ncx = long(ncx_), ncy = long(ncy_);
    std::size_t cols[5];
    for (long cx = 0; cx < ncx; ++cx) {
      // Neighbouring columns, each once (all of them where fewer than 2m + 1 exist).
      std::size_t n_cols = 0;
      if (!s_.periodic_x) {
        for (long q = std::max(0L, cx - m); q <= std::min(ncx - 1, cx + m); ++q) {
          cols[n_cols++] = std::size_t(q);
        }
      } else if (ncx < 2 * m + 1) {
        for (long q = 0; q < ncx; ++q) cols[n_cols++] = std::size_t(q);
      } else {
        for (long d = -m; d <= m; ++d) cols[n_cols++] = std::size_t((cx + d + ncx) % ncx);
      }
      for (long cy = 0; cy < ncy; ++cy) {
        // Neighbouring y cells [lo, hi] of each column: one range, two where they wrap.
        std::size_t ylo[2], yhi[2], n_y = 0;
        const long lo = cy - m, hi = cy + m;
        if (ncy < 2 * m + 1) {
          ylo[0] = 0, yhi[0] = std::size_t(ncy - 1), n_y = 1;
        } else if (lo < 0) {
          ylo[0] = 0, yhi[0] = std::size_t(hi), n_y = 2;
          ylo[1] = std::size_t(ncy + lo), yhi[1] = std::size_t(ncy - 1);
        } else if (hi >= ncy) {
          ylo[0] = std::size_t(lo), yhi[0] = std::size_t(ncy - 1), n_y = 2;
          ylo[1] = 0, yhi[1] = std::size_t(hi - ncy);
        } else {
          ylo[0] = std::size_t(lo), yhi[0] = std::size_t(hi), n_y = 1;
        }
        const std::size_t c = std::size_t(cx * ncy + cy);
        for (std::size_t i = start_[c]; i < start_[c + 1]; ++i) {
          for (std::size_t a = 0; a < n_cols; ++a) {
            for (std::size_t b = 0; b < n_y; ++b) {
              const std::size_t j0 = std::max(start_[cols[a] * ncy_ + ylo[b]], i + 1);
              const std::size_t j1 = start_[cols[a] * ncy_ + yhi[b] + 1];
              if (j0 < j1) span(i, j0, j1);
            }
          }
        }
      }
    }
    for (std::size_t b = 0; b < b_lim_; ++b) {
      counts[b] += hist_[4 * b] + hist_[4 * b + 1] + hist_[4 * b + 2] + hist_[4 * b + 3];
    }
  }

 private:
  void sort(const Points& p) {
    const std::size_t n = p.x.size(), nc = ncx_ * ncy_;
    cell_.resize(n);
    xs_.resize(n);
    ys_.resize(n);
    bins_.resize(n);
    std::fill(start_.begin(), start_.end(), 0);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t cx = std::min(ncx_ - 1, std::size_t(p.x[i] / cx_w_));
      const std::size_t cy = std::min(ncy_ - 1, std::size_t(p.y[i] / cy_w_));
      cell_[i] = cx * ncy_ + cy;
      ++start_[cell_[i] + 1];
    }
    for (std::size_t c = 0; c < nc; ++c) start_[c + 1] += start_[c];
    fill_.assign(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t k = fill_[cell_[i]]++;
      xs_[k] = p.x[i];
      ys_[k] = p.y[i];
    }
  }

  /// Bins of the pairs (i, j), j in [j0, j1): trunc(sqrt(r2) inv_dr) when r2 < r_lim^2 and
  /// that is < b_lim, else b_lim; r2 from the minimum-image differences exactly as min_image()
  /// (d > h: d - l; d < -h: d + l; else d, and (d - (l or 0)) + (l or 0) gives those doubles).
  /// The double sqrt is the slow step (4 cycles per value here), so four pairs at a time take
  /// s = sqrt(r2) inv_dr in single precision (relative error < 2.2e-7, so |s - s_exact| <
  /// 2.2e-7 (b_lim + 1) < 1e-3 for b_lim <= 4000) and keep its bin unless s lies within 1e-3
  /// of an integer; such rare groups (and everything when b_lim > 4000) take the double path.
  /// The bins are therefore those of the double arithmetic, bit for bit.
  void span(std::size_t i, std::size_t j0, std::size_t j1) {
    const double xi = xs_[i], yi = ys_[i];
    const double lx = s_.lx, hx = 0.5 * s_.lx, ly = s_.ly, hy = 0.5 * s_.ly;
    const double inv = s_.inv_dr, lim2 = r_lim2_, blim = double(b_lim_);
    const double* xs = xs_.data();
    const double* ys = ys_.data();
    std::int32_t* out = bins_.data();
    std::size_t j = j0;
    std::size_t k = 0;
    const bool px = s_.periodic_x;
#if defined(__SSE2__)
    const __m128d vxi = _mm_set1_pd(xi), vyi = _mm_set1_pd(yi);
    const __m128d vhx = _mm_set1_pd(hx), vnhx = _mm_set1_pd(-hx), vlx = _mm_set1_pd(lx);
    const __m128d vhy = _mm_set1_pd(hy), vnhy = _mm_set1_pd(-hy), vly = _mm_set1_pd(ly);
    const __m128d vinv = _mm_set1_pd(inv), vlim2 = _mm_set1_pd(lim2), vblim = _mm_set1_pd(blim);
    auto r2_at = [&](std::size_t q) {
      __m128d dx = _mm_sub_pd(_mm_loadu_pd(xs + q), vxi);
      if (px) {
        dx = _mm_add_pd(_mm_sub_pd(dx, _mm_and_pd(_mm_cmpgt_pd(dx, vhx), vlx)),
                        _mm_and_pd(_mm_cmplt_pd(dx, vnhx), vlx));
      }
      __m128d dy = _mm_sub_pd(_mm_loadu_pd(ys + q), vyi);
      dy = _mm_add_pd(_mm_sub_pd(dy, _mm_and_pd(_mm_cmpgt_pd(dy, vhy), vly)),
                      _mm_and_pd(_mm_cmplt_pd(dy, vnhy), vly));
      return _mm_add_pd(_mm_mul_pd(dx, dx), _mm_mul_pd(dy, dy));
    };
    auto exact = [&](__m128d r2, __m128d in, std::int32_t* o) {
      __m128d t = _mm_min_pd(_mm_mul_pd(_mm_sqrt_pd(r2), vinv), vblim);
      t = _mm_or_pd(_mm_and_pd(in, t), _mm_andnot_pd(in, vblim));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(o), _mm_cvttpd_epi32(t));
    };
#ifdef SHAKER_HAVE_AVX2_KERNEL
    if (avx2_ && b_lim_ <= 4000) {
      const SpanGeometry g{lx, hx, ly, hy, inv, lim2, std::int32_t(b_lim_), px};
      k = span_avx2(xi, yi, xs + j, ys + j, j1 - j, g, out);
      j += k;
    }
#endif
    if (b_lim_ <= 4000) {
      const __m128 vinvf = _mm_set1_ps(float(inv)), vblimf = _mm_set1_ps(float(b_lim_));
      const __m128 vnear = _mm_set1_ps(1e-3f), vfar = _mm_set1_ps(1.0f - 1e-3f);
      const __m128i vblimi = _mm_set1_epi32(std::int32_t(b_lim_));
      for (; j + 4 <= j1; j += 4, k += 4) {
        const __m128d ra = r2_at(j), rb = r2_at(j + 2);
        const __m128d ina = _mm_cmplt_pd(ra, vlim2), inb = _mm_cmplt_pd(rb, vlim2);
        const __m128 f = _mm_movelh_ps(_mm_cvtpd_ps(ra), _mm_cvtpd_ps(rb));
        const __m128 sf = _mm_min_ps(_mm_mul_ps(_mm_sqrt_ps(f), vinvf), vblimf);
        const __m128i t = _mm_cvttps_epi32(sf);
        const __m128 frac = _mm_sub_ps(sf, _mm_cvtepi32_ps(t));
        const __m128 in =
            _mm_shuffle_ps(_mm_castpd_ps(ina), _mm_castpd_ps(inb), _MM_SHUFFLE(2, 0, 2, 0));
        const __m128 near =
            _mm_and_ps(in, _mm_or_ps(_mm_cmplt_ps(frac, vnear), _mm_cmpgt_ps(frac, vfar)));
        if (_mm_movemask_ps(near)) {
          exact(ra, ina, out + k);
          exact(rb, inb, out + k + 2);
        } else {
          const __m128i mi = _mm_castps_si128(in);
          const __m128i b = _mm_or_si128(_mm_and_si128(mi, t), _mm_andnot_si128(mi, vblimi));
          _mm_storeu_si128(reinterpret_cast<__m128i*>(out + k), b);
        }
      }
    }
    for (; j + 2 <= j1; j += 2, k += 2) {
      const __m128d r2 = r2_at(j);
      exact(r2, _mm_cmplt_pd(r2, vlim2), out + k);
    }
#endif  // __SSE2__: elsewhere the scalar loop below does every pair
    for (; j < j1; ++j, ++k) {
      double dx = xs[j] - xi;
      if (px) dx = (dx - (dx > hx ? lx : 0.0)) + (dx < -hx ? lx : 0.0);
      double dy = ys[j] - yi;
      dy = (dy - (dy > hy ? ly : 0.0)) + (dy < -hy ? ly : 0.0);
      const double r2 = dx * dx + dy * dy;
      const double t = std::min(std::sqrt(r2) * inv, blim);
      out[k] = std::int32_t(r2 < lim2 ? t : blim);
    }
    // Four interleaved copies of the histogram: many consecutive pairs fall in the same bin
    // (above all the out-of-range slot b_lim), and increments of one counter would wait on
    // each other through memory.
    std::uint64_t* h = hist_.data();
    for (std::size_t m = 0; m < k; ++m) ++h[(std::size_t(out[m]) << 2) | (m & 3)];
  }

  Setup s_;
  std::size_t b_lim_;
  std::size_t m_ = 1;  // neighbours within m_ cells
  bool avx2_ = false;
  double r_lim2_ = 0.0, cx_w_ = 0.0, cy_w_ = 0.0;
  std::size_t ncx_ = 1, ncy_ = 1;
  std::vector<std::size_t> cell_, start_, fill_;
  std::vector<double> xs_, ys_;
  std::vector<std::int32_t> bins_;
  std::vector<std::uint64_t> hist_;
};

/// Smallest double r2 with trunc(sqrt(r2) * inv_dr) >= b: binning by comparisons with these
/// edges gives exactly the bins of the sqrt (which is monotone in r2), without the sqrt.
double bin_edge_r2(std::size_t b, const Setup& s) {
  auto reaches = [&](double r2) { return std::size_t(std::sqrt(r2) * s.inv_dr) >= b; };
  double t = (double(b) * s.dr) * (double(b) * s.dr);
  if (reaches(t)) {
    while (t > 0.0 && reaches(std::nextafter(t, 0.0))) t = std::nextafter(t, 0.0);
  } else {
    while (!reaches(t)) t = std::nextafter(t, std::numeric_limits<double>::infinity());
  }
  return t;
}

/// The FFT grid counts from bin b_lo on, with the grid, its buffer, plans and the lattice
/// expectations made once. C(m) = sum_c n(c) n(c + m) by FFT (Wiener-Khinchin): for m != 0 the
/// number of ordered pairs of points whose cells are displaced by m, i.e. the unordered pairs
/// at +-m. The values are integers up to round-off ~1e-16 log2(G) sum_c n(c)^2 (< 1e-9 for
/// N = 80 000), so rounding recovers them exactly; a run of displacements in one bin and one
/// grid row is summed before rounding (the error of a sum of < 10^5 values stays < 1e-4).
class GridCounter {
 public:
  GridCounter(const Setup& s, double a, std::size_t b_lo)
      : s_(s), g_(make_grid(s, a)), b_lo_(b_lo) {
    nyc_ = g_.my / 2 + 1;
    stride_ = 2 * nyc_;
    total_ = g_.px * stride_;
    buf_ = detail::grid_buffer(total_);
    auto* c = reinterpret_cast<fftw_complex*>(buf_.get());
    {
      std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
      fwd_ = fftw_plan_dft_r2c_2d(int(g_.px), int(g_.my), buf_.get(), c, FFTW_ESTIMATE);
      bwd_ = fftw_plan_dft_c2r_2d(int(g_.px), int(g_.my), c, buf_.get(), FFTW_ESTIMATE);
    }
    if (!fwd_ || !bwd_) throw std::runtime_error("pair_correlation: FFTW planning failed");
    fraction_.assign(s.n_bins, 0.0);
    for_each_lattice_vector(s, g_, b_lo,
                            [&](long, long, std::size_t b, double prob) { fraction_[b] += prob; });
    edge_.resize(s.n_bins + 1);
    for (std::size_t b = 0; b <= s.n_bins; ++b) edge_[b] = bin_edge_r2(b, s);
    dy2_.resize(std::size_t(g_.ky) + 1);
    for (long my = 0; my <= g_.ky; ++my) {
      const double dy = double(my) * g_.ay;
      dy2_[std::size_t(my)] = dy * dy;
    }
  }
  ~GridCounter() {
    std::lock_guard<std::mutex> lock(detail::fftw_planner_mutex());
    fftw_destroy_plan(fwd_);
    fftw_destroy_plan(bwd_);
  }
  GridCounter(const GridCounter&) = delete;
  GridCounter& operator=(const GridCounter&) = delete;

  const Grid& grid() const { return g_; }
  const std::vector<double>& fraction() const { return fraction_; }

  /// Adds the counts of bins [b_lo, n_bins) to counts.
  void count(const Points& p, std::vector<std::uint64_t>& counts) {
    double* a = buf_.get();
    std::memset(a, 0, total_ * sizeof(double));
    for (std::size_t i = 0; i < p.x.size(); ++i) {
      const std::size_t cx = std::min(g_.mx - 1, std::size_t(p.x[i] / g_.ax));
      const std::size_t cy = std::min(g_.my - 1, std::size_t(p.y[i] / g_.ay));
      a[cx * stride_ + cy] += 1.0;
    }
    fftw_execute(fwd_);
    auto* c = reinterpret_cast<fftw_complex*>(a);
    for (std::size_t k = 0; k < g_.px * nyc_; ++k) {
      c[k][0] = c[k][0] * c[k][0] + c[k][1] * c[k][1];
      c[k][1] = 0.0;
    }
    fftw_execute(bwd_);
    const double scale = 1.0 / (double(g_.px) * double(g_.my));  // FFTW is unnormalised
    const double* edge = edge_.data();
    const std::size_t nb = s_.n_bins;
    // The displacements of for_each_lattice_vector, row by row; along a row r2 grows with my,
    // so the bin only steps up.
    const long my_last = std::min(g_.ky, (long(g_.my) - 1) / 2);
    for (long mx = -g_.kx; mx <= g_.kx; ++mx) {
      if (s_.periodic_x && 2 * std::labs(mx) >= long(g_.mx)) continue;
      const double dx = double(mx) * g_.ax;
      const double dx2 = dx * dx;
      const double* row = a + std::size_t((mx + long(g_.px)) % long(g_.px)) * stride_;
      long my = mx > 0 ? 0 : 1;
      if (my > my_last) continue;
      double r2 = dx2 + dy2_[std::size_t(my)];
      std::size_t b = std::size_t(std::upper_bound(edge, edge + nb + 1, r2) - edge) - 1;
      while (b < nb) {
        const double next = edge[b + 1];
        double sum = 0.0;
        while (r2 < next) {
          sum += row[my];
          if (++my > my_last) break;
          r2 = dx2 + dy2_[std::size_t(my)];
        }
        if (b >= b_lo_) counts[b] += std::uint64_t(std::llround(std::max(0.0, sum * scale)));
        if (my > my_last) break;
        while (b < nb && edge[b + 1] <= r2) ++b;
      }
    }
  }

 private:
  Setup s_;
  Grid g_;
  std::size_t b_lo_;
  std::size_t nyc_ = 0, stride_ = 0, total_ = 0;
  std::unique_ptr<double, detail::AlignedFree> buf_;
  fftw_plan fwd_ = nullptr, bwd_ = nullptr;
  std::vector<double> fraction_, edge_, dy2_;
};

}  // namespace

struct PairCounter::Impl {
  Setup s;
  std::size_t b_cut;
  double a;
  std::vector<double> continuum;  // uniform-pair fractions of every bin
  Points points;
  std::vector<std::uint64_t> counts;
  std::optional<ExactCounter> exact_cut, exact_all;
  std::unique_ptr<GridCounter> grid;

  explicit Impl(const PairCorrelationOptions& o)
      : s(make_setup(o)), b_cut(cut_bin(o, s)), a(auto_grid_spacing(o, s)) {}

  void begin(std::span<const double> x, std::span<const double> y, const PairHistogram& hist) {
    if (hist.pairs.size() != s.n_bins) throw std::invalid_argument("pair_correlation: bins differ");
    wrap_into(x, y, s, points);
    if (continuum.empty()) continuum = continuum_fractions(s);
    counts.assign(s.n_bins, 0);
  }
};

PairCounter::PairCounter(const PairCorrelationOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}
PairCounter::~PairCounter() = default;
PairCounter::PairCounter(PairCounter&&) noexcept = default;
PairCounter& PairCounter::operator=(PairCounter&&) noexcept = default;

void PairCounter::accumulate(std::span<const double> x, std::span<const double> y,
                             PairHistogram& hist) {
  Impl& m = *impl_;
  m.begin(x, y, hist);
  if (!m.exact_cut) m.exact_cut.emplace(m.s, m.b_cut);
  m.exact_cut->count(m.points, m.counts);
  add_counts(hist, m.counts, m.continuum, m.points.x.size(), 0, m.b_cut);
  if (m.b_cut < m.s.n_bins) {
    if (!m.grid) m.grid = std::make_unique<GridCounter>(m.s, m.a, m.b_cut);
    m.grid->count(m.points, m.counts);
    add_counts(hist, m.counts, m.grid->fraction(), m.points.x.size(), m.b_cut, m.s.n_bins);
    hist.grid_spacing_x = m.grid->grid().ax;
    hist.grid_spacing_y = m.grid->grid().ay;
    hist.r_cut = double(m.b_cut) * m.s.dr;
  }
  ++hist.snapshots;
}

void PairCounter::accumulate_cells(std::span<const double> x, std::span<const double> y,
                                   PairHistogram& hist) {
  Impl& m = *impl_;
  m.begin(x, y, hist);
  if (!m.exact_all) m.exact_all.emplace(m.s, m.s.n_bins);
  m.exact_all->count(m.points, m.counts);
  add_counts(hist, m.counts, m.continuum, m.points.x.size(), 0, m.s.n_bins);
  ++hist.snapshots;
}

namespace {

/// The reference twin of PairCounter::accumulate: count_cells_reference below r_cut and the
/// brute-force cell-pair loop above.
void accumulate_grid_reference(std::span<const double> x, std::span<const double> y,
                               const PairCorrelationOptions& o, PairHistogram& hist) {
  const Setup s = make_setup(o);
  if (hist.pairs.size() != s.n_bins) throw std::invalid_argument("pair_correlation: bins differ");
  const Points p = wrap_points(x, y, s);
  const std::size_t b_cut = cut_bin(o, s);
  std::vector<std::uint64_t> counts(s.n_bins, 0);
  std::vector<double> fraction = continuum_fractions(s);
  count_cells_reference(p, s, b_cut, counts);
  add_counts(hist, counts, fraction, p.x.size(), 0, b_cut);
  if (b_cut < s.n_bins) {
    const Grid g = make_grid(s, auto_grid_spacing(o, s));
    std::fill(fraction.begin(), fraction.end(), 0.0);
    count_grid_direct(p, s, g, b_cut, counts, fraction);
    add_counts(hist, counts, fraction, p.x.size(), b_cut, s.n_bins);
    hist.grid_spacing_x = g.ax;
    hist.grid_spacing_y = g.ay;
    hist.r_cut = double(b_cut) * s.dr;
  }
  ++hist.snapshots;
}

}  // namespace

double uniform_pair_fraction(double r1, double r2, double lx, double ly, bool periodic_x) {
  if (periodic_x) return kPi * (r2 * r2 - r1 * r1) / (lx * ly);
  return (slit_disc_integral(r2, lx) - slit_disc_integral(r1, lx)) / (lx * lx * ly);
}

PairHistogram make_pair_histogram(const PairCorrelationOptions& options) {
  const Setup s = make_setup(options);
  PairHistogram h;
  h.dr = s.dr;
  h.pairs.assign(s.n_bins, 0.0);
  h.ideal.assign(s.n_bins, 0.0);
  h.variance.assign(s.n_bins, 0.0);
  return h;
}

void accumulate_pairs_reference(std::span<const double> x, std::span<const double> y,
                                const PairCorrelationOptions& o, PairHistogram& hist) {
  const Setup s = make_setup(o);
  if (hist.pairs.size() != s.n_bins) throw std::invalid_argument("pair_correlation: bins differ");
  const Points p = wrap_points(x, y, s);
  const std::size_t n = p.x.size();
  const double r_max2 = double(s.n_bins) * s.dr * double(s.n_bins) * s.dr;
  const double hx = 0.5 * s.lx, hy = 0.5 * s.ly;
  std::vector<std::uint64_t> counts(s.n_bins, 0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      double dx = p.x[j] - p.x[i];
      if (s.periodic_x) dx = min_image(dx, s.lx, hx);
      const double dy = min_image(p.y[j] - p.y[i], s.ly, hy);
      const double r2 = dx * dx + dy * dy;
      if (r2 < r_max2) {
        const auto b = std::size_t(std::sqrt(r2) * s.inv_dr);
        if (b < s.n_bins) ++counts[b];
      }
    }
  }
  add_counts(hist, counts, continuum_fractions(s), n, 0, s.n_bins);
  ++hist.snapshots;
}

void accumulate_pairs_cells(std::span<const double> x, std::span<const double> y,
                            const PairCorrelationOptions& o, PairHistogram& hist) {
  PairCounter(o).accumulate_cells(x, y, hist);
}

void accumulate_pairs(std::span<const double> x, std::span<const double> y,
                      const PairCorrelationOptions& options, PairHistogram& hist) {
  PairCounter(options).accumulate(x, y, hist);
}

void accumulate_pairs_grid_reference(std::span<const double> x, std::span<const double> y,
                                     const PairCorrelationOptions& options, PairHistogram& hist) {
  accumulate_grid_reference(x, y, options, hist);
}

PairCorrelation normalise_pairs(const PairHistogram& hist, const PairCorrelationOptions& o) {
  const Setup s = make_setup(o);
  if (hist.pairs.size() != s.n_bins) throw std::invalid_argument("pair_correlation: bins differ");
  PairCorrelation out;
  out.snapshots = hist.snapshots;
  out.grid_spacing_x = hist.grid_spacing_x;
  out.grid_spacing_y = hist.grid_spacing_y;
  out.r_cut = hist.r_cut;
  out.r.resize(s.n_bins);
  out.h.resize(s.n_bins);
  out.h_error.resize(s.n_bins);
  for (std::size_t b = 0; b < s.n_bins; ++b) {
    out.r[b] = (double(b) + 0.5) * s.dr;
    if (hist.ideal[b] > 0.0) {
      out.h[b] = hist.pairs[b] / hist.ideal[b] - 1.0;
      out.h_error[b] = std::sqrt(hist.variance[b]) / hist.ideal[b];
    } else {  // no expectation (no lattice vector in the bin): carries no information
      out.h[b] = 0.0;
      out.h_error[b] = std::numeric_limits<double>::infinity();
    }
  }
  // O(1/N) offset: inverse-variance weighted mean of h over r >= r_end - width.
  const double r_end = double(s.n_bins) * s.dr;
  const double width = o.offset_width > 0.0 ? o.offset_width : std::max(s.dr, 0.05 * r_end);
  double sw = 0.0, swh = 0.0;
  for (std::size_t b = 0; b < s.n_bins; ++b) {
    if (out.r[b] < r_end - width || !std::isfinite(out.h_error[b]) || out.h_error[b] <= 0.0) {
      continue;
    }
    const double w = 1.0 / (out.h_error[b] * out.h_error[b]);
    sw += w;
    swh += w * out.h[b];
  }
  if (sw > 0.0) {
    out.offset = swh / sw;
    out.offset_error = 1.0 / std::sqrt(sw);
  }
  if (o.subtract_offset) {
    for (double& v : out.h) v -= out.offset;
    out.offset_subtracted = true;
  }
  return out;
}

PairCorrelation pair_correlation_reference(std::span<const double> x, std::span<const double> y,
                                           const PairCorrelationOptions& options) {
  PairHistogram h = make_pair_histogram(options);
  accumulate_pairs_reference(x, y, options, h);
  return normalise_pairs(h, options);
}

PairCorrelation pair_correlation_cells(std::span<const double> x, std::span<const double> y,
                                       const PairCorrelationOptions& options) {
  PairHistogram h = make_pair_histogram(options);
  accumulate_pairs_cells(x, y, options, h);
  return normalise_pairs(h, options);
}

PairCorrelation pair_correlation(std::span<const double> x, std::span<const double> y,
                                 const PairCorrelationOptions& options) {
  PairHistogram h = make_pair_histogram(options);
  accumulate_pairs(x, y, options, h);
  return normalise_pairs(h, options);
}

}  // namespace shaker::analysis
