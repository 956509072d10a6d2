// The whole calibration: composes the stages. Options in, result out; numerical outcomes are
// reported in the result (status, usable, warnings), bad options throw OptionsError.
#pragma once

#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include "imualign/series.h"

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

/// The parameter vector's covariance: [rotation 3 (rad, marker axes), bias 3, offset, drift].
using Matrix8d = Eigen::Matrix<double, 8, 8>;

// ---- The stages' options and the measurements the result reports (docs/math.md per stage) ----

enum class RateMethod {
  /// The paper's Eq. (10): omega_k = 2 vec(q_k* ⊗ q_{k+1}) / (t_{k+1} - t_k), assigned to t_k.
  /// First order, and lags by half a sample.
  forward_difference,
  /// Our default: omega = Log(q_a* ⊗ q_b) / (t_b - t_a) over a window [t_a, t_b] of samples
  /// a = k - h, b = k + h, assigned to the window's midpoint (t_a + t_b) / 2. Centred, second
  /// order, exact for rotation at constant rate about a fixed axis at any angle.
  central_log,
};

struct RateOptions {
  RateMethod method = RateMethod::central_log;  ///< Default value: central_log.
  /// (in s) central_log: target window length t_b - t_a; h = max(1, round(window / 2 / dt)) with
  /// dt the median sample interval. Longer windows average optical noise; shorter ones keep fast
  /// motion. Default value: 0.1 s.
  double window_s = 0.1;
  /// (in s) central_log: windows start every max(1, round(this / dt)) samples. Keep every window:
  /// although neighbours overlap, their optical noise largely cancels in the fit, and a step of
  /// two samples at 200 Hz made the rotation error 3x larger (Monte-Carlo, docs/math.md).
  /// Default value: 0 (every sample).
  double window_step_s = 0.0;
  /// An interval longer than this factor times the median interval is a gap, never bridged.
  /// Default value: 3.0.
  double max_gap_factor = 3.0;
};

struct GyroIntegrationOptions {
  /// A gyro interval longer than this factor times the median interval, or a NaN sample, ends a
  /// valid stretch; windows never span one. Default value: 3.0.
  double max_gap_factor = 3.0;
};

struct TimeOffsetSearchOptions {
  /// (in s) Offsets searched: [-max_offset_s, +max_offset_s]. Default value: 5 s.
  double max_offset_s = 5.0;
  /// (in s) Grid of the correlation: max(this, the optical sample interval); the parabola and
  /// the joint fit make up for a coarse grid. Default value: 0.01 s.
  double grid_s = 0.01;
  /// Overlap needed at a lag, as a fraction of the shorter stream. Default value: 0.5.
  double min_overlap_fraction = 0.5;
  /// Below this normalised correlation at the peak, the peak is weak (a warning; real recordings
  /// give 0.9-0.995, spurious peaks of rich motion up to ~0.8). Default value: 0.85.
  double weak_correlation = 0.85;
  /// A second peak (outside the main one) above this fraction of it is ambiguous. Default: 0.9.
  double ambiguous_ratio = 0.9;
  /// (in s) On optical recordings shorter than this, |omega| rests on a few independent samples
  /// and a lag that overlaps part of the recording can correlate spuriously well: the best few
  /// peaks are then all fitted, and the fit decides (docs/math.md Eq. 36). Default value: 10 s.
  double fit_all_peaks_below_s = 10.0;
};

struct TimeOffsetSearch {
  bool found = false;
  double offset_s = 0.0;          ///< t_optical = t_imu + offset_s.
  double correlation = 0.0;       ///< Normalised correlation at the peak (-1..1).
  double second_peak = 0.0;       ///< Highest correlation outside the main peak.
  double second_offset_s = 0.0;   ///< Where it is.
  bool weak = false;
  bool ambiguous = false;
  bool at_edge = false;           ///< The peak lies at the end of the searched range.
  /// The best local maxima (up to 4, best first, the first = offset_s), for a weak or ambiguous
  /// peak: the joint fit decides among them.
  std::vector<double> candidates_s;
  std::vector<std::string> warnings;
};

struct Excitation {
  /// sqrt(eigenvalue / n) of S, ascending (rad/s): the RMS rate that rotates the body away from
  /// each principal axis. Excitation of 0 about an axis = rotation about it undetermined.
  Vector3d rms_rad_s = Vector3d::Zero();
  Matrix3d axes_marker = Matrix3d::Identity();  ///< Columns: the principal axes, marker frame.
  double ratio = 0.0;                           ///< rms_rad_s[0] / rms_rad_s[2] (0..1).
  std::size_t samples = 0;
};

enum class ClusterFit {
  /// Least squares (Horn 1987) of the cluster's mean geometry to every frame, with every marker
  /// that is present (at least 3, not collinear). Our default: uses all markers, averages noise.
  least_squares,
  /// The paper: the frame built directly from markers A, B, C in each frame; the frame is missing
  /// when any of the three is.
  triad,
};

/// What a result's rotation rests on, every source counted (the gyro, and the accelerometer where
/// it took part): the principal 1-sigmas of the final rotation covariance.
struct Observability {
  bool accelerometer = false;                   ///< The accelerometer took part ("gyro+accelerometer").
  Vector3d std_deg = Vector3d::Zero();          ///< Principal 1-sigmas, largest first (deg).
  Matrix3d axes_marker = Matrix3d::Identity();  ///< Columns: their axes, marker frame; col(0) the weakest.
  /// The gyro alone's largest 1-sigma, about its own weakest axis (deg; std_deg[0] without the
  /// accelerometer): what the accelerometer added is std_deg[0] against it.
  double weakest_std_deg_gyro_only = 0.0;
};

struct ClusterOptions {
  ClusterFit fit = ClusterFit::least_squares;  ///< Default value: least_squares.
  /// Markers of the cluster, by index into MarkerSeries::labels; the first three define the axes.
  /// Empty = all markers in file order. Default value: empty.
  std::vector<std::size_t> marker_indices;
  /// Markers closer than this to a line through the others are treated as collinear (m).
  /// Default value: 0.005 m.
  double min_spread_m = 0.005;
  /// least_squares: check every frame against the rigid geometry and drop markers (spikes,
  /// swaps) that lie farther from the fitted cluster than the threshold. Default value: true.
  bool reject_outliers = true;
  /// Threshold = max(outlier_factor x the median marker residual of the recording,
  /// min_outlier_m). Default values: 8 and 0.001 m.
  double outlier_factor = 8.0;
  double min_outlier_m = 0.001;
  /// Threads for the geometry and the frames (0 = all cores); the result is the same for any
  /// number. calibrate_markers sets it from CalibrationOptions::threads. Default value: 0.
  unsigned threads = 0;
};

/// The covariance from the fit's residuals (kernel sandwich, docs/math.md Eq. 26).
struct CovarianceOptions {
  /// The empirical estimate is floored by the model-based one while it has fewer than this many
  /// effective degrees of freedom (and the recording has at most max_model_windows windows).
  /// Default value: 60.
  double model_floor_max_dof = 60.0;
  /// Below this many effective degrees of freedom per parameter the model-based covariance is
  /// used alone. Default value: 3.
  double model_only_dof_per_parameter = 3.0;
  /// Largest recording (in windows) for the model-based floor, whose cost grows with the
  /// bandwidth. Default value: 40000.
  std::size_t max_model_windows = 40000;
  /// Equal stretches whose own solutions test the covariance for what the residuals' correlation
  /// cannot show (a result that changes along the recording; Eq. 26d); 0 = no test.
  /// Default value: 8.
  std::size_t segments = 8;
  /// On recordings of over max_model_windows windows the kernel's bandwidth is capped so that its
  /// middle keeps at least this many effective degrees of freedom (Eq. 26b): a correlation too
  /// weak and slow for the residuals to resolve is left to the segments' test, not to a kernel
  /// that would measure the noise from a handful of terms. Default value: 64 (8 per parameter).
  double min_kernel_dof = 64.0;
};

struct RefineOptions {
  int max_iterations = 50;            ///< Iteration cap. Default value: 50.
  /// Converged when every step is below relative_step_tolerance times its parameter's 1-sigma
  /// (sigma^2 (J^T J)^-1, sigma^2 from the current residuals): iterating further changes nothing a
  /// user could measure (1 % of a sigma moves a variance by 0.01 %). Default value: 0.01.
  double relative_step_tolerance = 0.01;
  /// ... or below this absolute floor (rad, rad/s, s, and 1 for the drift). Default value: 1e-12.
  double step_tolerance = 1e-12;
  CovarianceOptions covariance;
  /// Huber loss on |r| beyond this many robust sigmas (IRLS); 0 = plain least squares. The
  /// sigma is median(|r|) / 1.538 at the start (the median of |r| for a 3-D Gaussian).
  /// Default value: 3.
  double huber_threshold = 3.0;
  /// (in rad/s) The residual sigma for the Huber loss; 0 = from the data as above. Default: 0.
  double residual_sigma_rad_s = 0.0;
};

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

/// Whether a gyro scale/misalignment matrix K is fitted with the rotation (docs/math.md Eq. 41d).
enum class GyroScaleMode {
  /// K = I where the window pairs can check it (rich motion: the check, and its budget, Eq.
  /// 41-41b); estimated jointly where the motion is too nearly planar for that check (gait),
  /// since there an uncalibrated gyro's scale error moves the rotation far beyond K = I's
  /// 1-sigma unseen.
  automatic,
  on,   ///< Always estimated jointly (Eq. 41c).
  off,  ///< K = I: for a calibrated gyro. On motion the check cannot judge, a warning says so.
};

enum class ConventionMode {
  check,  ///< A detected mistake throws ConventionError naming the fix (exit 2 on the command line).
  fix,    ///< A detected mistake is corrected, with a warning (--auto-conventions).
  off,
};

// ---- The accelerometer's information on the rotation (docs/math.md Eqs. 63-65) ----------------

enum class AccelerometerMode {
  off,        ///< The gyro alone.
  automatic,  ///< Used where the IMU holds an accelerometer, the optical data give positions (markers or a rigid
              ///< body's origin), the two agree, and it narrows the gyro's weakest axis by 10 % or more. The default.
  on,         ///< Used wherever the IMU holds an accelerometer and the optical data give positions.
};

struct AccelerometerOptions {
  AccelerometerMode mode = AccelerometerMode::automatic;  ///< --accelerometer. Default value: automatic (auto).
  /// (s) Half-span H of the second difference that both streams are seen through (Eq. 63):
  /// longer spans average the markers' noise (which grows as 1/H²), shorter ones keep fast
  /// motion. Default value: 0.1 s.
  double span_s = 0.1;
  /// 1-sigma priors per axis: the accelerometer bias as a share of gravity, and the lever arm (m).
  /// Default values: 0.01 (10 mg) and 0.5 m.
  double bias_prior = 0.01;
  double lever_arm_prior_m = 0.5;
  /// (deg) 1-sigma per axis of the accelerometer's misalignment against the gyro's axes, which
  /// define the IMU frame: the accelerometer sees the rotation of its own axes, so that its
  /// information on q_marker_imu can never be finer than this. Default value: 0.2 deg (MEMS
  /// IMUs calibrated in the factory: 0.05-0.2 deg; at 0.1 deg, simulated 0.2 % scale errors put
  /// some errors beyond 3 sigma).
  double misalignment_prior_deg = 0.2;
};

/// What the accelerometer added.
struct AccelerometerFit {
  /// "used", "off", "no_accelerometer", "orientation_only" (no markers: no accelerations),
  /// "insufficient_data", "not_run".
  std::string status = "not_run";
  std::string message;
  Vector3d lever_arm_marker_m = Vector3d::Zero();  ///< The IMU's position in the marker frame, from the origin.
  Vector3d lever_arm_std_m = Vector3d::Zero();
  Vector3d acc_bias = Vector3d::Zero();  ///< IMU axes, accelerometer unit.
  Vector3d acc_bias_std = Vector3d::Zero();
  Vector3d rotation_std_deg_gyro = Vector3d::Zero();  ///< The gyro's 1-sigma before the update.
  Matrix3d rotation_covariance_gyro = Matrix3d::Zero();  ///< The gyro's rotation covariance before it (rad²).
  Vector3d rotation_change_deg = Vector3d::Zero();    ///< The update applied (marker axes).
  std::size_t windows = 0;
  double noise_m_s2 = 0.0;  ///< Residual sigma per axis and window, after the correlation widening.
  /// The gyro's rotation against the accelerometer's own, misalignment prior included: χ² on
  /// consistency_dof degrees of freedom (the axes the accelerometer sees). Beyond p = 0.001 the two
  /// disagree (a warning; auto leaves the accelerometer out).
  double consistency_chi2 = 0.0;
  int consistency_dof = 0;
};

// ---- The world frame: the IMU's earth frame against the optical lab frame (docs/math.md Eq. 56) --

enum class WorldFrameMode {
  automatic,  ///< Estimated when the IMU series holds an accelerometer (and the calibration is usable).
  off,
};
/// The optical world's declared vertical (Vicon: z up; many OptiTrack set-ups: y up).
enum class WorldUp { z, y };
/// The IMU fusion's earth frame, z up: ENU (x east, y north) or NWU (x north, y west).
enum class EarthFrame { enu, nwu };

struct WorldFrameOptions {
  WorldFrameMode mode = WorldFrameMode::automatic;  ///< --world-frame. Default value: automatic.
  WorldUp world_up = WorldUp::z;                     ///< --world-up. Default value: z.
  EarthFrame earth_frame = EarthFrame::enu;          ///< --earth-frame. Default value: enu.
  /// (s) Windows in which the IMU is judged quasi-static (gravity alone). Default value: 0.25.
  double static_window_s = 0.25;
  /// (rad/s) A quasi-static window's mean |gyro - bias|. Default value: 0.05.
  double static_max_gyro_rad_s = 0.05;
  /// A quasi-static window's accelerometer spread (RMS about its mean), as a share of gravity.
  /// Default value: 0.01.
  double static_max_acc_spread = 0.01;
  /// 1-sigma prior of the accelerometer bias per axis, as a share of gravity (0.01 = 10 mg,
  /// --acc-bias-prior-mg): with fewer than three poses the bias and the tilt cannot be told
  /// apart, and the prior is what bounds the tilt (10 mg: 0.57°). Default value: 0.01.
  double acc_bias_prior = 0.01;
  /// (s) Magnetometer blocks: the field is fitted on block means. Default value: 1.
  double mag_block_s = 1.0;
  /// A block whose field magnitude differs from the recording's median by more than this share,
  /// or whose dip differs by more than mag_max_dip_deviation_deg, is disturbed and left out.
  /// Default values: 0.05 and 3 deg.
  double mag_max_field_deviation = 0.05;
  double mag_max_dip_deviation_deg = 3.0;
  /// (deg) Heading is reported as free (not determined) when its 1-sigma exceeds this, or when
  /// more than half the blocks are disturbed. Default value: 3.
  double max_heading_std_deg = 3.0;
};

/// q_earth_world and how it was found.
struct WorldAlignment {
  /// "estimated", "off", "no_accelerometer", "no_quasi_static_samples", "vertical_mismatch"
  /// (gravity is far from the declared world vertical), "not_run" (the calibration is not usable).
  std::string status = "not_run";
  std::string message;
  Quaterniond q_earth_world = Quaterniond::Identity();  ///< v_earth = q ⊗ v_world ⊗ q*.
  /// (deg) 1-sigma about the earth axes x, y (inclination) and z (heading); z infinite when free.
  Vector3d std_deg = Vector3d::Constant(std::numeric_limits<double>::infinity());
  /// (rad²) Covariance of the left increment Exp(δ) ⊗ q_earth_world, earth axes; the heading's
  /// row and column are zero when it is free. Includes the calibration's rotation uncertainty.
  Matrix3d covariance = Matrix3d::Zero();
  /// (rad²) Cross-covariance with q_marker_imu's rotation (rows earth axes, columns marker axes):
  /// q_earth_world is found through q_marker_imu, so their errors are correlated.
  Matrix3d cross_covariance_marker_imu = Matrix3d::Zero();
  /// (rad·s, rad) Cross-covariance with the clock offset and drift (columns), through q_marker_imu.
  Eigen::Matrix<double, 3, 2> cross_covariance_clock = Eigen::Matrix<double, 3, 2>::Zero();
  std::string heading_source = "free";  ///< "magnetometer" or "free"
  EarthFrame earth_frame = EarthFrame::enu;
  WorldUp world_up = WorldUp::z;
  /// (deg) Angle between the declared world vertical and gravity (a level lab: under 1°).
  double world_tilt_deg = std::numeric_limits<double>::quiet_NaN();
  std::size_t static_windows = 0;
  std::size_t static_poses = 0;  ///< Distinct poses among them (5 deg apart): the independent observations.
  double gravity = std::numeric_limits<double>::quiet_NaN();  ///< |g| in the accelerometer's unit.
  Vector3d acc_bias = Vector3d::Zero();                       ///< IMU axes, accelerometer unit.
  Vector3d acc_bias_std = Vector3d::Zero();
  /// (deg) RMS angle between each magnetometer block's field (in world axes) and the fitted
  /// field: how much the field wanders; NaN without a magnetometer.
  double magnetometer_disturbance_deg = std::numeric_limits<double>::quiet_NaN();
  double magnetometer_disturbed_fraction = std::numeric_limits<double>::quiet_NaN();  ///< Blocks left out.
  double magnetic_dip_deg = std::numeric_limits<double>::quiet_NaN();  ///< Below the horizon, positive.
  Vector3d magnetometer_offset = Vector3d::Zero();  ///< Hard-iron offset fitted (IMU axes, file unit).
  std::size_t magnetometer_blocks = 0;
  /// The heading's 1-sigma was multiplied by this where the recording's quarters disagreed
  /// beyond their own sigma (1 when they agree).
  double heading_dispersion = 1.0;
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
  /// (and moves the clock by at least a microsecond over the recording). Default value: sqrt(2),
  /// Akaike's criterion for one parameter (docs/math.md Eq. 39a): a drift left out costs the
  /// offset away from the reference time more than a drift kept costs in variance.
  double drift_min_significance = 1.4142135623730951;
  /// A gyro scale/misalignment matrix K (symmetric), omega_imu = K R^T omega_marker + b, fitted
  /// jointly with rotation, bias and clock, with one covariance (docs/math.md Eq. 41c), always
  /// (on), never (off), or where the motion cannot check K = I (automatic, Eq. 41d). Default
  /// value: automatic: on rich motion K is left at I, as an estimated K's uncertainty would widen
  /// the rotation's for nothing.
  GyroScaleMode gyro_scale = GyroScaleMode::automatic;
  /// Where K is not estimated: the gyro scale error that the check sees, and that the fit
  /// leaves in, joins the covariance through its pull on the result (Eq. 41b). Default: true.
  bool scale_error_budget = true;
  /// Leave out gyro samples at the sensor's range limit (plateaus of a constant maximum
  /// magnitude per axis) and the windows that contain them. Default value: true.
  bool detect_saturation = true;
  /// Default method: after the fit over rate windows, fit again by generalised least squares
  /// over windows between successive optical samples, whitened with the noise model that their
  /// own residuals show (docs/math.md Eq. 45): the optical noise of a sample telescopes between
  /// neighbouring windows, so that ordinary least squares over overlapping windows is not
  /// efficient. The estimate and its covariance are then the whitened fit's; the residual RMS,
  /// excitation and fit checks stay those of the rate windows. Recordings with fewer than 350
  /// successive-sample windows keep the ordinary fit. Default value: true.
  bool whiten = true;
  /// Threads the calibration may use; 0 = all cores. From 4096 windows a second thread computes
  /// the windows' residuals while the first sums them in order: the result is the same to the
  /// last bit for any number. Default value: 0.
  unsigned threads = 0;
  /// Rate estimation (window, gaps). Ignored by Method::paper except max_gap_factor.
  RateOptions rates;
  GyroIntegrationOptions gyro;
  RefineOptions refine;
  ObservabilityOptions observability;
  /// q_earth_world from the accelerometer and magnetometer, once q_marker_imu is known.
  WorldFrameOptions world;
  /// The accelerometer's information on the rotation (marker input only).
  AccelerometerOptions accelerometer;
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
  /// What the rotation rests on, every source counted.
  Observability observability;
  /// (s) The offset's ambiguity floor (Eq. 36a: candidate offsets that fit as well); 0 when none.
  double time_offset_ambiguity_s = 0.0;
  /// A degenerate_motion result whose only refusal is the gyro's excitation about one axis (the
  /// accelerometer may make it usable, Eq. 65).
  bool axis_degenerate_only = false;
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
  std::string gyro_scale_decision;          ///< Why the gyro scale was estimated or left at I.
  /// The drift the fit with it measured, and its 1-sigma (ppm), whether auto kept it or not (the
  /// reported clock_drift_ppm is 0 when left out); NaN when the drift was not fitted at all.
  double clock_drift_measured_ppm = std::numeric_limits<double>::quiet_NaN();
  double clock_drift_measured_std_ppm = std::numeric_limits<double>::quiet_NaN();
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
  /// With the gyro scale estimated: the 1-sigma of each element of gyro_scale_matrix (joint fit).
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
  /// 0 when not estimated (--clock-drift off, or the offset fixed). When auto left it out, the
  /// 1-sigma the data allow about 0: the covariance then carries it (Eq. 39b), so that the offset
  /// away from clock_reference_time_s is as uncertain as the clock's unknown drift makes it.
  double clock_drift_std_ppm = 0.0;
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
  /// q_earth_world (docs/math.md Eq. 56): status "estimated" where the IMU holds an accelerometer.
  WorldAlignment world;
  /// The accelerometer's part in the rotation (Eqs. 63-65); status "used" where it took part.
  AccelerometerFit accelerometer;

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
/// The same, giving the markers' memory back as soon as the cluster's orientation is known (the
/// positions are most of a long recording's optical memory, 69 MB an hour at 200 Hz with four
/// markers): `markers` is left empty.
CalibrationResult calibrate_markers(const ImuSeries& imu, MarkerSeries&& markers, const CalibrationOptions& options = {},
                                    ClusterOptions cluster = {});

}  // namespace imualign
