#pragma once
/// \file
/// Fits used by the analyses of docs/model.md "Analyses": weighted straight lines, the slit
/// finite-size law, relaxation laws (exponential vs Haff), the rightmost extremum of h(r),
/// power laws, the two-parameter scaling collapse and the Brownian reference h_D(r, t).
/// Free functions over spans; every result carries its errors. Units are those of the data
/// (docs/model.md "Units": sigma = m = g = 1).

#include <array>
#include <cstddef>
#include <span>

namespace shaker::analysis {

/// Straight line y = a + b x.
struct LinearFit {
  double a = 0.0;        ///< intercept (units of y)
  double b = 0.0;        ///< slope (units of y / units of x)
  double a_error = 0.0;  ///< 1-sigma error of a
  double b_error = 0.0;  ///< 1-sigma error of b
  double cov_ab = 0.0;   ///< covariance of (a, b)
  double chi2 = 0.0;     ///< sum of squared normalised residuals
  std::size_t dof = 0;   ///< points - 2
  [[nodiscard]] double chi2_per_dof() const { return dof > 0 ? chi2 / double(dof) : 0.0; }
};

/// Weighted least-squares line. `sigma` (1-sigma error of each y) may be empty: then all
/// weights are 1 and the parameter errors are scaled by sqrt(chi2/dof) (errors from the
/// scatter). With sigma given the errors are the plain covariance (J^T W J)^-1.
/// Precondition: at least 2 points with distinct x; sigma > 0.
LinearFit fit_linear(std::span<const double> x, std::span<const double> y,
                     std::span<const double> sigma = {});

/// Slit finite-size law Y(Lx) = Y_bulk (1 + a_Y sigma/Lx) (docs/model.md "Slit, steady state").
struct FiniteSizeFit {
  double y_bulk = 0.0, y_bulk_error = 0.0;  ///< Lx -> infinity limit (units of Y)
  double a = 0.0, a_error = 0.0;            ///< a_Y (dimensionless)
  double cov = 0.0;                         ///< covariance of (Y_bulk, a_Y)
  double chi2 = 0.0;
  std::size_t dof = 0;
};

/// Fits Y = A + B u with u = sigma_d / Lx (linear in 1/Lx), then Y_bulk = A, a_Y = B / A with
/// first-order error propagation including cov(A, B). `lx` in sigma; `sigma_d` = sphere
/// diameter (1 in shaker units). `sigma_y` may be empty (errors from the scatter).
FiniteSizeFit fit_finite_size(std::span<const double> lx, std::span<const double> y,
                              std::span<const double> sigma_y = {}, double sigma_d = 1.0);

enum class RelaxationModel { exponential, haff };

/// A three-parameter relaxation law.
///  exponential: Y(t) = p0 + (p1 - p0) exp(-t/p2)   (p = Y_inf, Y_0, tau)
///  haff:        T(t) = p0 + p1 / (1 + t/p2)^2      (p = T_inf, T0, t0; Haff's law, docs/model.md)
struct RelaxationFit {
  RelaxationModel model = RelaxationModel::exponential;
  std::array<double, 3> p{};        ///< parameters in the order above
  std::array<double, 3> p_error{};  ///< 1-sigma errors
  std::array<std::array<double, 3>, 3> covariance{};
  double chi2 = 0.0;
  std::size_t dof = 0;
  double aic = 0.0;  ///< Akaike information criterion chi2 + 2 k (k = 3)
  bool converged = false;
  [[nodiscard]] double chi2_per_dof() const { return dof > 0 ? chi2 / double(dof) : 0.0; }
};

/// Value of a fitted relaxation law at time t (tau0).
double relaxation_value(const RelaxationFit& fit, double t);

/// Levenberg-Marquardt fit of the exponential law; t in tau0, sigma may be empty (unit weights,
/// errors scaled by chi2/dof). Starting values are taken from the data (first value, mean of
/// the last 10 %, 1/e time) and a few multiples of them; the best converged fit is returned.
RelaxationFit fit_exponential(std::span<const double> t, std::span<const double> y,
                              std::span<const double> sigma = {});

/// Levenberg-Marquardt fit of Haff's law T(t) = T_inf + T0 / (1 + t/t0)^2; as fit_exponential.
RelaxationFit fit_haff(std::span<const double> t, std::span<const double> y,
                       std::span<const double> sigma = {});

/// Both fits and the choice between them by AIC (both have k = 3, so this is the chi2 choice).
struct RelaxationChoice {
  RelaxationFit exponential, haff;
  RelaxationModel best = RelaxationModel::exponential;
  double delta_aic = 0.0;  ///< AIC(other) - AIC(best) >= 0; > 10 is a decisive preference
};
RelaxationChoice classify_relaxation(std::span<const double> t, std::span<const double> y,
                                     std::span<const double> sigma = {});

/// An extremum located by a local quadratic fit.
struct Extremum {
  bool found = false;
  bool is_maximum = false;
  double r = 0.0, r_error = 0.0;  ///< location r_E (units of r, sigma for h(r))
  double h = 0.0, h_error = 0.0;  ///< value h_E (units of h)
};

/// Rightmost significant local extremum of h(r) at r > r_min (docs/model.md "Analyses": r_E, h_E).
/// Candidates are local extrema of h smoothed by a running mean over +-half_width (sigma) whose
/// smoothed value differs from 0 by more than n_sigma errors (noise extrema of a flat tail do
/// not qualify) and whose window reaches half_width/2 to both sides. n_sigma is per candidate:
/// a pure-noise tail 75 sigma long with half_width = 3 gives a false extremum in 4 % of cases
/// at n_sigma = 3 and 0.15 % at the default 4 (2000 seeds). The rightmost candidate is refined by a
/// weighted quadratic fit of the raw h over r_E +- half_width (re-centred on the vertex up to three
/// times); errors of r_E and h_E come from the fit covariance (statistical only: for a skewed
/// extremum the vertex of a quadratic fitted over +-w is biased by -(h'''/h'') w^2/10, so keep
/// half_width well inside the peak). `h_error` > 0 per point; it may be empty: unit weights, fit
/// errors from the scatter, and no significance cut (every smoothed local extremum counts).
Extremum rightmost_extremum(std::span<const double> r, std::span<const double> h,
                            std::span<const double> h_error, double r_min = 5.0,
                            double half_width = 1.0, double n_sigma = 4.0);

/// Power law y = A x^exponent from a weighted straight-line fit of ln y versus ln x over
/// x in [x_min, x_max] (alpha of r_E ~ t^alpha, beta of |h_E| ~ r_E^beta). Needs y > 0 there;
/// sigma_y (may be empty) is propagated as sigma_ln y = sigma_y / y.
struct PowerLawFit {
  double exponent = 0.0, exponent_error = 0.0;
  double prefactor = 0.0, prefactor_error = 0.0;
  double chi2 = 0.0;
  std::size_t dof = 0;
};
PowerLawFit fit_power_law(std::span<const double> x, std::span<const double> y,
                          std::span<const double> sigma_y, double x_min, double x_max);

/// Two-parameter scaling collapse Y(t/s_t, L) = s_Y Y(t, inf) (docs/model.md "Slit, quench").
struct CollapseOptions {
  double t_final = 0.0;  ///< t_F (tau0), upper end of the E integral; required > 0
  double s_t_min = 0.1;  ///< scanned range of s_t
  double s_t_max = 10.0;
  std::size_t n_scan = 4001;  ///< log-spaced grid points of s_t
  std::size_t n_time = 4001;  ///< trapezoid nodes on [0, t_F] for the E integral
};
struct CollapseFit {
  double s_t = 0.0, s_t_error = 0.0;
  double s_y = 0.0, s_y_error = 0.0;
  double e_min = 0.0;  ///< E at the optimum
};

/// E(s_t, s_Y) = (1/t_F) int_0^{t_F} [Y(t/s_t, L) / (s_Y Y(t, inf)) - 1]^2 dt, both series
/// linearly interpolated in t (held constant beyond their ends). Precondition: Y(t, inf) != 0
/// on [0, t_F]; times ascending.
double collapse_error(std::span<const double> t_l, std::span<const double> y_l,
                      std::span<const double> t_inf, std::span<const double> y_inf, double t_final,
                      double s_t, double s_y, std::size_t n_time = 4001);

/// Minimises E over (s_t, s_Y). For fixed s_t, E is a quadratic in 1/s_Y, so the exact
/// optimum s_Y = <u^2>/<u> (u = Y(t/s_t, L)/Y(t, inf), <.> the time average) is used: the 2-D
/// grid search reduces to a fine log grid in s_t refined by golden section. Errors: the
/// distance at which E(s +- sigma_s) = 2 E_min along each parameter with the other held at its
/// optimum (mean of the two sides).
CollapseFit fit_scaling_collapse(std::span<const double> t_l, std::span<const double> y_l,
                                 std::span<const double> t_inf, std::span<const double> y_inf,
                                 const CollapseOptions& options);

/// Brownian correlation length r_D = sqrt(4 D_F t) (sigma), D_F in sigma^2/tau0, t in tau0.
double brownian_r_d(double d_f, double t);

/// Diffusive (Brownian) theory of docs/model.md "Analyses", d = 2:
/// h_D(r, t) = ((S_I - S_F)/rho) exp(-r^2/(2 r_D^2)) / (2 pi r_D^2), rho in sigma^-2.
double brownian_h(double r, double t, double s_i, double s_f, double rho, double d_f);

/// h_D at r = r_D: (S_I - S_F) / (rho sqrt(e) 2 pi r_D^2). r_D is where r h_D(r) (the radial
/// pair excess in d = 2) is extremal and where h_D has its inflection point.
double brownian_h_at_r_d(double t, double s_i, double s_f, double rho, double d_f);

}  // namespace shaker::analysis
