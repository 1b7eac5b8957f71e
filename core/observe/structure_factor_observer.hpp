#pragma once
/// \file
/// Static structure factor S(k) = <|rho_k|^2> / N (rho_k = sum_j exp(-i k.r_j), projected
/// positions) on the allowed wave vectors of the periodic box, radially binned, and S(k -> 0)
/// (intercept of S = S(0) + c k^2 over the lowest bins); snapshots every
/// observers.structure_factor_interval at t = (j + 1/2) interval (PHYSICS.md "Measurements").
/// FFT estimator with PCS assignment (core/analysis/structure_factor.hpp). Mode sums are
/// pooled over snapshots and realizations.
/// Output: /observables/structure_factor/{k, value, error, modes, s0, s0_error};
/// summary structure_factor_k0 {mean, stderr}.
///
/// Dynamic structure factor: rho_k(t) every observers.dynamic_interval for the wave vectors of
/// the observers.dynamic_shells smallest |k| (direct sums), stored per realization (rows
/// [modes][samples][re, im]); S(k, omega) per shell from all its series (Hann window, whole
/// series, mean removed; core/analysis). The Brillouin (sound) frequency omega_B(k) is the
/// maximum of the longitudinal current spectrum C_L = omega^2 S(k, omega) (current_peak):
/// multiplying by omega^2 removes the central Rayleigh line, which in these driven gases is
/// as high as the sound peaks and hides them in S itself. The speed of sound is the fit
/// omega_B = c_s k through the origin over the shells (error: the smoothing window / sqrt(12)
/// over sqrt(sum k^2)). The largest local maximum of S itself at omega > 0 is kept as
/// omega_peak_s. Output: /observables/dynamic_structure_factor/{k, omega_peak, omega_peak_s,
/// found, c_s_shell, omega, value [shells][omega], c_s, c_s_error}; summary speed_of_sound.

#include <array>
#include <complex>
#include <cstdint>
#include <span>

#include "core/analysis/structure_factor.hpp"
#include "core/observe/observer.hpp"

namespace shaker::observe {

class StructureFactorObserver final : public Observer {
 public:
  explicit StructureFactorObserver(const Scene& scene);
  std::string name() const override { return "structure_factor"; }
  std::vector<double> snapshot_times() const override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;
  static analysis::StructureFactorOptions options(const Scene& scene);

 private:
  const Scene& scene_;
  analysis::StructureFactorOptions options_;
  analysis::StructureFactorSums sums_;
  std::unique_ptr<analysis::StructureFactorFft> fft_;  // made at the first snapshot
};

/// A wave vector 2 pi (nx/Lx, ny/Ly) of one |k| shell.
struct WaveVector {
  int nx = 0, ny = 0;
  double k = 0.0;
  std::size_t shell = 0;
};
/// The wave vectors of the `shells` smallest |k| shells (half plane: nx > 0, or nx = 0, ny > 0).
std::vector<WaveVector> smallest_shells(double lx, double ly, std::size_t shells);

/// Frequency of the maximum of omega^2 s(omega) smoothed over +-max(1, n/100) bins (parabolic
/// refinement); 0 if none. `error` receives the smoothing window / sqrt(12).
double current_peak(const std::vector<double>& omega, const std::vector<double>& s, double* error);

class DynamicStructureFactorObserver final : public Observer {
 public:
  explicit DynamicStructureFactorObserver(const Scene& scene);
  std::string name() const override { return "dynamic_structure_factor"; }
  std::vector<double> snapshot_times() const override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

 private:
  const Scene& scene_;
  std::vector<WaveVector> modes_;
  std::size_t samples_ = 0;
  std::vector<double> series_;  // [mode][sample][2]
  std::size_t next_ = 0;
  std::vector<std::complex<double>> sum_, px_, py_;  // scratch of on_snapshot
  static constexpr int kPhaseSectors = 64;
  std::array<std::complex<double>, kPhaseSectors> phase_table_;  // exp(2 pi i j / 64)
  std::vector<double> c_, s_, phase_;  // scratch of phases() and on_snapshot
  std::vector<std::int32_t> sector_;
  void phases(std::span<const double> v, double inv_l, double* re, double* im);
};

}  // namespace shaker::observe
