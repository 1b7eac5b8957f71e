#pragma once
/// \file
/// Total correlation function h(r) = g(r) - 1 of the projected (xy) positions
/// (docs/model.md "Measurements"). Three estimators with the same signature:
///  - pair_correlation_reference: all pairs, minimum image; the obviously-correct reference.
///  - pair_correlation_cells:     cell-list counting; exact (identical counts), cheap for short r.
///  - pair_correlation:           exact cell-list counts for r < r_cut plus, for r >= r_cut, the
///    exact pair counts of nearest-grid-point cells at each grid displacement, obtained from an
///    FFT autocorrelation of the cell occupation numbers (integers, rounded from the FFT).
///
/// Normalisation. Bin b holds the number n_b of unordered pairs whose distance lies in
/// [b dr, (b+1) dr). It is divided by its expectation E_b for N independent uniform points in
/// the same geometry, h_b = n_b / E_b - 1, so uniform points give E[h_b] = 0 exactly:
///  - periodic box:  E_b = M pi (r2^2 - r1^2) / (Lx Ly), M = N (N-1)/2  (annulus inside the
///    minimum-image cell because r_max <= min(Lx, Ly)/2);
///  - slit (x not periodic): E_b = M [F(r2) - F(r1)] / (Lx^2 Ly) with F(r) the integral over the
///    disc of radius r of the triangular dx distribution (Lx - |dx|)_+ (exact, see the .cpp);
///  - grid bins: E_b = M sum_{m in b} P(m), P(m) the exact probability that two uniform points
///    fall in cells with displacement +-m (2/G periodic, 2 (Mx-|mx|)/(Mx^2 My) in the slit).
/// The grid estimator is thus unbiased for uniform points; for correlated points it measures h
/// smoothed by the NGP cell-pair window (triangle of half-width a per axis, variance a^2/6), a
/// bias of about (a^2/12) laplacian(h), negligible for the smooth tails at r >= r_cut. The
/// window also moves pairs across bin edges: the radial resolution is ~ sqrt(dr^2/12 + a^2/6),
/// and fast and reference differ per bin by ~0.6 error bars (a = dr/2; measured in the tests).
/// With a > dr (the observer's a = 0.25 at dr = 0.1) most pairs move by up to a bin, so
/// neighbouring bins are correlated and fast and reference differ per bin by ~1.1 error bars
/// (two partly independent counts of the same pairs; on 1-sigma bins by ~0.35). A bin then
/// also averages h over the directions of its lattice vectors only: that matters for an h that
/// is anisotropic in the mean (a coherent plane-wave density modulation: chi2/nu 1.6 - 1.9
/// against the exact J0 at a = 0.25, dr = 0.1, against 1.0 at a = 0.1), not for isotropic
/// ensembles (tests: uniform points, isotropic clusters).
///
/// Errors. h_error is the binomial count error of each bin: var(n_b) = n_b (1 - p_b),
/// p_b = E_b / M (exact for uniform points in the periodic box, where the indicator variables of
/// pairs sharing a point are independent); empty bins use n_b = 1 (an upper-limit-like error).
/// It ignores the correlations of pair counts in a correlated fluid, so it is a lower bound
/// there; average over snapshots and compare with the snapshot-to-snapshot scatter when needed.
///
/// Finite-size offset. A fixed-N two-point function carries an O(1/N) offset; `offset` is the
/// weighted mean of h over the last bins (r >= r_max - offset_width) and its error. It is
/// always reported and subtracted from h only when subtract_offset is set.

#include <cstddef>
#include <memory>
#include <span>
#include <vector>

namespace shaker::analysis {

struct PairCorrelationOptions {
  double lx = 0.0;            ///< box length in x (sigma); the slit's wall separation
  double ly = 0.0;            ///< box length in y (sigma), always periodic
  bool periodic_x = true;     ///< false: slit, walls at x = 0 and x = lx, no image in x
  double dr = 0.1;            ///< bin width (sigma)
  double r_max = 0.0;         ///< largest r (sigma); 0 -> min(lx, ly)/2. The slit allows <= ly/2
  double r_cut = 10.0;        ///< fast estimator: exact counting below, grid at and above (sigma)
  double grid_spacing = 0.0;  ///< fast estimator: largest grid cell side a (sigma); 0 -> auto,
                              ///< min(max(dr/2, 0.1), 0.25)
  double offset_width = 0.0;  ///< width of the r range at r_max used for the offset (sigma);
                              ///< 0 -> max(dr, 0.05 r_max)
  bool subtract_offset = false;  ///< shift h so that its mean over the offset range is 0
};

/// Pair counts accumulated over snapshots (sums over snapshots of n_b, E_b and var n_b).
struct PairHistogram {
  double dr = 0.0;
  std::vector<double> pairs;     ///< sum of n_b (unordered pairs)
  std::vector<double> ideal;     ///< sum of E_b (uniform-density expectation, same N)
  std::vector<double> variance;  ///< sum of the binomial var(n_b)
  std::size_t snapshots = 0;
  double grid_spacing_x = 0.0;  ///< grid cell sides used by the fast estimator (0 if unused)
  double grid_spacing_y = 0.0;
  double r_cut = 0.0;  ///< r from which grid counts were used (bin edge; 0 if unused)
};

struct PairCorrelation {
  std::vector<double> r;        ///< bin centres (sigma)
  std::vector<double> h;        ///< g - 1 (offset-subtracted iff offset_subtracted)
  std::vector<double> h_error;  ///< binomial count error (see file comment)
  double offset = 0.0;          ///< mean h over the offset range (before any subtraction)
  double offset_error = 0.0;
  bool offset_subtracted = false;
  std::size_t snapshots = 0;
  double grid_spacing_x = 0.0, grid_spacing_y = 0.0, r_cut = 0.0;  ///< as in PairHistogram
};

/// Empty histogram with the bins of `options` (validates them; throws std::invalid_argument).
PairHistogram make_pair_histogram(const PairCorrelationOptions& options);

/// Add one snapshot of N points (x, y in sigma; any real x, y in the periodic directions, x in
/// [0, lx] in the slit) to `hist`. Reference: all N(N-1)/2 pairs.
void accumulate_pairs_reference(std::span<const double> x, std::span<const double> y,
                                const PairCorrelationOptions& options, PairHistogram& hist);
/// As accumulate_pairs_reference with a cell list of cell side >= r_max; identical counts.
void accumulate_pairs_cells(std::span<const double> x, std::span<const double> y,
                            const PairCorrelationOptions& options, PairHistogram& hist);
/// Fast: cell list for bins below r_cut, FFT grid-cell counts from r_cut on (see file comment).
/// Cost ~ N rho pi r_cut^2 / 2 pair distances + two FFTs of (lx/a) x (ly/a) points; memory
/// 8 (lx/a)(ly/a) bytes (128 MB for L = 400, a = 0.1). One-shot: builds a PairCounter, so a
/// series of snapshots should use one PairCounter instead.
void accumulate_pairs(std::span<const double> x, std::span<const double> y,
                      const PairCorrelationOptions& options, PairHistogram& hist);
/// Twin of accumulate_pairs whose grid part is a brute-force loop over all pairs of their NGP
/// cells: the FFT result must equal it exactly (tests).
void accumulate_pairs_grid_reference(std::span<const double> x, std::span<const double> y,
                                     const PairCorrelationOptions& options, PairHistogram& hist);

/// The fast and the cell-list estimators as a reusable workspace for one geometry and set of
/// bins: the bin-edge tables, the uniform-pair expectations of every bin (continuum and grid),
/// the cell list, the FFT grid buffer and its FFTW plans are made once, at the first snapshot
/// that needs them, and reused by every later one (a fresh 128 MB grid costs more than its
/// FFTs where memory is first touched through a hypervisor). Each call adds exactly what the
/// free functions add (same counts, same expectations). One counter per thread; counters in
/// different threads may run concurrently (FFTW planner calls are serialised internally).
class PairCounter {
 public:
  explicit PairCounter(
      const PairCorrelationOptions& options);  ///< validates; allocates nothing big
  ~PairCounter();
  PairCounter(PairCounter&&) noexcept;
  PairCounter& operator=(PairCounter&&) noexcept;
  PairCounter(const PairCounter&) = delete;
  PairCounter& operator=(const PairCounter&) = delete;

  /// accumulate_pairs: exact below r_cut, FFT grid counts from r_cut on.
  void accumulate(std::span<const double> x, std::span<const double> y, PairHistogram& hist);
  /// accumulate_pairs_cells: exact counts in every bin.
  void accumulate_cells(std::span<const double> x, std::span<const double> y, PairHistogram& hist);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// h(r), errors and offset from accumulated counts.
PairCorrelation normalise_pairs(const PairHistogram& hist, const PairCorrelationOptions& options);

/// One-snapshot conveniences: make_pair_histogram + accumulate_* + normalise_pairs.
PairCorrelation pair_correlation_reference(std::span<const double> x, std::span<const double> y,
                                           const PairCorrelationOptions& options);
PairCorrelation pair_correlation_cells(std::span<const double> x, std::span<const double> y,
                                       const PairCorrelationOptions& options);
PairCorrelation pair_correlation(std::span<const double> x, std::span<const double> y,
                                 const PairCorrelationOptions& options);

/// Probability that two independent uniform points in the geometry are at a distance in
/// [r1, r2) (dimensionless; r2 <= r_max of the geometry). Exposed for tests.
double uniform_pair_fraction(double r1, double r2, double lx, double ly, bool periodic_x);

}  // namespace shaker::analysis
