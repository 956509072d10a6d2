// Several trials calibrated jointly (docs/math.md Eqs. 60-62): one q_marker_imu per segment (a
// mounting of an IMU on a body), shared by every trial of that segment, and one q_earth_world per
// lab set-up, each the information-weighted mean of the trials' own estimates on SO(3). A trial
// whose rotation disagrees with the others beyond their sigma (a changed mounting) is named and
// left out, never averaged in; a trial too weakly excited to be usable borrows its segment's.
//
//   std::vector<imualign::TrialCalibration> trials = {{"walk1", "thigh", "lab", r1}, ...};
//   imualign::CombinedCalibration set = imualign::combine_calibrations(trials);
//   for (const auto& s : set.segments) if (s.ok) use(s.q_marker_imu, s.rotation_std_deg);
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "imualign/calibrate.h"

namespace imualign {

/// One trial's own calibration and where it belongs.
struct TrialCalibration {
  std::string name;
  std::string segment;  ///< The mounting: trials of one segment share q_marker_imu.
  std::string lab;      ///< The capture volume and its calibration: trials of one lab share q_earth_world.
  CalibrationResult result;
};

struct CombineOptions {
  /// A trial whose leave-one-out disagreement (χ² with 3 degrees of freedom, Eq. 61) is less
  /// probable than this is left out as a changed mounting (or a changed lab). Default: 0.001.
  double min_p_value = 0.001;
  /// Widen the combined covariance by χ²/dof where the kept trials scatter more than their sigmas
  /// say (Birge's ratio, Eq. 62). Default: true.
  bool inflate = true;
};

/// A rotation shared by several trials: a segment's q_marker_imu (marker axes) or a lab's
/// q_earth_world (earth axes).
struct CombinedRotation {
  std::string name;  ///< The segment or the lab.
  bool ok = false;   ///< At least one trial gave it.
  std::string message;
  Quaterniond q = Quaterniond::Identity();
  Vector3d std_deg = Vector3d::Constant(std::numeric_limits<double>::infinity());
  Matrix3d covariance = Matrix3d::Zero();  ///< rad², left increment; inflated where the trials scatter.
  std::vector<std::string> used;           ///< Trials in the mean.
  std::vector<std::pair<std::string, std::string>> left_out;  ///< Trial, why.
  double chi2 = 0.0;      ///< Of the kept trials about the mean.
  int dof = 0;
  double inflation = 1.0;  ///< The factor applied to the covariance (Eq. 62).
  std::string heading_source;  ///< Labs: "magnetometer" when any kept trial gave the heading, else "free".
};

/// A trial's bias and clock given its segment's shared rotation (Eq. 62a): its own fit's joint
/// Gaussian conditioned on the rotation, with the shared rotation's covariance carried through.
/// Where the trial's bias or clock trade off against the rotation, the shared rotation narrows
/// them: a weakly excited trial borrows from the others.
struct TrialRefit {
  std::string name;
  std::string segment;
  /// True where the segment's rotation was applied; false where the trial keeps its own fit
  /// (left out as changed, no segment rotation, or no finite covariance), the values then its own.
  bool refit = false;
  std::string message;  ///< Why not, where refit is false.
  Vector3d gyro_bias_rad_s = Vector3d::Zero();
  Vector3d gyro_bias_std_rad_s = Vector3d::Zero();
  double time_offset_s = 0.0;       ///< At the trial's clock_reference_time_s.
  double time_offset_std_s = 0.0;
  double clock_drift_ppm = 0.0;
  double clock_drift_std_ppm = 0.0;
  Matrix8d covariance = Matrix8d::Zero();  ///< [rotation (rad), bias, offset (s), drift], as CalibrationResult's.
};

struct CombinedCalibration {
  std::vector<CombinedRotation> segments;  ///< q_marker_imu per segment, in order of first appearance.
  std::vector<TrialRefit> trials;          ///< Per trial, in the order given (Eq. 62a).
  std::vector<CombinedRotation> labs;      ///< q_earth_world per lab, where any trial estimated it.
  std::vector<std::string> warnings;
};

/// Combines the trials' own results. Throws OptionsError for an empty name or segment.
CombinedCalibration combine_calibrations(const std::vector<TrialCalibration>& trials, const CombineOptions& options = {});

}  // namespace imualign
