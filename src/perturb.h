// A known change applied to a real recording, so that its recovery can be checked: the IMU is
// turned by q_delta (a new IMU frame), its clock shifted, and a bias added. See docs/math.md
// Eq. (42).
#pragma once

#include "imualign/io/load.h"
#include "imualign/series.h"
#include "simulate.h"

namespace imualign {

struct Perturbation {
  Quaterniond q_delta = Quaterniond::Identity();  ///< New IMU frame in the old: q_oldimu_newimu.
  /// New optical world frame from the old: q_newworld_oldworld (Eq. 42a).
  Quaterniond q_world_delta = Quaterniond::Identity();
  double time_offset_s = 0.0;                     ///< Added to t_optical - t_imu.
  Vector3d gyro_bias_rad_s = Vector3d::Zero();    ///< Added, in the new IMU frame.
};

/// gyro' = R(q_delta)^T gyro + bias, t_imu' = t_imu - offset; the accelerometer and
/// magnetometer turned into the new IMU frame too.
ImuSeries perturb_imu(const ImuSeries& imu, const Perturbation& p);
/// The optical data in the new world frame: q_world'_marker = q_world_delta ⊗ q_world_marker,
/// marker positions p' = R(q_world_delta) p.
OpticalRecording perturb_optical(const OpticalRecording& optical, const Perturbation& p);

/// The result the perturbed recording must give, from the original's (base):
/// q' = q_base ⊗ q_delta, b' = R(q_delta)^T b_base + b, offset' = offset_base + offset,
/// q_earth_world' = q_earth_world_base ⊗ q_world_delta*.
SimulationTruth perturbed_truth(const SimulationTruth& base, const Perturbation& p);

}  // namespace imualign
