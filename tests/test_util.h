// Shared test helpers: sign-aware quaternion comparison and finite-difference Jacobians.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "imualign/quaternion.h"

namespace imualign::test {

/// Angle (deg) between two rotations, insensitive to the quaternions' signs.
inline double rotation_error_deg(const Quaterniond& a, const Quaterniond& b) {
  return angle_between(a, b) * 180.0 / M_PI;
}

/// Passes when the two quaternions are the same rotation (up to sign) within tol_rad.
inline ::testing::AssertionResult same_rotation(const Quaterniond& a, const Quaterniond& b, double tol_rad) {
  const double angle = angle_between(a, b);
  if (angle <= tol_rad) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "rotations differ by " << angle << " rad (tolerance " << tol_rad
                                       << "): [" << a.w() << " " << a.x() << " " << a.y() << " " << a.z() << "] vs ["
                                       << b.w() << " " << b.x() << " " << b.y() << " " << b.z() << "]";
}

inline Quaterniond random_quat(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return quat_from_wxyz(n(rng), n(rng), n(rng), n(rng)).normalized();
}

inline Vector3d random_vec(std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  return Vector3d(n(rng), n(rng), n(rng));
}

/// Central finite-difference Jacobian of f: R^n -> R^m at x, step h.
inline Eigen::MatrixXd numeric_jacobian(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                        const Eigen::VectorXd& x, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd j(f0.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    j.col(i) = (f(xp) - f(xm)) / (2.0 * h);
  }
  return j;
}

}  // namespace imualign::test
