#pragma once
/// \file
/// Sound in a driven bulk gas at one amplitude (docs/analysis.md "Sound"): the per-shell phase
/// velocity c(k) of a steady run, the temperature relaxation rate gamma from paired amplitude
/// steps, the k -> 0 limit c_0 and the adiabatic c_inf from the relaxation-model fit to c(k)
/// with gamma held fixed (core/analysis/sound_dispersion.hpp), and the thermodynamic
/// c_0 = sqrt(dP/d(m n)) from steady runs at densities either side (steady_sound_speed.hpp).
/// c_s is the model's c_0: the k -> 0 limit, which does not depend on the box.
///
/// Runs used, found among the files of one `shaker analyze` (or a study):
///  - the steady bulk run with S(k, omega) (the shells);
///  - steps: bulk quenches A -> A(1 + a) and A -> A(1 - a), 0 < a <= 0.2, same density, with
///    per-realization T(t), preferably of the same seed (common states, see
///    step_relaxation.hpp); gamma is a k = 0 property, so their box may differ;
///  - densities: steady bulk runs at A with densities n_- < n < n_+, the nearest either side
///    within 25 %.

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/analysis/sound_dispersion.hpp"
#include "core/analysis/steady_sound_speed.hpp"
#include "core/analysis/step_relaxation.hpp"
#include "core/study/run_data.hpp"

namespace shaker::study {

struct SoundRuns {
  const RunData* steady = nullptr;
  const RunData* step_up = nullptr;
  const RunData* step_down = nullptr;
  const RunData* dilute = nullptr;  ///< n_- < n
  const RunData* dense = nullptr;   ///< n_+ > n
};

/// The runs of `pool` that the sound analysis of `steady` uses (steady itself may be in pool).
SoundRuns find_sound_runs(const RunData& steady, const std::vector<const RunData*>& pool);

struct SoundOptions {
  /// The model fit uses the shells with k l <= kl_max, l = <|v_xy|> / r_c the mean free path
  /// of the projected motion (sqrt(pi T / (2 m)) / r_c): the model has no viscosity or heat
  /// conduction, whose rates grow as k^2 (docs/analysis.md "Sound").
  double kl_max = 0.15;
};

struct SoundResult {
  double amplitude = 0.0, a_omega = 0.0;
  std::vector<double> k, c, c_error;  ///< the shells with a peak
  double mean_free_path = 0.0;        ///< l (sigma); 0 when unknown (no cut)
  double k_fit_max = 0.0;             ///< kl_max / l: the model fit uses k <= k_fit_max
  std::optional<Measured> c_origin_fit;
  std::optional<analysis::StepRelaxationFit> relaxation;
  double step = 0.0;  ///< relative amplitude step a
  std::optional<analysis::SoundDispersionFit> model;
  /// The model refitted with the late step rate (step_relaxation.hpp): |c_0(late) - c_0| is the
  /// systematic error of the one-rate model's c_0 (and likewise for c_inf).
  std::optional<analysis::SoundDispersionFit> model_late;
  double c_0_systematic = 0.0, c_inf_systematic = 0.0;
  std::vector<double> model_k, model_c;  ///< the fitted curve c(k), k from 0 to 1.1 k_max
  std::optional<analysis::SteadySoundSpeed> thermo;
  double n_minus = 0.0, n_plus = 0.0;
  Measured p_minus, p_plus;  ///< P = n T + P_int at n_-, n_+
};

SoundResult analyse_sound(const SoundRuns& runs, const SoundOptions& options = {});

/// JSON with every number and its error (c's also over A omega) and which one is c_s.
nlohmann::json to_json(const SoundResult& r, const SoundRuns& runs);

/// Steady pressure P = n T + P_int of a run, the time average of the per-bin sum (so the
/// correlation of the T and P_int fluctuations is in the block error).
std::optional<Measured> steady_pressure(const RunData& run);

}  // namespace shaker::study
