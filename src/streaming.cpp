// The live estimate: windows of both streams into fixed-size sums, the closed form from them.
// docs/math.md Eq. (50).
#include "imualign/streaming.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "imualign/errors.h"
#include "imualign/quaternion.h"
#include "nearest_rotation.h"
#include "observability.h"

namespace imualign {

void StreamingOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw OptionsError(what);
  };
  need(std::isfinite(time_offset_s), "streaming: time_offset_s must be finite");
  need(std::isfinite(window_s) && window_s > 0.0, "streaming: window_s must be > 0 s");
  need(std::isfinite(max_gap_s) && max_gap_s > 0.0, "streaming: max_gap_s must be > 0 s");
  need(std::isfinite(max_latency_s) && max_latency_s > window_s, "streaming: max_latency_s must exceed window_s");
  need(min_windows >= 3, "streaming: min_windows must be >= 3");
}

StreamingCalibrator::StreamingCalibrator(const StreamingOptions& options) : options_(options) { options_.validate(); }

void StreamingCalibrator::add_gyro(double t_imu_s, const Vector3d& omega_imu_rad_s) {
  ++gyro_count_;
  if (!std::isfinite(t_imu_s) || (!gyro_.empty() && !(t_imu_s > gyro_.back().t))) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "a finite time after the previous sample's %.9g s, found %.9g s",
                  gyro_.empty() ? -INFINITY : gyro_.back().t, t_imu_s);
    throw InputError("gyro stream", static_cast<long>(gyro_count_), 1, buf);
  }
  if (!omega_imu_rad_s.allFinite()) {
    gyro_break_ = true;  // a missing sample: no window spans it
    return;
  }
  GyroSample s{t_imu_s, omega_imu_rad_s, Quaterniond::Identity(), stretch_};
  if (gyro_.empty() || gyro_break_ || t_imu_s - gyro_.back().t > options_.max_gap_s) {
    s.stretch = ++stretch_;
  } else {
    const GyroSample& last = gyro_.back();
    s.q = (last.q * so3_exp(0.5 * (last.omega + omega_imu_rad_s) * (t_imu_s - last.t))).normalized();
  }
  gyro_.push_back(s);
  gyro_break_ = false;
  while (gyro_.front().t < t_imu_s - options_.max_latency_s) gyro_.pop_front();
  process_pending();
}

void StreamingCalibrator::add_orientation(double t_optical_s, const Quaterniond& q_world_marker) {
  ++optical_count_;
  if (!std::isfinite(t_optical_s) || (optical_count_ > 1 && !(t_optical_s > last_optical_t_))) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "a finite time after the previous frame's %.9g s, found %.9g s", last_optical_t_,
                  t_optical_s);
    throw InputError("optical stream", static_cast<long>(optical_count_), 1, buf);
  }
  Quaterniond q;
  const bool valid = normalized_if_finite(q_world_marker, &q);
  const double previous = last_optical_t_;
  last_optical_t_ = t_optical_s;
  if (!valid) {
    have_start_ = false;  // a missing frame: no window spans it
    return;
  }
  if (!have_start_ || t_optical_s - previous > options_.max_gap_s) {
    have_start_ = true;
  } else if (t_optical_s - start_t_ >= options_.window_s * (1.0 - 1e-9)) {
    pending_.push_back({start_t_, t_optical_s, so3_log(start_q_.conjugate() * q) / (t_optical_s - start_t_)});
  } else {
    return;  // the window runs on
  }
  start_t_ = t_optical_s;
  start_q_ = q;
  while (!pending_.empty() && pending_.front().t_b < t_optical_s - options_.max_latency_s) {
    pending_.pop_front();
    ++dropped_;
  }
  process_pending();
}

bool StreamingCalibrator::gyro_rotation_at(double t_imu, Quaterniond* q, long* stretch) const {
  if (gyro_.empty() || t_imu < gyro_.front().t || t_imu > gyro_.back().t) return false;
  // The last sample at or before t_imu.
  auto next = std::upper_bound(gyro_.begin(), gyro_.end(), t_imu, [](double t, const GyroSample& s) { return t < s.t; });
  const GyroSample& a = *(next - 1);
  *stretch = a.stretch;
  if (next == gyro_.end() || t_imu == a.t) {
    *q = a.q;
    return true;
  }
  if (next->stretch != a.stretch) return false;  // a gap between the two samples
  const double f = (t_imu - a.t) / (next->t - a.t);
  const Vector3d omega = a.omega + f * (next->omega - a.omega);
  *q = a.q * so3_exp(0.5 * (a.omega + omega) * (t_imu - a.t));
  return true;
}

void StreamingCalibrator::process_pending() {
  while (!pending_.empty()) {
    const Window& w = pending_.front();
    const double ta = w.t_a - options_.time_offset_s, tb = w.t_b - options_.time_offset_s;
    if (gyro_.empty() || gyro_.back().t < tb) return;  // wait for the gyro to cover it
    Quaterniond qa, qb;
    long sa = 0, sb = 0;
    if (gyro_rotation_at(ta, &qa, &sa) && gyro_rotation_at(tb, &qb, &sb) && sa == sb) {
      accumulate(w, so3_log(qa.conjugate() * qb) / (w.t_b - w.t_a));
    } else {
      ++dropped_;
      have_last_ = false;
    }
    pending_.pop_front();
  }
}

void StreamingCalibrator::accumulate(const Window& w, const Vector3d& v) {
  const Vector3d& u = w.omega_marker;
  ++n_;
  sum_u_ += u;
  sum_v_ += v;
  sum_uu_.noalias() += u * u.transpose();
  sum_vv_.noalias() += v * v.transpose();
  sum_uv_.noalias() += u * v.transpose();
  Vector6d x;
  x << u, v;
  if (have_last_ && w.t_a == last_t_b_) {
    ++n1_;
    sum_next_ += x;
    sum_prev_ += last_x_;
    sum_next_prev_.noalias() += x * last_x_.transpose();
    const Vector3d dv = v - last_x_.tail<3>();
    sum_dvdv_.noalias() += dv * dv.transpose();
  }
  have_last_ = true;
  last_t_b_ = w.t_b;
  last_x_ = x;
}

StreamingEstimate StreamingCalibrator::estimate() const {
  StreamingEstimate e;
  e.windows = n_;
  e.windows_dropped = dropped_;
  e.excitation.samples = n_;
  if (n_ < options_.min_windows) {
    e.message = std::to_string(n_) + " windows so far; " + std::to_string(options_.min_windows) + " needed";
    return e;
  }
  const double n = static_cast<double>(n_);
  const Vector3d mean_u = sum_u_ / n, mean_v = sum_v_ / n;
  // Centred sums: u optical rate (marker axes), v gyro rate (IMU axes); v = R^T u + b (Eq. 50).
  const Matrix3d c_uv = sum_uv_ - n * mean_u * mean_v.transpose();
  const Matrix3d c_uu = sum_uu_ - n * mean_u * mean_u.transpose();
  const Matrix3d c_vv = sum_vv_ - n * mean_v * mean_v.transpose();
  e.q_marker_imu = nearest_rotation(c_uv).q;
  const Matrix3d r = e.q_marker_imu.toRotationMatrix();
  e.gyro_bias_rad_s = mean_v - r.transpose() * mean_u;
  // sum |v~ - R^T u~|^2, and the residual variance per window and axis.
  const double ss = std::max(c_vv.trace() - 2.0 * (r.transpose() * c_uv).trace() + c_uu.trace(), 0.0);
  const double gamma0 = ss / std::max(3.0 * n - 6.0, 1.0);
  e.residual_rms_rad_s = std::sqrt(ss / (3.0 * n));
  // The residuals' lag-1 covariance per axis, r = L x - b with L = [-R^T, I]. A frame's optical
  // noise enters the window that ends there and the next with opposite signs (gamma1 = -s_o^2 < 0):
  // in the estimate it telescopes, weighted only by the regressor's change between the two. So
  // the middle of the sandwich is g H + o D (Eq. 50a): g = gamma0 + 2 gamma1 what does not
  // telescope, o = -gamma1 the optical part, D from the change of the gyro rate.
  double gamma1 = 0.0;
  if (n1_ > 2) {
    Eigen::Matrix<double, 3, 6> l;
    l << -r.transpose(), Matrix3d::Identity();
    const Vector3d& bias = e.gyro_bias_rad_s;
    const Matrix3d lag = l * sum_next_prev_ * l.transpose() - (l * sum_next_) * bias.transpose() -
                         bias * (l * sum_prev_).transpose() + static_cast<double>(n1_) * bias * bias.transpose();
    gamma1 = lag.trace() / (3.0 * static_cast<double>(n1_));
  }
  const double g = std::max(gamma0 + 2.0 * gamma1, 0.05 * gamma0), o = std::max(-gamma1, 0.0);
  // The information about a rotation of the marker side (marker axes) and the bias, from the
  // gyro rates in marker axes w = R (v - b) (the low-noise side, as Eq. 32): H = sum J^T J with
  // J = [-R^T [w]x, -I].
  const Vector3d b = e.gyro_bias_rad_s;
  const Matrix3d sum_ww = r * (sum_vv_ - sum_v_ * b.transpose() - b * sum_v_.transpose() + n * b * b.transpose()) * r.transpose();
  const Vector3d sum_w = r * (sum_v_ - n * b);
  Eigen::Matrix<double, 6, 6> h;
  h.topLeftCorner<3, 3>() = sum_ww.trace() * Matrix3d::Identity() - sum_ww;
  h.topRightCorner<3, 3>() = -skew(sum_w) * r;
  h.bottomLeftCorner<3, 3>() = h.topRightCorner<3, 3>().transpose();
  h.bottomRightCorner<3, 3>() = n * Matrix3d::Identity();
  // The bias eliminated: the rotation's information S (Eq. 32), its axes and excitation.
  const Matrix3d s = h.topLeftCorner<3, 3>() - h.topRightCorner<3, 3>() * h.bottomLeftCorner<3, 3>() / n;
  e.excitation = excitation_from_schur(s, n_);
  e.weakest_axis_marker = e.excitation.axes_marker.col(0);
  const Vector3d& rms = e.excitation.rms_rad_s;
  if (!(rms[0] * rms[0] > 1e-9 * rms[2] * rms[2]) || !(rms[2] > 0.0)) {
    e.message = "no rotation away from " + describe_axis(e.weakest_axis_marker) +
                " yet: the rotation about it is undetermined";
    return e;
  }
  const Eigen::Matrix<double, 6, 6> h_inv = h.ldlt().solve(Eigen::Matrix<double, 6, 6>::Identity());
  const Matrix3d sum_dwdw = r * sum_dvdv_ * r.transpose();  // the bias cancels in a change
  Eigen::Matrix<double, 6, 6> d = Eigen::Matrix<double, 6, 6>::Zero();
  d.topLeftCorner<3, 3>() = sum_dwdw.trace() * Matrix3d::Identity() - sum_dwdw;
  const Eigen::Matrix<double, 6, 6> cov = g * h_inv + o * h_inv * d * h_inv;
  const Vector3d weak = e.weakest_axis_marker;
  e.weakest_axis_std_deg = std::sqrt(std::max(weak.dot(cov.topLeftCorner<3, 3>() * weak), 0.0)) * 180.0 / M_PI;
  for (int i = 0; i < 3; ++i) {
    e.rotation_std_deg[i] = std::sqrt(std::max(cov(i, i), 0.0)) * 180.0 / M_PI;
    e.gyro_bias_std_rad_s[i] = std::sqrt(std::max(cov(3 + i, 3 + i), 0.0));
  }
  e.ok = e.rotation_std_deg.allFinite();
  if (!e.ok) e.message = "the information matrix is singular";
  return e;
}

}  // namespace imualign
