// Excitation per axis. docs/math.md Eq. (32).
#include "observability.h"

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
  return excitation_from_schur(c.trace() * Matrix3d::Identity() - c, n_);
}

Excitation excitation_from_schur(const Matrix3d& s, std::size_t n) {
  Excitation e;
  e.samples = n;
  if (n == 0) return e;
  const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(0.5 * (s + s.transpose()));
  const double nn = static_cast<double>(n);
  for (int i = 0; i < 3; ++i) e.rms_rad_s[i] = std::sqrt(std::max(eig.eigenvalues()[i], 0.0) / nn);
  e.axes_marker = eig.eigenvectors();
  e.ratio = e.rms_rad_s[2] > 0.0 ? e.rms_rad_s[0] / e.rms_rad_s[2] : 0.0;
  return e;
}

Excitation excitation_from_information(const Matrix8d& h, const std::vector<int>& marginalise, std::size_t n) {
  Excitation e;
  e.samples = n;
  if (n == 0) return e;
  const auto m = static_cast<Eigen::Index>(marginalise.size());
  Matrix3d s = h.topLeftCorner<3, 3>();
  if (m > 0) {
    Eigen::MatrixXd hxx(m, m), hrx(3, m);
    for (Eigen::Index i = 0; i < m; ++i) {
      for (Eigen::Index k = 0; k < m; ++k) hxx(i, k) = h(marginalise[i], marginalise[k]);
      for (int r = 0; r < 3; ++r) hrx(r, i) = h(r, marginalise[i]);
    }
    // Pseudo-inverse, so that a nuisance parameter the data cannot see removes nothing.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(hxx);
    const double top = std::max(eig.eigenvalues().maxCoeff(), 0.0);
    Eigen::MatrixXd pinv = Eigen::MatrixXd::Zero(m, m);
    for (Eigen::Index i = 0; i < m; ++i) {
      const double l = eig.eigenvalues()[i];
      if (l > 1e-12 * top && l > 0.0) pinv += eig.eigenvectors().col(i) * eig.eigenvectors().col(i).transpose() / l;
    }
    s -= hrx * pinv * hrx.transpose();
  }
  return excitation_from_schur(s, n);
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
