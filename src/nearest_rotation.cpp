// Bar-Itzhack's nearest quaternion. docs/math.md Eqs. (17)-(19).
#include "nearest_rotation.h"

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

bool nearest_rotation_newton(const Matrix3d& m, Quaterniond* q) {
  // F(d) = trace((Exp(d) R)^T M) = tr N + z.d - d^T (tr N I - sym N) d / 2 + O(d^3), N = M R^T.
  Quaterniond r = *q;
  for (int it = 0; it < 8; ++it) {
    const Matrix3d n = m * r.toRotationMatrix().transpose();
    const Vector3d z(n(2, 1) - n(1, 2), n(0, 2) - n(2, 0), n(1, 0) - n(0, 1));
    Matrix3d h = -0.5 * (n + n.transpose());
    const double tr = n.trace();
    h.diagonal().array() += tr;
    // A well-separated maximum has h positive definite with margin (leading minors).
    const double eps = 1e-9 * std::abs(tr);
    const double m1 = h(0, 0);
    const double m2 = h(0, 0) * h(1, 1) - h(0, 1) * h(0, 1);
    const Matrix3d adj = (Matrix3d() << h(1, 1) * h(2, 2) - h(1, 2) * h(1, 2), h(0, 2) * h(1, 2) - h(0, 1) * h(2, 2),
                          h(0, 1) * h(1, 2) - h(0, 2) * h(1, 1), 0, h(0, 0) * h(2, 2) - h(0, 2) * h(0, 2),
                          h(0, 1) * h(0, 2) - h(0, 0) * h(1, 2), 0, 0, m2)
                             .finished()
                             .selfadjointView<Eigen::Upper>();
    const double det = h(0, 0) * adj(0, 0) + h(0, 1) * adj(1, 0) + h(0, 2) * adj(2, 0);
    if (!(m1 > eps && m2 > eps * std::abs(tr) && det > eps * tr * tr)) return false;
    const Vector3d d = adj * z / det;
    if (!d.allFinite() || d.squaredNorm() > 0.25) return false;  // guess too far: not Newton's basin
    r = (so3_exp(d) * r).normalized();
    if (d.squaredNorm() < 1e-14) {  // quadratic convergence: the error left is ~|d|^2
      *q = canonical(r);
      return true;
    }
  }
  return false;
}

}  // namespace imualign
