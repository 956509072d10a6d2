// Synthetic recordings with known truth, for tests, benchmarks and users who want to check the
// tool. Seeded and reproducible. The orientation is analytic, q_world_marker(t) =
// q0 ⊗ Exp(phi(t)), and the body rate exact, omega_marker = J_r(phi) dphi/dt (docs/math.md Eq. 33).
#pragma once

#include <cstdint>
#include <limits>
#include <string>

#include "imualign/series.h"

namespace imualign {

enum class MotionKind {
  rich,         ///< Three-axis rotation, several incommensurate frequencies per axis (0.1-1.6 Hz).
  walking,      ///< Gait-like: a large sagittal swing at the stride frequency with harmonics.
  single_axis,  ///< Rotation about one fixed axis only (degenerate on purpose).
  /// Coning: the rate vector turns in the marker x-y plane at a nearly constant |omega| (a
  /// time shift then equals a rotation about marker z, and |omega| has nothing to correlate).
  coning,
  /// Tilts about all three axes at harmonics of 0.1 Hz: the motion repeats exactly every 10 s
  /// (a turntable, a robot, a paced task).
  periodic,
  /// Small tilts (±0.06 rad) about marker x and y only: near-planar rates, where the inverse
  /// quaternion class fits almost as well as the true one.
  small_planar,
  /// Swings of about ±1 rad about marker z with a 0.5° wobble about x and y: nearly planar, so
  /// that the gyro barely sees rotation about z (a hinge, a knee in flexion, a turntable).
  planar,
};

/// "rich" / "walking" / "single_axis"; parse throws OptionsError for other names.
const char* motion_name(MotionKind kind);
MotionKind parse_motion(const std::string& name);

struct SimulationOptions {
  std::uint64_t seed = 1;                ///< Default value: 1.
  MotionKind motion = MotionKind::rich;  ///< Default value: rich.
  double duration_s = 60.0;              ///< (in s) Default value: 60 s.
  double imu_rate_hz = 1000.0;           ///< (in Hz) Default value: 1000 Hz.
  double optical_rate_hz = 200.0;        ///< (in Hz) Default value: 200 Hz.
  /// (in rad/s/sqrt(Hz)) White gyro noise density; sample std = density * sqrt(rate).
  /// Default value: 0.0002 (≈ 0.011 deg/s/sqrt(Hz), a good MEMS gyro).
  double gyro_noise_density = 2e-4;
  /// (in rad/s) Constant gyro bias; < 0 = draw each axis uniformly in ±0.02 rad/s. Default: -1.
  double gyro_bias_rad_s = -1.0;
  /// (in m) Std of white noise on each marker coordinate. Default value: 0.0003 m.
  double marker_noise_m = 3e-4;
  /// (in m) Typical distance between cluster markers. Default value: 0.12 m.
  double cluster_size_m = 0.12;
  int markers = 4;                       ///< Cluster markers (>= 3). Default value: 4.
  /// The true q_marker_imu; a zero quaternion (the default) = drawn at random from the seed.
  Quaterniond q_marker_imu = Quaterniond(0, 0, 0, 0);
  /// Jitter of optical timestamps (s, std); 0 = uniform. Default value: 0.
  double optical_time_jitter_s = 0.0;
  /// walking: stride-to-stride variability of the stride frequency (fraction; real gait ~0.02-0.04).
  /// 0 makes the gait exactly periodic. Default value: 0.03.
  double gait_variability = 0.03;
  /// (in s) Clock offset, t_optical = t_imu + offset at mid-recording. Default value: 0 s.
  double time_offset_s = 0.0;
  /// (in ppm) Clock drift: the IMU clock loses this on the optical clock per second (ClockModel::drift * 1e6). Default: 0.
  double clock_drift_ppm = 0.0;
  // Faults of real recordings (all off by default).
  double marker_spike_fraction = 0.0;  ///< Fraction of marker samples displaced by a spike.
  double marker_spike_m = 0.02;        ///< (in m) Spike size. Default value: 0.02 m.
  int marker_swaps = 0;                ///< Events where two markers' labels swap for 5-30 frames.
  int optical_dropouts = 0;            ///< Gaps of 0.05-1 s where one marker, or all, are lost.
  int imu_dropouts = 0;                ///< Gaps of 0.02-0.5 s without IMU samples.
  double gyro_spike_fraction = 0.0;    ///< Fraction of gyro samples replaced by a spike of ±5 rad/s.
  /// Rest phases: this many still periods of 2 s (with 0.5 s ramps), spread evenly, the first
  /// at the start. Default value: 0.
  int rest_phases = 0;
  /// Gyro scale/misalignment K: omega_imu = K R^T omega_marker + b. Default value: identity.
  Matrix3d gyro_scale_matrix = Matrix3d::Identity();
  /// Also an accelerometer and a magnetometer (docs/math.md Eq. 33a), from their own random stream
  /// (the gyro and markers stay as without): the IMU at a lever arm of 2-5 cm from the cluster's
  /// centroid, in an earth frame (ENU) tilted 0.5-1.5 deg from the world and turned at random,
  /// gravity 9.81 m/s², bias N(0, 5 mg), scale and misalignment errors of 0.2 %, noise 0.02 m/s²;
  /// a field of 50 (µT) dipping 65°, a hard-iron offset of about 5, noise 0.3. Default: false.
  bool accelerometer = false;
  /// (m) Amplitude of a brisk translation of the cluster (0.5-1.2 Hz per axis) on top of its slow
  /// wander: the linear accelerations that let the accelerometer see rotation about a plane's
  /// normal. Default value: 0 (the slow wander alone).
  double translation_m = 0.0;
  void validate() const;  ///< Throws OptionsError.
};

struct SimulationTruth {
  Quaterniond q_marker_imu = Quaterniond::Identity();
  Vector3d gyro_bias_rad_s = Vector3d::Zero();
  double time_offset_s = 0.0;            ///< At clock_reference_time_s.
  double clock_drift_ppm = 0.0;
  double clock_reference_time_s = 0.0;   ///< (optical clock) mid-recording.
  /// The IMU's earth frame against the optical world (perturb --q-world); identity unless known.
  Quaterniond q_earth_world = Quaterniond::Identity();
  bool q_earth_world_known = false;  ///< Written to truth.json only then.
  /// (m) The IMU's position in the marker frame, from the cluster's centroid (simulated
  /// accelerometer); written to truth.json when q_earth_world_known comes from `simulate`.
  Vector3d lever_arm_marker_m = Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  /// The offset at another reference instant: t_optical - t_imu there.
  double offset_at(double reference_time_s) const {
    return time_offset_s + clock_drift_ppm * 1e-6 * (reference_time_s - clock_reference_time_s);
  }
};

struct SimulatedRecording {
  /// Gyro = R(q_marker_imu)^T omega_marker + bias + noise, on the IMU clock, covering the optical
  /// recording with 1 s to spare at each end.
  ImuSeries imu;
  MarkerSeries markers;           ///< Labels M1..Mn; M1, M2, M3 define the marker frame exactly.
  OrientationSeries orientation;  ///< True q_world_marker at the optical instants.
  SimulationTruth truth;
  std::vector<Vector3d> cluster_p_marker_m;  ///< The cluster geometry in the marker frame.
};

SimulatedRecording simulate(const SimulationOptions& options);

/// True body rate of the simulated motion at time t (rad/s, marker frame) and orientation; for
/// tests that need the exact rates (Cramér-Rao bounds).
struct SimulatedMotion {
  explicit SimulatedMotion(const SimulationOptions& options);
  Quaterniond q_world_marker(double t) const;
  Vector3d omega_marker(double t) const;

 private:
  // amplitude * sin(omega t + phase + sum_i mod[i] sin(mod_omega[i] t + mod_phase[i]))
  struct Term {
    Vector3d amplitude;
    double omega;
    double phase;
    double mod[2] = {0, 0};
    double mod_omega[2] = {0, 0};
    double mod_phase[2] = {0, 0};
    double angle(double t) const;
    double angle_rate(double t) const;
  };
  std::vector<Term> terms_;
  Quaterniond q0_;
  // Rest phases: the motion runs on a warped clock g(t), g' = speed(t) in [0, 1].
  struct Rest {
    double start, end;  // still from start to end, ramps of kRamp before and after
  };
  std::vector<Rest> rests_;
  double speed(double t) const;
  double warped(double t) const;
  Vector3d phi(double t) const;
  Vector3d phi_dot(double t) const;
};

}  // namespace imualign
