#pragma once
/// \file
/// Static structure factor S(k) = |rho_k|^2 / N, rho_k = sum_j exp(-i k . r_j), of the projected
/// positions on the allowed wave vectors k = 2 pi (n_x/Lx, n_y/Ly) of the periodic box
/// (docs/model.md "Measurements"), radially binned; its k -> 0 limit; and the dynamic structure
/// factor S(k, omega) with the speed of sound from its Brillouin peak.
///
/// Two estimators with one signature: a direct sum over particles (O(N K), the reference; also
/// the right tool for a few small k) and an FFT of the density on a grid with 4th-order (PCS)
/// assignment whose window sinc^4 is divided out; with the grid's Nyquist wave number >= 4
/// k_max (default) the remaining aliasing error of |rho_k| is <~ (1/7)^4 = 4e-4 relative.
/// Only wave vectors of one half plane are used: rho_{-k} = conj(rho_k) carries no new
/// information, so `modes` counts independent modes.

#include <complex>
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

namespace shaker::analysis {

struct StructureFactorOptions {
  double lx = 0.0, ly = 0.0;         ///< periodic box (sigma)
  double k_max = 6.283185307179586;  ///< largest |k| kept (1/sigma); default 2 pi
  double dk = 0.0;                   ///< bin width in |k| (1/sigma); 0 -> 2 pi / max(lx, ly)
  double grid_spacing = 0.0;         ///< FFT estimator: grid cell side (sigma); 0 -> pi / (4 k_max)
  std::size_t s0_bins = 4;           ///< number of lowest non-empty bins used for S(k -> 0)
};

/// Sums over modes and snapshots per |k| bin (bins [b dk, (b+1) dk)).
struct StructureFactorSums {
  std::vector<double> sum_s, sum_s2, sum_k;  ///< sums of S of a mode, S^2 and |k|
  std::vector<std::size_t> modes;            ///< number of (mode, snapshot) samples
  std::size_t snapshots = 0;
};

struct StructureFactor {
  std::vector<double> k;        ///< mean |k| of the modes in each non-empty bin (1/sigma)
  std::vector<double> s;        ///< mean S over the bin's modes and snapshots
  std::vector<double> s_error;  ///< standard error of that mean: sample sd / sqrt(samples)
                                ///< with >= 10 samples, else S / sqrt(samples) (S of one
                                ///< Gaussian mode is exponentially distributed, sd = mean)
  std::vector<std::size_t> modes;
  double s0 = 0.0, s0_error = 0.0;  ///< S(k -> 0), see finish_structure_factor
};

StructureFactorSums make_structure_factor_sums(const StructureFactorOptions& options);
/// Direct sum over particles: rho_k for every half-plane k with 0 < |k| < k_max.
void accumulate_structure_factor_direct(std::span<const double> x, std::span<const double> y,
                                        const StructureFactorOptions& options,
                                        StructureFactorSums& sums);
/// FFT of the PCS-assigned density, deconvolved. One-shot: builds a StructureFactorFft, so a
/// series of snapshots should use one StructureFactorFft instead.
void accumulate_structure_factor(std::span<const double> x, std::span<const double> y,
                                 const StructureFactorOptions& options, StructureFactorSums& sums);

/// accumulate_structure_factor as a reusable workspace: the grid buffer, its FFTW plan and the
/// table of modes (grid index, |k| bin, window correction) are made once, at the first
/// snapshot, and reused; each call adds exactly what accumulate_structure_factor adds. One
/// workspace per thread; workspaces in different threads may run concurrently (FFTW planner
/// calls are serialised internally).
class StructureFactorFft {
 public:
  explicit StructureFactorFft(const StructureFactorOptions& options);  ///< validates
  ~StructureFactorFft();
  StructureFactorFft(StructureFactorFft&&) noexcept;
  StructureFactorFft& operator=(StructureFactorFft&&) noexcept;
  StructureFactorFft(const StructureFactorFft&) = delete;
  StructureFactorFft& operator=(const StructureFactorFft&) = delete;
  void accumulate(std::span<const double> x, std::span<const double> y, StructureFactorSums& sums);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Bin means and errors. S(k -> 0): straight-line fit of S against k^2 over the lowest
/// `s0_bins` non-empty bins, the intercept (S is even and analytic in k for short-ranged
/// correlations, S = S(0) + c k^2 + O(k^4)); with one bin, that bin's value. The fit weights
/// are model-based, sigma_b = S_fit(k_b)/sqrt(samples_b), iterated (see the .cpp), so s0_error
/// assumes Gaussian modes; a strongly clustered state needs the snapshot-to-snapshot scatter.
/// Calibration on uniform points (N = 1000, L = 45, k_max = 2, 400 seeds): mean S(0) = 1.03,
/// pull sd 1.26 with 4 bins; 1.01 and 1.06 with 8 bins (few exponential modes per bin).
StructureFactor finish_structure_factor(const StructureFactorSums& sums,
                                        const StructureFactorOptions& options);

StructureFactor structure_factor_direct(std::span<const double> x, std::span<const double> y,
                                        const StructureFactorOptions& options);
StructureFactor structure_factor(std::span<const double> x, std::span<const double> y,
                                 const StructureFactorOptions& options);

/// rho_k = sum_j exp(-i k . r_j) for one wave vector k = 2 pi (nx/lx, ny/ly): the time-series
/// input of dynamic_structure_factor.
std::complex<double> density_mode(std::span<const double> x, std::span<const double> y, double lx,
                                  double ly, int nx, int ny);

struct DynamicStructureFactorOptions {
  double dt = 0.0;                 ///< sampling interval of rho_k(t) (tau0)
  double k = 0.0;                  ///< |k| of the series (1/sigma)
  std::size_t n_particles = 0;     ///< N
  std::size_t segment_length = 0;  ///< Welch segments (50 % overlap); 0 -> whole series
  std::size_t smooth_bins = 1;     ///< running mean over this many omega bins before the search
  double omega_min = 0.0;          ///< the Brillouin peak is searched at omega > omega_min
};

struct DynamicStructureFactor {
  std::vector<double> omega;  ///< omega >= 0 (1/tau0), spacing 2 pi / (segment_length dt)
  std::vector<double> s;      ///< S(k, omega) folded, (S(omega) + S(-omega))/2 (tau0)
  bool found = false;
  double omega_peak = 0.0;        ///< Brillouin peak (parabolic interpolation of the smoothed S)
  double omega_resolution = 0.0;  ///< bin spacing: a conservative error of omega_peak
  double c_s = 0.0;               ///< speed of sound omega_peak / k (sigma/tau0)
};

/// S(k, omega) = (dt / (N T)) |sum_j w_j rho_k(t_j) e^{i omega t_j}|^2 / <w^2> with a Hann
/// window w, averaged over segments and over the given series (several k vectors of the same
/// |k|, realisations); normalised so that sum_omega S domega/2pi = S(k). The mean of each
/// segment is removed (a constant rho_k is no fluctuation). `rho_k` holds n_series series of
/// n_t samples each, series-major. The peak is the largest local maximum of the smoothed
/// folded spectrum at omega > omega_min (the Rayleigh line at omega = 0 is excluded).
DynamicStructureFactor dynamic_structure_factor(std::span<const std::complex<double>> rho_k,
                                                std::size_t n_t,
                                                const DynamicStructureFactorOptions& options);

}  // namespace shaker::analysis
