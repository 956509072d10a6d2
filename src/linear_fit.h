// Step 3 of the paper (Eqs. 13-20): linear least squares for a general 3x3 matrix R~ and bias b in
// omega_imu = R~ omega_marker + b, by accumulated normal equations: O(N) time, O(1) memory.
// R~ estimates R(q_imu_marker) (the paper's R_MI: marker coordinates to IMU coordinates).
#pragma once

#include <Eigen/Core>

#include "imualign/quaternion.h"

namespace imualign {

/// Unknowns x = [R~ row 0, R~ row 1, R~ row 2, b] (12). See docs/math.md Eqs. (15)-(16).
using Vector12d = Eigen::Matrix<double, 12, 1>;
using Matrix12d = Eigen::Matrix<double, 12, 12>;

class LinearFitAccumulator {
 public:
  /// Adds one pair (omega_marker, omega_imu), both in rad/s, with a weight (default 1).
  void add(const Vector3d& omega_marker, const Vector3d& omega_imu, double weight = 1.0);
  std::size_t count() const { return count_; }
  /// The 12x12 normal matrix A^T A and the right-hand side A^T y, assembled from the 4x4 moments
  /// (the 12x12 matrix is block diagonal, I3 ⊗ sum [w;1][w;1]^T).
  Matrix12d normal_matrix() const;
  Vector12d right_hand_side() const;

 private:
  Eigen::Matrix4d moments_ = Eigen::Matrix4d::Zero();        // sum z z^T, z = [omega_marker; 1]
  Eigen::Matrix<double, 4, 3> cross_ = Eigen::Matrix<double, 4, 3>::Zero();  // sum z omega_imu^T
  std::size_t count_ = 0;
};

struct LinearFitResult {
  Matrix3d r_tilde = Matrix3d::Zero();  ///< General matrix, ≈ R(q_imu_marker).
  Vector3d gyro_bias_rad_s = Vector3d::Zero();
  double condition_number = 0.0;        ///< Of the 12x12 normal matrix (inf when singular).
  bool ok = false;                      ///< False when the normal matrix is singular.
};

LinearFitResult solve_linear_fit(const LinearFitAccumulator& accumulator);

}  // namespace imualign
