// Excitation per axis. docs/math.md Eq. (32).
#include "imualign/observability.h"

#include <Eigen/Eigenvalues>
#include <cstdio>
#include <string>

namespace imualign {

void ExcitationAccumulator::add(const Vector3d& omega_marker) {
  outer_.noalias() += omega_marker * omega_marker.transpose();
  sum_ += omega_marker;
  ++n_;
}

Excitation ExcitationAccumulator::compute() const {
  Excitation e;
  e.samples = n_;
  if (n_ == 0) return e;
  const double n = static_cast<double>(n_);
  // sum [u~]x^T [u~]x = sum (|u~|^2 I - u~ u~^T), with u~ = u - mean.
  const Matrix3d c = outer_ - sum_ * sum_.transpose() / n;
  const Matrix3d s = c.trace() * Matrix3d::Identity() - c;
  const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(s);
  for (int i = 0; i < 3; ++i) e.rms_rad_s[i] = std::sqrt(std::max(eig.eigenvalues()[i], 0.0) / n);
  e.axes_marker = eig.eigenvectors();
  e.ratio = e.rms_rad_s[2] > 0.0 ? e.rms_rad_s[0] / e.rms_rad_s[2] : 0.0;
  return e;
}

std::string describe_axis(const Vector3d& axis_marker) {
  const Vector3d a = axis_marker.normalized();
  const char* names[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    if (std::abs(a[i]) > std::cos(10.0 * M_PI / 180.0)) return std::string("marker ") + names[i];
  }
  char buf[96];
  std::snprintf(buf, sizeof buf, "marker [%.2f, %.2f, %.2f]", a.x(), a.y(), a.z());
  return buf;
}

}  // namespace imualign
