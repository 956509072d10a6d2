// Judging an IMU orientation estimate (a user's sensor fusion) against the optical system, with
// the error metrics of BROAD (Laidig et al. 2021): total, heading and inclination error over time,
// and their RMSE over the movement phase. docs/math.md Eqs. (51)-(55).
//
// The estimate is q_earth_imu on the IMU clock. The optical reference at the same instant is
//   q_earth_imu_ref(t_imu) = q_earth_world ⊗ q_world_marker(t_optical(t_imu)) ⊗ q_marker_imu,
// the optical orientation interpolated on SO(3) between neighbouring tracked frames (never across
// a gap), the time mapped by the calibration's clock model (Eq. 34).
//
//   imualign::ReferenceAlignment a = imualign::reference_alignment(calibration_result);
//   a.q_earth_world = ...;                          // the IMU's earth frame against the lab's
//   imualign::EvaluationResult e = imualign::evaluate_orientation(fusion, optical, a);
//   if (e.ok) std::printf("%.2f ± %.2f deg\n", e.movement.total_rmse_deg, e.movement.total_rmse_std_deg);
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "imualign/calibrate.h"
#include "imualign/series.h"

namespace imualign {

/// The transformations that make the optical orientation a reference for q_earth_imu, and how
/// uncertain they are.
struct ReferenceAlignment {
  Quaterniond q_marker_imu = Quaterniond::Identity();   ///< v_marker = q ⊗ v_imu ⊗ q*.
  Quaterniond q_earth_world = Quaterniond::Identity();  ///< v_earth = q ⊗ v_world ⊗ q*.
  double time_offset_s = 0.0;           ///< At clock_reference_time_s: t_optical = t_imu + offset.
  double clock_drift_ppm = 0.0;         ///< Eq. (34): the IMU clock loses this many µs per s.
  double clock_reference_time_s = 0.0;  ///< Optical time at which time_offset_s holds.
  /// Covariance of [rotation of q_marker_imu (rad, marker axes, left increment Exp(δ) ⊗ q), time
  /// offset (s), drift (1, not ppm), rotation of q_earth_world (rad, earth axes, Exp(ε) ⊗ q)].
  /// Zero: taken as exact (an identity alignment, BROAD's own).
  Eigen::Matrix<double, 8, 8> covariance = Eigen::Matrix<double, 8, 8>::Zero();
  /// q_earth_world's heading is not determined (heading_source "free"): evaluate_orientation then
  /// needs remove_heading_offset, and the heading's variance is zero.
  bool heading_free = false;
};

/// The alignment a calibration found: its q_marker_imu, clock, q_earth_world where it was estimated
/// (identity otherwise), and their covariance (with the world frame's cross-covariance).
ReferenceAlignment reference_alignment(const CalibrationResult& calibration);

/// t_optical of an IMU instant under the alignment's clock model (Eq. 34).
double optical_time_s(const ReferenceAlignment& alignment, double t_imu_s);

/// A stretch of the recording to report on its own (a trial's phase, a rest), on the IMU clock.
struct EvaluationSegment {
  std::string label;
  double start_s = 0.0;  ///< IMU clock (s), inclusive.
  double end_s = 0.0;    ///< IMU clock (s), inclusive.
};

struct EvaluationOptions {
  /// Remove one constant heading offset (a rotation about the earth's vertical, the circular mean
  /// of the signed heading error over the movement phase, Eq. 54) before the metrics: for 6D
  /// fusion, whose heading is arbitrary. Default value: false.
  bool remove_heading_offset = false;
  /// Neighbouring optical frames further apart than this many median frame intervals are a gap:
  /// no reference is interpolated across it. Default value: 1.5.
  double max_gap_intervals = 1.5;
  /// Propagate the alignment's covariance into each RMSE (Eq. 55). Default value: true.
  bool propagate_uncertainty = true;
};

/// RMSE figures over a set of samples, in degrees. NaN when the set has no compared sample.
struct ErrorFigures {
  std::size_t samples = 0;  ///< Compared samples in the set.
  double total_rmse_deg = std::numeric_limits<double>::quiet_NaN();
  double heading_rmse_deg = std::numeric_limits<double>::quiet_NaN();
  double inclination_rmse_deg = std::numeric_limits<double>::quiet_NaN();
  /// 1-sigma of each RMSE from the alignment's covariance (Eq. 55); 0 when it is exact.
  double total_rmse_std_deg = 0.0;
  double heading_rmse_std_deg = 0.0;
  double inclination_rmse_std_deg = 0.0;
  double total_max_deg = std::numeric_limits<double>::quiet_NaN();
};

struct SegmentFigures {
  EvaluationSegment segment;
  ErrorFigures figures;
};

struct EvaluationResult {
  bool ok = false;      ///< Some estimate sample had a reference.
  std::string message;  ///< Why not, when !ok.
  /// Per estimate sample (IMU clock): the errors in degrees, NaN where there is no reference (an
  /// optical gap, outside the optical recording, a missing estimate), and the movement flag.
  std::vector<double> time_s;
  std::vector<double> total_deg, heading_deg, inclination_deg;
  std::vector<std::uint8_t> movement;
  ErrorFigures movement_phase;  ///< Over the movement phase (every compared sample when no mask).
  ErrorFigures all;             ///< Over every compared sample.
  std::vector<SegmentFigures> segments;
  bool movement_mask_given = false;
  /// (deg) The heading offset removed (Eq. 54), NaN when none was.
  double heading_offset_removed_deg = std::numeric_limits<double>::quiet_NaN();
  std::size_t compared = 0;       ///< Estimate samples with a reference.
  std::size_t in_gaps = 0;        ///< Inside the optical span, but no tracked neighbours to interpolate.
  std::size_t outside = 0;        ///< Before the first or after the last optical frame.
  std::size_t estimate_missing = 0;  ///< Estimate samples that are not a quaternion (NaN).
  std::vector<std::string> warnings;
};

/// Compares the estimate q_earth_imu (time on the IMU clock) with the optical q_world_marker.
/// `movement_per_optical_frame`: empty, or one flag per optical frame (1 = the movement phase,
/// BROAD's `movement`); an estimate sample takes its nearest optical frame's flag. Segments are
/// reported in the order given. Throws OptionsError for an invalid option or a segment that ends
/// before it starts; a result with ok = false when the two do not overlap.
EvaluationResult evaluate_orientation(const OrientationSeries& estimate_earth_imu,
                                      const OrientationSeries& optical_world_marker,
                                      const ReferenceAlignment& alignment,
                                      const std::vector<std::uint8_t>& movement_per_optical_frame = {},
                                      const std::vector<EvaluationSegment>& segments = {},
                                      const EvaluationOptions& options = {});

/// The error quaternion in the earth frame, q_est ⊗ q_ref* (Eq. 51), and its angles (rad): total
/// (Eq. 52), heading and inclination (Eq. 53). For tests and for users' own figures.
struct ErrorAngles {
  double total_rad = 0.0, heading_rad = 0.0, inclination_rad = 0.0;
};
ErrorAngles error_angles(const Quaterniond& q_earth_imu_estimate, const Quaterniond& q_earth_imu_reference);

}  // namespace imualign
