#pragma once
/// \file
/// Static structure factor S(k) = <|rho_k|^2> / N (rho_k = sum_j exp(-i k.r_j), projected
/// positions) on the allowed wave vectors of the periodic box, radially binned, and S(k -> 0)
/// (intercept of S = S(0) + c k^2 over the lowest bins); snapshots every
/// observers.structure_factor_interval at t = (j + 1/2) interval (docs/model.md "Measurements").
/// FFT estimator with PCS assignment (core/analysis/structure_factor.hpp). Mode sums are
/// pooled over snapshots and realizations.
/// Output: /results/structure_factor/{k, value, error, modes, s0, s0_error};
/// summary structure_factor_k0 {mean, stderr}.
///
/// Dynamic structure factor: rho_k(t) every observers.dynamic_interval for the wave vectors of
/// the observers.dynamic_shells smallest |k| (direct sums), stored per realization (rows
/// [modes][samples][re, im]); S(k, omega) per shell from all its series (Hann window, whole
/// series, mean removed; core/analysis). Per shell the sound frequency omega_B(k), the maximum
/// of the longitudinal current spectrum omega^2 S(k, omega), its error (grouped jackknife over
/// the shell's realization x wave-vector series, plus the frequency bin / sqrt(12)) and the
/// phase velocity c(k) = omega_B / k (core/analysis/brillouin_peak.hpp). Sound is dispersive
/// in a driven gas, so no single number is fitted here: the k -> 0 limit c_s needs the
/// temperature relaxation rate and is made by `shaker analyze` (core/study/sound_analysis).
/// The old through-origin fit omega_B = c k over the three lowest shells is kept, labelled,
/// as c_origin_fit. The largest local maximum of S itself at omega > 0 is kept as
/// omega_peak_s. Output: /results/dynamic_structure_factor/{k, vectors, omega_peak,
/// omega_peak_error, omega_peak_error_jackknife, omega_peak_s, found, c_shell, c_shell_error,
/// omega, value [shells][omega], c_origin_fit, c_origin_fit_error}; summary
/// sound_c_origin_fit.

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
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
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

class DynamicStructureFactorObserver final : public Observer {
 public:
  explicit DynamicStructureFactorObserver(const Scene& scene);
  std::string name() const override { return "dynamic_structure_factor"; }
  std::vector<double> snapshot_times() const override;
  void on_snapshot(const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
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
