// The whole calibration: composes the stages. Options in, result out; numerical outcomes are
// reported in the result (status, usable, warnings), bad options throw OptionsError.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "imualign/angular_velocity.h"
#include "imualign/gyro_integration.h"
#include "imualign/observability.h"
#include "imualign/refine.h"
#include "imualign/series.h"
#include "imualign/time_offset.h"
#include "imualign/triad.h"

namespace imualign {

enum class Method {
  /// Ours: centred log-map rates over windows, the gyro integrated over the same windows,
  /// closed-form initial rotation (Horn), Gauss-Newton on the increments, residuals in the
  /// marker frame, block-sandwich covariance.
  standard,
  /// The paper exactly: forward differences (Eq. 10), gyro sampled at the rate's instant, linear
  /// least squares (Eqs. 13-20), Bar-Itzhack (Eq. 21), Gauss-Newton on rates (Eqs. 28-31).
  paper,
};

/// "default" / "paper", as in the JSON and on the command line.
const char* method_name(Method method);

/// The outcome of a calibration; a string only at the JSON and command-line boundary.
enum class Status {
  not_run,
  converged,          ///< usable
  degenerate_motion,  ///< an axis (or the clock) the motion cannot separate
  poorly_determined,  ///< a 1-sigma beyond its limit
  poor_fit,           ///< the streams do not show the same motion
  not_converged,
  insufficient_data,
};

/// "converged", "degenerate_motion", ... as in the JSON.
const char* status_name(Status status);
inline std::ostream& operator<<(std::ostream& os, Status status) { return os << status_name(status); }

struct ObservabilityOptions {
  /// Degenerate when the weakest axis's excitation is below this fraction of the strongest.
  /// Default value: 0.03.
  double min_excitation_ratio = 0.03;
  /// (in rad/s) Degenerate when the weakest axis's excitation is below this. Default: 0.05 rad/s.
  double min_excitation_rad_s = 0.05;
  /// (in deg) Poorly determined when the 1-sigma about any axis exceeds this. Default value: 3°.
  double max_rotation_std_deg = 3.0;
  /// (in s) Poorly determined when the estimated clock offset's 1-sigma exceeds this: the
  /// clock is then not determined, and the rotation cannot be trusted. Default value: 0.01 s.
  double max_time_offset_std_s = 0.01;
  /// A warning (weak excitation) below this ratio. Default value: 0.15.
  double warn_excitation_ratio = 0.15;
  /// (in deg) A warning above this 1-sigma. Default value: 0.5°.
  double warn_rotation_std_deg = 0.5;
  /// Fewer usable rate samples than this: insufficient_data. Default value: 50.
  std::size_t min_samples = 50;
  /// Fewer effective degrees of freedom in the residuals than this many times the number of
  /// parameters: insufficient_data (the recording is too short to measure its own noise).
  /// Default value: 1.5.
  double min_dof_per_parameter = 1.5;
  /// poor_fit when the model explains less than this fraction of the optical rates' *signal*
  /// variance, i.e. after the variance that the measured noise of both streams predicts is taken
  /// out (Eq. 43): the streams do not show the same motion (an offset beyond the search range,
  /// another trial, wrong units or conventions). Noise alone never makes a poor fit.
  /// Default value: 0.8.
  double min_explained_variance = 0.8;
  /// poor_fit when the gyro scale matrix from the fit departs from identity by more than this
  /// (and by more than 3 sigma): no real gyro is that far off; a convention or a mismatch is.
  /// Default value: 0.05.
  double max_gyro_scale_departure = 0.05;
  /// A warning when it departs by more than this and by more than 3 sigma. Default: 0.003.
  double warn_gyro_scale_departure = 0.003;
};

enum class DriftMode {
  automatic,  ///< Fitted, then kept only where the data show it (Eq. 39a).
  on,
  off,
};

enum class ConventionMode {
  check,  ///< A detected mistake throws ConventionError naming the fix (exit 2 on the command line).
  fix,    ///< A detected mistake is corrected, with a warning (--auto-conventions).
  off,
};

struct CalibrationOptions {
  Method method = Method::standard;  ///< Default value: standard ("default").
  /// Convention mistakes (gyro unit, quaternion order and direction, marker unit), docs/math.md
  /// Eq. (40). Default value: check.
  ConventionMode conventions = ConventionMode::check;
  /// The user has verified that the quaternions are q_world_marker, scalar first (for example
  /// against the markers): motion on which the other quaternion class fits as well (Eq. 40a) is
  /// then accepted. A class that fits clearly better is refused all the same. Default: false.
  bool quaternion_class_known = false;
  /// Estimate the clock offset (default method only): a search over ±time_offset_search.max_offset_s
  /// around 0, then a joint fit with rotation and bias. False: time_offset_s is used as given
  /// (`--time-offset-s`). Default value: true.
  bool estimate_time_offset = true;
  /// (in s) The clock offset when it is not estimated, t_optical = t_imu + time_offset_s.
  /// Default value: 0 s.
  double time_offset_s = 0.0;
  TimeOffsetSearchOptions time_offset_search;
  /// Clock drift (default method, and only with the offset estimated). Default value: automatic.
  DriftMode clock_drift = DriftMode::automatic;
  /// DriftMode::automatic keeps the drift when it differs from 0 by more than this many sigma
  /// (and moves the clock by at least a microsecond over the recording). Default value: 3.
  double drift_min_significance = 3.0;
  /// Estimate a gyro scale/misalignment matrix K (symmetric), omega_imu = K R^T omega_marker + b,
  /// jointly with rotation, bias and clock, with one covariance (docs/math.md Eq. 41c). Default
  /// value: false: on weak motion K is poorly determined, and its uncertainty then widens the
  /// rotation's.
  bool estimate_gyro_scale = false;
  /// Without estimate_gyro_scale: a significant gyro scale error (beyond 3 sigma) that the fit
  /// leaves in joins the covariance through its pull on the result (Eq. 41b). Default: true.
  bool scale_error_budget = true;
  /// Leave out gyro samples at the sensor's range limit (plateaus of a constant maximum
  /// magnitude per axis) and the windows that contain them. Default value: true.
  bool detect_saturation = true;
  /// Default method: after the fit over rate windows, fit again by generalised least squares
  /// over windows between successive optical samples, whitened with the noise model that their
  /// own residuals show (docs/math.md Eq. 45): the optical noise of a sample telescopes between
  /// neighbouring windows, so that ordinary least squares over overlapping windows is not
  /// efficient. The estimate and its covariance are then the whitened fit's; the residual RMS,
  /// excitation and fit checks stay those of the rate windows. Recordings with fewer than 500
  /// successive-sample windows keep the ordinary fit. Default value: true.
  bool whiten = true;
  /// Rate estimation (window, gaps). Ignored by Method::paper except max_gap_factor.
  RateOptions rates;
  GyroIntegrationOptions gyro;
  RefineOptions refine;
  ObservabilityOptions observability;
  /// Throws OptionsError naming the first invalid option.
  void validate() const;
};

/// What the calibration measured on the way, for people and for the JSON's "diagnostics".
struct CalibrationDiagnostics {
  Quaterniond q_marker_imu_initial = Quaterniond::Identity();  ///< Before Gauss-Newton.
  Vector3d gyro_bias_initial_rad_s = Vector3d::Zero();
  double linear_fit_condition_number = 0.0;  ///< paper: of the 12x12 normal matrix.
  /// Rotation information with bias and clock marginalised (Eq. 32a): what the result rests on.
  Excitation excitation;
  /// The same with the clock held fixed; differs from excitation where rotation and clock trade off.
  Excitation excitation_clock_fixed;
  /// 1 - sum|r|^2 / sum|omega_marker - mean|^2 over the inliers (raw; noise lowers it).
  double explained_variance = 0.0;
  /// The share of the optical rates' signal variance explained, noise taken out (Eq. 43).
  double explained_signal_variance = 0.0;
  double predicted_noise_rms_rad_s = 0.0;   ///< Residual RMS per axis that the streams' noise predicts.
  double optical_noise_rad = 0.0;           ///< Orientation noise per axis measured from the optical data.
  double gyro_noise_rad_s = 0.0;            ///< Gyro noise per sample per axis measured from the gyro.
  TimeOffsetSearch time_offset_search;      ///< The coarse search (found = false when not run).
  std::vector<double> offset_candidates_s;  ///< Offsets fitted in full.
  std::vector<double> offset_candidate_costs;  ///< Their robust costs (mean per residual).
  std::string clock_drift_decision;         ///< Why the drift was kept or left out.
  int iterations = 0;
  double rate_window_s = 0.0;               ///< Window length used (median t_b - t_a).
  std::size_t covariance_bandwidth_windows = 0;  ///< Flat-top kernel bandwidth (Eq. 26b).
  double covariance_dof = 0.0;              ///< Effective degrees of freedom of the residuals.
  bool covariance_model_floor = false;      ///< The noise-model floor raised the covariance.
  double covariance_dispersion = 1.0;       ///< Variance factor the segments' dispersion demanded (Eq. 26d).
  double robust_sigma_rad_s = 0.0;          ///< The residual sigma behind the Huber threshold (Eq. 27).
  /// "whitened" (Eq. 45), or "ordinary" with the reason when the whitened fit was not used.
  std::string fit_weighting;
  /// The whitened fit's noise model, per marker axis: orientation noise per optical sample
  /// (rad) and the gyro noise of one inter-sample window's mean rate (rad/s).
  Vector3d whitening_optical_noise_rad = Vector3d::Zero();
  Vector3d whitening_gyro_noise_rad_s = Vector3d::Zero();
  std::size_t whitened_windows = 0;         ///< Windows in the whitened fit.
  std::size_t optical_samples = 0;
  std::size_t optical_missing = 0;
  std::size_t imu_samples = 0;
  std::size_t rate_samples = 0;             ///< Rate windows from the optical data.
  std::size_t imu_samples_missing = 0;      ///< Gyro samples with NaN (left out; short holes bridged).
  std::size_t imu_gaps = 0;                 ///< Holes longer than 3x the median interval (never bridged).
  std::size_t imu_samples_saturated = 0;    ///< Gyro samples at the range limit (left out with their windows).
  std::size_t optical_frames_rejected = 0;  ///< Marker frames that failed the rigid-geometry check.
  std::size_t marker_samples_dropped = 0;   ///< Marker samples left out as spikes or swaps.
  double cluster_fit_rms_m = 0.0;           ///< Markers' RMS distance from the fitted cluster.
  /// 1-sigma of the marker frame's definition from the estimated cluster geometry (Eq. 6a),
  /// about the marker axes; part of rotation_std_deg.
  Vector3d marker_frame_std_deg = Vector3d::Zero();
  std::size_t residuals_downweighted = 0;   ///< Residuals beyond the Huber threshold.
  /// K from the fit's window pairs, checked on every fit (Eq. 41), with its 1-sigma per element.
  Matrix3d gyro_scale_check = Matrix3d::Identity();
  Matrix3d gyro_scale_check_std = Matrix3d::Zero();
  bool gyro_scale_checked = false;
  /// With estimate_gyro_scale: the 1-sigma of each element of gyro_scale_matrix (joint fit).
  Matrix3d gyro_scale_std = Matrix3d::Zero();
  /// Quaternion input: the unexplained shares of the two quaternion classes (Eq. 40a).
  double quaternion_class_unexplained_given = 0.0;
  double quaternion_class_unexplained_other = 0.0;
};

struct CalibrationResult {
  Quaterniond q_marker_imu = Quaterniond::Identity();  ///< v_marker = q ⊗ v_imu ⊗ q*, w >= 0.
  Vector3d gyro_bias_rad_s = Vector3d::Zero();         ///< IMU frame.
  double time_offset_s = 0.0;                          ///< As used (fixed or estimated), at clock_reference_time_s.
  Vector3d rotation_std_deg = Vector3d::Zero();        ///< 1-sigma about the marker-frame axes.
  Vector3d gyro_bias_std_rad_s = Vector3d::Zero();
  double time_offset_std_s = 0.0;                      ///< 0 when the offset was fixed.
  double clock_drift_ppm = 0.0;                        ///< IMU clock's loss on the optical clock (0 when not fitted).
  double clock_drift_std_ppm = 0.0;                    ///< 0 when not fitted.
  bool clock_drift_fitted = false;
  double clock_reference_time_s = 0.0;                 ///< Optical time at which time_offset_s holds.
  Matrix8d covariance = Matrix8d::Zero();              ///< [rotation (rad), bias, offset (s), drift].
  Matrix3d gyro_scale_matrix = Matrix3d::Identity();   ///< K (identity unless estimated).
  bool gyro_scale_estimated = false;
  double residual_rms_rad_s = 0.0;
  std::size_t samples_used = 0;                        ///< Rate samples (windows) in the fit.
  Method method = Method::standard;
  bool usable = false;
  Status status = Status::not_run;
  std::string message;
  std::vector<std::string> warnings;
  CalibrationDiagnostics diagnostics;

  /// Rotation of q_marker_imu as intrinsic z-y-x (yaw, pitch, roll) angles in degrees.
  Vector3d euler_zyx_deg() const;
  /// A few lines for people: estimate, uncertainty, residual, status, warnings.
  std::string brief_report() const;
};

/// Calibrates from an orientation series q_world_marker and a gyro series.
/// See docs/math.md for each stage.
CalibrationResult calibrate(const ImuSeries& imu, const OrientationSeries& optical,
                            const CalibrationOptions& options = {});

/// The same from marker trajectories: the cluster orientation first (least squares with the
/// rigid-geometry check; the paper's triad for Method::paper), its counts in the result.
CalibrationResult calibrate_markers(const ImuSeries& imu, const MarkerSeries& markers,
                                    const CalibrationOptions& options = {}, ClusterOptions cluster = {});

}  // namespace imualign
