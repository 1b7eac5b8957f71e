#pragma once
/// \file
/// `shaker analyze FILE ...`: every analysis of docs/model.md "Analyses" that the given run files
/// support, printed as JSON and written back into the files under /analysis (the group is
/// replaced; the whole JSON of a file's analyses is the string attribute /analysis@json, and
/// the curves the figures need are datasets below it):
///  - each file: steady state -> headline numbers (v_T = sqrt(T/m), T_z, r_c, s, D, S(k->0),
///    the per-shell sound speeds c(k) and their through-origin fit, velocities also divided
///    by A omega) and, for a bulk run with S(k, omega), the sound analysis (sound_analysis.hpp:
///    gamma from amplitude steps among the files, c_0 from the relaxation model = c_s, c_0
///    from dP/drho of density neighbours, c_inf); quench -> relaxation of T and P_int and, with
///    h(r, t), the extremum track r_E(t), h_E(t), v_E, alpha/beta regimes, the collapse and,
///    when steady bulk references at A_I and A_F are among the files or --reference files,
///    the Brownian reference (S_I, S_F from S(k->0), D_F from the MSD).
///  - slit steady runs of one amplitude with >= 2 Lx: the finite-size fits (compared with a
///    bulk steady run of the same amplitude and density when given);
///  - slit quenches of one (A_I, A_F) with >= 2 Lx: extrapolation, Delta T, Delta P_wall,
///    scaling collapse, a_t, a_Y, t_E.
/// Layout: /analysis/{steady, sound/{k, c, c_error, model_k, model_c, step_t, step_signal,
/// step_signal_error, step_fit}, relaxation/<name>/{t, exponential, haff}, correlation/{t, r_E,
/// r_E_error, h_E, h_E_error}, collapse/{t, x, y}, brownian/{t, r_d, h_d_at_r_d, h},
/// slit_steady/<quantity>/{lx, value, error}, slit_quench/{lx, t, <Y>_inf, <Y>_inf_error,
/// delta_<Y> [Lx][t], delta_<Y>_error}}.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/study/bulk_analysis.hpp"
#include "core/study/slit_analysis.hpp"
#include "core/study/sound_analysis.hpp"

namespace shaker::study {

struct AnalyzeOptions {
  ExtremumOptions extremum;
  double ve_t_min = 0.0, ve_t_max = 1e300;  ///< v_E fit window (tau0)
  /// alpha/beta regime split (tau0); 0 = at the temperature's relaxation time when its fit
  /// is good, else the split of least chi^2
  double crossover = 0.0;
  SlitQuenchOptions slit;
  SoundOptions sound;
  std::vector<std::string> references;  ///< extra steady runs (Brownian S_I, S_F, D_F; bulk limit)
  bool write = true;                    ///< write /analysis back into each analysed file
};

/// Analyses `files` (and uses `options.references` as references only); returns
/// {"files": {path: {...}}, "slit_steady": [...], "slit_quench": [...]}.
nlohmann::json analyze_files(const std::vector<std::string>& files, const AnalyzeOptions& options);

/// Headline numbers of one steady run (see file comment).
nlohmann::json steady_headline(const RunData& run);

/// The mechanism check of one regime of a front: v_T, r_c and the s sampled at collisions
/// over the regime's time window, and the s = (v_E - v_T) / r_c that v_E implies, with the
/// pull between the two (null when the regime has no v_E).
nlohmann::json front_mechanism(const RunData& run, const Regime& regime);

}  // namespace shaker::study
