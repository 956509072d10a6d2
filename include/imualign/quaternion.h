// SO(3) helpers shared by every stage.
//
// Quaternions are Hamilton, and cross every boundary (CSV, JSON, CLI, NumPy) scalar first
// [w, x, y, z] through quat_from_wxyz() / quat_to_wxyz() only. A quaternion q_a_b maps
// coordinates from frame b into frame a: v_a = q_a_b ⊗ v_b ⊗ q_a_b*. Rotation vectors
// ("phi") are angle × unit axis, in radians. See docs/conventions.md.
#pragma once

#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace imualign {

using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;

/// Builds a quaternion from scalar-first components. No normalisation.
inline Quaterniond quat_from_wxyz(double w, double x, double y, double z) {
  return Quaterniond(w, x, y, z);  // Eigen's 4-argument constructor is scalar first.
}
inline Quaterniond quat_from_wxyz(const std::array<double, 4>& wxyz) {
  return quat_from_wxyz(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
}
/// Scalar-first components of q (Eigen stores x, y, z, w internally).
inline std::array<double, 4> quat_to_wxyz(const Quaterniond& q) {
  return {q.w(), q.x(), q.y(), q.z()};
}

/// The same rotation with w >= 0 (for w == 0 the first non-zero vector component is made positive).
Quaterniond canonical(const Quaterniond& q);

/// `q` scaled to unit norm without overflow (components up to the largest double): false, and
/// `unit` untouched, when `q` is zero or not finite.
bool normalized_if_finite(const Quaterniond& q, Quaterniond* unit);

/// A quaternion whose four components are NaN: a missing orientation sample.
inline Quaterniond missing_quat() {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  return quat_from_wxyz(nan, nan, nan, nan);
}
inline bool is_missing(const Quaterniond& q) { return !std::isfinite(q.w()); }
inline bool is_finite(const Vector3d& v) { return v.allFinite(); }

/// Cross-product matrix: skew(a) * b == a.cross(b).
inline Matrix3d skew(const Vector3d& a) {
  Matrix3d m;
  m << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return m;
}

/// Exponential map: the unit quaternion of rotation vector phi. Exact for tiny angles too.
/// (Inline: it runs once per gyro sample.)
inline Quaterniond so3_exp(const Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  double w;
  double s;  // sin(theta/2) / theta
  if (theta2 < 1e-4) {
    // Taylor series; the first omitted terms are below 1e-17 for theta < 1e-2.
    w = 1.0 - theta2 / 8.0 + theta2 * theta2 / 384.0;
    s = 0.5 - theta2 / 48.0 + theta2 * theta2 / 3840.0;
  } else {
    const double theta = std::sqrt(theta2);
    w = std::cos(0.5 * theta);
    s = std::sin(0.5 * theta) / theta;
  }
  return quat_from_wxyz(w, s * phi.x(), s * phi.y(), s * phi.z());
}

/// Logarithm: rotation vector of q, angle in [0, pi] (q and -q give the same result).
/// q must be of unit norm.
Vector3d so3_log(const Quaterniond& q);

/// Right Jacobian J_r(phi): Exp(phi + d) ≈ Exp(phi) Exp(J_r(phi) d).
Matrix3d right_jacobian(const Vector3d& phi);
/// Inverse right Jacobian: Log(Exp(phi) Exp(d)) ≈ phi + J_r^-1(phi) d.
Matrix3d right_jacobian_inverse(const Vector3d& phi);

/// Angle of the rotation q_a* ⊗ q_b in radians, in [0, pi]; insensitive to the sign of either.
double angle_between(const Quaterniond& q_a, const Quaterniond& q_b);

}  // namespace imualign
