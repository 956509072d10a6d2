// Gauss-Newton on SO(3) x R^3 with a block-sandwich covariance. docs/math.md Eqs. (20)-(27).
#include "imualign/refine.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

namespace imualign {

void rate_residual(const Vector3d& omega_marker, const Vector3d& omega_imu, const Matrix3d& r_marker_imu,
                   const Vector3d& bias, Vector3d* residual, Matrix36d* jacobian) {
  // R^T Exp(-d) w ≈ R^T w + R^T [w]x d   (Eq. 29)
  *residual = omega_imu - r_marker_imu.transpose() * omega_marker - bias;
  jacobian->leftCols<3>() = -r_marker_imu.transpose() * skew(omega_marker);
  jacobian->rightCols<3>() = -Matrix3d::Identity();
}

void increment_residual(const Quaterniond& q_gyro_increment_lin, const Matrix3d& J_increment_bias,
                        const Vector3d& bias_lin, const Vector3d& phi_marker, double duration_s,
                        const Matrix3d& r_marker_imu, const Vector3d& bias, Vector3d* residual,
                        Matrix36d* jacobian) {
  const Vector3d phi_imu = so3_log(q_gyro_increment_lin * so3_exp(J_increment_bias * (bias - bias_lin)));
  const Vector3d u = r_marker_imu * phi_imu;
  const double inv_t = 1.0 / duration_s;
  *residual = (u - phi_marker) * inv_t;                     // Eq. (22)
  jacobian->leftCols<3>() = -skew(u) * inv_t;               // Exp(d) R phi ≈ R phi - [R phi]x d
  jacobian->rightCols<3>() = r_marker_imu * right_jacobian_inverse(phi_imu) * J_increment_bias * inv_t;
}

namespace {

// Accumulates the normal equations and, for the covariance, the per-block score sums.
struct Accumulator {
  double block_s;
  Matrix6d h = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  double cost = 0.0;
  std::size_t n = 0;
  Matrix6d score_outer = Matrix6d::Zero();
  Vector6d block_score = Vector6d::Zero();
  double block_start = std::numeric_limits<double>::quiet_NaN();
  std::size_t blocks = 0;

  void add(double time_s, const Vector3d& r, const Matrix36d& j) {
    // J = [A B]: the three distinct 3x3 blocks of J^T J, with fixed-size products.
    const Matrix3d a = j.leftCols<3>();
    const Matrix3d b = j.rightCols<3>();
    h.block<3, 3>(0, 0).noalias() += a.transpose().lazyProduct(a);
    h.block<3, 3>(0, 3).noalias() += a.transpose().lazyProduct(b);
    h.block<3, 3>(3, 3).noalias() += b.transpose().lazyProduct(b);
    const Vector6d s = j.transpose() * r;
    g += s;
    cost += r.squaredNorm();
    ++n;
    if (!(time_s - block_start < block_s)) {
      flush();
      block_start = time_s;
    }
    block_score += s;
  }
  void symmetrise() { h.block<3, 3>(3, 0) = h.block<3, 3>(0, 3).transpose(); }
  void flush() {
    if (!std::isnan(block_start)) {
      score_outer.noalias() += block_score * block_score.transpose();
      ++blocks;
    }
    block_score.setZero();
  }
};

// H^-1 M H^-1 with a small-sample factor; directions H cannot see get infinite variance.
Matrix6d sandwich_covariance(const Matrix6d& h, const Matrix6d& m, std::size_t blocks) {
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(h);
  const double top = std::max(eig.eigenvalues()[5], 0.0);
  Matrix6d h_pinv = Matrix6d::Zero();
  Eigen::Matrix<double, 6, 1> unobservable = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 0; i < 6; ++i) {
    const double l = eig.eigenvalues()[i];
    const Vector6d v = eig.eigenvectors().col(i);
    if (l > 1e-12 * top && l > 0.0) {
      h_pinv += v * v.transpose() / l;
    } else {
      unobservable += v.cwiseAbs();
    }
  }
  Matrix6d cov = h_pinv * m * h_pinv;
  if (blocks > 7) cov *= static_cast<double>(blocks) / static_cast<double>(blocks - 6);
  const double inf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 6; ++i) {
    if (unobservable[i] > 1e-6) cov(i, i) = inf;
  }
  return cov;
}

// Model: for_each(R, b, f) calls f(time, r, J) for every residual; prepare(b) may relinearise.
template <class Model>
RefineResult gauss_newton(Model& model, const Quaterniond& q0, const Vector3d& b0, const RefineOptions& options) {
  RefineResult out;
  Quaterniond q = canonical(q0.normalized());
  Vector3d b = b0;
  auto linearise = [&](const Quaterniond& qq, const Vector3d& bb) {
    Accumulator acc{options.covariance_block_s};
    model.prepare(bb);
    const Matrix3d r = qq.toRotationMatrix();
    model.for_each(r, bb, [&](double t, const Vector3d& res, const Matrix36d& j) { acc.add(t, res, j); });
    acc.flush();
    acc.symmetrise();
    return acc;
  };
  Accumulator acc = linearise(q, b);
  if (acc.n < 6) {
    out.message = "fewer than 6 residuals";
    out.q_marker_imu = q;
    out.gyro_bias_rad_s = b;
    return out;
  }
  double lambda = 0.0;
  for (int it = 0; it < options.max_iterations; ++it) {
    out.iterations = it + 1;
    Matrix6d a = acc.h;
    const double scale = a.diagonal().maxCoeff();
    a.diagonal().array() += lambda * a.diagonal().array() + 1e-14 * scale;
    const Vector6d step = a.ldlt().solve(-acc.g);  // (J^T J) d = -J^T r  (Eq. 31, with J^T)
    if (!step.allFinite()) {
      out.message = "the normal equations could not be solved";
      break;
    }
    const Quaterniond q_new = canonical(so3_exp(step.head<3>()) * q).normalized();
    const Vector3d b_new = b + step.tail<3>();
    if (step.head<3>().norm() < options.step_tolerance && step.tail<3>().norm() < options.step_tolerance) {
      // Converged: the linearisation one tolerance-sized step away is the same to ~1e-11, so
      // keep it for the covariance rather than pay another pass over the data.
      q = q_new;
      b = b_new;
      out.converged = true;
      break;
    }
    Accumulator trial = linearise(q_new, b_new);
    if (trial.cost <= acc.cost * (1.0 + 1e-12)) {
      // A flat valley (weakly excited axis): the cost no longer changes although steps do.
      const bool stalled = acc.cost - trial.cost <= 1e-14 * acc.cost;
      q = q_new;
      b = b_new;
      acc = trial;
      lambda = lambda > 0.0 ? lambda * 0.1 : 0.0;
      if (lambda < 1e-9) lambda = 0.0;
      if (stalled) {
        out.converged = true;
        break;
      }
    } else {
      lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6;  // Levenberg-Marquardt fallback
      if (lambda > 1e6) {
        out.converged = true;  // no descent direction left: at a minimum to rounding
        break;
      }
    }
  }
  out.q_marker_imu = q;
  out.gyro_bias_rad_s = b;
  out.information = acc.h;
  out.residuals = acc.n;
  out.residual_rms_rad_s = std::sqrt(acc.cost / (3.0 * static_cast<double>(acc.n)));
  out.covariance = sandwich_covariance(acc.h, acc.score_outer, acc.blocks);
  if (!out.converged && out.message.empty()) {
    out.message = "no convergence within " + std::to_string(options.max_iterations) + " iterations";
  }
  return out;
}

struct RateModel {
  const std::vector<Vector3d>& wm;
  const std::vector<Vector3d>& wi;
  const std::vector<double>& t;
  void prepare(const Vector3d&) {}
  template <class F>
  void for_each(const Matrix3d& r, const Vector3d& b, F&& f) const {
    Vector3d res;
    Matrix36d j;
    for (std::size_t k = 0; k < wm.size(); ++k) {
      rate_residual(wm[k], wi[k], r, b, &res, &j);
      f(t[k], res, j);
    }
  }
};

struct IncrementModel {
  const ImuSeries& imu;
  const OrientationSeries& orientation;
  const RateSeries& windows;
  double offset;
  GyroPrefix prefix;
  GyroIntegrationOptions gyro_options;
  std::vector<double> breakpoints;

  void prepare(const Vector3d& b) {
    // The first-order bias correction errs by about T |db|^2 (1e-9 rad/s at 1e-4 rad/s and
    // T = 0.1 s): re-integrate beyond that.
    if ((b - prefix.bias_rad_s).norm() <= 1e-4) return;
    if (breakpoints.empty()) {
      breakpoints.reserve(orientation.size());
      for (double t : orientation.time_s) breakpoints.push_back(t - offset);
    }
    prefix = integrate_gyro(imu, breakpoints, b, gyro_options);
  }
  template <class F>
  void for_each(const Matrix3d& r, const Vector3d& b, F&& f) const {
    Vector3d res;
    Matrix36d j;
    Quaterniond dq;
    Matrix3d jb;
    for (std::size_t k = 0; k < windows.size(); ++k) {
      const std::size_t a = windows.index_start[k];
      const std::size_t e = windows.index_end[k];
      if (!gyro_increment(prefix, a, e, &dq, &jb)) continue;
      const double duration = windows.t_end_s[k] - windows.t_start_s[k];
      const Vector3d phi_marker = windows.omega_marker_rad_s[k] * duration;
      increment_residual(dq, jb, prefix.bias_rad_s, phi_marker, duration, r, b, &res, &j);
      f(windows.time_s[k], res, j);
    }
  }
};

}  // namespace

RefineResult refine_rates(const std::vector<Vector3d>& omega_marker_rad_s,
                          const std::vector<Vector3d>& omega_imu_rad_s, const std::vector<double>& time_s,
                          const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                          const RefineOptions& options) {
  RateModel model{omega_marker_rad_s, omega_imu_rad_s, time_s};
  return gauss_newton(model, q_marker_imu_initial, gyro_bias_initial, options);
}

RefineResult refine_increments(const ImuSeries& imu, const OrientationSeries& orientation,
                               const RateSeries& windows, double time_offset_s, GyroPrefix prefix,
                               const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                               const RefineOptions& options, const GyroIntegrationOptions& gyro_options) {
  IncrementModel model{imu, orientation, windows, time_offset_s, std::move(prefix), gyro_options, {}};
  return gauss_newton(model, q_marker_imu_initial, gyro_bias_initial, options);
}

}  // namespace imualign
