// Composes the stages into one calibration. docs/math.md, "Pipelines".
#include "imualign/calibrate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "imualign/conventions.h"
#include "imualign/errors.h"
#include "imualign/linear_fit.h"
#include "imualign/nearest_rotation.h"

#include <Eigen/Eigenvalues>

namespace imualign {

const char* method_name(Method method) { return method == Method::paper ? "paper" : "default"; }

void CalibrationOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw OptionsError(what);
  };
  need(std::isfinite(time_offset_s), "time offset must be a finite number of seconds");
  need(rates.window_s > 0.0 && std::isfinite(rates.window_s), "rate window must be > 0 s");
  need(rates.max_gap_factor > 1.0, "gap factor must be > 1");
  need(gyro.max_gap_factor > 1.0, "gyro gap factor must be > 1");
  need(refine.max_iterations > 0, "iteration cap must be > 0");
  need(refine.step_tolerance > 0.0, "step tolerance must be > 0");
  need(refine.relative_step_tolerance >= 0.0 && refine.relative_step_tolerance < 1.0,
       "relative step tolerance must be in [0, 1)");
  need(refine.covariance_block_s > 0.0, "covariance block must be > 0 s");
  need(observability.min_excitation_ratio >= 0.0 && observability.min_excitation_ratio < 1.0,
       "minimum excitation ratio must be in [0, 1)");
  need(observability.max_rotation_std_deg > 0.0, "maximum rotation 1-sigma must be > 0 deg");
  need(time_offset_search.max_offset_s > 0.0, "time offset search range must be > 0 s");
  need(drift_min_duration_s >= 0.0, "drift minimum duration must be >= 0 s");
}

Vector3d CalibrationResult::euler_zyx_deg() const {
  const Matrix3d r = q_marker_imu.toRotationMatrix();
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  return Vector3d(yaw, pitch, roll) * 180.0 / M_PI;
}

std::string CalibrationResult::brief_report() const {
  char buf[512];
  std::ostringstream s;
  const Quaterniond q = canonical(q_marker_imu);
  std::snprintf(buf, sizeof buf, "q_marker_imu [w x y z]  %.6f %.6f %.6f %.6f\n", q.w(), q.x(), q.y(), q.z());
  s << buf;
  const Vector3d e = euler_zyx_deg();
  std::snprintf(buf, sizeof buf, "  as z-y-x angles (deg)  yaw %.3f  pitch %.3f  roll %.3f\n", e[0], e[1], e[2]);
  s << buf;
  std::snprintf(buf, sizeof buf, "  1-sigma (deg) about marker x y z  %.4f %.4f %.4f\n", rotation_std_deg[0],
                rotation_std_deg[1], rotation_std_deg[2]);
  s << buf;
  const Vector3d b = gyro_bias_rad_s * 180.0 / M_PI;
  const Vector3d bs = gyro_bias_std_rad_s * 180.0 / M_PI;
  std::snprintf(buf, sizeof buf, "gyro bias (deg/s)  %.4f %.4f %.4f   1-sigma %.4f %.4f %.4f\n", b[0], b[1], b[2],
                bs[0], bs[1], bs[2]);
  s << buf;
  if (time_offset_std_s > 0.0 || clock_drift_fitted) {
    std::snprintf(buf, sizeof buf, "time offset (ms)   %.3f   1-sigma %.3f (estimated; t_optical = t_imu + offset)\n",
                  time_offset_s * 1e3, time_offset_std_s * 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "time offset (ms)   %.3f (fixed)\n", time_offset_s * 1e3);
  }
  s << buf;
  if (clock_drift_fitted) {
    std::snprintf(buf, sizeof buf, "clock drift (ppm)  %.2f   1-sigma %.2f (offset holds at optical t = %.3f s)\n",
                  clock_drift_ppm, clock_drift_std_ppm, clock_reference_time_s);
    s << buf;
  }
  std::snprintf(buf, sizeof buf, "residual RMS %.4f rad/s over %zu rate samples; excitation (deg/s) %.1f %.1f %.1f\n",
                residual_rms_rad_s, samples_used, excitation.rms_rad_s[0] * 180 / M_PI,
                excitation.rms_rad_s[1] * 180 / M_PI, excitation.rms_rad_s[2] * 180 / M_PI);
  s << buf;
  std::snprintf(buf, sizeof buf,
                "data: %zu of %zu rate samples used; optical %zu missing, %zu rejected as not rigid, %zu marker "
                "samples dropped; IMU %zu missing, %zu gaps; %zu residuals down-weighted\n",
                samples_used, rate_samples, optical_missing, optical_frames_rejected, marker_samples_dropped,
                imu_samples_missing, imu_gaps, residuals_downweighted);
  s << buf;
  s << "method " << method_name(method) << ", status " << status << (usable ? " (usable)" : " (NOT usable)");
  if (!message.empty()) s << ": " << message;
  s << "\n";
  if (gyro_scale_estimated) {
    const Matrix3d& k = gyro_scale_matrix;
    std::snprintf(buf, sizeof buf, "gyro scale matrix  [%.5f %.5f %.5f; %.5f %.5f %.5f; %.5f %.5f %.5f]\n", k(0, 0), k(0, 1),
                  k(0, 2), k(1, 0), k(1, 1), k(1, 2), k(2, 0), k(2, 1), k(2, 2));
    s << buf;
  }
  for (const auto& w : warnings) s << "warning: " << w << "\n";
  return s.str();
}

namespace {

struct Pairs {
  std::vector<Vector3d> omega_marker;
  std::vector<Vector3d> omega_imu;
  std::vector<double> time_s;
  void push(const Vector3d& m, const Vector3d& i, double t) {
    omega_marker.push_back(m);
    omega_imu.push_back(i);
    time_s.push_back(t);
  }
};

std::string deg(double rad_s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f deg/s", rad_s * 180.0 / M_PI);
  return buf;
}

void assess(const ObservabilityOptions& o, CalibrationResult* r) {
  char buf[400];
  // A fit where most residuals are outliers explains nothing either.
  const double inlier_fraction =
      r->samples_used > 0 ? 1.0 - static_cast<double>(r->residuals_downweighted) / static_cast<double>(r->samples_used) : 0.0;
  if (!(r->explained_variance >= o.min_explained_variance) || inlier_fraction < 0.5) {
    r->status = "poor_fit";
    r->usable = false;
    std::snprintf(buf, sizeof buf,
                  "the gyro and optical rates do not agree: the fit explains %.1f %% of the optical rates' variance "
                  "(residual %.3f rad/s); check that both files hold the same recording, the time offset (beyond the "
                  "searched range?), the units (--gyro-unit) and the quaternion conventions (--quat-order)",
                  100.0 * r->explained_variance, r->residual_rms_rad_s);
    r->message = buf;
    return;
  }
  const Excitation& e = r->excitation;
  const std::string weak_axis = describe_axis(e.axes_marker.col(0));
  if (e.ratio < o.min_excitation_ratio || e.rms_rad_s[0] < o.min_excitation_rad_s) {
    r->status = "degenerate_motion";
    r->usable = false;
    r->message = "the rotation about " + weak_axis + " cannot be determined: the body turned away from that axis at only " +
                 deg(e.rms_rad_s[0]) + " RMS (vs " + deg(e.rms_rad_s[2]) +
                 " about the best axis), so an IMU turned about it would record the same; record rotation about "
                 "two other axes (tilt the body forwards/backwards and sideways, not only about " + weak_axis + ")";
    return;
  }
  int worst = 0;
  r->rotation_std_deg.maxCoeff(&worst);
  const double worst_std = r->rotation_std_deg[worst];
  if (!(worst_std <= o.max_rotation_std_deg)) {
    r->status = "poorly_determined";
    r->usable = false;
    std::snprintf(buf, sizeof buf,
                  "the rotation is too uncertain: 1-sigma %.2f deg about marker %c (limit %.2f deg); a longer recording "
                  "with more rotation, or less noise, would determine it",
                  worst_std, "xyz"[worst], o.max_rotation_std_deg);
    r->message = buf;
    return;
  }
  if (e.ratio < o.warn_excitation_ratio || worst_std > o.warn_rotation_std_deg) {
    std::snprintf(buf, sizeof buf, " (1-sigma %.2f deg, excitation %.2f of the best axis)", worst_std, e.ratio);
    r->warnings.push_back("weak excitation about " + weak_axis + buf +
                          ": more rotation about the other axes would improve the result");
  }
}

}  // namespace

namespace {

// Intervals longer than gap_factor x the median: holes that are never bridged.
std::size_t count_gaps(const ImuSeries& imu, double gap_factor) {
  const double max_gap = gap_factor * median_interval_s(imu.time_s);
  std::size_t gaps = 0;
  for (std::size_t k = 1; k < imu.size(); ++k) gaps += imu.time_s[k] - imu.time_s[k - 1] > max_gap ? 1 : 0;
  return gaps;
}

// Gyro samples with NaN left out (the integration then bridges holes of up to 3x the median
// interval and never longer ones), and the number of holes that stay gaps.
ImuSeries without_missing(const ImuSeries& imu, std::size_t* missing, std::size_t* gaps, double gap_factor) {
  ImuSeries out;
  out.time_s.reserve(imu.size());
  out.gyro_imu_rad_s.reserve(imu.size());
  for (std::size_t k = 0; k < imu.size(); ++k) {
    if (!imu.gyro_imu_rad_s[k].allFinite()) {
      ++*missing;
      continue;
    }
    out.time_s.push_back(imu.time_s[k]);
    out.gyro_imu_rad_s.push_back(imu.gyro_imu_rad_s[k]);
  }
  *gaps = count_gaps(out, gap_factor);
  return out;
}

ImuSeries without_missing_copy(const ImuSeries& imu) {
  std::size_t missing = 0, gaps = 0;
  return without_missing(imu, &missing, &gaps, 3.0);
}

}  // namespace

namespace {

// The default method from a given starting clock: gyro integrated over the optical windows,
// Horn's closed form, then Gauss-Newton (with the clock when asked).
struct DefaultFit {
  Pairs pairs;
  RefineResult refined;
  Quaterniond q0;
  Vector3d b0;
};

DefaultFit fit_default(const ImuSeries& imu, const OrientationSeries& optical, const RateSeries& rates,
                       const ClockModel& clock, const RefineOptions& refine_options,
                       const GyroIntegrationOptions& gyro_options) {
  DefaultFit fit;
  std::vector<double> breakpoints(optical.size());
  for (std::size_t i = 0; i < optical.size(); ++i) breakpoints[i] = clock.imu_time(optical.time_s[i]);
  // Increments alone for the closed form; Gauss-Newton integrates again with its Jacobians.
  GyroPrefix prefix = integrate_gyro(imu, breakpoints, Vector3d::Zero(), gyro_options, false);
  Quaterniond dq;
  Matrix3d jb;
  for (std::size_t k = 0; k < rates.size(); ++k) {
    if (!gyro_increment(prefix, rates.index_start[k], rates.index_end[k], &dq, &jb)) continue;
    const double duration = rates.t_end_s[k] - rates.t_start_s[k];
    fit.pairs.push(rates.omega_marker_rad_s[k], so3_log(dq) / duration, rates.time_s[k]);
  }
  if (fit.pairs.time_s.size() < 7) return fit;
  // Horn's closed form for the centred pairs, maximising trace(R^T sum w (w_m - m)(w_i - i)^T)
  // (Eq. 19), by IRLS with Huber weights so that outliers cannot steer the start (Eq. 27).
  const std::size_t n = fit.pairs.time_s.size();
  std::vector<double> weight(n, 1.0), norms(n);
  double sigma = 0.0;
  const int irls_rounds = refine_options.huber_threshold > 0.0 ? 3 : 1;
  for (int round = 0; round < irls_rounds; ++round) {
    double sum_w = 0.0;
    Vector3d mean_m = Vector3d::Zero();
    Vector3d mean_i = Vector3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      sum_w += weight[k];
      mean_m += weight[k] * fit.pairs.omega_marker[k];
      mean_i += weight[k] * fit.pairs.omega_imu[k];
    }
    mean_m /= sum_w;
    mean_i /= sum_w;
    Matrix3d m = Matrix3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      m.noalias() += weight[k] * (fit.pairs.omega_marker[k] - mean_m) * (fit.pairs.omega_imu[k] - mean_i).transpose();
    }
    fit.q0 = nearest_rotation(m).q;
    const Matrix3d rt = fit.q0.toRotationMatrix().transpose();
    fit.b0 = mean_i - rt * mean_m;
    for (std::size_t k = 0; k < n; ++k) {
      norms[k] = (fit.pairs.omega_imu[k] - rt * fit.pairs.omega_marker[k] - fit.b0).norm();
    }
    // The median of |r| (from up to ~20000 spread samples); for a 3-D Gaussian it is 1.538 sigma.
    std::vector<double> sample;
    const std::size_t stride = std::max<std::size_t>(1, n / 20000);
    for (std::size_t k = 0; k < n; k += stride) sample.push_back(norms[k]);
    auto mid = sample.begin() + static_cast<std::ptrdiff_t>(sample.size() / 2);
    std::nth_element(sample.begin(), mid, sample.end());
    sigma = *mid / 1.538;
    const double c = refine_options.huber_threshold * sigma;
    for (std::size_t k = 0; k < n; ++k) weight[k] = c > 0.0 && norms[k] > c ? c / norms[k] : 1.0;
  }
  RefineOptions options = refine_options;
  if (!(options.residual_sigma_rad_s > 0.0)) options.residual_sigma_rad_s = sigma;
  fit.refined = refine_increments(imu, optical, rates, clock, std::move(prefix), fit.q0, fit.b0, options,
                                  gyro_options);
  return fit;
}

}  // namespace

namespace {
CalibrationResult calibrate_impl(const ImuSeries& imu_in, const OrientationSeries& optical_in,
                                 const CalibrationOptions& options, bool from_markers,
                                 std::vector<std::string> warnings);
}  // namespace

namespace {

// K from pairs of window rates (Eq. 41): the linear fit of omega_marker on the gyro (the
// low-noise side as regressor), A = R K^-1, split by the polar decomposition.
bool scale_from_pairs(const std::vector<Vector3d>& omega_marker, const std::vector<Vector3d>& omega_imu, Matrix3d* k,
                      std::string* why) {
  LinearFitAccumulator acc;
  for (std::size_t i = 0; i < omega_marker.size(); ++i) acc.add(omega_imu[i], omega_marker[i]);
  const LinearFitResult lin = solve_linear_fit(acc);
  if (!lin.ok || lin.condition_number > 1e8) {
    *why = "the gyro scale cannot be determined from this motion (linear fit condition number " +
           std::to_string(lin.condition_number) + ")";
    return false;
  }
  // A = R P with P = K^-1 symmetric positive definite: P = sqrt(A^T A).
  const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(lin.r_tilde.transpose() * lin.r_tilde);
  if (!(eig.eigenvalues().minCoeff() > 0.0)) {
    *why = "the gyro scale fit is singular";
    return false;
  }
  const Matrix3d p = eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().asDiagonal() * eig.eigenvectors().transpose();
  *k = p.inverse();
  return k->allFinite();
}

// K from the windows at the fitted clock (Eq. 41): the linear fit of omega_marker on the gyro
// (the low-noise side as regressor), A = R K^-1, split by the polar decomposition.
bool estimate_scale(const ImuSeries& imu, const OrientationSeries& optical, const CalibrationResult& fit,
                    const CalibrationOptions& options, Matrix3d* k, std::string* why) {
  ClockModel clock;
  clock.offset_s = fit.time_offset_s;
  clock.drift = fit.clock_drift_ppm * 1e-6;
  clock.reference_time_s = fit.clock_reference_time_s;
  const RateSeries rates = angular_velocity(optical, options.rates);
  std::vector<double> bp(optical.size());
  for (std::size_t i = 0; i < optical.size(); ++i) bp[i] = clock.imu_time(optical.time_s[i]);
  const GyroPrefix prefix = integrate_gyro(imu, bp, fit.gyro_bias_rad_s, options.gyro, false);
  std::vector<Vector3d> wm, wi;
  Quaterniond dq;
  Matrix3d jb;
  for (std::size_t k_ = 0; k_ < rates.size(); ++k_) {
    if (!gyro_increment(prefix, rates.index_start[k_], rates.index_end[k_], &dq, &jb)) continue;
    wm.push_back(rates.omega_marker_rad_s[k_]);
    wi.push_back(so3_log(dq) / (rates.t_end_s[k_] - rates.t_start_s[k_]));  // bias-free gyro
  }
  return scale_from_pairs(wm, wi, k, why);
}

}  // namespace

namespace {

// The default fit, then the gyro scale: estimated and applied (estimate_gyro_scale), or only
// checked, with a warning when the gyro looks mis-scaled (Eq. 41).
CalibrationResult calibrate_scaled(const ImuSeries& imu, const OrientationSeries& optical,
                                   const CalibrationOptions& options, bool from_markers,
                                   std::vector<std::string> warnings) {
  CalibrationOptions plain = options;
  plain.estimate_gyro_scale = false;
  CalibrationResult first = calibrate_impl(imu, optical, plain, from_markers, std::move(warnings));
  if (!first.usable || options.method == Method::paper) return first;
  Matrix3d k = Matrix3d::Identity();
  std::string why;
  if (!options.estimate_gyro_scale) {
    // The check: K from the closed-form start's window pairs, kept by the fit (no extra pass).
    k = first.gyro_scale_check;
    const double departure = (k - Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (first.gyro_scale_checked && departure > 0.005) {
      char buf[300];
      std::snprintf(buf, sizeof buf,
                    "the gyro looks mis-scaled or misaligned by up to %.1f %% (scale matrix diagonal %.4f %.4f %.4f); "
                    "that biases the rotation: consider --estimate-gyro-scale",
                    100.0 * departure, k(0, 0), k(1, 1), k(2, 2));
      first.warnings.push_back(buf);
    }
    return first;
  }
  if (!estimate_scale(imu, optical, first, options, &k, &why)) {
    first.warnings.push_back(why + "; the gyro scale was not estimated");
    return first;
  }
  // Correct the gyro with K (g' = K^-1 (g - b) + b) and fit again.
  ImuSeries corrected = without_missing_copy(imu);
  const Matrix3d k_inv = k.inverse();
  for (auto& g : corrected.gyro_imu_rad_s) g = k_inv * (g - first.gyro_bias_rad_s) + first.gyro_bias_rad_s;
  plain.conventions = ConventionMode::off;  // checked already, on the data as given
  CalibrationResult result = calibrate_impl(corrected, optical, plain, from_markers, first.warnings);
  result.gyro_scale_matrix = k;
  result.gyro_scale_estimated = true;
  result.imu_samples_missing = first.imu_samples_missing;
  return result;
}

}  // namespace

CalibrationResult calibrate(const ImuSeries& imu, const OrientationSeries& optical, const CalibrationOptions& options) {
  return calibrate_scaled(imu, optical, options, false, {});
}

CalibrationResult calibrate_markers(const ImuSeries& imu, const MarkerSeries& markers_in,
                                    const CalibrationOptions& options, ClusterOptions cluster) {
  cluster.fit = options.method == Method::paper ? ClusterFit::triad : cluster.fit;
  std::vector<std::string> warnings;
  MarkerSeries scaled;
  const MarkerSeries* markers = &markers_in;
  if (options.conventions != ConventionMode::off) {
    std::string why;
    const double factor = check_marker_scale(markers_in, &why);
    if (factor != 1.0) {
      if (options.conventions == ConventionMode::check) throw ConventionError(why);
      scaled = markers_in;
      for (auto& p : scaled.positions_world_m) p *= factor;
      markers = &scaled;
      warnings.push_back("applied --auto-conventions: " + why.substr(0, why.find("; give")) + "; scaled to metres");
    }
  }
  const ClusterResult c = cluster_orientation(*markers, cluster);
  CalibrationResult result = calibrate_scaled(imu, c.orientation, options, true, std::move(warnings));
  result.optical_frames_rejected = c.frames_rejected;
  result.marker_samples_dropped = c.markers_dropped;
  result.cluster_fit_rms_m = c.fit_rms_m;
  return result;
}


namespace {
CalibrationResult calibrate_impl(const ImuSeries& imu_in, const OrientationSeries& optical_in,
                                 const CalibrationOptions& options, bool from_markers,
                                 std::vector<std::string> warnings) {
  options.validate();
  CalibrationResult result;
  result.warnings = std::move(warnings);
  // The IMU series is copied only when it must change: samples to leave out, or a fix to apply.
  bool any_missing = false;
  for (const auto& g : imu_in.gyro_imu_rad_s) any_missing = any_missing || !g.allFinite();
  ImuSeries imu_storage;
  const ImuSeries* imu_ptr = &imu_in;
  if (any_missing) {
    imu_storage = without_missing(imu_in, &result.imu_samples_missing, &result.imu_gaps, options.gyro.max_gap_factor);
    imu_ptr = &imu_storage;
  } else {
    result.imu_gaps = count_gaps(imu_in, options.gyro.max_gap_factor);
  }
  OrientationSeries fixed_optical;
  const OrientationSeries* optical_ptr = &optical_in;
  if (options.conventions != ConventionMode::off) {
    const ConventionCheck check = check_conventions(*imu_ptr, optical_in, from_markers);
    if (check.mistake) {
      const ConventionHypothesis& best = check.hypotheses[static_cast<std::size_t>(check.best)];
      if (options.conventions == ConventionMode::check || best.ambiguous) throw ConventionError(check.message);
      if (imu_ptr != &imu_storage) {
        imu_storage = imu_in;
        imu_ptr = &imu_storage;
      }
      fixed_optical = optical_in;
      apply_convention(best, &imu_storage, &fixed_optical);
      optical_ptr = &fixed_optical;
      result.warnings.push_back("applied --auto-conventions: " + check.message.substr(0, check.message.find("; give")) +
                                " (" + best.fix + ")");
    }
  }
  const ImuSeries& imu = *imu_ptr;
  const OrientationSeries& optical = *optical_ptr;
  result.method = options.method;
  result.time_offset_s = options.time_offset_s;
  result.optical_samples = optical.size();
  result.imu_samples = imu_in.size();
  for (const auto& q : optical.q_world_marker) result.optical_missing += is_missing(q) ? 1 : 0;
  const bool paper = options.method == Method::paper;

  RateOptions rate_options = options.rates;
  if (paper) rate_options.method = RateMethod::forward_difference;
  const RateSeries rates = angular_velocity(optical, rate_options);
  result.rate_samples = rates.size();
  if (!rates.t_end_s.empty()) {
    result.rate_window_s = rates.t_end_s[rates.size() / 2] - rates.t_start_s[rates.size() / 2];
  }
  auto insufficient = [&](std::size_t have) {
    result.status = "insufficient_data";
    result.message = "only " + std::to_string(have) +
                     " rate samples where both streams are valid and overlap in time (need " +
                     std::to_string(options.observability.min_samples) +
                     "); check the time offset and that both files cover the same motion";
    return result;
  };
  const std::size_t min_samples = std::max<std::size_t>(options.observability.min_samples, 7);

  Pairs pairs;
  RefineResult refined;
  double result_offset_ambiguity = 0.0;
  if (paper) {
    std::vector<double> t_imu(rates.size());
    for (std::size_t k = 0; k < rates.size(); ++k) t_imu[k] = rates.time_s[k] - options.time_offset_s;
    const std::vector<Vector3d> gyro = interpolate_gyro(imu, t_imu, options.gyro);
    for (std::size_t k = 0; k < rates.size(); ++k) {
      if (gyro[k].allFinite()) pairs.push(rates.omega_marker_rad_s[k], gyro[k], rates.time_s[k]);
    }
    result.samples_used = pairs.time_s.size();
    if (pairs.time_s.size() < min_samples) return insufficient(pairs.time_s.size());
    LinearFitAccumulator acc;
    for (std::size_t k = 0; k < pairs.time_s.size(); ++k) acc.add(pairs.omega_marker[k], pairs.omega_imu[k]);
    const LinearFitResult lin = solve_linear_fit(acc);
    result.linear_fit_condition_number = lin.condition_number;
    const Quaterniond q0 = lin.ok ? Quaterniond(nearest_rotation(lin.r_tilde).q.conjugate()) : Quaterniond::Identity();
    const Vector3d b0 = lin.ok ? lin.gyro_bias_rad_s : Vector3d::Zero();
    result.q_marker_imu_initial = canonical(q0);
    result.gyro_bias_initial_rad_s = b0;
    refined = refine_rates(pairs.omega_marker, pairs.omega_imu, pairs.time_s, q0, b0, options.refine);
    refined.clock.offset_s = options.time_offset_s;
  } else {
    ClockModel clock;
    clock.offset_s = options.time_offset_s;
    double offset_ambiguity = 0.0;
    if (!rates.time_s.empty()) clock.reference_time_s = 0.5 * (rates.time_s.front() + rates.time_s.back());
    RefineOptions refine_options = options.refine;
    // Residuals are correlated over a window: blocks of at least five windows (Eq. 26).
    refine_options.covariance_block_s = std::max(refine_options.covariance_block_s, 5.0 * result.rate_window_s);
    std::vector<double> candidates = {clock.offset_s};
    if (options.estimate_time_offset) {
      result.time_offset_search = search_time_offset(imu, rates, options.time_offset_search);
      const TimeOffsetSearch& search = result.time_offset_search;
      for (const auto& w : search.warnings) result.warnings.push_back(w);
      if (search.found) {
        candidates = {search.offset_s};
        // Periodic motion, or a weak peak: fit the best few peaks and keep the one that explains
        // the data best (Eq. 36).
        if (search.ambiguous || search.weak) candidates = search.candidates_s;
      }
      refine_options.estimate_offset = true;
      const double span = rates.time_s.empty() ? 0.0 : rates.time_s.back() - rates.time_s.front();
      refine_options.estimate_drift = options.clock_drift == DriftMode::on ||
                                      (options.clock_drift == DriftMode::automatic && span >= options.drift_min_duration_s);
    }
    DefaultFit best;
    double other_cost = std::numeric_limits<double>::infinity();
    double other_offset = 0.0;
    for (double candidate : candidates) {
      clock.offset_s = candidate;
      DefaultFit fit = fit_default(imu, optical, rates, clock, refine_options, options.gyro);
      // Candidates are compared by their Huber cost under one robust sigma (the first's): a few
      // gross outliers must not decide which offset explains the data.
      if (refine_options.residual_sigma_rad_s <= 0.0 && fit.refined.residual_sigma_rad_s > 0.0) {
        refine_options.residual_sigma_rad_s = fit.refined.residual_sigma_rad_s;
      }
      const bool better = best.pairs.time_s.empty() ||
                          (fit.pairs.time_s.size() >= min_samples && fit.refined.robust_cost < best.refined.robust_cost);
      if (!best.pairs.time_s.empty()) {
        // Keep the runner-up: the cheaper of the two that is not the new best.
        const double loser_cost = better ? best.refined.robust_cost : fit.refined.robust_cost;
        const double loser_offset = better ? best.refined.clock.offset_s : fit.refined.clock.offset_s;
        if (loser_cost < other_cost) {
          other_cost = loser_cost;
          other_offset = loser_offset;
        }
      }
      if (better) best = std::move(fit);
    }
    if (candidates.size() > 1) {
      char buf[300];
      std::string list;
      for (double c : candidates) list += (list.empty() ? "" : ", ") + std::to_string(static_cast<long>(std::lround(c * 1e3)));
      std::snprintf(buf, sizeof buf, "of the candidate offsets %s ms, %.1f ms fits best (robust cost %.3g vs %.3g next)",
                    list.c_str(), best.refined.clock.offset_s * 1e3, best.refined.robust_cost, other_cost);
      result.warnings.push_back(buf);
      if (other_cost < 1.05 * best.refined.robust_cost) {
        std::snprintf(buf, sizeof buf, "the next candidate, %.1f ms, fits about equally well: the offset is known only up "
                      "to the motion's period; rotation and bias are unaffected, but check the offset independently",
                      other_offset * 1e3);
        result.warnings.push_back(buf);
        // The offset's 1-sigma cannot honestly be the local one: widen it to the ambiguity.
        offset_ambiguity = std::abs(other_offset - best.refined.clock.offset_s);
      }
    }
    result.samples_used = best.pairs.time_s.size();
    if (best.pairs.time_s.size() < min_samples) return insufficient(best.pairs.time_s.size());
    pairs = std::move(best.pairs);
    refined = std::move(best.refined);
    result.q_marker_imu_initial = canonical(best.q0);
    result.gyro_bias_initial_rad_s = best.b0;
    result.clock_drift_fitted = refine_options.estimate_drift;
    result.clock_reference_time_s = refined.clock.reference_time_s;
    result_offset_ambiguity = offset_ambiguity;
  }
  result.q_marker_imu = canonical(refined.q_marker_imu);
  result.gyro_bias_rad_s = refined.gyro_bias_rad_s;
  result.time_offset_s = refined.clock.offset_s;
  result.clock_drift_ppm = refined.clock.drift * 1e6;
  result.covariance = refined.covariance;
  result.residual_rms_rad_s = refined.residual_rms_rad_s;
  result.iterations = refined.iterations;
  result.residuals_downweighted = refined.downweighted;
  for (int i = 0; i < 3; ++i) {
    result.rotation_std_deg[i] = std::sqrt(refined.covariance(i, i)) * 180.0 / M_PI;
    result.gyro_bias_std_rad_s[i] = std::sqrt(refined.covariance(3 + i, 3 + i));
  }
  result.time_offset_std_s = std::max(std::sqrt(refined.covariance(6, 6)), result_offset_ambiguity);
  result.clock_drift_std_ppm = std::sqrt(refined.covariance(7, 7)) * 1e6;

  if (!paper) {
    std::string unused;
    result.gyro_scale_checked = scale_from_pairs(pairs.omega_marker, pairs.omega_imu, &result.gyro_scale_check, &unused);
  }
  ExcitationAccumulator excitation;
  const Matrix3d r = result.q_marker_imu.toRotationMatrix();
  for (const auto& w : pairs.omega_imu) excitation.add(r * (w - result.gyro_bias_rad_s));
  result.excitation = excitation.compute();
  {
    Vector3d mean = Vector3d::Zero();
    for (const auto& w : pairs.omega_marker) mean += w;
    mean /= static_cast<double>(pairs.omega_marker.size());
    double spread = 0.0;
    for (const auto& w : pairs.omega_marker) spread += (w - mean).squaredNorm();
    // Over the inliers: the outliers that the Huber loss tolerates do not make a poor fit.
    const auto inliers = static_cast<double>(refined.residuals - refined.downweighted);
    const double residual_sq = 3.0 * refined.inlier_rms_rad_s * refined.inlier_rms_rad_s * inliers;
    const double inlier_spread = spread * inliers / static_cast<double>(pairs.omega_marker.size());
    result.explained_variance = inlier_spread > 0.0 ? 1.0 - residual_sq / inlier_spread : 0.0;
  }

  // Degeneracy first: on a degenerate recording it is the reason, whether or not GN settled.
  result.status = "converged";
  result.usable = true;
  assess(options.observability, &result);
  if (result.usable && !refined.converged) {
    result.status = "not_converged";
    result.usable = false;
    result.message = refined.message;
  }
  return result;
}

}  // namespace

}  // namespace imualign
