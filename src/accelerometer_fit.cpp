// The accelerometer's information on q_marker_imu (docs/math.md, "The accelerometer", Eqs. 63-65).
#include "accelerometer_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "imualign/evaluate.h"
#include "orientation_lookup.h"

namespace imualign {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;
using Matrix12d = Eigen::Matrix<double, 12, 12>;
using Vector12d = Eigen::Matrix<double, 12, 1>;
using Row3x12 = Eigen::Matrix<double, 3, 12>;
using Matrix8d_ = Eigen::Matrix<double, 8, 8>;

struct Window {
  Row3x12 a;
  Vector3d y;
};

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

std::vector<Vector3d> cluster_origin(const MarkerSeries& markers, const OrientationSeries& orientation,
                                     const std::vector<Vector3d>& p_marker_m) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Vector3d> out(markers.frames(), Vector3d::Constant(nan));
  if (p_marker_m.size() != markers.markers() || orientation.size() != markers.frames()) return out;
  for (std::size_t k = 0; k < markers.frames(); ++k) {
    const Quaterniond& q = orientation.q_world_marker[k];
    if (is_missing(q)) continue;
    const Matrix3d r = q.toRotationMatrix();
    Vector3d sum = Vector3d::Zero();
    int seen = 0;
    for (std::size_t j = 0; j < markers.markers(); ++j) {
      const Vector3d& p = markers.at(k, j);
      if (!p.allFinite()) continue;
      sum += p - r * p_marker_m[j];
      ++seen;
    }
    if (seen > 0) out[k] = sum / seen;
  }
  return out;
}

void fit_accelerometer(const ImuSeries& imu, const OrientationSeries& optical, const std::vector<Vector3d>& origin,
                       const AccelerometerOptions& o, CalibrationResult* result) {
  AccelerometerFit& f = result->accelerometer;
  f = AccelerometerFit{};
  f.rotation_std_deg_gyro = result->rotation_std_deg;
  f.rotation_covariance_gyro = result->covariance.topLeftCorner<3, 3>();
  if (o.mode == AccelerometerMode::off) {
    f.status = "off";
    return;
  }
  if (imu.acc_imu_m_s2.empty()) {
    f.status = "no_accelerometer";
    f.message = "the IMU series holds no accelerometer";
    return;
  }
  if (origin.empty()) {
    f.status = "orientation_only";
    f.message = "the optical file holds orientations only: without marker positions there are no accelerations, and only "
                "quasi-static gravity (q_earth_world) uses the accelerometer";
    return;
  }
  const ReferenceAlignment clock = reference_alignment(*result);
  const Matrix3d r_hat = result->q_marker_imu.toRotationMatrix();
  const std::vector<double>& t = optical.time_s;
  const std::size_t n = t.size();
  const double dt = median_interval_s(t);
  const auto m = static_cast<std::size_t>(std::max(1.0, std::round(o.span_s / std::max(dt, 1e-12))));
  OrientationLookup lookup(optical, 1.5 * dt * (1.0 + 1e-9));
  std::vector<double> t_opt(imu.size());
  for (std::size_t i = 0; i < imu.size(); ++i) t_opt[i] = optical_time_s(clock, imu.time_s[i]);

  // Eq. (63): per window, the second difference of the IMU's position on the cluster against the
  // triangle-weighted specific force in the world: y = F - D_p = G δθ + γ + B b_a + D_R r.
  std::vector<Window> windows;
  std::size_t i0 = 0;
  for (std::size_t k = m; k + m < n; k += 2 * m) {
    const std::size_t a = k - m, b = k + m;
    if (is_missing(optical.q_world_marker[a]) || is_missing(optical.q_world_marker[k]) || is_missing(optical.q_world_marker[b]) ||
        !origin[a].allFinite() || !origin[k].allFinite() || !origin[b].allFinite()) {
      continue;
    }
    const double h1 = t[k] - t[a], h2 = t[b] - t[k];
    if (std::abs(h1 - h2) > 1e-3 * dt) continue;  // not evenly sampled: the identity of Eq. (63) needs it
    const double h = 0.5 * (h1 + h2);
    const Matrix3d ra = optical.q_world_marker[a].toRotationMatrix(), rk = optical.q_world_marker[k].toRotationMatrix(),
                   rb = optical.q_world_marker[b].toRotationMatrix();
    const Vector3d d_p = (origin[b] - 2.0 * origin[k] + origin[a]) / (h * h);
    const Matrix3d d_r = (rb - 2.0 * rk + ra) / (h * h);
    while (i0 < imu.size() && t_opt[i0] <= t[a]) ++i0;
    Vector3d sf = Vector3d::Zero();
    Matrix3d g = Matrix3d::Zero(), bm = Matrix3d::Zero();
    double sw = 0.0;
    bool broken = false;
    std::size_t used = 0;
    for (std::size_t i = i0; i < imu.size() && t_opt[i] < t[b]; ++i) {
      const double w = h - std::abs(t_opt[i] - t[k]);
      if (w <= 0.0) continue;
      Quaterniond q;
      std::size_t nearest = 0;
      if (!imu.acc_imu_m_s2[i].allFinite() || lookup.at(t_opt[i], &q, &nearest) != OrientationLookup::Found::ok) {
        broken = true;
        break;
      }
      const Matrix3d rw = q.normalized().toRotationMatrix();
      const Vector3d fm = r_hat * imu.acc_imu_m_s2[i];
      sf += w * rw * fm;
      g += w * rw * skew(fm);
      bm += w * rw * r_hat;
      sw += w;
      ++used;
    }
    if (broken || used < 4 || !(sw > 0.0)) continue;
    Window win;
    win.a.block<3, 3>(0, 0) = g / sw;
    win.a.block<3, 3>(0, 3) = Matrix3d::Identity();
    win.a.block<3, 3>(0, 6) = bm / sw;
    win.a.block<3, 3>(0, 9) = d_r;
    win.y = sf / sw - d_p;
    windows.push_back(win);
  }
  f.windows = windows.size();
  if (windows.size() < 30) {
    f.status = "insufficient_data";
    f.message = "fewer than 30 windows with the markers and the accelerometer both valid";
    return;
  }

  // Eq. (64): the joint solution with the gyro's rotation as a prior (for the residuals, the lever
  // arm and the bias), Huber-weighted windows, the residual sigma widened for its lag-1 correlation.
  const double g_scale = 9.81;
  Matrix8d_ c = result->covariance;
  Matrix3d c_rot = c.topLeftCorner<3, 3>();
  if (!c.allFinite()) {  // an unbounded axis: a wide prior there, and no cross terms
    for (int i = 0; i < 8; ++i) {
      for (int k = 0; k < 8; ++k) {
        if (!std::isfinite(c(i, k))) c(i, k) = i == k ? std::pow(10.0 / kDeg, 2) : 0.0;
      }
    }
    c_rot = c.topLeftCorner<3, 3>();
  }
  Matrix12d prior = Matrix12d::Zero();
  prior.block<3, 3>(6, 6) = Matrix3d::Identity() / std::pow(o.bias_prior * g_scale, 2);
  prior.block<3, 3>(9, 9) = Matrix3d::Identity() / std::pow(o.lever_arm_prior_m, 2);
  std::vector<double> weights(windows.size(), 1.0);
  double sigma = 0.3;  // m/s², a first guess
  Vector12d x = Vector12d::Zero();
  Matrix12d joint_cov = Matrix12d::Zero();
  auto solve = [&](bool with_gyro, Matrix12d* normal, Vector12d* rhs) {
    normal->setZero();
    rhs->setZero();
    for (std::size_t k = 0; k < windows.size(); ++k) {
      const double w = weights[k] / (sigma * sigma);
      *normal += w * windows[k].a.transpose() * windows[k].a;
      *rhs += w * windows[k].a.transpose() * windows[k].y;
    }
    *normal += prior;
    if (with_gyro) normal->topLeftCorner<3, 3>() += c_rot.ldlt().solve(Matrix3d::Identity());
  };
  for (int round = 0; round < 3; ++round) {
    Matrix12d normal;
    Vector12d rhs;
    solve(true, &normal, &rhs);
    Eigen::LDLT<Matrix12d> ldlt(normal);
    x = ldlt.solve(rhs);
    joint_cov = ldlt.solve(Matrix12d::Identity());
    std::vector<double> norms(windows.size());
    for (std::size_t k = 0; k < windows.size(); ++k) norms[k] = (windows[k].y - windows[k].a * x).norm();
    const double s = std::max(1.4826 * median_of(norms) / std::sqrt(3.0), 1e-6);
    double sum = 0.0, sum_w = 0.0, lag = 0.0;
    for (std::size_t k = 0; k < windows.size(); ++k) {
      weights[k] = norms[k] <= 3.0 * std::sqrt(3.0) * s ? 1.0 : 3.0 * std::sqrt(3.0) * s / norms[k];
      sum += weights[k] * norms[k] * norms[k];
      sum_w += weights[k];
      if (k + 1 < windows.size()) lag += (windows[k].y - windows[k].a * x).dot(windows[k + 1].y - windows[k + 1].a * x);
    }
    const double white = std::sqrt(sum / std::max(1.0, 3.0 * sum_w - 12.0));
    const double rho = std::clamp(lag / std::max(sum, 1e-300), 0.0, 0.9);
    sigma = white * std::sqrt((1.0 + rho) / (1.0 - rho));
  }
  f.noise_m_s2 = sigma;
  f.acc_bias = x.segment<3>(6);
  f.acc_bias_std = joint_cov.diagonal().segment<3>(6).cwiseSqrt();
  f.lever_arm_marker_m = x.segment<3>(9);
  f.lever_arm_std_m = joint_cov.diagonal().segment<3>(9).cwiseSqrt();

  // Eq. (65): the accelerometer's own information on δθ (the others marginalised), as a Kalman
  // step on the calibration's full covariance, so that bias and clock move with the rotation.
  Matrix12d normal;
  Vector12d rhs;
  solve(false, &normal, &rhs);
  const Eigen::Matrix<double, 9, 9> noo = normal.bottomRightCorner<9, 9>();
  const Eigen::Matrix<double, 3, 9> nto = normal.topRightCorner<3, 9>();
  const Eigen::LDLT<Eigen::Matrix<double, 9, 9>> oo(noo);
  const Matrix3d info_raw = normal.topLeftCorner<3, 3>() - nto * oo.solve(nto.transpose());
  const Vector3d h_raw = rhs.head<3>() - nto * oo.solve(rhs.tail<9>());
  // The accelerometer's misalignment against the gyro (a constant error of its rotation): its
  // measurement of δθ, z = info⁻¹ h, has covariance info⁻¹ + σ_m² I, in information form
  // info (I + σ_m² info)⁻¹ (defined where info is singular too).
  const double sm2 = std::pow(o.misalignment_prior_deg / kDeg, 2);
  const Matrix3d damp = (Matrix3d::Identity() + sm2 * info_raw).inverse();
  const Matrix3d info_full = damp.transpose() * info_raw;
  const Matrix3d info = 0.5 * (info_full + info_full.transpose());
  const Vector3d h = damp.transpose() * h_raw;
  // The gyro's rotation against the accelerometer's own: the innovation h has covariance
  // info C info + info (both in information form), χ² over the axes the accelerometer sees.
  {
    const Matrix3d innovation = info * c.topLeftCorner<3, 3>() * info + info;
    const Eigen::SelfAdjointEigenSolver<Matrix3d> es(0.5 * (innovation + innovation.transpose()));
    const double top = es.eigenvalues().maxCoeff();
    f.consistency_chi2 = 0.0;
    f.consistency_dof = 0;
    for (int i = 0; i < 3; ++i) {
      if (!(es.eigenvalues()[i] > 1e-9 * top) || !(top > 0.0)) continue;
      const double proj = es.eigenvectors().col(i).dot(h);
      f.consistency_chi2 += proj * proj / es.eigenvalues()[i];
      ++f.consistency_dof;
    }
  }
  const Matrix3d s_inv = (info * c.topLeftCorner<3, 3>() + Matrix3d::Identity()).inverse();
  const Eigen::Matrix<double, 8, 3> gain = c.leftCols<3>() * s_inv;
  const Eigen::Matrix<double, 8, 1> step = gain * h;
  Matrix8d_ updated = c - gain * info * c.topRows<3>();
  updated = 0.5 * (updated + updated.transpose());
  if (!step.allFinite() || !updated.allFinite()) {
    f.status = "insufficient_data";
    f.message = "the accelerometer's information could not be combined with the gyro's";
    return;
  }
  result->q_marker_imu = canonical((so3_exp(step.head<3>()) * result->q_marker_imu).normalized());
  result->gyro_bias_rad_s += step.segment<3>(3);
  if (result->time_offset_std_s > 0.0) result->time_offset_s += step[6];
  if (result->clock_drift_fitted) result->clock_drift_ppm += step[7] * 1e6;
  result->covariance = updated;
  result->rotation_std_deg = updated.diagonal().head<3>().cwiseMax(0.0).cwiseSqrt() * kDeg;
  result->gyro_bias_std_rad_s = updated.diagonal().segment<3>(3).cwiseMax(0.0).cwiseSqrt();
  if (result->time_offset_std_s > 0.0) {  // the ambiguity floor of Eq. (36a) stays
    result->time_offset_std_s = std::max(std::sqrt(std::max(updated(6, 6), 0.0)), result->diagnostics.time_offset_ambiguity_s);
  }
  if (result->clock_drift_std_ppm > 0.0) result->clock_drift_std_ppm = std::sqrt(std::max(updated(7, 7), 0.0)) * 1e6;
  f.rotation_change_deg = step.head<3>() * kDeg;
  f.status = "used";
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "%zu windows of %.3f s, residual %.3f m/s^2 per axis; lever arm %.1f %.1f %.1f cm; rotation 1-sigma about "
                "marker x y z %.4f %.4f %.4f deg with the gyro alone, %.4f %.4f %.4f with the accelerometer",
                windows.size(), 2.0 * static_cast<double>(m) * dt, sigma, 100 * f.lever_arm_marker_m.x(),
                100 * f.lever_arm_marker_m.y(), 100 * f.lever_arm_marker_m.z(), f.rotation_std_deg_gyro.x(),
                f.rotation_std_deg_gyro.y(), f.rotation_std_deg_gyro.z(), result->rotation_std_deg.x(),
                result->rotation_std_deg.y(), result->rotation_std_deg.z());
  f.message = buf;
}

}  // namespace imualign
