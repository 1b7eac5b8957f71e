#pragma once
/// \file
/// Analyses of one bulk run (docs/model.md "Analyses"), on top of the fits of core/analysis/fits:
///  - relaxation of T(t), P_int(t) after a quench: exponential vs Haff's law (AIC choice) and
///    the relaxation time t_rel, the time at which the fitted |Y - Y_inf| has fallen to 1/e of
///    its jump (exponential: tau; Haff: t0 (sqrt(e) - 1)), comparable across models;
///  - the rightmost extremum of h(r, t) beyond r_min at each correlation time: r_E(t), h_E(t);
///  - v_E from a straight-line fit of r_E(t) over a time window; alpha (r_E ~ t^alpha) and beta
///    (|h_E| ~ r_E^beta) in a short- and a long-time regime split at a crossover time (given,
///    or the split minimising the total chi^2 of the two power-law fits of r_E(t));
///  - the rescaled collapse h/|h_E| versus r/r_E;
///  - the Brownian reference h_D(r, t), r_D(t) = sqrt(4 D_F t), h_D(r_D) (S_I, S_F, D_F from
///    steady-state runs at A_I and A_F).
/// Results are plain structs with their errors, plus to_json for the CLI and the files.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/analysis/fits.hpp"
#include "core/study/run_data.hpp"

namespace shaker::study {

struct RelaxationResult {
  bool ok = false;
  analysis::RelaxationChoice choice;
  std::string model;                      ///< "exponential" or "haff"
  double time = 0.0, time_error = 0.0;    ///< t_rel (tau0)
  double y_inf = 0.0, y_inf_error = 0.0;  ///< fitted final value
  double error_scale = 1.0;  ///< max(1, sqrt(chi^2/nu)) applied to the errors above
  /// The data's own 1/e time, free of any law: the first time |Y - Y_end| <= |Y_0 - Y_end| / e,
  /// Y_0 the first point and Y_end the mean of the last fifth (0 when the series has not
  /// settled: its last fifth still drifts by more than a tenth of the jump).
  double time_from_data = 0.0;
};
/// The data's 1/e time of a relaxing series (see RelaxationResult::time_from_data); with
/// `fraction` another point of the jump (0.5: the time half of it is done).
double relaxation_time_from_data(const Series& s, double fraction = 0.36787944117144233);
/// 1/e time of a fitted relaxation law and its error.
double relaxation_time(const analysis::RelaxationFit& fit, double* error = nullptr);
/// Fits both laws to s over t >= t_min; `ok` false when there are fewer than 6 points, the
/// better fit did not converge, or its t_rel is not in (0, 10 x the time window).
RelaxationResult analyse_relaxation(const Series& s, double t_min = 0.0);

struct ExtremumOptions {
  double r_min = 5.0;           ///< sigma: only beyond the liquid structure
  double n_sigma = 4.0;         ///< significance of h_E
  double curvature_sigma = 1.0;  ///< significance of the curvature's sign
  double width_factor = 1.0;    ///< fit half window / the extremum's half width at half height
  /// Files without the change Delta h (no baseline: steady runs, older files) fall back to
  /// the fine-bin h with its O(1/N) offset subtracted, smoothed and fitted over +-half_width,
  /// bins treated as independent.
  double half_width = 2.0;
  bool subtract_offset = true;
};
/// r_E(t), h_E(t): at each correlation time the rightmost significant extremum of
/// Delta h(r, t) = h(r, t) - h_I(r) on the wide bins with the covariance of its mean
/// (core/analysis/profile_extremum.hpp). Only times with an extremum are listed.
struct ExtremumTrack {
  std::vector<double> t, r, r_error, h, h_error;  ///< only correlation times with an extremum
  std::vector<double> significance, half_window;  ///< |h_E| / error; fit half window (sigma)
  std::vector<int> is_maximum;
  std::vector<int> extrema;  ///< number of significant extrema at that time
  std::size_t searched = 0;  ///< correlation times searched
  std::string method;        ///< "delta_wide" or "fine_offset"
  std::size_t size() const { return t.size(); }
};
/// Which extrema a track follows: the rightmost significant one of either sign (r_E of the
/// definition), or the rightmost significant maximum / minimum only (a front's leading bump
/// and trailing dip are separate fronts with their own speeds).
enum class ExtremumKind { any, maximum, minimum };
ExtremumTrack track_extremum(const CorrelationData& c, const ExtremumOptions& o = {},
                             ExtremumKind kind = ExtremumKind::any);
/// A front: among every significant extremum of one sign at every time, the longest sequence
/// (one per time) whose r_E never moves inward by more than twice the combined error; ties go
/// to the more significant sequence. A front spreads outward, so this keeps the extrema of one
/// front and drops those of other structure (the liquid's short-range change at 5-7 sigma,
/// the trailing front once the leading one has left the box) that a per-time "rightmost"
/// choice would splice into it.
ExtremumTrack track_front(const CorrelationData& c, const ExtremumOptions& o, bool maxima);

struct Regime {
  std::string name;  ///< "short", "long" or "all"
  double t_min = 0.0, t_max = 0.0;
  std::size_t points = 0;
  bool ve_ok = false;
  analysis::LinearFit ve;       ///< r_E = a + v_E t over the regime
  analysis::PowerLawFit alpha;  ///< r_E ~ t^alpha
  analysis::PowerLawFit beta;   ///< |h_E| ~ r_E^beta
};
struct PropagationResult {
  bool ok = false;
  analysis::LinearFit ve_fit;  ///< r_E = a + v_E t
  double v_e = 0.0, v_e_error = 0.0;
  double window_min = 0.0, window_max = 0.0;
  double crossover = 0.0;  ///< tau0; 0 = a single regime
  std::string crossover_source;  ///< "given", "relaxation" (of T), "chi2" (best split) or ""
  std::vector<Regime> regimes;
};
/// v_E over [ve_t_min, ve_t_max] (all points when the window holds fewer than 2); regimes
/// split at `crossover` (> 0), else at `relaxation_time` (> 0: the temperature's 1/e time from
/// the data,
/// the short regime while T relaxes, the long one at constant T), else at the split of least
/// chi^2 (>= 6 points). A split that leaves fewer than 3 points on a side gives the single
/// regime "all". Each regime has its own v_E, alpha and beta.
PropagationResult analyse_propagation(const ExtremumTrack& e, double ve_t_min = 0.0,
                                      double ve_t_max = 1e300, double crossover = 0.0,
                                      double relaxation_time = 0.0);
/// Index b (3 <= b <= n-3) of the split of the power-law fits of y(x) into [0, b), [b, n)
/// with the smallest total chi^2; 0 when n < 6.
std::size_t best_split(const std::vector<double>& x, const std::vector<double>& y,
                       const std::vector<double>& sigma);

/// h/|h_E| versus r/r_E at every time of the track: Delta h on the wide bins where the run
/// has it, else the fine h with its offset removed.
struct RescaledCorrelation {
  std::vector<double> t;
  std::vector<std::vector<double>> x, y;  ///< r/r_E and h/|h_E| per time of the track
};
RescaledCorrelation rescale(const CorrelationData& c, const ExtremumTrack& e,
                            bool subtract_offset = true);

/// Delta h(r, t) of one quench in two boxes combined, as the reference study combined its
/// L = 100 and L = 400 runs: the small box's wide bins up to r_split (its r_max), the large
/// box's beyond, at every time of the large box's grid (the fronts grids of all boxes share
/// their times; where the small box has no such time, the large box alone). The runs are
/// independent, so the covariance is block-diagonal. Both must carry Delta h.
CorrelationData combine_boxes(const CorrelationData& small, double r_split,
                              const CorrelationData& large);

/// On the wide bins where the run has Delta h, else on the fine bins.
struct BrownianReference {
  double s_i = 0.0, s_f = 0.0, rho = 0.0, d_f = 0.0;
  std::vector<double> t, r_d, h_d_at_r_d;  ///< at each correlation time
  std::vector<std::vector<double>> h;      ///< h_D(r, t) on the r bins
};
BrownianReference brownian_reference(const CorrelationData& c, double s_i, double s_f, double rho,
                                     double d_f);

nlohmann::json to_json(const RelaxationResult& r);
nlohmann::json to_json(const ExtremumTrack& e);
nlohmann::json to_json(const PropagationResult& p, double plate_speed);
nlohmann::json to_json(const analysis::PowerLawFit& f);

}  // namespace shaker::study
