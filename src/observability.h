// Which rotations the recording can determine. The information about the rotation, after the
// bias is eliminated, is S = sum [u~]x^T [u~]x with u~ the gyro rate in marker axes minus its mean
// (docs/math.md Eq. 32). A rotation about an axis the body never turned away from is invisible.
// The gyro side is used, not the optical side: optical noise would pose as excitation.
#pragma once

#include <cstddef>
#include <string>

#include <vector>

#include "covariance.h"
#include "imualign/quaternion.h"

namespace imualign {


class ExcitationAccumulator {
 public:
  /// omega_marker: the bias-corrected gyro rate expressed in marker axes (rad/s).
  void add(const Vector3d& omega_marker);
  Excitation compute() const;

 private:
  Matrix3d outer_ = Matrix3d::Zero();
  Vector3d sum_ = Vector3d::Zero();
  std::size_t n_ = 0;
};

/// The excitation that a bias-marginalised rotation information S (marker axes) holds over n
/// samples: sqrt(eig(S) / n) ascending, the principal axes, and the ratio (Eq. 32).
Excitation excitation_from_schur(const Matrix3d& s, std::size_t n);

/// The excitation that a fit's information matrix H (rotation first, docs/math.md Eq. 32a)
/// holds about the rotation once the parameters in `marginalise` are eliminated (the Schur
/// complement), per residual: with the bias marginalised it is Eq. (32); with the clock too,
/// it shows where a time shift looks like a rotation (coning motion).
Excitation excitation_from_information(const Matrix8d& h, const std::vector<int>& marginalise, std::size_t n);

/// "x", "y" or "z" when the unit axis lies within 10° of a marker axis, else "[x, y, z]".
std::string describe_axis(const Vector3d& axis_marker);

}  // namespace imualign
