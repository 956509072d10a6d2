// The covariance of the fitted parameters from the fit's own residuals (docs/math.md Eqs. 26-26c).
//
// Residuals of neighbouring windows are correlated: windows overlap (the gyro noise they integrate
// is shared), and the optical noise of a sample enters the two windows that start and end there
// with opposite signs, so that it telescopes in the sum of scores. Real recordings add slower
// correlation (mount flex, time-varying bias, filtered optical data). The estimate is therefore a
// sandwich H^-1 M H^-1 whose middle M is a kernel sum of the per-window scores s_k = J_k^T psi_k
// (psi the Huber influence of the residual) with a flat-top (trapezoid) kernel whose bandwidth is
// chosen from the residuals' autocorrelation (Politis 2003), never shorter than the correlation
// the windows build in. On short recordings, where that empirical estimate has few degrees of
// freedom, it is floored by the covariance that the residuals' pooled 3x3 autocovariance implies.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "imualign/calibrate.h"

namespace imualign {

using Vector8d = Eigen::Matrix<double, 8, 1>;
using Matrix38d = Eigen::Matrix<double, 3, 8>;
using Matrix86d = Eigen::Matrix<double, 8, 6>;
/// The full parameter vector of the fit: [rotation 3, bias 3, offset, drift, gyro scale S 6]
/// with K = I + S, S = [S11 S22 S33 S12 S13 S23] (Eq. 41).
constexpr int kFullParameters = 14;
using Matrix14d = Eigen::Matrix<double, 14, 14>;
using Vector14d = Eigen::Matrix<double, 14, 1>;
using Matrix314d = Eigen::Matrix<double, 3, 14>;

/// What calibrate derives from the data for the covariance, beside the user's options.
struct CovarianceSettings : CovarianceOptions {
  /// (in windows) Shortest kernel bandwidth: the lag over which the windows themselves make
  /// residuals correlated (their length in window steps). Default value: 1.
  std::size_t min_lag_windows = 1;
  /// ((rad/s)^2) Long-run variance per window of the gyro's white noise alone,
  /// sigma_g^2 / (f_gyro dt_window): the covariance is never smaller than this times H^-1 in any
  /// direction (Eq. 26c). A kernel estimate can drive a direction to zero where the optical noise
  /// telescopes; the gyro's noise never does. 0 = no floor. Default value: 0.
  double white_noise_floor = 0.0;
};

/// Per-window quantities at the solution, collected by the fit's last pass.
struct ScoreSeries {
  std::vector<Eigen::Matrix<float, 14, 1>> score;  ///< s_k = J_k^T psi_k.
  std::vector<Eigen::Vector3f> psi;                ///< The residual times its Huber weight.
  std::vector<Matrix314d> jacobian;                ///< J_k, kept only for short recordings.
  /// psi: the residual times its Huber weight (the influence); j: the unweighted Jacobian.
  void add(const Vector3d& psi_k, const Matrix314d& j, bool keep_jacobian);
  /// The same with s_k = J^T psi_k already computed.
  void add(const Vector3d& psi_k, const Vector14d& score_k, const Matrix314d& j, bool keep_jacobian);
  std::size_t size() const { return psi.size(); }
};

struct CovarianceEstimate {
  Matrix14d covariance = Matrix14d::Zero();  ///< Active parameters; infinite where H cannot see.
  std::size_t bandwidth_windows = 0;       ///< Flat to this lag, tapering to zero at twice it.
  double dof = 0.0;                        ///< Effective degrees of freedom of the empirical middle.
  bool model_floor = false;                ///< The model-based floor raised some direction.
  /// The largest variance factor the segments' dispersion demanded (1 = the test passed).
  double dispersion = 1.0;
};

/// The rows and columns idx of a square matrix (the active parameters of a fit).
template <class M>
Eigen::MatrixXd active_block(const M& m, const std::vector<int>& idx) {
  Eigen::MatrixXd out(idx.size(), idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) {
    for (std::size_t k = 0; k < idx.size(); ++k) out(i, k) = m(idx[i], idx[k]);
  }
  return out;
}

/// The covariance c of [o; s] when the error of its trailing `size` parameters s is sqrt(factor)
/// times what c says, and the rest o depends on s as c does: o = G s + u with G = C_os C_ss^-1
/// and u independent of s keeps u, so that C_oo + (factor - 1) G C_ss G^T, C_os and C_ss times
/// factor (docs/math.md Eq. 26e). c is returned unchanged where C_ss cannot be factorised.
Eigen::MatrixXd inflate_trailing_block(const Eigen::MatrixXd& c, Eigen::Index size, double factor);

/// H: the Hessian of the robust cost (the bread); idx: the active parameters.
CovarianceEstimate estimate_covariance(const ScoreSeries& scores, const Matrix14d& h, const std::vector<int>& idx,
                                       const CovarianceSettings& options = {});


/// P(χ²_dof > x) for 1 to 3 degrees of freedom, in closed form (1 where there are none): the
/// accelerometer's consistency (Eq. 65a) and the trials' changed-mounting test (Eq. 61).
inline double chi2_survival(double x, int dof) {
  if (dof <= 0 || !(x > 0.0)) return 1.0;
  if (dof == 1) return std::erfc(std::sqrt(x / 2.0));
  if (dof == 2) return std::exp(-x / 2.0);
  return std::erfc(std::sqrt(x / 2.0)) + std::sqrt(2.0 * x / 3.14159265358979323846) * std::exp(-x / 2.0);
}

}  // namespace imualign
