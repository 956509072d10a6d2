// Paper step 3: accumulated normal equations. docs/math.md Eqs. (15)-(16).
#include "linear_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <limits>

namespace imualign {

void LinearFitAccumulator::add(const Vector3d& omega_marker, const Vector3d& omega_imu, double weight) {
  const Eigen::Vector4d z(omega_marker.x(), omega_marker.y(), omega_marker.z(), 1.0);
  moments_.noalias() += weight * z * z.transpose();
  cross_.noalias() += weight * z * omega_imu.transpose();
  ++count_;
}

Matrix12d LinearFitAccumulator::normal_matrix() const {
  // Row i of the 3x12 design block is [0..0, omega_marker^T (at 3i), 0..0 | e_i^T (at 9)].
  Matrix12d a = Matrix12d::Zero();
  for (int i = 0; i < 3; ++i) {
    a.block<3, 3>(3 * i, 3 * i) = moments_.block<3, 3>(0, 0);
    a.block<3, 1>(3 * i, 9 + i) = moments_.block<3, 1>(0, 3);
    a.block<1, 3>(9 + i, 3 * i) = moments_.block<1, 3>(3, 0);
    a(9 + i, 9 + i) = moments_(3, 3);
  }
  return a;
}

Vector12d LinearFitAccumulator::right_hand_side() const {
  Vector12d rhs;
  for (int i = 0; i < 3; ++i) {
    rhs.segment<3>(3 * i) = cross_.block<3, 1>(0, i);
    rhs(9 + i) = cross_(3, i);
  }
  return rhs;
}

LinearFitResult solve_linear_fit(const LinearFitAccumulator& accumulator) {
  LinearFitResult out;
  const Matrix12d a = accumulator.normal_matrix();
  const Eigen::SelfAdjointEigenSolver<Matrix12d> eig(a, Eigen::EigenvaluesOnly);
  const double lo = eig.eigenvalues()[0];
  const double hi = eig.eigenvalues()[11];
  out.condition_number = lo > 0.0 ? hi / lo : std::numeric_limits<double>::infinity();
  if (!(lo > hi * 1e-14)) return out;
  const Vector12d x = a.ldlt().solve(accumulator.right_hand_side());
  for (int i = 0; i < 3; ++i) out.r_tilde.row(i) = x.segment<3>(3 * i).transpose();
  out.gyro_bias_rad_s = x.segment<3>(9);
  out.ok = x.allFinite();
  return out;
}

}  // namespace imualign
