#pragma once
/// \file
/// Analyses across slit runs of several wall separations Lx (docs/model.md "Analyses"):
///  - steady state: T, P_int, P_wall, the total pressure P = rho T + P_int (time averages,
///    block errors) and, where the run has the stress profile, the uniform P_xx (bin average
///    of its total) versus 1/Lx, fits Y(Lx) = Y_bulk (1 + a_Y sigma/Lx); the Lx -> inf limit
///    compared with a bulk run (pull; the bulk's P_xx, or its P where it has no profile, is the
///    reference of P_xx: the bulk is isotropic); per Lx the momentum balance P_xx = P_wall;
///  - quench: Y(t, Lx) extrapolated to Lx -> inf at each t (straight line in 1/Lx), the
///    differences Delta Y(t, Lx) = Y(t, inf) - Y(t, Lx) for Y = T, P_wall, the two-parameter
///    scaling collapse Y(t/s_t, Lx) = s_Y Y(t, inf) per Lx (core/analysis fit_scaling_collapse)
///    with the slopes a_t, a_Y of s_t = c_t + a_t sigma/Lx and s_Y = c_Y + a_Y sigma/Lx, and the
///    times t_E of the extrema of Delta P_wall(t) (local quadratic fits, right to left).

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/analysis/fits.hpp"
#include "core/study/run_data.hpp"

namespace shaker::study {

struct FiniteSizeResult {
  /// "temperature", "pressure_internal", "pressure_wall", "pressure_total", "pressure_xx"
  std::string quantity;
  std::vector<double> lx, value, error;
  /// Per Lx: first half against second half of the run (time-series quantities only).
  std::vector<std::optional<Stationarity>> stationarity;
  analysis::FiniteSizeFit fit;
  std::optional<Measured> bulk;  ///< the bulk run's value, when given
  double pull = 0.0;             ///< (Y_bulk fit - bulk) / combined error
};
/// Momentum balance of one slit run: its uniform P_xx against its P_wall.
struct BalanceRow {
  double lx = 0.0;
  StressProfileSummary stress;
};
struct SlitSteadyResult {
  double amplitude = 0.0;
  std::vector<FiniteSizeResult> fits;
  std::vector<BalanceRow> balance;  ///< runs with the stress profile, in input order
};
/// Fits for runs of one amplitude (at least 2 distinct Lx). `bulk` may be null.
/// P = rho T + P_int is formed time bin by time bin, so its block error holds the covariance.
SlitSteadyResult analyse_slit_steady(const std::vector<const RunData*>& runs, const RunData* bulk);

/// Y(t, inf) at each t from straight-line fits of Y(t, Lx) in sigma/Lx (weighted when every
/// series has errors; else errors from the scatter, which needs 3 or more Lx).
Series extrapolate_to_bulk(const std::vector<double>& lx, const std::vector<const Series*>& series);

struct CollapsePerLx {
  double lx = 0.0;
  analysis::CollapseFit fit;
};
struct SlopeFit {
  analysis::LinearFit fit;  ///< s = a + b sigma/Lx: b is the slope (a_t or a_Y)
};
struct ScalingResult {
  std::string quantity;       ///< "temperature" or "pressure_wall"
  Series bulk;                ///< Y(t, inf)
  std::vector<Series> delta;  ///< Y(t, inf) - Y(t, Lx), per Lx
  std::vector<CollapsePerLx> collapse;
  analysis::LinearFit s_t_fit, s_y_fit;  ///< versus sigma/Lx (needs 2 Lx)
  bool slopes_ok = false;
};
struct SlitQuenchResult {
  double a_i = 0.0, a_f = 0.0;
  std::vector<double> lx;
  std::vector<ScalingResult> scaling;  ///< temperature, pressure_wall
  std::vector<std::vector<analysis::Extremum>>
      t_e;  ///< extrema of Delta P_wall, per Lx, in t order
};
struct SlitQuenchOptions {
  double te_half_width = 0.0;  ///< tau0; 0 -> 4 time-series bins
  double te_n_sigma = 3.0;
};
SlitQuenchResult analyse_slit_quench(const std::vector<const RunData*>& runs,
                                     const SlitQuenchOptions& options = {});

/// Every significant local extremum of y(t) (smoothed over +-half_width), right to left by
/// repeated rightmost_extremum on t < t_E - half_width; returned in increasing t. As for h(r),
/// a maximum must lie n_sigma above 0 and a minimum n_sigma below 0: the extrema of a
/// difference such as Delta P_wall, which vanishes in the steady state.
std::vector<analysis::Extremum> all_extrema(const std::vector<double>& t,
                                            const std::vector<double>& y,
                                            const std::vector<double>& error, double half_width,
                                            double n_sigma);

nlohmann::json to_json(const SlitSteadyResult& r);
nlohmann::json to_json(const SlitQuenchResult& r);

}  // namespace shaker::study
