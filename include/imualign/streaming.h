// A live estimate while recording (docs/math.md Eq. 50): samples go in as they arrive, and at any
// moment, in microseconds, out come the current q_marker_imu and gyro bias, their per-axis
// 1-sigma and the weakest axis, so that a recording can be guided ("turn about marker y") and
// stopped once it is rich enough. The clock offset is known (a synchronised system, or a previous
// calibration); drift, gyro scale and the whitened fit are the batch calibration's (calibrate.h),
// which gives the result to publish.
//
// How: the optical orientation is cut into consecutive, non-overlapping windows of window_s; each
// window's rotation (optical: q_a* ⊗ q_b; gyro: integrated over the same stretch on the IMU clock)
// gives a pair of mean rates, and the pairs accumulate into sums of fixed size (n, Σu, Σv, Σuuᵀ,
// Σvvᵀ, Σuvᵀ, and over neighbouring windows their lag-1 products). The estimate is the closed form
// of the batch's start (Eq. 19/27 without the Huber weights), its covariance a sandwich in which
// the optical noise shared by neighbouring windows telescopes (Eq. 50a), from the same sums: O(1)
// in the recording's length.
//
//   imualign::StreamingCalibrator live({.time_offset_s = 0.0});
//   live.add_gyro(t_imu, omega);              // whenever a gyro sample arrives
//   live.add_orientation(t_optical, q);       // whenever an optical frame arrives
//   const imualign::StreamingEstimate e = live.estimate();
//   if (e.ok && e.rotation_std_deg.maxCoeff() < 0.1) { /* enough */ }
#pragma once

#include <cstddef>
#include <deque>
#include <limits>
#include <string>

#include "imualign/calibrate.h"
#include "imualign/series.h"

namespace imualign {

struct StreamingOptions {
  /// (s) The known clock offset: t_optical = t_imu + time_offset_s. Default value: 0.
  double time_offset_s = 0.0;
  /// (s) Length of each window (consecutive, not overlapping). Default value: 0.1.
  double window_s = 0.1;
  /// (s) A stream that pauses longer than this (or a missing sample) breaks the window across it.
  /// Default value: 0.05.
  double max_gap_s = 0.05;
  /// (s) How far one stream may run ahead of the other: gyro samples older than this behind the
  /// newest are dropped, and so are windows still waiting for them. Bounds the memory.
  /// Default value: 10.
  double max_latency_s = 10.0;
  /// Windows needed before an estimate is given. Default value: 20.
  std::size_t min_windows = 20;
  /// Throws OptionsError naming the first invalid field.
  void validate() const;
};

struct StreamingEstimate {
  bool ok = false;       ///< An estimate exists: enough windows, and rotation about every axis.
  std::string message;   ///< Why not, when !ok.
  Quaterniond q_marker_imu = Quaterniond::Identity();
  Vector3d gyro_bias_rad_s = Vector3d::Zero();  ///< IMU axes.
  /// (deg, marker axes) 1-sigma of the rotation; infinite about an axis not yet turned away from.
  Vector3d rotation_std_deg = Vector3d::Constant(std::numeric_limits<double>::infinity());
  Vector3d gyro_bias_std_rad_s = Vector3d::Constant(std::numeric_limits<double>::infinity());
  /// The direction (marker axes) about which the rotation is least determined, and its 1-sigma
  /// (deg): rotate the body *away from* this axis to improve it.
  Vector3d weakest_axis_marker = Vector3d::UnitX();
  double weakest_axis_std_deg = std::numeric_limits<double>::infinity();
  Excitation excitation;            ///< As the batch's Eq. (32), over the windows so far.
  double residual_rms_rad_s = 0.0;  ///< Per window and axis.
  std::size_t windows = 0;          ///< Windows accumulated.
  std::size_t windows_dropped = 0;  ///< Windows without gyro cover (gaps, latency), left out.
};

/// Not thread-safe: one thread adds samples and asks for estimates (or guard it with a mutex).
class StreamingCalibrator {
 public:
  explicit StreamingCalibrator(const StreamingOptions& options = {});

  /// One gyro sample (rad/s, IMU axes) at t_imu_s, IMU clock. Times must increase (InputError
  /// naming the "gyro stream", the sample's 1-based number and column 1); a non-finite rate is a
  /// missing sample.
  void add_gyro(double t_imu_s, const Vector3d& omega_imu_rad_s);
  /// One optical frame, q_world_marker at t_optical_s. Times must increase (InputError naming the
  /// "optical stream"); a non-finite or zero quaternion is a missing frame; others are normalised.
  void add_orientation(double t_optical_s, const Quaterniond& q_world_marker);

  /// The estimate from every window so far: O(1), a few microseconds.
  StreamingEstimate estimate() const;

 private:
  struct GyroSample {
    double t;
    Vector3d omega;
    Quaterniond q;  // integrated rotation since the stretch's first sample
    long stretch;   // gap-free stretch
  };
  struct Window {
    double t_a, t_b;
    Vector3d omega_marker;
  };
  bool gyro_rotation_at(double t_imu, Quaterniond* q, long* stretch) const;
  void process_pending();
  void accumulate(const Window& w, const Vector3d& omega_imu);

  StreamingOptions options_;
  std::deque<GyroSample> gyro_;
  std::size_t gyro_count_ = 0;
  long stretch_ = 0;
  bool gyro_break_ = true;  // the next valid sample starts a new stretch
  std::size_t optical_count_ = 0;
  double last_optical_t_ = -std::numeric_limits<double>::infinity();
  bool have_start_ = false;
  double start_t_ = 0.0;
  Quaterniond start_q_ = Quaterniond::Identity();
  std::deque<Window> pending_;
  // The sums (optical rate u, gyro rate v, per window).
  std::size_t n_ = 0, dropped_ = 0;
  Vector3d sum_u_ = Vector3d::Zero(), sum_v_ = Vector3d::Zero();
  Matrix3d sum_uu_ = Matrix3d::Zero(), sum_vv_ = Matrix3d::Zero(), sum_uv_ = Matrix3d::Zero();
  // Over pairs of windows that share a boundary frame (x = [u; v]): their residuals' lag-1
  // covariance, and the gyro rate's change between them.
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  std::size_t n1_ = 0;
  Vector6d sum_next_ = Vector6d::Zero(), sum_prev_ = Vector6d::Zero();
  Matrix6d sum_next_prev_ = Matrix6d::Zero();
  Matrix3d sum_dvdv_ = Matrix3d::Zero();
  bool have_last_ = false;
  double last_t_b_ = 0.0;
  Vector6d last_x_ = Vector6d::Zero();
};

}  // namespace imualign
