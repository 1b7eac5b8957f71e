#include "core/analysis/fft_support.hpp"
#include "core/analysis/pair_correlation.hpp"

#include <fftw3.h>
#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <memory>
#include <numbers>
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

Points wrap_points(std::span<const double> x, std::span<const double> y, const Setup& s) {
  if (x.size() != y.size()) throw std::invalid_argument("pair_correlation: |x| != |y|");
  if (x.size() < 2) throw std::invalid_argument("pair_correlation: need at least 2 points");
  Points p{std::vector<double>(x.size()), std::vector<double>(y.size())};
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
/// the periodic boundary) still count each pair once.
void count_cells(const Points& p, const Setup& s, std::size_t b_lim,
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

using detail::AlignedFree;
using detail::grid_buffer;

/// C(m) = sum_c n(c) n(c + m) by FFT (Wiener-Khinchin): for m != 0 the number of ordered pairs
/// of points whose cells are displaced by m, i.e. the unordered pairs at +-m. The values are
/// integers up to round-off ~1e-16 sum_c n(c)^2, so rounding recovers them exactly.
void count_grid_fft(const Points& p, const Setup& s, const Grid& g, std::size_t b_lo,
                    std::vector<std::uint64_t>& counts, std::vector<double>& fraction) {
  const std::size_t nyc = g.my / 2 + 1, stride = 2 * nyc;
  const std::size_t total = g.px * stride;
  const auto buf = grid_buffer(total);
  double* a = buf.get();
  std::vector<std::size_t> cx, cy;
  grid_cells(p, g, cx, cy);
  for (std::size_t i = 0; i < cx.size(); ++i) a[cx[i] * stride + cy[i]] += 1.0;
  auto* c = reinterpret_cast<fftw_complex*>(a);
  fftw_plan fwd = fftw_plan_dft_r2c_2d(int(g.px), int(g.my), a, c, FFTW_ESTIMATE);
  fftw_plan bwd = fftw_plan_dft_c2r_2d(int(g.px), int(g.my), c, a, FFTW_ESTIMATE);
  fftw_execute(fwd);
  for (std::size_t k = 0; k < g.px * nyc; ++k) {
    c[k][0] = c[k][0] * c[k][0] + c[k][1] * c[k][1];
    c[k][1] = 0.0;
  }
  fftw_execute(bwd);
  fftw_destroy_plan(fwd);
  fftw_destroy_plan(bwd);
  const double scale = 1.0 / (double(g.px) * double(g.my));  // FFTW is unnormalised
  for_each_lattice_vector(s, g, b_lo, [&](long mx, long my, std::size_t b, double prob) {
    const std::size_t row = std::size_t((mx + long(g.px)) % long(g.px));
    const double v = a[row * stride + std::size_t(my)] * scale;
    counts[b] += std::uint64_t(std::llround(std::max(0.0, v)));
    fraction[b] += prob;
  });
}

/// Brute-force twin of count_grid_fft: all pairs, their cells' displacement folded to the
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

enum class GridMethod { fft, direct };

void accumulate_split(std::span<const double> x, std::span<const double> y,
                      const PairCorrelationOptions& o, PairHistogram& hist, GridMethod method) {
  const Setup s = make_setup(o);
  if (hist.pairs.size() != s.n_bins) throw std::invalid_argument("pair_correlation: bins differ");
  const Points p = wrap_points(x, y, s);
  const auto b_cut = std::min(s.n_bins, std::size_t(std::ceil(o.r_cut / s.dr - 1e-9)));
  std::vector<std::uint64_t> counts(s.n_bins, 0);
  std::vector<double> fraction = continuum_fractions(s);
  count_cells(p, s, b_cut, counts);
  add_counts(hist, counts, fraction, p.x.size(), 0, b_cut);
  if (b_cut < s.n_bins) {
    const double a =
        o.grid_spacing > 0.0 ? o.grid_spacing : std::min(std::max(0.5 * s.dr, 0.1), 0.25);
    const Grid g = make_grid(s, a);
    std::fill(fraction.begin(), fraction.end(), 0.0);
    if (method == GridMethod::fft) {
      count_grid_fft(p, s, g, b_cut, counts, fraction);
    } else {
      count_grid_direct(p, s, g, b_cut, counts, fraction);
    }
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
  const Setup s = make_setup(o);
  if (hist.pairs.size() != s.n_bins) throw std::invalid_argument("pair_correlation: bins differ");
  const Points p = wrap_points(x, y, s);
  std::vector<std::uint64_t> counts(s.n_bins, 0);
  count_cells(p, s, s.n_bins, counts);
  add_counts(hist, counts, continuum_fractions(s), p.x.size(), 0, s.n_bins);
  ++hist.snapshots;
}

void accumulate_pairs(std::span<const double> x, std::span<const double> y,
                      const PairCorrelationOptions& options, PairHistogram& hist) {
  accumulate_split(x, y, options, hist, GridMethod::fft);
}

void accumulate_pairs_grid_reference(std::span<const double> x, std::span<const double> y,
                                     const PairCorrelationOptions& options, PairHistogram& hist) {
  accumulate_split(x, y, options, hist, GridMethod::direct);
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
