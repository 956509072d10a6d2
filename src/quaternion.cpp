// SO(3) exponential, logarithm and Jacobians. Formulas: docs/math.md Eqs. (1)-(4).
#include "imualign/quaternion.h"

#include <cmath>

#include <algorithm>

namespace imualign {

Quaterniond canonical(const Quaterniond& q) {
  const auto c = q.coeffs();  // x, y, z, w
  bool flip = q.w() < 0.0;
  if (q.w() == 0.0) {
    for (int i = 0; i < 3; ++i) {
      if (c[i] != 0.0) {
        flip = c[i] < 0.0;
        break;
      }
    }
  }
  return flip ? Quaterniond(-q.w(), -q.x(), -q.y(), -q.z()) : q;
}

Vector3d so3_log(const Quaterniond& q_in) {
  const Quaterniond q = q_in.w() < 0.0 ? Quaterniond(-q_in.w(), -q_in.x(), -q_in.y(), -q_in.z()) : q_in;
  const Vector3d v = q.vec();
  const double sin_half = v.norm();
  if (sin_half < 1e-8) {
    // theta/sin(theta/2) = 2 (1 + theta^2/24 + ...), with theta ~ 2 sin_half.
    return (2.0 / q.w()) * (1.0 + sin_half * sin_half / (6.0 * q.w() * q.w())) * v;
  }
  const double theta = 2.0 * std::atan2(sin_half, q.w());  // robust near pi, where w -> 0
  return (theta / sin_half) * v;
}

Matrix3d right_jacobian(const Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Matrix3d k = skew(phi);
  if (theta2 < 1e-8) return Matrix3d::Identity() - 0.5 * k + k * k / 6.0;
  const double theta = std::sqrt(theta2);
  return Matrix3d::Identity() - (1.0 - std::cos(theta)) / theta2 * k +
         (theta - std::sin(theta)) / (theta2 * theta) * k * k;
}

Matrix3d right_jacobian_inverse(const Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Matrix3d k = skew(phi);
  // Series 1/12 + theta^2/720 + theta^4/30240; the next term is below 1e-12 for theta < 0.1.
  double c;
  if (theta2 < 1e-2) {
    c = 1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0;
  } else {
    const double theta = std::sqrt(theta2);
    c = 1.0 / theta2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  }
  // k^2 = phi phi^T - theta^2 I
  Matrix3d j = 0.5 * k + c * (phi * phi.transpose());
  j.diagonal().array() += 1.0 - c * theta2;
  return j;
}

double angle_between(const Quaterniond& q_a, const Quaterniond& q_b) {
  // 2 atan2(|vec|, |w|) of the relative quaternion is accurate at every angle.
  const Quaterniond rel = q_a.normalized().conjugate() * q_b.normalized();
  return 2.0 * std::atan2(rel.vec().norm(), std::abs(rel.w()));
}

bool normalized_if_finite(const Quaterniond& q, Quaterniond* unit) {
  const double scale = q.coeffs().cwiseAbs().maxCoeff();
  if (!(scale > 0.0) || !std::isfinite(scale)) return false;
  *unit = Quaterniond(q.coeffs() / scale).normalized();
  return true;
}

}  // namespace imualign
