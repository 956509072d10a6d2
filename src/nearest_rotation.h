// Step 4 of the paper: the rotation nearest to a general 3x3 matrix, by the eigenvector of the
// largest eigenvalue of a symmetric 4x4 matrix K (Bar-Itzhack 2000; the same K serves Horn's 1987
// absolute orientation, which is how the cluster fit and our initial estimate use it).
// See docs/math.md Eqs. (17)-(19).
#pragma once

#include <Eigen/Core>

#include "imualign/quaternion.h"

namespace imualign {

/// K(M) for scalar-first quaternions q = [w x y z], such that q^T K q = trace(R(q)^T M).
Eigen::Matrix4d nearest_rotation_k_matrix(const Matrix3d& m);

struct NearestRotation {
  Quaterniond q;              ///< Canonical (w >= 0) unit quaternion of the rotation nearest to M.
  double eigenvalue_gap = 0;  ///< (lambda_1 - lambda_2) / max(|lambda_1|, tiny): 0 = ambiguous.
};

/// The rotation R(q) that maximises trace(R^T M), i.e. minimises the Frobenius norm |R - M|.
/// For M = a rotation matrix the result is that rotation. For a singular M of rank < 2 the
/// answer is not unique, which eigenvalue_gap shows.
NearestRotation nearest_rotation(const Matrix3d& m);

/// The same optimum by Newton's method on SO(3) from a nearby guess (Eq. 19a): fast when the
/// guess is within a few degrees (consecutive frames). Returns false, leaving *q unchanged, when
/// the iteration does not converge or the maximum is not well separated; then call
/// nearest_rotation().
bool nearest_rotation_newton(const Matrix3d& m, Quaterniond* q);

}  // namespace imualign
