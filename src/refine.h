// Step 5 of the paper: Gauss-Newton on SO(3) x R^3 for q_marker_imu and the gyro bias, with the
// clock offset and drift as optional further parameters (default method only).
//
// The rotation is updated on the left, in the marker frame: R <- Exp(d_theta) R with
// R = R(q_marker_imu), the others additively; the increments are reset to zero after each
// iteration. Parameter order everywhere: [d_theta (3, marker axes), d_bias (3), d_offset, d_drift].
// See docs/math.md Eqs. (20)-(31) and (37)-(39).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "covariance.h"
#include "gyro_integration.h"
#include "imualign/series.h"

namespace imualign {

/// The clocks: t_imu = t_optical - offset_s - drift * (t_optical - reference_time_s), i.e.
/// t_optical = t_imu + offset_s at t_optical = reference_time_s; with drift > 0 the IMU clock
/// runs slow: it *loses* drift seconds per optical second (clock_drift_ppm = 1e6 drift).
struct ClockModel {
  double offset_s = 0.0;
  double drift = 0.0;
  double reference_time_s = 0.0;  ///< (in s, optical clock)
  double imu_time(double t_optical) const { return t_optical - offset_s - drift * (t_optical - reference_time_s); }
};

/// The noise of windows between successive optical samples k, k+1 (docs/math.md Eq. 45). With
/// the orientation noise u_k of each optical sample (body axes, covariance `orientation`), a
/// window's residual holds (B_k u_k - A_k u_{k+1}) / T_k + v_k, A_k = J_r^-1(phi_k),
/// B_k = J_r^-1(phi_k)^T, phi_k = Log(q_k* q_{k+1}), plus the gyro noise v_k of the window's mean
/// rate (covariance `gyro`). Neighbouring windows share a sample, so that their residuals are
/// correlated; the whitened fit models exactly that.
struct IncrementNoise {
  Matrix3d orientation = Matrix3d::Zero();  ///< (rad^2) Per optical sample, marker axes.
  Matrix3d gyro = Matrix3d::Zero();         ///< ((rad/s)^2) Of one window's mean gyro rate, marker axes.
  std::size_t windows = 0;  ///< Residuals it was measured from (0 = no model: ordinary least squares).
  bool valid() const { return windows > 0 && (orientation + gyro).trace() > 0.0; }
  /// The windows beyond 5.5 sigmas of their own noise model (Eq. 45) at the parameters the model
  /// was measured at (`measured_at`), which a whitened fit leaves out. A fit that starts there,
  /// on the same gyro samples and windows, takes them from here instead of another pass over the
  /// data; any other judges its own.
  std::vector<std::size_t> outliers;
  struct {
    bool known = false;
    const Vector3d* gyro = nullptr;  // the gyro samples measured (their storage)
    std::size_t windows = 0;         // the size of the window series
    Quaterniond q_marker_imu = Quaterniond::Identity();
    Vector3d gyro_bias_rad_s = Vector3d::Zero();
    double offset_s = 0.0, drift = 0.0;
  } measured_at;
};

/// The fit as calibrate sets it up: the user's options and what the stage derives from the data.
struct RefineSettings : RefineOptions {
  RefineSettings() = default;
  explicit RefineSettings(const RefineOptions& user) : RefineOptions(user) {}
  bool estimate_offset = false;  ///< Refine the clock offset (increment model only). Default: false.
  bool estimate_drift = false;   ///< Refine the clock drift (increment model only). Default: false.
  /// The gyro scale S is a parameter of the fit (its Gauss-Newton step is the caller's): the
  /// covariance is then joint, over all 14 parameters. Default: false.
  bool scale_in_covariance = false;
  /// With a valid model, generalised least squares: each residual is whitened against the ones
  /// before it in its run of windows that share end samples (Eq. 45); the residuals, Huber
  /// weights and covariance are then those of the whitened series. Default: none (ordinary).
  IncrementNoise whitening;
  /// false: the last pass gives the information (H, g) and the residuals' robust sigma only; the
  /// covariance (the kernel sandwich and the segments' dispersion, most of that pass's cost) is
  /// not estimated and stays NaN. For fits whose covariance a later fit replaces. Default: true.
  bool with_covariance = true;
  /// true: no step; one pass at the start gives the residuals' figures, the information and the
  /// robust sigma there (converged is then false unless the caller says otherwise). For the
  /// ordinary fit's diagnostics where a fit on every k-th window has settled and the whitened
  /// fit supersedes the estimate. Needs residual_sigma_rad_s where Huber weights apply.
  /// Default: false.
  bool evaluate_only = false;
  /// Threads for the passes over the windows (1: this one alone; a second computes each
  /// window's residual while this one sums, src/pipeline.h). The result is the same to the last
  /// bit for any number. Default: 1.
  unsigned threads = 1;
  /// See CovarianceSettings; set by calibrate from the windows and the gyro noise.
  std::size_t min_lag_windows = 1;
  double white_noise_floor = 0.0;
  /// The covariance stage's settings: the user's options with the two above.
  CovarianceSettings covariance_settings() const {
    CovarianceSettings c;
    static_cast<CovarianceOptions&>(c) = covariance;
    c.min_lag_windows = min_lag_windows;
    c.white_noise_floor = white_noise_floor;
    return c;
  }
};

struct RefineResult {
  Quaterniond q_marker_imu = Quaterniond::Identity();
  Vector3d gyro_bias_rad_s = Vector3d::Zero();
  ClockModel clock;
  /// The Hessian of the robust cost at the solution, sum J^T W J with W the Huber weight's
  /// Hessian (fixed parameters: 0).
  Matrix8d information = Matrix8d::Zero();
  Matrix8d covariance = Matrix8d::Zero();   ///< Kernel sandwich (Eq. 26); inf where unobservable.
  CovarianceEstimate covariance_estimate;   ///< Its bandwidth, degrees of freedom, floor.
  /// sum J^T W J_S: how a gyro scale error S (K = I + S; S11 S22 S33 S12 S13 S23) would pull
  /// the parameters (Eq. 41b). Increment model only.
  Matrix86d scale_cross_information = Matrix86d::Zero();
  Eigen::Matrix<double, 6, 6> scale_information = Eigen::Matrix<double, 6, 6>::Zero();  ///< sum J_S^T W J_S.
  Eigen::Matrix<double, 6, 1> scale_score = Eigen::Matrix<double, 6, 1>::Zero();        ///< sum J_S^T psi.
  /// With scale_in_covariance: the joint covariance of all 14 (the scale last, Eq. 41c).
  Matrix14d covariance_full = Matrix14d::Zero();
  double residual_rms_rad_s = 0.0;          ///< sqrt(sum |r|^2 / (3 n)).
  std::size_t residuals = 0;                ///< n, the number of 3-vector residuals.
  std::size_t downweighted = 0;             ///< Residuals beyond the Huber threshold at the end.
  std::size_t excluded = 0;                 ///< Whitened fit: windows left out as outliers at the start.
  double inlier_rms_rad_s = 0.0;            ///< RMS over the residuals within the Huber threshold.
  double robust_cost = 0.0;                 ///< Mean Huber cost 2 rho(|r|) per residual at the end.
  double residual_sigma_rad_s = 0.0;        ///< The robust sigma used (0 = plain least squares).
  double final_sigma_rad_s = 0.0;           ///< median(|r|) / 1.538 at the solution.
  int iterations = 0;
  bool converged = false;
  std::string message;
};

/// The paper's model (Eqs. 28-31): r = omega_imu - R^T omega_marker - b, in the IMU frame,
/// over pairs of rates, in time order (the covariance uses their order). Clock parameters are
/// not estimated.
RefineResult refine_rates(const std::vector<Vector3d>& omega_marker_rad_s,
                          const std::vector<Vector3d>& omega_imu_rad_s, const std::vector<double>& time_s,
                          const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                          const RefineSettings& options = {});

/// Our model (Eqs. 20-25, 37-39): over each window [t_a, t_b] of `windows`,
/// r = (R Log(gyro increment) - Log(q_a* q_b)) / (t_b - t_a), in the marker frame, with the
/// gyro integrated over exactly the window, mapped to the IMU clock by `clock`.
/// `prefix` is the gyro integrated at clock.imu_time(orientation.time_s) with some bias, or one
/// that an earlier fit handed on (its `source` says where it was integrated; a prefix of other
/// gyro samples is integrated afresh); it is integrated again when bias or clock move far enough
/// from those to matter.
RefineResult refine_increments(const ImuSeries& imu, const OrientationSeries& orientation,
                               const RateSeries& windows, const ClockModel& clock, GyroPrefix prefix,
                               const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                               const RefineSettings& options = {},
                               const GyroIntegrationOptions& gyro_options = {});
/// The same with the integration lent: *prefix holds the fit's last integration afterwards (at
/// the bias and clock of some iterate, not necessarily the solution's), so that another fit can
/// take its memory and its stretches without a copy, or take it over (GyroPrefix::source).
RefineResult refine_increments(const ImuSeries& imu, const OrientationSeries& orientation,
                               const RateSeries& windows, const ClockModel& clock, GyroPrefix* prefix,
                               const Quaterniond& q_marker_imu_initial, const Vector3d& gyro_bias_initial,
                               const RefineSettings& options = {}, const GyroIntegrationOptions& gyro_options = {});

/// The noise model of the windows `increments` (successive samples, see successive_increments)
/// from their own residuals at (q, b, clock), over runs of windows that share end samples, with
/// residuals beyond 5 robust sigmas left out: orientation from the lag-1 autocovariance; the gyro
/// share from how the variance of sums of L consecutive residuals grows with L, beyond what the
/// orientation noise explains (L twice the whitening's memory), never below gyro_floor (rad/s)^2
/// per axis (the white noise measured from the gyro itself). *prefix: the gyro integrated at
/// clock and gyro_bias; it is lent to the measurement and given back (integrated at those, should
/// it not have been), so that the fit that follows uses it without a copy (160 bytes per sample).
IncrementNoise measure_increment_noise(const ImuSeries& imu, const OrientationSeries& orientation,
                                       const RateSeries& increments, const ClockModel& clock, GyroPrefix* prefix,
                                       const Quaterniond& q_marker_imu, const Vector3d& gyro_bias, double gyro_floor,
                                       const GyroIntegrationOptions& gyro_options = {});

/// Whitens a run of residuals with the noise model (Eq. 45) by the innovations algorithm, for
/// the block-tridiagonal covariance D_k = Cov(r_k), C_k = Cov(r_k, r_{k-1}):
/// i_k = r_k - Theta_k i_{k-1}, Theta_k = C_k V_{k-1}^-1, V_k = D_k - Theta_k C_k^T = L_k L_k^T,
/// whitened r~_k = s L_k^-1 i_k with s = sqrt(tr Gamma / 3), Gamma = 2 orientation / T^2 + gyro of the
/// first window, which keeps the whitened residual in rad/s. Jacobian columns are whitened alike.
class Whitener {
 public:
  explicit Whitener(const IncrementNoise& noise) : noise_(noise) {}
  /// continues: the window starts at the sample where the previous one ended. phi_marker:
  /// Log(q_a* q_b) of the window; duration_s: t_b - t_a.
  void apply(bool continues, const Vector3d& phi_marker, double duration_s, Vector3d* residual, Matrix314d* jacobian);
  /// apply() in two steps: the window's coefficients Theta_k and s L_k^-1 (which advance the
  /// recursion), then the transform of a residual and Jacobian with them.
  void coefficients(bool continues, const Vector3d& phi_marker, double duration_s, Matrix3d* theta, Matrix3d* l_inv);
  void transform(bool continues, const Matrix3d& theta, const Matrix3d& l_inv, Vector3d* residual,
                 Matrix314d* jacobian);
  /// transform() of a residual alone (the same numbers), for a pass that needs no Jacobian.
  void transform_residual(bool continues, const Matrix3d& theta, const Matrix3d& l_inv, Vector3d* residual);

 private:
  IncrementNoise noise_;
  double scale_ = 0.0;
  bool started_ = false;
  Matrix3d v_ = Matrix3d::Zero();  // V_{k-1}
  Matrix3d a_previous_ = Matrix3d::Zero();  // A_{k-1} / T_{k-1}
  Vector3d previous_r_ = Vector3d::Zero();
  Matrix314d previous_j_ = Matrix314d::Zero();
};

/// Residual and Jacobian of one window of the increment model, exposed for tests. Inputs: the
/// gyro increment over the window (integrated with bias b_lin, already moved to the current
/// clock), its bias Jacobian, the bias-free gyro rates at the window's ends, and the levers
/// d(shift)/d(drift) = t - reference_time of the ends; parameters (R, b). jacobian may be null
/// (the residual alone).
void increment_residual(const Quaterniond& q_gyro_increment_lin, const Matrix3d& J_increment_bias,
                        const Vector3d& bias_lin, const Vector3d& rate_start, const Vector3d& rate_end,
                        double lever_start_s, double lever_end_s, const Vector3d& phi_marker, double duration_s,
                        const Matrix3d& r_marker_imu, const Vector3d& bias, Vector3d* residual,
                        Matrix38d* jacobian);

/// Residual and Jacobian of one pair of the paper's rate model, exposed for tests.
void rate_residual(const Vector3d& omega_marker, const Vector3d& omega_imu, const Matrix3d& r_marker_imu,
                   const Vector3d& bias, Vector3d* residual, Matrix38d* jacobian);

/// The rotation the gyro sees between two breakpoints whose times moved by shift_s since
/// integration: Exp(c) with c = (rate - db) shift - rate_dot shift^2 / 2 (Eq. 38).
Vector3d shift_rotation(const Vector3d& rate, const Vector3d& rate_dot, const Vector3d& bias_change,
                        double shift_s);

}  // namespace imualign
