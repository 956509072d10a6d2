// A known change applied to a real recording, so that its recovery can be checked: the IMU is
// turned by q_delta (a new IMU frame), its clock shifted, and a bias added. See docs/math.md
// Eq. (42).
#pragma once

#include "imualign/series.h"
#include "simulate.h"

namespace imualign {

struct Perturbation {
  Quaterniond q_delta = Quaterniond::Identity();  ///< New IMU frame in the old: q_oldimu_newimu.
  double time_offset_s = 0.0;                     ///< Added to t_optical - t_imu.
  Vector3d gyro_bias_rad_s = Vector3d::Zero();    ///< Added, in the new IMU frame.
};

/// gyro' = R(q_delta)^T gyro + bias, t_imu' = t_imu - offset.
ImuSeries perturb_imu(const ImuSeries& imu, const Perturbation& p);

/// The result the perturbed recording must give, from the original's (base):
/// q' = q_base ⊗ q_delta, b' = R(q_delta)^T b_base + b, offset' = offset_base + offset.
SimulationTruth perturbed_truth(const SimulationTruth& base, const Perturbation& p);

}  // namespace imualign
