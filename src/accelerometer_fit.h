// The accelerometer's information on q_marker_imu (docs/math.md Eqs. 63-65): the IMU's specific
// force, rotated into the world by the optical orientation and the calibration, against the
// acceleration of its position on the cluster, both seen through the same second difference of
// span H. Where the gyro cannot see a rotation (nearly planar motion), gravity turning in the
// marker frame and the cluster's accelerations can.
#pragma once

#include <vector>

#include "imualign/calibrate.h"
#include "imualign/series.h"

namespace imualign {

/// Updates `result` (q_marker_imu, bias, clock and their covariance, by a Kalman step on the
/// calibration's 8 x 8 covariance) with the accelerometer's information, and fills
/// result->accelerometer. `origin_world_m` is the cluster frame's origin per optical frame (NaN
/// where not tracked), `optical` its orientation. Never throws on data: a status says why not.
void fit_accelerometer(const ImuSeries& imu, const OrientationSeries& optical, const std::vector<Vector3d>& origin_world_m,
                       const AccelerometerOptions& options, CalibrationResult* result);

/// The cluster frame's origin per frame: the mean over the markers seen of p_j − R p_j^marker.
std::vector<Vector3d> cluster_origin(const MarkerSeries& markers, const OrientationSeries& orientation,
                                     const std::vector<Vector3d>& p_marker_m);

}  // namespace imualign
