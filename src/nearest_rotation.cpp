// Bar-Itzhack's nearest quaternion. docs/math.md Eqs. (17)-(19).
#include "imualign/nearest_rotation.h"

#include <Eigen/Eigenvalues>

namespace imualign {

Eigen::Matrix4d nearest_rotation_k_matrix(const Matrix3d& m) {
  // trace(R(q)^T M) with R(q) = (w^2 - v.v) I + 2 v v^T + 2 w [v]x, written as q^T K q.
  const double tr = m.trace();
  const Vector3d z(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1));
  Eigen::Matrix4d k;
  k(0, 0) = tr;
  k.block<1, 3>(0, 1) = z.transpose();
  k.block<3, 1>(1, 0) = z;
  k.block<3, 3>(1, 1) = m + m.transpose() - tr * Matrix3d::Identity();
  return k;
}

NearestRotation nearest_rotation(const Matrix3d& m) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(nearest_rotation_k_matrix(m));
  const Eigen::Vector4d values = eig.eigenvalues();  // ascending
  const Eigen::Vector4d v = eig.eigenvectors().col(3);
  NearestRotation out;
  out.q = canonical(quat_from_wxyz(v[0], v[1], v[2], v[3]).normalized());
  const double scale = std::max({std::abs(values[3]), std::abs(values[0]), 1e-300});
  out.eigenvalue_gap = (values[3] - values[2]) / scale;
  return out;
}

}  // namespace imualign
