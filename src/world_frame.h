// The world frame: q_earth_world, the IMU fusion's earth frame (z up; ENU or NWU) against the
// optical lab frame, from the accelerometer (gravity in quasi-static stretches: inclination) and
// the magnetometer (heading, gated for disturbances), once q_marker_imu and the clock are known.
// docs/math.md Eqs. (56)-(59).
#pragma once

#include "imualign/calibrate.h"
#include "imualign/evaluate.h"
#include "imualign/series.h"

namespace imualign {

/// `alignment` gives q_marker_imu and the clock (its q_earth_world is ignored); `rotation_rows`
/// are the calibration covariance's rows of q_marker_imu's rotation (rad, marker axes) against
/// [rotation (3), offset (s), drift (1)], so that the world frame's cross-covariance with the
/// clock is carried too; `gyro_bias_rad_s` is the calibration's. The IMU series'
/// accelerometer and magnetometer are used where present. Never throws on data: a status says
/// why nothing was estimated.
WorldAlignment estimate_world_frame(const ImuSeries& imu, const OrientationSeries& optical,
                                    const ReferenceAlignment& alignment,
                                    const Eigen::Matrix<double, 3, 5>& rotation_rows,
                                    const Vector3d& gyro_bias_rad_s, const WorldFrameOptions& options);

/// The earth frame's axes from gravity's direction `up_world` and the field `field_world` (world
/// axes), or, when `field_world` is null (heading free), from the world's x axis made horizontal.
Matrix3d earth_from_world(const Vector3d& up_world, const Vector3d* field_world, EarthFrame earth);

}  // namespace imualign
