// Step 5 of the paper: Gauss-Newton on SO(3) x R^3 for q_marker_imu and the gyro bias.
//
// The rotation is updated on the left, in the marker frame: R <- Exp(d_theta) R with
// R = R(q_marker_imu), and the bias additively; the three tangent-space increments are reset
// to zero after each iteration. Parameter order everywhere: [d_theta (marker axes), d_bias].
// See docs/math.md Eqs. (20)-(27).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "imualign/gyro_integration.h"
#include "imualign/series.h"

namespace imualign {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix36d = Eigen::Matrix<double, 3, 6>;

struct RefineOptions {
  int max_iterations = 50;            ///< Iteration cap. Default value: 50.
  /// Converged when |d_theta| (rad) and |d_bias| (rad/s) both fall below this. Default: 1e-11.
  double step_tolerance = 1e-11;
  /// (in s) Residuals are summed in blocks this long for the covariance, so that residuals
  /// correlated over shorter times (optical noise through the differences, overlapping windows)
  /// are accounted for. Default value: 0.5 s.
  double covariance_block_s = 0.5;
};

struct RefineResult {
  Quaterniond q_marker_imu = Quaterniond::Identity();
  Vector3d gyro_bias_rad_s = Vector3d::Zero();
  Matrix6d information = Matrix6d::Zero();  ///< sum J^T J at the solution.
  Matrix6d covariance = Matrix6d::Zero();   ///< Block-sandwich covariance (Eq. 26); inf where unobservable.
  double residual_rms_rad_s = 0.0;          ///< sqrt(sum |r|^2 / (3 n)).
  std::size_t residuals = 0;                ///< n, the number of 3-vector residuals.
  int iterations = 0;
  bool converged = false;
  std::string message;
};

/// The paper's model (Eqs. 11, 28-31): r = omega_imu - R^T omega_marker - b, in the IMU frame,
/// over pairs of rates. time_s orders the pairs into covariance blocks.
RefineResult refine_rates(const std::vector<Vector3d>& omega_marker_rad_s,
                          const std::vector<Vector3d>& omega_imu_rad_s, const std::vector<double>& time_s,
                          const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                          const RefineOptions& options = {});

/// Our model (Eqs. 20-25): over each window [t_a, t_b] of `windows`,
/// r = (R Log(gyro increment(b)) - Log(q_a* q_b)) / (t_b - t_a), in the marker frame, with the
/// gyro integrated over exactly the window (time_offset_s maps t_imu = t_optical - offset).
/// `prefix` is the gyro integrated at orientation.time_s - offset with some bias; it is
/// re-integrated here when the bias moves far enough from that one to matter.
RefineResult refine_increments(const ImuSeries& imu, const OrientationSeries& orientation,
                               const RateSeries& windows, double time_offset_s, GyroPrefix prefix,
                               const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                               const RefineOptions& options = {},
                               const GyroIntegrationOptions& gyro_options = {});

/// Residual and Jacobian of one window of the increment model, exposed for tests: given the gyro
/// increment integrated with bias b_lin and its bias Jacobian, at the parameters (R, b).
void increment_residual(const Quaterniond& q_gyro_increment_lin, const Matrix3d& J_increment_bias,
                        const Vector3d& bias_lin, const Vector3d& phi_marker, double duration_s,
                        const Matrix3d& r_marker_imu, const Vector3d& bias, Vector3d* residual,
                        Matrix36d* jacobian);

/// Residual and Jacobian of one pair of the paper's rate model, exposed for tests.
void rate_residual(const Vector3d& omega_marker, const Vector3d& omega_imu, const Matrix3d& r_marker_imu,
                   const Vector3d& bias, Vector3d* residual, Matrix36d* jacobian);

}  // namespace imualign
