#pragma once
/// \file
/// Statistics of a profile y_b (b = 0 .. p-1, e.g. P_xx in bins of x) measured in n
/// independent blocks (time blocks of several realizations): per-bin means and standard
/// errors, and two tests that use the covariance between bins, which neighbouring bins share
/// (one collision deposits into several) and which a fluctuation of the whole box's pressure
/// puts into every bin at once:
///
///  - uniform: the generalised least-squares constant c = (1' C^-1 ybar)/(1' C^-1 1) with
///    C = S/n the covariance of the block means, and
///    chi2 = (ybar - c)' C^-1 (ybar - c), which for Gaussian blocks is Hotelling's T^2 of the
///    q = p - 1 contrasts; it is multiplied by (n - q - 2)/(n - 1) (Hartlap et al. 2007) so that
///    its expectation is q = dof for the estimated covariance;
///  - zero: chi2 = ybar' C^-1 ybar of the hypothesis "every bin is 0" (q = p; a difference
///    profile such as P_xx(x) - P_wall, formed block by block), corrected the same way.
///
/// S needs n well above p: the bins are first merged into `groups` contiguous groups of
/// near-equal size (the mean of each group's bins), groups = min(p, max_groups, (n - 4)/2),
/// so that the covariance is estimated from at least twice as many blocks as it has rows.
/// The per-bin diagonal chi2 (weights 1/err_b^2, ignoring the covariance) is reported beside
/// it for comparison. The p-value is exact for Gaussian blocks: T^2 (n - q) / ((n - 1) q) is
/// Fisher-F distributed with (q, n - q) degrees of freedom.

#include <cstddef>
#include <vector>

namespace shaker::analysis {

struct BlockProfile {
  std::vector<double> mean, error;  ///< per bin: mean over blocks, standard error of the mean
  double bin_average = 0.0;         ///< mean over bins (the box average), and its error
  double bin_average_error = 0.0;
  std::size_t blocks = 0;
};

/// `samples`: n rows of p values. Errors are 0 for n < 2.
BlockProfile block_profile(const std::vector<std::vector<double>>& samples);

struct ProfileTest {
  double constant = 0.0, constant_error = 0.0;  ///< GLS constant (uniform test only)
  double chi2 = 0.0;                            ///< covariance chi2 (Hartlap-corrected)
  std::size_t dof = 0;
  std::size_t groups = 0;          ///< bins merged into this many groups; 0: test not possible
  double p_value = 0.0;            ///< P(chi2 this large or larger | hypothesis), Hotelling
  double chi2_diagonal = 0.0;      ///< all bins, diagonal errors
  std::size_t dof_diagonal = 0;
};

/// Regularized incomplete beta function I_x(a, b) (a, b > 0, x in [0, 1]; continued fraction).
double incomplete_beta(double a, double b, double x);
/// P(F > f) for a Fisher-F variable with (d1, d2) degrees of freedom.
double fisher_f_survival(double f, double d1, double d2);

/// Is the profile constant (the uniform test)?
ProfileTest test_uniform(const std::vector<std::vector<double>>& samples,
                         std::size_t max_groups = 64);
/// Is the profile zero in every bin (the zero test)?
ProfileTest test_zero(const std::vector<std::vector<double>>& samples,
                      std::size_t max_groups = 64);

}  // namespace shaker::analysis
