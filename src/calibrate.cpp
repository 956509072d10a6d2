// Composes the stages into one calibration, as named steps (docs/math.md, "Pipelines"):
// prepare the inputs, rates, clock candidates, conventions, closed-form start, joint fit,
// drift decision, covariance, assessment.
#include "imualign/calibrate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>

#include "angular_velocity.h"
#include "conventions.h"
#include "gyro_integration.h"
#include "imualign/errors.h"
#include "linear_fit.h"
#include "nearest_rotation.h"
#include "observability.h"
#include "pipeline.h"
#include "refine.h"
#include "time_offset.h"
#include "triad.h"
#include "accelerometer_fit.h"
#include "world_frame.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

namespace imualign {

const char* method_name(Method method) { return method == Method::paper ? "paper" : "default"; }

const char* status_name(Status status) {
  switch (status) {
    case Status::not_run: return "not_run";
    case Status::converged: return "converged";
    case Status::degenerate_motion: return "degenerate_motion";
    case Status::poorly_determined: return "poorly_determined";
    case Status::poor_fit: return "poor_fit";
    case Status::not_converged: return "not_converged";
    case Status::insufficient_data: return "insufficient_data";
  }
  return "not_run";
}

void CalibrationOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw OptionsError(what);
  };
  // 1e10 s covers clocks that differ by an epoch (Unix seconds against seconds since the start).
  need(std::abs(time_offset_s) <= 1e10,
       "the time offset (--time-offset-s) must be a finite number of seconds, at most 1e10 in size");
  need(rates.window_s > 0.0 && std::isfinite(rates.window_s), "the rate window (--rate-window-s) must be > 0 s");
  need(rates.max_gap_factor > 1.0, "gap factor must be > 1");
  need(gyro.max_gap_factor > 1.0, "gyro gap factor must be > 1");
  need(refine.max_iterations > 0, "iteration cap must be > 0");
  need(refine.step_tolerance > 0.0, "step tolerance must be > 0");
  need(refine.relative_step_tolerance >= 0.0 && refine.relative_step_tolerance < 1.0,
       "relative step tolerance must be in [0, 1)");
  need(observability.min_excitation_ratio >= 0.0 && observability.min_excitation_ratio < 1.0,
       "minimum excitation ratio must be in [0, 1)");
  need(observability.max_rotation_std_deg > 0.0, "maximum rotation 1-sigma must be > 0 deg");
  need(observability.max_time_offset_std_s > 0.0, "maximum time offset 1-sigma must be > 0 s");
  need(time_offset_search.fit_all_peaks_below_s >= 0.0, "fit_all_peaks_below_s must be >= 0 s");
  need(time_offset_search.max_offset_s > 0.0 && time_offset_search.max_offset_s <= 1e10,
       "the time offset search range (--max-time-offset-s) must be > 0 s and at most 1e10 s");
  need(drift_min_significance >= 0.0, "drift significance must be >= 0");
  need(world.acc_bias_prior > 0.0 && world.acc_bias_prior < 1.0,
       "the accelerometer bias prior (--acc-bias-prior-mg, acc_bias_prior_mg) must be > 0 mg and < 1000 mg");
}

Vector3d CalibrationResult::euler_zyx_deg() const {
  const Matrix3d r = q_marker_imu.toRotationMatrix();
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  return Vector3d(yaw, pitch, roll) * 180.0 / M_PI;
}

std::string CalibrationResult::brief_report() const {
  // Every number through one formatter: a value that is not finite never reaches the summary as
  // "nan" or "inf" (an unbounded 1-sigma is a direction the data cannot see).
  auto f = [](double v, int decimals) -> std::string {
    if (std::isnan(v)) return "n/a";
    if (std::isinf(v)) return "unbounded";
    char b[48];
    std::snprintf(b, sizeof b, "%.*f", decimals, v);
    return b;
  };
  auto f3 = [&](const Vector3d& v, int decimals) { return f(v[0], decimals) + " " + f(v[1], decimals) + " " + f(v[2], decimals); };
  std::ostringstream s;
  const CalibrationDiagnostics& d = diagnostics;
  const Quaterniond q = canonical(q_marker_imu);
  s << "q_marker_imu [w x y z]  " << f(q.w(), 6) << " " << f(q.x(), 6) << " " << f(q.y(), 6) << " " << f(q.z(), 6) << "\n";
  const Vector3d e = euler_zyx_deg();
  s << "  as z-y-x angles (deg)  yaw " << f(e[0], 3) << "  pitch " << f(e[1], 3) << "  roll " << f(e[2], 3) << "\n";
  s << "  1-sigma (deg) about marker x y z  " << f3(rotation_std_deg, 4) << "\n";
  s << "gyro bias (deg/s)  " << f3(gyro_bias_rad_s * 180.0 / M_PI, 4) << "   1-sigma "
    << f3(gyro_bias_std_rad_s * 180.0 / M_PI, 4) << "\n";
  if (time_offset_std_s > 0.0 || clock_drift_fitted) {
    s << "time offset (ms)   " << f(time_offset_s * 1e3, 3) << "   1-sigma " << f(time_offset_std_s * 1e3, 3)
      << " (estimated; t_optical = t_imu + offset)\n";
  } else {
    s << "time offset (ms)   " << f(time_offset_s * 1e3, 3) << " (fixed)\n";
  }
  if (clock_drift_fitted) {
    s << "clock drift (ppm)  " << f(clock_drift_ppm, 2) << "   1-sigma " << f(clock_drift_std_ppm, 2)
      << " (the IMU clock loses this; offset holds at optical t = " << f(clock_reference_time_s, 3) << " s)\n";
  }
  if (!d.clock_drift_decision.empty()) s << "  clock drift: " << d.clock_drift_decision << "\n";
  if (!d.gyro_scale_decision.empty()) s << "  gyro scale: " << d.gyro_scale_decision << "\n";
  s << "residual RMS " << f(residual_rms_rad_s, 4) << " rad/s (noise predicts " << f(d.predicted_noise_rms_rad_s, 4)
    << ") over " << samples_used << " rate samples; excitation (deg/s) " << f3(d.excitation.rms_rad_s * 180 / M_PI, 1)
    << "\n";
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "data: %zu of %zu rate samples used; optical %zu missing, %zu rejected as not rigid, %zu marker "
                "samples dropped; IMU %zu missing, %zu gaps, %zu saturated; %zu residuals down-weighted\n",
                samples_used, d.rate_samples, d.optical_missing, d.optical_frames_rejected, d.marker_samples_dropped,
                d.imu_samples_missing, d.imu_gaps, d.imu_samples_saturated, d.residuals_downweighted);
  s << buf;
  s << "method " << method_name(method) << ", status " << status_name(status) << (usable ? " (usable)" : " (NOT usable)");
  if (!message.empty()) s << ": " << message;
  s << "\n";
  if (world.status == "estimated") {
    const Quaterniond qw = canonical(world.q_earth_world);
    s << "q_earth_world [w x y z] " << f(qw.w(), 6) << " " << f(qw.x(), 6) << " " << f(qw.y(), 6) << " " << f(qw.z(), 6)
      << "  (earth " << (world.earth_frame == EarthFrame::enu ? "ENU" : "NWU") << " against the optical world)\n";
    s << "  1-sigma (deg) about earth x y z  " << f3(world.std_deg, 4) << "; heading from " << world.heading_source << "\n";
    s << "  " << world.message << "\n";
  } else if (world.status != "off") {
    s << "q_earth_world not estimated: " << world.message << "\n";
  }
  if (accelerometer.status != "off" && accelerometer.status != "not_run") {
    s << "accelerometer in the rotation: " << accelerometer.status
      << (accelerometer.message.empty() ? "" : " (" + accelerometer.message + ")") << "\n";
  }
  if (gyro_scale_estimated) {
    const Matrix3d& k = gyro_scale_matrix;
    s << "gyro scale matrix  [" << f3(k.row(0).transpose(), 5) << "; " << f3(k.row(1).transpose(), 5) << "; "
      << f3(k.row(2).transpose(), 5) << "]\n";
  }
  for (const auto& w : warnings) s << "warning: " << w << "\n";
  return s.str();
}

namespace {

using Index = std::vector<int>;

struct Pairs {
  std::vector<Vector3d> omega_marker;
  std::vector<Vector3d> omega_imu;
  std::vector<double> time_s;
  void push(const Vector3d& m, const Vector3d& i, double t) {
    omega_marker.push_back(m);
    omega_imu.push_back(i);
    time_s.push_back(t);
  }
  void reserve(std::size_t n) {
    omega_marker.reserve(n);
    omega_imu.reserve(n);
    time_s.reserve(n);
  }
  std::size_t size() const { return time_s.size(); }
};

std::string deg(double rad_s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f deg/s", rad_s * 180.0 / M_PI);
  return buf;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// ---------------------------------------------------------------------------------------------
// Step 1: prepare the inputs (missing samples, saturation).

// Intervals longer than gap_factor x the median: holes that are never bridged.
std::size_t count_gaps(const ImuSeries& imu, double gap_factor) {
  const double max_gap = gap_factor * median_interval_s(imu.time_s);
  std::size_t gaps = 0;
  for (std::size_t k = 1; k < imu.size(); ++k) gaps += imu.time_s[k] - imu.time_s[k - 1] > max_gap ? 1 : 0;
  return gaps;
}

// Samples at the gyro's range limit (Eq. 44): per axis, the largest magnitude, when it is
// held for two or more consecutive samples and reached at least three times, is a plateau of
// clipping. Returns a mask of them (empty when there are none) and their count; the caller makes
// them NaN, which ends a valid stretch, so that no window spans them.
std::vector<unsigned char> saturated_samples(const ImuSeries& imu, std::size_t* count) {
  *count = 0;
  const std::size_t n = imu.size();
  std::vector<unsigned char> clipped;
  if (n < 3) return clipped;
  for (int axis = 0; axis < 3; ++axis) {
    double limit = 0.0;
    for (const auto& g : imu.gyro_imu_rad_s) {
      if (std::isfinite(g[axis])) limit = std::max(limit, std::abs(g[axis]));
    }
    if (!(limit > 0.5)) continue;  // below 30 deg/s no gyro clips
    const double floor = limit * (1.0 - 1e-6);
    std::size_t at = 0, longest = 0, run = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double v = imu.gyro_imu_rad_s[k][axis];
      if (std::isfinite(v) && std::abs(v) >= floor) {
        ++at;
        longest = std::max(longest, ++run);
      } else {
        run = 0;
      }
    }
    if (at < 3 || longest < 2) continue;
    if (clipped.empty()) clipped.assign(n, 0);
    for (std::size_t k = 0; k < n; ++k) {
      const double v = imu.gyro_imu_rad_s[k][axis];
      if (std::isfinite(v) && std::abs(v) >= floor) clipped[k] = 1;
    }
  }
  for (unsigned char c : clipped) *count += c;
  return clipped;
}

// The IMU series as the fit needs it: NaN samples left out (the integration then bridges holes
// of up to 3x the median interval and never longer ones), saturated samples made NaN (which ends
// a stretch). Copied only when something changes.
struct PreparedImu {
  ImuSeries storage;
  const ImuSeries* series = nullptr;
};

PreparedImu prepare_imu(const ImuSeries& imu_in, const CalibrationOptions& options, CalibrationDiagnostics* d) {
  PreparedImu out;
  out.series = &imu_in;
  bool any_missing = false;
  for (const auto& g : imu_in.gyro_imu_rad_s) any_missing = any_missing || !g.allFinite();
  if (any_missing) {
    out.storage.time_s.reserve(imu_in.size());
    out.storage.gyro_imu_rad_s.reserve(imu_in.size());
    for (std::size_t k = 0; k < imu_in.size(); ++k) {
      if (!imu_in.gyro_imu_rad_s[k].allFinite()) {
        ++d->imu_samples_missing;
        continue;
      }
      out.storage.time_s.push_back(imu_in.time_s[k]);
      out.storage.gyro_imu_rad_s.push_back(imu_in.gyro_imu_rad_s[k]);
    }
    out.series = &out.storage;
  }
  d->imu_gaps = count_gaps(*out.series, options.gyro.max_gap_factor);
  if (options.detect_saturation) {
    std::size_t saturated = 0;
    const std::vector<unsigned char> clipped = saturated_samples(*out.series, &saturated);
    if (saturated > 0) {  // copied only now (the IMU series may hold accelerometer and magnetometer too)
      if (out.series != &out.storage) out.storage = *out.series;
      out.series = &out.storage;
      const double nan = std::numeric_limits<double>::quiet_NaN();
      for (std::size_t k = 0; k < clipped.size(); ++k) {
        if (clipped[k]) out.storage.gyro_imu_rad_s[k] = Vector3d::Constant(nan);
      }
      d->imu_samples_saturated = saturated;
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Noise of each stream, measured from its own high frequencies (Eq. 43).

// The per-axis sigma of white noise from the squared norms of its third differences (variance
// 20 sigma^2 per axis): the median of |d|^2 is 2.366 times the per-axis variance of a 3-D
// Gaussian, so that motion and a few outliers do not decide it. 0 from fewer than 10.
double sigma_from_third_differences(std::vector<double> squared) {
  if (squared.size() < 10) return 0.0;
  return std::sqrt(median_of(std::move(squared)) / 2.366 / 20.0);
}

// Orientation noise per axis (rad): third differences of the per-step rotation vectors,
// e_{i+1} - 2 e_i + e_{i-1} with e_i = Log(q_i* q_{i+1}), hold (n_{i+2} - 3 n_{i+1} + 3 n_i - n_{i-1})
// (variance 20 sigma^2) and motion only as omega'' dt^3. Robust: the median of |d|^2 is 2.366
// times the per-axis variance for a 3-D Gaussian.
double optical_noise_rad(const OrientationSeries& o) {
  std::vector<double> sq;
  const std::size_t stride = std::max<std::size_t>(1, o.size() / 50000);
  for (std::size_t i = 1; i + 2 < o.size(); i += stride) {
    const Quaterniond& a = o.q_world_marker[i - 1];
    const Quaterniond& b = o.q_world_marker[i];
    const Quaterniond& c = o.q_world_marker[i + 1];
    const Quaterniond& e = o.q_world_marker[i + 2];
    if (is_missing(a) || is_missing(b) || is_missing(c) || is_missing(e)) continue;
    const Vector3d e0 = so3_log(a.conjugate() * b), e1 = so3_log(b.conjugate() * c), e2 = so3_log(c.conjugate() * e);
    sq.push_back((e2 - 2.0 * e1 + e0).squaredNorm());
  }
  return sigma_from_third_differences(std::move(sq));
}

// Gyro noise per sample per axis (rad/s), the same way from third differences of the samples.
double gyro_noise_rad_s(const ImuSeries& imu) {
  std::vector<double> sq;
  const std::size_t stride = std::max<std::size_t>(1, imu.size() / 50000);
  for (std::size_t i = 1; i + 2 < imu.size(); i += stride) {
    const auto& g = imu.gyro_imu_rad_s;
    if (!g[i - 1].allFinite() || !g[i].allFinite() || !g[i + 1].allFinite() || !g[i + 2].allFinite()) continue;
    sq.push_back((g[i + 2] - 3.0 * g[i + 1] + 3.0 * g[i] - g[i - 1]).squaredNorm());
  }
  return sigma_from_third_differences(std::move(sq));
}

// ---------------------------------------------------------------------------------------------
// Steps 4-5: closed-form start and joint fit, for one starting clock.

struct Fit {
  Pairs pairs;
  RefineResult refined;
  GyroPrefix prefix;  // the gyro as the fit last integrated it (kept when asked), for the next fit
  Quaterniond q0 = Quaterniond::Identity();
  Vector3d b0 = Vector3d::Zero();
};

// A median, a screen of candidate offsets or a first fit needs its figure to a per cent, which
// 20000 windows give: on longer recordings it takes every k-th window, k = thinning_stride(n).
std::size_t thinning_stride(std::size_t windows) { return std::max<std::size_t>(1, windows / 20000); }

// Horn's closed form for the centred pairs, maximising trace(R^T sum w (w_m - m)(w_i - i)^T)
// (Eq. 19), by IRLS with Huber weights so that outliers cannot steer the start (Eq. 27).
// Returns the robust residual sigma.
double closed_form_start(const Pairs& pairs, double huber_threshold, Quaterniond* q0, Vector3d* b0) {
  const std::size_t n = pairs.size();
  std::vector<double> weight(n, 1.0), norms(n);
  double sigma = 0.0;
  const int irls_rounds = huber_threshold > 0.0 ? 3 : 1;
  for (int round = 0; round < irls_rounds; ++round) {
    double sum_w = 0.0;
    Vector3d mean_m = Vector3d::Zero();
    Vector3d mean_i = Vector3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      sum_w += weight[k];
      mean_m += weight[k] * pairs.omega_marker[k];
      mean_i += weight[k] * pairs.omega_imu[k];
    }
    mean_m /= sum_w;
    mean_i /= sum_w;
    Matrix3d m = Matrix3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      m.noalias() += weight[k] * (pairs.omega_marker[k] - mean_m) * (pairs.omega_imu[k] - mean_i).transpose();
    }
    *q0 = nearest_rotation(m).q;
    const Matrix3d rt = q0->toRotationMatrix().transpose();
    *b0 = mean_i - rt * mean_m;
    for (std::size_t k = 0; k < n; ++k) norms[k] = (pairs.omega_imu[k] - rt * pairs.omega_marker[k] - *b0).norm();
    // The median of |r| (from up to ~20000 spread samples); for a 3-D Gaussian it is 1.538 sigma.
    std::vector<double> sample;
    const std::size_t stride = thinning_stride(n);
    for (std::size_t k = 0; k < n; k += stride) sample.push_back(norms[k]);
    sigma = median_of(std::move(sample)) / 1.538;
    const double c = huber_threshold * sigma;
    for (std::size_t k = 0; k < n; ++k) weight[k] = c > 0.0 && norms[k] > c ? c / norms[k] : 1.0;
  }
  return sigma;
}

// The gyro (less bias) integrated between the optical samples' times on the IMU clock.
GyroPrefix prefix_at(const ImuSeries& imu, const OrientationSeries& optical, const ClockModel& clock,
                     const Vector3d& bias_rad_s, const GyroIntegrationOptions& gyro_options, bool with_jacobians = true) {
  std::vector<double> breakpoints(optical.size());
  for (std::size_t i = 0; i < optical.size(); ++i) breakpoints[i] = clock.imu_time(optical.time_s[i]);
  return integrate_gyro(imu, breakpoints, bias_rad_s, gyro_options, with_jacobians);
}

// Each rate window's optical rate and the gyro's mean rate over it (bias not removed).
Pairs window_pairs(const GyroPrefix& prefix, const RateSeries& rates) {
  Pairs pairs;
  pairs.reserve(rates.size());
  Quaterniond dq;
  Matrix3d jb;
  for (std::size_t k = 0; k < rates.size(); ++k) {
    if (!gyro_increment(prefix, rates.index_start[k], rates.index_end[k], &dq, &jb)) continue;
    const double duration = rates.t_end_s[k] - rates.t_start_s[k];
    pairs.push(rates.omega_marker_rad_s[k], so3_log(dq) / duration, rates.time_s[k]);
  }
  return pairs;
}

// Every k-th window of a series (for a quick screen).
RateSeries every_kth(const RateSeries& rates, std::size_t k) {
  RateSeries out;
  out.step = rates.step * k;
  out.reserve((rates.size() + k - 1) / k);
  for (std::size_t i = 0; i < rates.size(); i += k) {
    out.time_s.push_back(rates.time_s[i]);
    out.t_start_s.push_back(rates.t_start_s[i]);
    out.t_end_s.push_back(rates.t_end_s[i]);
    out.index_start.push_back(rates.index_start[i]);
    out.index_end.push_back(rates.index_end[i]);
    out.omega_marker_rad_s.push_back(rates.omega_marker_rad_s[i]);
  }
  return out;
}

Fit fit_from_clock(const ImuSeries& imu, const OrientationSeries& optical, const RateSeries& rates,
                   const ClockModel& clock, const RefineSettings& refine_options,
                   const GyroIntegrationOptions& gyro_options, bool keep_prefix = false,
                   bool superseded = false) {
  Fit fit;
  // Increments alone for the closed form; Gauss-Newton integrates again with its Jacobians.
  GyroPrefix prefix = prefix_at(imu, optical, clock, Vector3d::Zero(), gyro_options, false);
  fit.pairs = window_pairs(prefix, rates);
  if (fit.pairs.size() < 7) return fit;
  const double sigma = closed_form_start(fit.pairs, refine_options.huber_threshold, &fit.q0, &fit.b0);
  RefineSettings options = refine_options;
  if (!(options.residual_sigma_rad_s > 0.0)) options.residual_sigma_rad_s = sigma;
  // On long recordings the fit first converges on every k-th window (at least 20000 of them),
  // which costs a k-th of a pass per iteration, and the robust sigma is taken again at that
  // solution, where the clock is no longer the coarse search's (the start's sigma carries the
  // clock's error; Step 6b would fit again). The fit over every window then starts there and
  // needs one or two passes instead of five or six.
  const std::size_t stride = thinning_stride(rates.size());
  if (stride > 1) {
    RefineSettings first = options;
    first.with_covariance = false;
    // The integration is lent to the first fit and comes back integrated at one of its iterates:
    // the fit over every window takes its memory and integrates afresh at its own start, as it
    // did from the increments' integration (a copy of that cost as much as the integration).
    // It comes back as the first fit last integrated it, near the point the next fit starts from:
    // corrected from there, unless it holds the windows' spans alone.
    const RefineResult pre =
        refine_increments(imu, optical, every_kth(rates, stride), clock, &prefix, fit.q0, fit.b0, first, gyro_options);
    if (pre.converged && pre.final_sigma_rad_s > 0.0) {
      if (!(refine_options.residual_sigma_rad_s > 0.0)) options.residual_sigma_rad_s = pre.final_sigma_rad_s;
      // Superseded (a whitened fit follows from here, and estimates anew): the first fit's
      // solution stands, and one pass over every window gives its figures and information.
      // Fitted on to every window's optimum, it moved by about sqrt(k) of its own sigma, which
      // the whitened fit's first step covers anyway (its steps shrink quadratically).
      options.evaluate_only = superseded && !options.with_covariance;
      fit.refined = refine_increments(imu, optical, rates, pre.clock, &prefix, pre.q_marker_imu, pre.gyro_bias_rad_s,
                                      options, gyro_options);
      if (options.evaluate_only && fit.refined.message.empty()) {
        fit.refined.converged = true;
        fit.refined.iterations = pre.iterations;
      }
      if (keep_prefix) fit.prefix = std::move(prefix);
      return fit;
    }
    prefix.has_jacobians = false;  // integrated at a point of a fit that did not settle
  }
  fit.refined = refine_increments(imu, optical, rates, clock, &prefix, fit.q0, fit.b0, options, gyro_options);
  if (keep_prefix) fit.prefix = std::move(prefix);
  return fit;
}

// ---------------------------------------------------------------------------------------------
// Gyro scale check (Eq. 41): K from the window pairs, with a 1-sigma per element.

struct ScaleFit {
  bool ok = false;
  Matrix3d k = Matrix3d::Identity();
  Matrix3d k_std = Matrix3d::Zero();
  std::string why;
};

// The linear fit of omega_marker on the gyro (the low-noise side as regressor), A = R K^-1, split
// by the polar decomposition. Its 1-sigma: the linear fit's, with the residual variance scaled by
// the windows' correlation length (window_steps).
ScaleFit scale_from_pairs(const Pairs& pairs, const Vector3d& bias, double window_steps, const Matrix3d& r_marker_imu,
                          double huber_c) {
  ScaleFit out;
  LinearFitAccumulator acc;
  // Huber weights from the fit's residuals, so that spikes and swaps do not pose as a scale.
  std::vector<double> weight(pairs.size(), 1.0);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const double norm = (pairs.omega_marker[i] - r_marker_imu * (pairs.omega_imu[i] - bias)).norm();
    if (huber_c > 0.0 && norm > huber_c) weight[i] = huber_c / norm;
    acc.add(pairs.omega_imu[i] - bias, pairs.omega_marker[i], weight[i]);
  }
  const LinearFitResult lin = solve_linear_fit(acc);
  if (!lin.ok || lin.condition_number > 1e8) {
    out.why = "the gyro scale cannot be determined from this motion (linear fit condition number " +
              std::to_string(lin.condition_number) + ")";
    return out;
  }
  const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(lin.r_tilde.transpose() * lin.r_tilde);
  if (!(eig.eigenvalues().minCoeff() > 0.0)) {
    out.why = "the gyro scale fit is singular";
    return out;
  }
  const Matrix3d p = eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().asDiagonal() * eig.eigenvectors().transpose();
  out.k = p.inverse();
  // Residual variance per component, and the regressors' information.
  Vector3d mean = Vector3d::Zero();
  Matrix3d outer = Matrix3d::Zero();
  double res = 0.0;
  double n = 0.0;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Vector3d x = pairs.omega_imu[i] - bias;
    mean += weight[i] * x;
    outer.noalias() += weight[i] * x * x.transpose();
    res += weight[i] * (pairs.omega_marker[i] - lin.r_tilde * x - lin.gyro_bias_rad_s).squaredNorm();
    n += weight[i];
  }
  mean /= n;
  const Matrix3d spread = outer - n * mean * mean.transpose();
  // Near-planar motion leaves a column of A to noise, and the polar split spreads it over all
  // of K: no check then (the rate about the weakest direction under a tenth of the strongest).
  const Eigen::SelfAdjointEigenSolver<Matrix3d> excitation(spread, Eigen::EigenvaluesOnly);
  if (!(excitation.eigenvalues()[0] > 0.01 * excitation.eigenvalues()[2])) {
    out.why = "the motion is too nearly planar to check the gyro scale";
    return out;
  }
  const double var = res / (3.0 * std::max(n - 4.0, 1.0)) * window_steps;
  const Vector3d a_var = var * spread.inverse().diagonal();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out.k_std(i, j) = i == j ? std::sqrt(a_var[j]) : 0.5 * std::sqrt(a_var[i] + a_var[j]);
  }
  out.ok = out.k.allFinite() && out.k_std.allFinite();
  return out;
}

// The largest departure of K from I, and its significance in sigmas.
void scale_departure(const ScaleFit& s, double* departure, double* sigmas) {
  *departure = 0.0;
  *sigmas = 0.0;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double d = std::abs(s.k(i, j) - (i == j ? 1.0 : 0.0));
      if (d > *departure) {
        *departure = d;
        *sigmas = s.k_std(i, j) > 0.0 ? d / s.k_std(i, j) : std::numeric_limits<double>::infinity();
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Step 8: assess (fit, observability, uncertainty).

void refuse(CalibrationResult* r, Status status, std::string message) {
  r->status = status;
  r->usable = false;
  r->message = std::move(message);
}

// judge_estimated_scale: an estimated K far from I is a failed fit too (automatic mode: nobody
// asked for K, so a K beyond any real gyro's error says the model is wrong, Eq. 41d).
// skip_excitation: the checks after the excitation's (for a result that the accelerometer may make
// usable where the gyro's excitation alone cannot).
void assess(const ObservabilityOptions& o, bool clock_estimated, bool judge_estimated_scale, CalibrationResult* r,
            bool skip_excitation = false) {
  char buf[700];
  const CalibrationDiagnostics& d = r->diagnostics;
  // A fit where most residuals are outliers explains nothing either.
  const double inlier_fraction =
      r->samples_used > 0 ? 1.0 - static_cast<double>(d.residuals_downweighted) / static_cast<double>(r->samples_used) : 0.0;
  if (!(d.explained_signal_variance >= o.min_explained_variance) || inlier_fraction < 0.5) {
    std::snprintf(buf, sizeof buf,
                  "the gyro and optical rates do not agree: the fit explains %.1f %% of the optical rates' variance "
                  "beyond their noise (residual %.3f rad/s where the noise of the two streams predicts %.3f); check "
                  "that both files hold the same recording, the time offset (beyond the searched range?), the units "
                  "(--gyro-unit) and the quaternion conventions (--quat-order, --invert-quaternions)",
                  100.0 * std::max(d.explained_signal_variance, 0.0), r->residual_rms_rad_s, d.predicted_noise_rms_rad_s);
    refuse(r, Status::poor_fit, buf);
    return;
  }
  const Excitation& e = d.excitation;
  const std::string weak_axis = describe_axis(e.axes_marker.col(0));
  if (!skip_excitation && (e.ratio < o.min_excitation_ratio || e.rms_rad_s[0] < o.min_excitation_rad_s)) {
    const Excitation& f = d.excitation_clock_fixed;
    const bool clock_trade = clock_estimated && f.ratio >= o.min_excitation_ratio && f.rms_rad_s[0] >= o.min_excitation_rad_s;
    if (clock_trade) {
      r->message = "the rotation about " + weak_axis +
                   " trades off against the clock offset: a time shift of the IMU looks like a turn about that axis in "
                   "this motion (as in coning, where the rate vector sweeps round it at a steady speed), so the two "
                   "cannot be separated (" + deg(e.rms_rad_s[0]) + " RMS left once the clock is free, " +
                   deg(f.rms_rad_s[0]) + " with it fixed); give --time-offset-s if the clocks are known, or record "
                   "motion whose speed varies";
    } else {
      r->message = "the rotation about " + weak_axis + " cannot be determined: the body turned away from that axis at only " +
                   deg(e.rms_rad_s[0]) + " RMS (vs " + deg(e.rms_rad_s[2]) +
                   " about the best axis), so an IMU turned about it would record the same; record rotation about "
                   "two other axes (tilt the body forwards/backwards and sideways, not only about " + weak_axis + ")";
    }
    r->status = Status::degenerate_motion;
    r->usable = false;
    return;
  }
  // K from the check, or the one estimated: far from I, it is no real gyro's error.
  if (r->gyro_scale_estimated ? judge_estimated_scale : d.gyro_scale_checked) {
    ScaleFit s;
    s.k = r->gyro_scale_estimated ? r->gyro_scale_matrix : d.gyro_scale_check;
    s.k_std = r->gyro_scale_estimated ? d.gyro_scale_std : d.gyro_scale_check_std;
    double departure = 0.0, sigmas = 0.0;
    scale_departure(s, &departure, &sigmas);
    if (departure > o.max_gyro_scale_departure && sigmas > 3.0) {
      std::snprintf(buf, sizeof buf,
                    "the gyro and optical rates differ by a scale or shape of up to %.1f %% (%.0f sigma; diagonal %.4f "
                    "%.4f %.4f), beyond any real gyro's error: the streams do not match as read. Check the units "
                    "(--gyro-unit), the quaternion conventions (--quat-order, --invert-quaternions) and that both files "
                    "hold the same recording",
                    100.0 * departure, sigmas, s.k(0, 0), s.k(1, 1), s.k(2, 2));
      refuse(r, Status::poor_fit, buf);
      return;
    }
  }
  int worst = 0;
  r->rotation_std_deg.maxCoeff(&worst);
  const double worst_std = r->rotation_std_deg[worst];
  if (!(worst_std <= o.max_rotation_std_deg)) {
    std::snprintf(buf, sizeof buf,
                  "the rotation is too uncertain: 1-sigma %.2f deg about marker %c (limit %.2f deg); a longer recording "
                  "with more rotation, or less noise, would determine it",
                  worst_std, "xyz"[worst], o.max_rotation_std_deg);
    refuse(r, Status::poorly_determined, buf);
    return;
  }
  if (clock_estimated) {
    const double local = std::sqrt(r->covariance(6, 6));
    if (!(local <= o.max_time_offset_std_s)) {
      std::snprintf(buf, sizeof buf,
                    "the clock offset is not determined: its 1-sigma is %.1f ms (limit %.1f ms), and a clock that "
                    "is not known turns the rotation; give --time-offset-s if the clocks are known, or record motion "
                    "with changes of speed",
                    local * 1e3, o.max_time_offset_std_s * 1e3);
      refuse(r, Status::poorly_determined, buf);
      return;
    }
  }
  // The 1-sigma about the weak axis itself (not about a marker axis).
  const Vector3d a = e.axes_marker.col(0);
  const double weak_std = std::sqrt(std::max(a.dot(r->covariance.topLeftCorner<3, 3>() * a), 0.0)) * 180.0 / M_PI;
  if (e.ratio < o.warn_excitation_ratio || worst_std > o.warn_rotation_std_deg) {
    std::snprintf(buf, sizeof buf, " (1-sigma about it %.2f deg, excitation %.2f of the best axis)", weak_std, e.ratio);
    r->warnings.push_back("weak excitation about " + weak_axis + buf +
                          ": more rotation about the other axes would improve the result");
  }
}

// Noise-aware share of the optical rates' variance that the fit explains (Eq. 43).
void explained_shares(const Pairs& pairs, const RefineResult& refined, double predicted_var, CalibrationDiagnostics* d) {
  Vector3d mean = Vector3d::Zero();
  for (const auto& w : pairs.omega_marker) mean += w;
  mean /= static_cast<double>(pairs.size());
  double spread = 0.0;
  for (const auto& w : pairs.omega_marker) spread += (w - mean).squaredNorm();
  // Over the inliers: the outliers that the Huber loss tolerates do not make a poor fit.
  const auto inliers = static_cast<double>(refined.residuals - refined.downweighted);
  const double residual_var = refined.inlier_rms_rad_s * refined.inlier_rms_rad_s;  // per axis
  const double spread_var = spread / (3.0 * static_cast<double>(pairs.size()));
  d->explained_variance = spread_var > 0.0 && inliers > 0.0 ? 1.0 - residual_var / spread_var : 0.0;
  if (residual_var <= predicted_var) {
    d->explained_signal_variance = 1.0;
  } else {
    const double signal = spread_var - predicted_var;
    d->explained_signal_variance = signal > 0.0 ? 1.0 - (residual_var - predicted_var) / signal : 0.0;
  }
}

// ---------------------------------------------------------------------------------------------

void fill_from_refined(const RefineResult& refined, CalibrationResult* result) {
  result->q_marker_imu = canonical(refined.q_marker_imu);
  result->gyro_bias_rad_s = refined.gyro_bias_rad_s;
  result->time_offset_s = refined.clock.offset_s;
  result->clock_drift_ppm = refined.clock.drift * 1e6;
  result->covariance = refined.covariance;
  result->residual_rms_rad_s = refined.residual_rms_rad_s;
  CalibrationDiagnostics& d = result->diagnostics;
  d.iterations = refined.iterations;
  d.residuals_downweighted = refined.downweighted;
  d.covariance_bandwidth_windows = refined.covariance_estimate.bandwidth_windows;
  d.covariance_dof = refined.covariance_estimate.dof;
  d.covariance_model_floor = refined.covariance_estimate.model_floor;
  d.covariance_dispersion = refined.covariance_estimate.dispersion;
  d.robust_sigma_rad_s = refined.residual_sigma_rad_s;
  if (result->gyro_scale_estimated) {
    const int ij[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    for (int e = 0; e < 6; ++e) {
      const double sd = std::sqrt(std::max(refined.covariance_full(8 + e, 8 + e), 0.0));
      d.gyro_scale_std(ij[e][0], ij[e][1]) = d.gyro_scale_std(ij[e][1], ij[e][0]) = sd;
    }
  }
}

void fill_sigmas(CalibrationResult* result, double offset_ambiguity_s) {
  result->diagnostics.time_offset_ambiguity_s = offset_ambiguity_s;
  for (int i = 0; i < 3; ++i) {
    result->rotation_std_deg[i] = std::sqrt(result->covariance(i, i)) * 180.0 / M_PI;
    result->gyro_bias_std_rad_s[i] = std::sqrt(result->covariance(3 + i, 3 + i));
  }
  result->time_offset_std_s = std::max(std::sqrt(result->covariance(6, 6)), offset_ambiguity_s);
  result->clock_drift_std_ppm = std::sqrt(result->covariance(7, 7)) * 1e6;
}

std::string candidate_list(const std::vector<double>& c) {
  std::string list;
  for (double v : c) list += (list.empty() ? "" : ", ") + std::to_string(static_cast<long>(std::lround(v * 1e3)));
  return list;
}

CalibrationResult calibrate_series(const ImuSeries& imu_in, const OrientationSeries& optical_in,
                                   const CalibrationOptions& options, bool from_markers,
                                   std::vector<std::string> warnings, const Matrix3d& frame_covariance);

// The default pipeline on the paper's inputs, with the user's clock options (the paper's own
// fit assumes the offset given and no drift) and no gyro scale, as the reference for the
// paper's sigma (Eq. 31a); empty, with the reason, when it gives no usable result.
std::optional<CalibrationResult> reference_fit(const ImuSeries& imu, const OrientationSeries& optical,
                                               const CalibrationOptions& options, std::string* why) {
  CalibrationOptions o = options;
  o.method = Method::standard;
  o.gyro_scale = GyroScaleMode::off;
  try {
    CalibrationResult r = calibrate_series(imu, optical, o, false, {}, Matrix3d::Zero());
    if (r.usable && r.covariance.topLeftCorner<6, 6>().allFinite()) return r;
    *why = std::string(status_name(r.status)) + ": " + r.message;
  } catch (const ConventionError& e) {
    *why = e.what();
  }
  return std::nullopt;
}

// The paper's pipeline (Eqs. 9, 15-18, 28-31), with the gyro sampled at the rate's instant.
CalibrationResult calibrate_paper(const ImuSeries& imu, const OrientationSeries& optical,
                                  const CalibrationOptions& options, CalibrationResult result) {
  CalibrationDiagnostics& d = result.diagnostics;
  RateOptions rate_options = options.rates;
  rate_options.method = RateMethod::forward_difference;
  const RateSeries rates = angular_velocity(optical, rate_options);
  d.rate_samples = rates.size();
  if (!rates.t_end_s.empty()) d.rate_window_s = rates.t_end_s[rates.size() / 2] - rates.t_start_s[rates.size() / 2];
  // The gyro at instants on the IMU clock: t_imu = t_optical - offset (the drift, if any, is
  // the user's to remove: the paper assumes one clock).
  auto pairs_at = [&](double shift_s) {
    std::vector<double> t_imu(rates.size());
    for (std::size_t k = 0; k < rates.size(); ++k) t_imu[k] = rates.time_s[k] + shift_s - options.time_offset_s;
    const std::vector<Vector3d> gyro = interpolate_gyro(imu, t_imu, options.gyro);
    Pairs pairs;
    for (std::size_t k = 0; k < rates.size(); ++k) {
      if (gyro[k].allFinite()) pairs.push(rates.omega_marker_rad_s[k], gyro[k], rates.time_s[k]);
    }
    return pairs;
  };
  const Pairs pairs = pairs_at(0.0);
  result.samples_used = pairs.size();
  const std::size_t min_samples = std::max<std::size_t>(options.observability.min_samples, 7);
  if (pairs.size() < min_samples) {
    refuse(&result, Status::insufficient_data,
           "only " + std::to_string(pairs.size()) + " rate samples where both streams are valid and overlap in time (need " +
               std::to_string(min_samples) + "); check the time offset and that both files cover the same motion");
    return result;
  }
  LinearFitAccumulator acc;
  for (std::size_t k = 0; k < pairs.size(); ++k) acc.add(pairs.omega_marker[k], pairs.omega_imu[k]);
  const LinearFitResult lin = solve_linear_fit(acc);
  d.linear_fit_condition_number = lin.condition_number;
  const Quaterniond q0 = lin.ok ? Quaterniond(nearest_rotation(lin.r_tilde).q.conjugate()) : Quaterniond::Identity();
  const Vector3d b0 = lin.ok ? lin.gyro_bias_rad_s : Vector3d::Zero();
  d.q_marker_imu_initial = canonical(q0);
  d.gyro_bias_initial_rad_s = b0;
  RefineSettings refine_options{options.refine};
  refine_options.min_lag_windows = 1;  // forward differences share one sample
  // Noise (Eq. 43): forward differences over one interval, the gyro sampled once, so that the
  // gyro's white noise per rate is its per-sample variance (the floor of Eq. 26c).
  d.optical_noise_rad = optical_noise_rad(optical);
  d.gyro_noise_rad_s = gyro_noise_rad_s(imu);
  refine_options.white_noise_floor = d.gyro_noise_rad_s * d.gyro_noise_rad_s;
  RefineResult refined = refine_rates(pairs.omega_marker, pairs.omega_imu, pairs.time_s, q0, b0, refine_options);
  refined.clock.offset_s = options.time_offset_s;
  fill_from_refined(refined, &result);
  // An honest sigma for the paper (Eq. 31a). Its error is mostly systematic, not noise: the
  // forward difference is the mean rate over [t_k, t_k+1] but is compared with the gyro at t_k,
  // half a sample early (a clock error that rotates the result, Eq. 37), and the chord of a
  // turning body is not its mean rate; and a clock offset other than the one given is an error
  // too. Its own sandwich takes those residuals for noise many times the real one, yet cannot
  // see what they do to the estimate. The default pipeline on the same orientation series has
  // none of them: its covariance plus the outer product of the two estimates' difference is the
  // paper's. Where the default gives no usable result, the paper's fit again with the gyro at the
  // intervals' midpoints (no lag) gives the noise's covariance, and the difference of the two
  // fits the lag's effect.
  struct Better {
    Quaterniond q_marker_imu;
    Vector3d gyro_bias_rad_s;
    Matrix8d covariance;
    CovarianceEstimate how;  // its covariance's diagnostics (the matrix itself unused)
  };
  std::string reference_message;
  const std::optional<CalibrationResult> reference = reference_fit(imu, optical, options, &reference_message);
  std::optional<Better> better;
  if (reference) {
    const CalibrationDiagnostics& rd = reference->diagnostics;
    better = Better{reference->q_marker_imu, reference->gyro_bias_rad_s, reference->covariance,
                    {Matrix14d::Zero(), rd.covariance_bandwidth_windows, rd.covariance_dof, rd.covariance_model_floor,
                     rd.covariance_dispersion}};
  } else if (const Pairs centred = pairs_at(0.5 * d.rate_window_s); centred.size() >= min_samples) {
    const RefineResult shifted = refine_rates(centred.omega_marker, centred.omega_imu, centred.time_s,
                                              refined.q_marker_imu, refined.gyro_bias_rad_s, refine_options);
    better = Better{shifted.q_marker_imu, shifted.gyro_bias_rad_s, shifted.covariance, shifted.covariance_estimate};
  }
  if (better) {
    Vector8d delta = Vector8d::Zero();
    delta.head<3>() = so3_log(better->q_marker_imu * refined.q_marker_imu.conjugate());
    delta.segment<3>(3) = better->gyro_bias_rad_s - refined.gyro_bias_rad_s;
    if (delta.allFinite() && better->covariance.topLeftCorner<6, 6>().allFinite()) {
      result.covariance.setZero();
      result.covariance.topLeftCorner<6, 6>() = (better->covariance + delta * delta.transpose()).topLeftCorner<6, 6>();
      d.covariance_bandwidth_windows = better->how.bandwidth_windows;
      d.covariance_dof = better->how.dof;
      d.covariance_model_floor = better->how.model_floor;
      d.covariance_dispersion = better->how.dispersion;
    }
  }
  if (reference) {
    // The paper assumes one clock, with the offset given: a clock the reference finds elsewhere
    // is an error of the paper's result (in its sigma), and the user can remove it.
    const double shift_s = reference->time_offset_s - options.time_offset_s;
    if (std::abs(shift_s) > std::max(3.0 * reference->time_offset_std_s, 1e-4) ||
        std::abs(reference->clock_drift_ppm) > 3.0 * reference->clock_drift_std_ppm) {
      char buf[400];
      std::snprintf(buf, sizeof buf,
                    "the default method finds the clocks apart (t_optical = t_imu + %.3f ms, drift %.2f ppm) where "
                    "the paper assumes %.3f ms and no drift: the paper's result carries that error, and its 1-sigma "
                    "includes it; --time-offset-s %.6f would remove the offset",
                    reference->time_offset_s * 1e3, reference->clock_drift_ppm, options.time_offset_s * 1e3,
                    reference->time_offset_s);
      result.warnings.push_back(buf);
    }
  } else {
    result.warnings.push_back("the default method gives no usable result on this recording (" + reference_message +
                              "): the paper's 1-sigma is its own fit's, with the known half-sample lag as a "
                              "systematic term, and does not cover the forward difference's other errors");
  }
  fill_sigmas(&result, 0.0);
  // Excitation from the gyro side (Eq. 32), as for the default.
  ExcitationAccumulator excitation;
  const Matrix3d r = result.q_marker_imu.toRotationMatrix();
  for (const auto& w : pairs.omega_imu) excitation.add(r * (w - result.gyro_bias_rad_s));
  d.excitation = excitation.compute();
  d.excitation_clock_fixed = d.excitation;
  const double t = std::max(d.rate_window_s, 1e-9);
  const double predicted = 2.0 * d.optical_noise_rad * d.optical_noise_rad / (t * t) + d.gyro_noise_rad_s * d.gyro_noise_rad_s;
  d.predicted_noise_rms_rad_s = std::sqrt(predicted);
  explained_shares(pairs, refined, predicted, &d);
  result.status = Status::converged;
  result.usable = true;
  assess(options.observability, false, false, &result);
  if (result.usable && !refined.converged) refuse(&result, Status::not_converged, refined.message);
  return result;
}

// The fit's information over its active parameters (H_xx) and against a gyro scale (H_xS),
// for the scale's budget (Eq. 41b) and its joint step (Eq. 41c).
struct ScaleBlocks {
  Index active;
  Eigen::MatrixXd hxx, hxs;
};

ScaleBlocks scale_blocks(const RefineResult& f, const RefineSettings& o) {
  ScaleBlocks out;
  out.active = {0, 1, 2, 3, 4, 5};
  if (o.estimate_offset) out.active.push_back(6);
  if (o.estimate_drift) out.active.push_back(7);
  const auto p = static_cast<Eigen::Index>(out.active.size());
  out.hxx.resize(p, p);
  out.hxs.resize(p, 6);
  for (Eigen::Index a = 0; a < p; ++a) {
    for (Eigen::Index b = 0; b < p; ++b) out.hxx(a, b) = f.information(out.active[a], out.active[b]);
    out.hxs.row(a) = f.scale_cross_information.row(out.active[a]);
  }
  return out;
}

// The scale's information with the fit's other parameters eliminated, H_SS - H_Sx H_xx^-1 H_xS
// (Eq. 41c), with H_xx^-1 itself; ok when H_xx factorises.
struct ScaleSchur {
  ScaleBlocks blocks;
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::MatrixXd hxx_inverse;
  bool ok = false;
};

ScaleSchur scale_schur(const RefineResult& f, const RefineSettings& o) {
  ScaleSchur out;
  out.blocks = scale_blocks(f, o);
  const Eigen::LDLT<Eigen::MatrixXd> hxx(out.blocks.hxx);
  if (hxx.info() != Eigen::Success) return out;
  out.hxx_inverse = hxx.solve(Eigen::MatrixXd::Identity(out.blocks.hxx.rows(), out.blocks.hxx.cols()));
  out.information = f.scale_information - out.blocks.hxs.transpose() * out.hxx_inverse * out.blocks.hxs;
  out.ok = out.information.allFinite();
  return out;
}

// S = K - I as its six elements (S11 S22 S33 S12 S13 S23), K's symmetric part.
Eigen::Matrix<double, 6, 1> scale_vector(const Matrix3d& k) {
  const Matrix3d s = 0.5 * (k + k.transpose()) - Matrix3d::Identity();
  return (Eigen::Matrix<double, 6, 1>() << s(0, 0), s(1, 1), s(2, 2), s(0, 1), s(0, 2), s(1, 2)).finished();
}

// The check's K as the six elements of S, with their 1-sigma.
void scale_elements(const ScaleFit& fit, Eigen::Matrix<double, 6, 1>* value, Eigen::Matrix<double, 6, 1>* sd) {
  *value = scale_vector(fit.k);
  *sd << fit.k_std(0, 0), fit.k_std(1, 1), fit.k_std(2, 2), fit.k_std(0, 1), fit.k_std(0, 2), fit.k_std(1, 2);
}

// What a gyro scale S = diag(variance) left in does to the fit's active parameters, G V G^T with
// G = -H^+ H_xS (Eq. 41b).
Eigen::MatrixXd scale_pull(const ScaleBlocks& blocks, const Eigen::Matrix<double, 6, 1>& variance) {
  const Eigen::MatrixXd g = -blocks.hxx.completeOrthogonalDecomposition().solve(blocks.hxs);
  return g * variance.asDiagonal() * g.transpose();
}

// Step 6d's decision (Eq. 41d): whether K is estimated, and why. Asked for (on, off), or
// (automatic) where the window pairs cannot check K = I, or check it too weakly to matter: there,
// in gait, a 0.3 % scale error moves the rotation by several of K = I's 1-sigma unseen. Not where
// the check sees K differ from I: on the real recordings a K estimated there gave halves 3-6
// sigma apart (a K fitted to real data takes up more than the gyro's scale), where K = I with the
// scale's budget keeps them within theirs.
struct ScaleDecision {
  bool estimate = false;
  std::string why;
};

ScaleDecision decide_gyro_scale(const RefineResult& f, const Pairs& pairs, const RefineSettings& settings,
                                double window_steps, const CalibrationOptions& options) {
  if (options.gyro_scale == GyroScaleMode::on) return {true, "estimated as asked (--gyro-scale on)"};
  if (options.gyro_scale == GyroScaleMode::off) return {false, "left at identity as asked (--gyro-scale off)"};
  const ScaleFit check = scale_from_pairs(pairs, f.gyro_bias_rad_s, window_steps + 1.0, f.q_marker_imu.toRotationMatrix(),
                                          settings.huber_threshold * f.residual_sigma_rad_s);
  // The check sees K only as well as its own 1-sigma: where that 1-sigma alone, pulled through
  // G, moves the rotation by more than 20 of the rotation's 1-sigma about some axis, a scale the
  // check cannot rule out would move the rotation unseen, and the check is blind in effect (gait
  // a little less planar than the limit: 62 and 331, and 1.0 and 1.9 deg off at 10 and 200 sigma
  // with K = I). Not at 1: on every real recording this ratio is 1.0-8.7, and a K estimated there
  // gave halves 1.5-2.2 RMS sigma apart.
  constexpr double kBlindCheck = 20.0;
  const ScaleSchur schur = scale_schur(f, settings);
  double blind = 0.0;
  if (check.ok) {
    Eigen::Matrix<double, 6, 1> value, sd;
    scale_elements(check, &value, &sd);
    const Eigen::MatrixXd pull = scale_pull(schur.blocks, sd.array().square().matrix());
    for (int i = 0; i < 3; ++i) {
      const double own = f.covariance(i, i);
      blind = std::max(blind, own > 0.0 ? std::sqrt(std::max(pull(i, i), 0.0) / own) : 0.0);
    }
    if (blind <= kBlindCheck) {
      return {false, "left at identity: the motion checks it (gyro_scale_check), and a scale error seen there joins "
                     "the 1-sigma (Eq. 41b)"};
    }
  }
  char why[200];
  if (check.ok) {
    std::snprintf(why, sizeof why, "the check's own 1-sigma of the scale would move the rotation by %.1f of its 1-sigma",
                  blind);
  } else {
    std::snprintf(why, sizeof why, "%s against identity", check.why.c_str());
  }
  // The joint fit must be able to tell K from the rest: each element's 1-sigma, from the Schur
  // complement scaled as the fit's own rotation covariance is to its information, under a third
  // of the departure that fails a fit. Motion too poor for that (one axis, coning, small tilts)
  // is judged with K = I, and refused there if degenerate.
  const double limit = options.observability.max_gyro_scale_departure / 3.0;
  double worst_sd = std::numeric_limits<double>::infinity();
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(schur.information);
  const double unscaled = schur.ok ? schur.hxx_inverse.topLeftCorner<3, 3>().trace() : 0.0;
  const double variance_per_information = unscaled > 0.0 ? f.covariance.topLeftCorner<3, 3>().trace() / unscaled : 0.0;
  if (schur.ok && ldlt.info() == Eigen::Success && ldlt.rcond() > 1e-12 && std::isfinite(variance_per_information) &&
      variance_per_information > 0.0) {
    const Eigen::Matrix<double, 6, 1> var =
        ldlt.solve(Eigen::Matrix<double, 6, 6>::Identity()).diagonal() * variance_per_information;
    if ((var.array() > 0.0).all() && var.allFinite()) worst_sd = std::sqrt(var.maxCoeff());
  }
  char buf[400];
  ScaleDecision out;
  out.estimate = worst_sd < limit;
  if (out.estimate) {
    std::snprintf(buf, sizeof buf,
                  "estimated: %s, where a scale error would move the rotation unseen; the joint fit determines it to "
                  "%.2f %% or better",
                  why, 100.0 * worst_sd);
  } else {
    std::snprintf(buf, sizeof buf, "left at identity: %s, and the joint fit would determine it only to %.2f %% (%.2f %% needed)",
                  why, 100.0 * worst_sd, 100.0 * limit);
  }
  out.why = buf;
  return out;
}

struct ClassAmbiguity {
  bool pending = false;
  std::string message;
};

// The default pipeline on prepared inputs.
CalibrationResult calibrate_series(const ImuSeries& imu_in, const OrientationSeries& optical_in,
                                   const CalibrationOptions& options, bool from_markers,
                                   std::vector<std::string> warnings, const Matrix3d& frame_covariance) {
  options.validate();
  CalibrationResult result;
  result.warnings = std::move(warnings);
  result.method = options.method;
  result.time_offset_s = options.time_offset_s;
  CalibrationDiagnostics& d = result.diagnostics;
  d.imu_samples = imu_in.size();
  d.optical_samples = optical_in.size();
  for (const auto& q : optical_in.q_world_marker) d.optical_missing += is_missing(q) ? 1 : 0;

  // Step 1: the inputs.
  PreparedImu prepared = prepare_imu(imu_in, options, &d);
  if (d.imu_samples_saturated > 0) {
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "%zu gyro samples sit at the sensor's range limit (a plateau of constant maximum magnitude): they and "
                  "the windows that contain them are left out; a gyro with a larger range would keep them",
                  d.imu_samples_saturated);
    result.warnings.push_back(buf);
  }
  if (options.method == Method::paper) return calibrate_paper(*prepared.series, optical_in, options, std::move(result));

  const ImuSeries* imu = prepared.series;
  const OrientationSeries* optical = &optical_in;
  OrientationSeries fixed_optical;

  // Step 2: rates. Step 3: the clock candidates (the user's offset, or the coarse search's).
  const double optical_span_s = optical_in.size() > 1 ? optical_in.time_s.back() - optical_in.time_s.front() : 0.0;
  if (optical_span_s > 0.0 && options.rates.window_s > 0.25 * optical_span_s) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the rate window (--rate-window-s) of %.6g s is longer than a quarter of the optical recording "
                  "(%.6g s): it would leave too few rate samples (default %.3g s)",
                  options.rates.window_s, optical_span_s, RateOptions{}.window_s);
    throw OptionsError(buf);
  }
  RateSeries rates = angular_velocity(*optical, options.rates);
  auto clock_candidates = [&](const RateSeries& rs) {
    std::vector<double> candidates = {options.time_offset_s};
    if (options.estimate_time_offset) {
      d.time_offset_search = search_time_offset(*imu, rs, options.time_offset_search);
      const TimeOffsetSearch& search = d.time_offset_search;
      if (search.found) {
        candidates = {search.offset_s};
        // Periodic motion, a weak peak, or a short recording: fit the best few peaks (Eq. 36).
        const bool short_recording = optical_span_s < options.time_offset_search.fit_all_peaks_below_s;
        if (search.ambiguous || search.weak || short_recording) candidates = search.candidates_s;
      }
    }
    return candidates;
  };
  std::vector<double> candidates = clock_candidates(rates);

  // Step 4: conventions, at the same candidates as the fit.
  ClassAmbiguity class_ambiguity;
  if (options.conventions != ConventionMode::off) {
    ConventionCheckOptions check_options;
    check_options.search = options.time_offset_search;
    check_options.offsets_s = candidates;
    const ConventionCheck check = check_conventions(*imu, *optical, from_markers, check_options);
    d.quaternion_class_unexplained_given = check.unexplained_given;
    d.quaternion_class_unexplained_other = check.unexplained_other;
    if (check.mistake) {
      const ConventionHypothesis& best = check.hypotheses[static_cast<std::size_t>(check.best)];
      if (options.conventions == ConventionMode::check || best.ambiguous) {
        throw ConventionError(check.message, best.gyro_scale != 1.0 ? ConventionError::Stream::imu
                                                                   : ConventionError::Stream::optical);
      }
      if (imu != &prepared.storage) {
        prepared.storage = *imu;
        imu = &prepared.storage;
      }
      fixed_optical = *optical;
      apply_convention(best, &prepared.storage, &fixed_optical);
      optical = &fixed_optical;
      result.warnings.push_back("applied --auto-conventions: " + check.message.substr(0, check.message.find("; give")) +
                                " (" + best.fix + ")");
      rates = angular_velocity(*optical, options.rates);
      candidates = clock_candidates(rates);
    } else if (check.class_better) {
      throw ConventionError(check.class_message, ConventionError::Stream::optical);
    } else if (check.class_ambiguous) {
      class_ambiguity = {true, check.class_message};
    }
  }
  for (const auto& w : d.time_offset_search.warnings) result.warnings.push_back(w);
  d.rate_samples = rates.size();
  if (!rates.t_end_s.empty()) d.rate_window_s = rates.t_end_s[rates.size() / 2] - rates.t_start_s[rates.size() / 2];
  const std::size_t min_samples = std::max<std::size_t>(options.observability.min_samples, 7);
  auto insufficient = [&](std::size_t have) {
    char spans[240] = "";
    if (imu->size() > 1 && optical->size() > 1) {
      std::snprintf(spans, sizeof spans,
                    " (the IMU covers %.6g..%.6g s on its clock, the optical recording %.6g..%.6g s on its own; "
                    "t_optical = t_imu + offset)",
                    imu->time_s.front(), imu->time_s.back(), optical->time_s.front(), optical->time_s.back());
    }
    refuse(&result, Status::insufficient_data,
           "only " + std::to_string(have) + " rate samples where both streams are valid and overlap in time (need " +
               std::to_string(min_samples) + "); check the time offset and that both files cover the same motion" + spans);
    return result;
  };

  // Steps 5-6: the closed-form start and the joint fit, from each candidate clock.
  ClockModel clock;
  if (!rates.time_s.empty()) clock.reference_time_s = 0.5 * (rates.time_s.front() + rates.time_s.back());
  RefineSettings refine_options{options.refine};
  refine_options.threads = resolve_threads(options.threads);
  const double window_steps =
      2.0 * static_cast<double>(central_half_window(*optical, options.rates)) / static_cast<double>(std::max<std::size_t>(rates.step, 1));
  // Windows 2h steps apart share one optical sample (Eq. 26b).
  refine_options.min_lag_windows = static_cast<std::size_t>(std::ceil(window_steps));
  // The gyro's own white noise is a floor under the covariance (Eq. 26c): per window, its
  // long-run variance is sigma_g^2 / (f_gyro dt_step).
  d.gyro_noise_rad_s = gyro_noise_rad_s(*imu);
  const double gyro_rate_hz = 1.0 / std::max(median_interval_s(imu->time_s), 1e-9);
  const double step_s = median_interval_s(optical->time_s) * static_cast<double>(std::max<std::size_t>(rates.step, 1));
  if (step_s > 0.0) {
    refine_options.white_noise_floor = d.gyro_noise_rad_s * d.gyro_noise_rad_s / (gyro_rate_hz * step_s);
  }
  const bool clock_estimated = options.estimate_time_offset;
  refine_options.estimate_offset = clock_estimated;
  refine_options.estimate_drift = clock_estimated && options.clock_drift != DriftMode::off;
  // A fit at each candidate clock. Candidates are compared under one robust sigma (the first's,
  // which *settings then holds): a few gross outliers must not decide which offset explains the
  // data. `used` gets the settings of each fit.
  auto fit_candidates = [&](const std::vector<double>& offsets, const RateSeries& windows, RefineSettings* settings,
                            std::vector<RefineSettings>* used, bool superseded = false) {
    std::vector<Fit> out;
    for (double offset : offsets) {
      clock.offset_s = offset;
      used->push_back(*settings);
      // One candidate: its fit keeps the gyro as it last integrated it, for the whitened fit.
      Fit fit = fit_from_clock(*imu, *optical, windows, clock, *settings, options.gyro, offsets.size() == 1,
                               superseded && offsets.size() == 1);
      if (settings->residual_sigma_rad_s <= 0.0 && fit.refined.residual_sigma_rad_s > 0.0) {
        settings->residual_sigma_rad_s = fit.refined.residual_sigma_rad_s;
      }
      out.push_back(std::move(fit));
    }
    return out;
  };
  // Several candidate offsets (periodic motion, a weak peak): each is first fitted for a few
  // iterations. One whose robust cost is then over twice the best one's cannot fit as well as it
  // (Eq. 36a asks for costs within a fraction of a per cent) and is not fitted in full; the others
  // are fitted exactly as without this screening: under the same first robust sigma, which the
  // screening found (a closed-form start's, the same however many iterations follow).
  // The screen runs on every k-th window (thinning_stride): a cost to a per cent is all it needs,
  // and on an hour of gait it was most of the run (9 of 16 s).
  if (candidates.size() > 1) {
    RefineSettings screen = refine_options;
    screen.max_iterations = 5;
    screen.with_covariance = false;
    std::vector<RefineSettings> unused;
    const std::size_t stride = thinning_stride(rates.size());
    const RateSeries sparse = stride > 1 ? every_kth(rates, stride) : RateSeries{};
    const std::vector<Fit> screened = fit_candidates(candidates, stride > 1 ? sparse : rates, &screen, &unused);
    std::vector<double> costs;
    for (const Fit& f : screened) {
      costs.push_back(f.pairs.size() >= min_samples && f.refined.robust_cost > 0.0
                          ? f.refined.robust_cost
                          : std::numeric_limits<double>::infinity());
    }
    const double best_cost = *std::min_element(costs.begin(), costs.end());
    if (std::isfinite(best_cost)) {
      std::vector<double> kept, dropped;
      for (std::size_t i = 0; i < candidates.size(); ++i) (costs[i] <= 2.0 * best_cost ? kept : dropped).push_back(candidates[i]);
      if (!dropped.empty()) {
        if (refine_options.residual_sigma_rad_s <= 0.0) refine_options.residual_sigma_rad_s = screen.residual_sigma_rad_s;
        result.warnings.push_back("the candidate offsets " + candidate_list(dropped) +
                                  " ms fit over twice as badly as the best after 5 iterations: not fitted in full");
        candidates = kept;
      }
    }
  }
  // A covariance is estimated only where it is used: the whitened fit (Step 6c) replaces the
  // ordinary fit's, which is then needed only to compare candidate offsets, or when the whitened
  // fit cannot be used (then the ordinary fit is repeated with it, the same fit to the last bit).
  const bool whitened_later = options.whiten;
  refine_options.with_covariance = !whitened_later || candidates.size() > 1;
  std::vector<RefineSettings> candidate_settings;
  std::vector<Fit> fits = fit_candidates(candidates, rates, &refine_options, &candidate_settings, whitened_later);
  std::size_t best = 0;
  for (std::size_t i = 1; i < fits.size(); ++i) {
    const bool enough = fits[i].pairs.size() >= min_samples;
    if (enough && (fits[best].pairs.size() < min_samples || fits[i].refined.robust_cost < fits[best].refined.robust_cost)) {
      best = i;
    }
  }
  for (const Fit& f : fits) {
    d.offset_candidates_s.push_back(f.refined.clock.offset_s);
    d.offset_candidate_costs.push_back(f.refined.robust_cost);
  }
  result.samples_used = fits[best].pairs.size();
  if (fits[best].pairs.size() < min_samples) return insufficient(fits[best].pairs.size());
  Fit fit = std::move(fits[best]);
  // The ordinary fit again, with its covariance (see above).
  bool ordinary_has_covariance = candidate_settings[best].with_covariance;
  std::function<RefineResult()> ordinary_with_covariance = [&, c = clock, s = candidate_settings[best],
                                                            offset = candidates[best]]() mutable {
    c.offset_s = offset;
    s.with_covariance = true;
    return fit_from_clock(*imu, *optical, rates, c, s, options.gyro).refined;
  };

  // Step 6a: candidates that fit as well (Eq. 36a). Their cost difference, in units of the
  // residual variance and of the windows' correlation length, is a chi-squared-like figure;
  // below 50 the data cannot prefer one. If such a candidate gives another rotation, the result
  // is not determined: the motion repeats.
  double offset_ambiguity = 0.0;
  std::string repeat_message;  // refused after the observability check, which may say more
  if (fits.size() > 1) {
    const double n = static_cast<double>(fit.refined.residuals);
    const double c0 = fit.refined.robust_cost;
    for (std::size_t i = 0; i < fits.size(); ++i) {
      if (i == best || fits[i].pairs.size() < min_samples) continue;
      const RefineResult& other = fits[i].refined;
      const double chi = c0 > 0.0 ? 3.0 * n * (other.robust_cost / c0 - 1.0) / std::max(window_steps, 1.0) : 0.0;
      if (!(chi < 50.0)) continue;
      const Vector3d dtheta = so3_log(other.q_marker_imu * fit.refined.q_marker_imu.conjugate());
      const Matrix3d c = fit.refined.covariance.topLeftCorner<3, 3>() + other.covariance.topLeftCorner<3, 3>();
      const double separation = std::abs(other.clock.offset_s - fit.refined.clock.offset_s);
      const double mahalanobis = c.allFinite() ? std::sqrt(std::max(dtheta.dot(c.ldlt().solve(dtheta)), 0.0)) : 0.0;
      char buf[500];
      if (mahalanobis > 3.0 && dtheta.norm() * 180.0 / M_PI > 0.01) {
        offset_ambiguity = std::max(offset_ambiguity, separation);
        std::snprintf(buf, sizeof buf,
                      "the motion repeats: clock offsets of %.1f ms and %.1f ms (%.3f s apart, the motion's period or "
                      "half of it) fit equally well but give rotations %.2f deg apart, so the rotation is not determined; "
                      "give --time-offset-s if the clocks are known, or record some motion that does not repeat",
                      fit.refined.clock.offset_s * 1e3, other.clock.offset_s * 1e3, separation, dtheta.norm() * 180.0 / M_PI);
        if (repeat_message.empty()) repeat_message = buf;
        continue;
      }
      offset_ambiguity = std::max(offset_ambiguity, separation);
      std::snprintf(buf, sizeof buf,
                    "the clock offsets %.1f ms and %.1f ms fit equally well (the motion repeats every %.3f s or so) and "
                    "give the same rotation: rotation and bias hold, but the offset is known only up to that period",
                    fit.refined.clock.offset_s * 1e3, other.clock.offset_s * 1e3, separation);
      result.warnings.push_back(buf);
    }
    std::string list = candidate_list(candidates);
    char buf[300];
    std::snprintf(buf, sizeof buf, "of the candidate offsets %s ms, %.1f ms fits best", list.c_str(),
                  fit.refined.clock.offset_s * 1e3);
    result.warnings.push_back(buf);
  }

  // Step 6b: the robust sigma came from the start (a coarse clock, Horn's rotation); taken again
  // at the solution, the Huber threshold is 3 sigma of the residuals the fit leaves (Eq. 27).
  if (refine_options.huber_threshold > 0.0 && options.refine.residual_sigma_rad_s <= 0.0 &&
      fit.refined.final_sigma_rad_s > 0.0 &&
      std::abs(fit.refined.final_sigma_rad_s / fit.refined.residual_sigma_rad_s - 1.0) > 0.1) {
    RefineSettings again = refine_options;
    again.residual_sigma_rad_s = fit.refined.final_sigma_rad_s;
    again.with_covariance = !whitened_later;
    auto refit = [&, start = fit.refined](const RefineSettings& settings) {
      GyroPrefix prefix = prefix_at(*imu, *optical, start.clock, start.gyro_bias_rad_s, options.gyro);
      return refine_increments(*imu, *optical, rates, start.clock, std::move(prefix), start.q_marker_imu,
                               start.gyro_bias_rad_s, settings, options.gyro);
    };
    fit.refined = refit(again);
    ordinary_has_covariance = again.with_covariance;
    ordinary_with_covariance = [refit, again]() mutable {
      again.with_covariance = true;
      return refit(again);
    };
    refine_options.residual_sigma_rad_s = again.residual_sigma_rad_s;
  }
  refine_options.with_covariance = true;  // every later fit's covariance is used

  const RateSeries* fit_windows = &rates;
  RateSeries increments;
  // Step 6c: the whitened fit (Eq. 45), from the ordinary fit's solution and with its
  // parameters, over windows between successive samples, whitened with the noise model that
  // their own residuals show there. The ordinary fit keeps the rate residuals, the excitation
  // and the fit checks, which are stated for rate windows. The gyro scale and the drift are then
  // decided on the whitened fit.
  RefineResult ordinary = fit.refined;
  // The gyro as the last accepted fit integrated it, for a later fit on the same samples (the
  // drift's); dropped where the gyro samples change (the scale's correction).
  GyroPrefix carried;
  // The whitened fit's noise model at a fit's solution (Eq. 45b), the gyro's white noise per
  // inter-sample window as its floor; *prefix: the gyro integrated at that clock and bias.
  auto measure_whitening = [&](const RefineResult& f, GyroPrefix* prefix) {
    const double dt = median_interval_s(optical->time_s);
    const double gyro_floor = d.gyro_noise_rad_s * d.gyro_noise_rad_s / std::max(dt * gyro_rate_hz, 1.0);
    // A prefix handed in (the ordinary fit's) is corrected from where it was integrated, or
    // integrated afresh there when it lies too far.
    if (prefix->source.gyro == nullptr) *prefix = prefix_at(*imu, *optical, f.clock, f.gyro_bias_rad_s, options.gyro);
    return measure_increment_noise(*imu, *optical, increments, f.clock, prefix, f.q_marker_imu, f.gyro_bias_rad_s,
                                   gyro_floor, options.gyro);
  };
  d.fit_weighting = "ordinary: the whitened fit was not asked for (--no-whiten)";
  if (options.whiten) {
    increments = successive_increments(*optical, options.rates);
    const RefineResult& f = fit.refined;
    GyroPrefix prefix = std::exchange(fit.prefix, GyroPrefix{});
    const IncrementNoise noise = measure_whitening(f, &prefix);
    // The noise model is measured from the windows' own residuals: under 350 windows (1.75 s at
    // 200 Hz) it is too uncertain (at 300, some recordings came out 4 sigma off on every axis), and
    // shorter recordings keep the ordinary fit, whose covariance has a floor for them (Eq. 26c).
    // From 400 (2 s) the whitened fit's 1-sigma holds where the ordinary fit's errs large (Eq. 45b).
    constexpr std::size_t kMinWhitenedWindows = 350;
    if (!noise.valid() || noise.windows < kMinWhitenedWindows) {
      d.fit_weighting = "ordinary: " + std::to_string(noise.windows) +
                        " successive-sample windows are too few to measure their noise (" +
                        std::to_string(kMinWhitenedWindows) + " needed)";
    } else {
      RefineSettings w = refine_options;
      w.whitening = noise;
      w.residual_sigma_rad_s = 0.0;  // the Huber sigma of the whitened residuals
      w.min_lag_windows = 1;
      w.white_noise_floor = 0.0;  // whitened, nothing telescopes
      RefineResult g = refine_increments(*imu, *optical, increments, f.clock, &prefix, f.q_marker_imu,
                                         f.gyro_bias_rad_s, w, options.gyro);
      const bool finite = g.covariance.topLeftCorner<3, 3>().allFinite();
      if (g.converged && finite && g.residuals >= min_samples) {
        fit.refined = std::move(g);
        carried = std::move(prefix);
        refine_options = w;
        fit_windows = &increments;
        d.fit_weighting = "whitened";
        d.whitened_windows = fit.refined.residuals;
        for (int i = 0; i < 3; ++i) {
          d.whitening_optical_noise_rad[i] = std::sqrt(std::max(noise.orientation(i, i), 0.0));
          d.whitening_gyro_noise_rad_s[i] = std::sqrt(std::max(noise.gyro(i, i), 0.0));
        }
      } else {
        d.fit_weighting = std::string("ordinary: the whitened fit ") +
                          (g.converged ? "could not see every rotation axis" : "did not converge: " + g.message);
      }
    }
  }
  if (carried.source.gyro == nullptr) carried = std::exchange(fit.prefix, GyroPrefix{});  // unwhitened: the ordinary fit's
  if (fit_windows == &rates && !ordinary_has_covariance) {
    // Iterated to every window's optimum where the first was only evaluated there (long
    // recordings): its figures and its convergence are then those of the fit reported.
    fit.refined = ordinary_with_covariance();
    ordinary = fit.refined;
  }
  // Step 6d: the gyro scale, one problem with rotation, bias and clock (Eq. 41c). At the fit's
  // solution the scale's Newton step, with the other parameters eliminated, is
  // dS = -(H_SS - H_Sx H_xx^+ H_xS)^-1 g_S; the gyro is corrected by K = K (I + dS) and the fit
  // moved on from where it was, until the step is far below the scale's own sigma. The last
  // pass gives the joint covariance of all 14 parameters.
  // Which fits K (Eq. 41d).
  const ScaleDecision scale_decision = decide_gyro_scale(fit.refined, fit.pairs, refine_options, window_steps, options);
  const bool estimate_scale = scale_decision.estimate;
  d.gyro_scale_decision = scale_decision.why;
  ImuSeries scaled_imu;
  Matrix3d k_scale = Matrix3d::Identity();
  if (estimate_scale) {
    carried = GyroPrefix{};
    Eigen::Matrix<double, 6, 1> scale_sd = Eigen::Matrix<double, 6, 1>::Zero();
    RefineSettings joint = refine_options;
    joint.scale_in_covariance = true;
    auto symmetric = [](const Eigen::Matrix<double, 6, 1>& v) {
      Matrix3d m;
      m << v[0], v[3], v[4], v[3], v[1], v[5], v[4], v[5], v[2];
      return m;
    };
    for (int iteration = 0; iteration < 10; ++iteration) {
      const RefineResult& f = fit.refined;
      const ScaleSchur schur = scale_schur(f, joint);
      const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(schur.information);
      if (!schur.ok || ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) {
        result.warnings.push_back("the gyro scale cannot be determined from this motion; it was not estimated");
        d.gyro_scale_decision = "left at identity: the joint fit cannot determine it from this motion";
        break;
      }
      const Eigen::Matrix<double, 6, 1> ds = -ldlt.solve(f.scale_score);
      const Eigen::Matrix<double, 6, 1> sd = ldlt.solve(Eigen::Matrix<double, 6, 6>::Identity()).diagonal().cwiseMax(0.0).cwiseSqrt() *
                                            std::max(f.residual_rms_rad_s, 1e-12);
      const bool small = (ds.cwiseAbs().array() <= 0.01 * sd.array() + 1e-9).all();
      scale_sd = sd;
      // Unasked, a first step far beyond any real gyro's error (3x the departure that fails a
      // fit; a 3 % scale's first step reached 6 %) is not followed: on small tilts whose rates
      // the optical noise swamps (40 s of +-3 deg, 200 Hz, 2e-3 rad) the joint fit ran from the
      // true K = I to a 130 % "scale" that the fit with K = I does not show.
      const double first_step = ds.cwiseAbs().maxCoeff();
      if (iteration == 0 && options.gyro_scale == GyroScaleMode::automatic &&
          !(first_step <= 3.0 * options.observability.max_gyro_scale_departure)) {
        char buf[400];
        std::snprintf(buf, sizeof buf,
                      "left at identity: the motion is too nearly planar to check it, and the joint fit's first step "
                      "(%.0f %%) is far beyond any real gyro's error, so it was not followed",
                      100.0 * first_step);
        d.gyro_scale_decision = buf;
        break;
      }
      // Settled after a step: the last fit already ran on this K, with the joint covariance.
      if (small && iteration > 0) break;
      if (!small) {
        k_scale = k_scale * (Matrix3d::Identity() + symmetric(ds));
        k_scale = 0.5 * (k_scale + k_scale.transpose());
      }
      // Correct the gyro with K (g' = K^-1 (g - b) + b) and fit on, with the joint covariance.
      const Matrix3d k_inv = k_scale.inverse();
      if (scaled_imu.time_s.empty()) scaled_imu.time_s = imu->time_s;
      scaled_imu.gyro_imu_rad_s.resize(imu->size());
      const Vector3d b = f.gyro_bias_rad_s;
      for (std::size_t i = 0; i < imu->size(); ++i) scaled_imu.gyro_imu_rad_s[i] = k_inv * (imu->gyro_imu_rad_s[i] - b) + b;
      GyroPrefix prefix = prefix_at(scaled_imu, *optical, f.clock, b, options.gyro);
      fit.refined = refine_increments(scaled_imu, *optical, *fit_windows, f.clock, std::move(prefix), f.q_marker_imu, b,
                                      joint, options.gyro);
      if (small) break;
    }
    if (!scaled_imu.time_s.empty()) {
      prepared.storage = std::move(scaled_imu);
      imu = &prepared.storage;
      refine_options = joint;
      result.gyro_scale_matrix = k_scale;
      result.gyro_scale_estimated = true;
      // Whitened: the noise model was measured with the scale error still in the gyro, where it
      // accumulates like noise (Eq. 45b); measured again on the corrected gyro, and fitted once
      // more, unless K is within 3 sigma of I or the rate error it removes, |S| times the RMS
      // rate, is under a tenth of the model's gyro noise per window (the model measured with it
      // is the same: on an hour of rich motion K = I +- 2e-5 is significant, yet changes nothing).
      const Eigen::Matrix<double, 6, 1> s_now = scale_vector(k_scale);
      double rate_square = 0.0;
      for (const Vector3d& w : fit.pairs.omega_imu) rate_square += (w - fit.refined.gyro_bias_rad_s).squaredNorm();
      const double rate_rms = fit.pairs.size() > 0 ? std::sqrt(rate_square / static_cast<double>(fit.pairs.size())) : 0.0;
      const bool scale_moved = (s_now.cwiseAbs().array() > 3.0 * scale_sd.array()).any() &&
                               s_now.cwiseAbs().maxCoeff() * rate_rms > 0.1 * d.whitening_gyro_noise_rad_s.minCoeff();
      if (fit_windows == &increments && scale_moved) {
        const RefineResult& f = fit.refined;
        GyroPrefix prefix;
        const IncrementNoise noise = measure_whitening(f, &prefix);
        if (noise.valid()) {
          RefineSettings again = refine_options;
          again.whitening = noise;
          again.residual_sigma_rad_s = 0.0;
          RefineResult g = refine_increments(*imu, *optical, increments, f.clock, std::move(prefix), f.q_marker_imu,
                                             f.gyro_bias_rad_s, again, options.gyro);
          if (g.converged && g.covariance.topLeftCorner<3, 3>().allFinite()) {
            fit.refined = std::move(g);
            refine_options = again;
            for (int i = 0; i < 3; ++i) d.whitening_gyro_noise_rad_s[i] = std::sqrt(std::max(noise.gyro(i, i), 0.0));
          }
        }
      }
    }
  }

  // Step 7: the drift, kept only where the data show it (Eq. 39a).
  const double span = rates.time_s.empty() ? 0.0 : rates.time_s.back() - rates.time_s.front();
  auto decide_drift = [&](const RefineResult& f, std::string* why) {
    const double drift = f.clock.drift;
    const double std = std::sqrt(f.covariance(7, 7));
    const double z = std > 0.0 ? std::abs(drift) / std : 0.0;
    char buf[300];
    const bool keep = options.clock_drift == DriftMode::on ||
                      (std::isfinite(z) && z >= options.drift_min_significance && std::abs(drift) * 0.5 * span >= 1e-6);
    if (options.clock_drift == DriftMode::on) {
      std::snprintf(buf, sizeof buf, "fitted as asked (--clock-drift on): %.2f ± %.2f ppm", drift * 1e6, std * 1e6);
    } else if (keep) {
      std::snprintf(buf, sizeof buf, "kept: %.2f ± %.2f ppm differs from 0 by %.1f sigma (at least %.1f needed)",
                    drift * 1e6, std * 1e6, z, options.drift_min_significance);
    } else {
      std::snprintf(buf, sizeof buf,
                    "left out: %.2f ± %.2f ppm is %.1f sigma from 0 (%.1f needed) or moves the clock by under 1 us; "
                    "reported as 0 ± %.2f ppm",
                    drift * 1e6, std * 1e6, z, options.drift_min_significance, std * 1e6);
    }
    *why = buf;
    d.clock_drift_measured_ppm = drift * 1e6;
    d.clock_drift_measured_std_ppm = std * 1e6;
    return keep;
  };
  if (refine_options.estimate_drift) {
    const bool keep = decide_drift(fit.refined, &d.clock_drift_decision);
    if (!keep) {
      // The drift left out is 0 +- sigma_delta, not 0 exactly (Eq. 39b): its uncertainty reaches
      // every parameter as in the fit with it, through their regression on it, s = C[:,7] / C77.
      const Matrix8d with_drift = fit.refined.covariance;
      RefineSettings without = refine_options;
      without.estimate_drift = false;
      ClockModel c = fit.refined.clock;
      c.drift = 0.0;
      without.residual_sigma_rad_s = fit.refined.residual_sigma_rad_s;
      GyroPrefix prefix = std::exchange(carried, GyroPrefix{});
      if (prefix.source.gyro == nullptr) prefix = prefix_at(*imu, *optical, c, fit.refined.gyro_bias_rad_s, options.gyro);
      fit.refined = refine_increments(*imu, *optical, *fit_windows, c, std::move(prefix), fit.refined.q_marker_imu,
                                      fit.refined.gyro_bias_rad_s, without, options.gyro);
      refine_options = without;
      const double var_drift = with_drift(7, 7);
      if (std::isfinite(var_drift) && var_drift > 0.0 && with_drift.col(7).allFinite()) {
        const Eigen::Matrix<double, 8, 1> s = with_drift.col(7) / var_drift;
        fit.refined.covariance += var_drift * s * s.transpose();
      }
    }
  } else if (clock_estimated) {
    d.clock_drift_decision = "not fitted (--clock-drift off)";
  }
  carried = GyroPrefix{};  // its memory back before the pairs' integration
  result.clock_drift_fitted = refine_options.estimate_drift;
  result.clock_reference_time_s = fit.refined.clock.reference_time_s;
  d.q_marker_imu_initial = canonical(fit.q0);
  d.gyro_bias_initial_rad_s = fit.b0;
  fill_from_refined(fit.refined, &result);
  // The rate windows' residuals, for people and for the fit checks (Eq. 43).
  result.samples_used = ordinary.residuals;
  result.residual_rms_rad_s = ordinary.residual_rms_rad_s;
  d.residuals_downweighted = ordinary.downweighted;
  d.robust_sigma_rad_s = ordinary.residual_sigma_rad_s;
  // The marker frame itself is known only as well as the cluster geometry (Eq. 6a).
  result.covariance.topLeftCorner<3, 3>() += frame_covariance;
  for (int i = 0; i < 3; ++i) d.marker_frame_std_deg[i] = std::sqrt(std::max(frame_covariance(i, i), 0.0)) * 180.0 / M_PI;
  fill_sigmas(&result, offset_ambiguity);

  // The gyro scale, checked on every fit (Eq. 41), with its 1-sigma, on pairs at the fitted
  // clock: those of the candidate's clock are misaligned wherever the clock moved since (a 20 ppm
  // drift over an hour shifts the ends by 36 ms, which read as a 1.4 % scale error).
  if (clock_estimated) {
    fit.pairs = window_pairs(prefix_at(*imu, *optical, fit.refined.clock, Vector3d::Zero(), options.gyro, false), rates);
  }
  const ScaleFit scale =
      scale_from_pairs(fit.pairs, result.gyro_bias_rad_s, window_steps + 1.0, result.q_marker_imu.toRotationMatrix(),
                       refine_options.huber_threshold * fit.refined.residual_sigma_rad_s);
  d.gyro_scale_checked = scale.ok;
  d.gyro_scale_check = scale.k;
  d.gyro_scale_check_std = scale.k_std;
  // A gyro scale error that the fit leaves in (K = I assumed) pulls the rotation by G s,
  // G = -H^+ H_xS (Eq. 41b): its square, less what the scale's own noise gives it (an unbiased
  // estimate of the true scale's square, never below 0), joins the covariance, so that the
  // 1-sigma covers what the scale does to the result. No gate: at 3 sigma (until December 2026)
  // the phones' 1.3 %, at 4 sigma in a whole recording but 2-3 in each half, entered no half.
  // Not where K is estimated, which removes it.
  if (scale.ok && !result.gyro_scale_estimated && options.scale_error_budget) {
    Eigen::Matrix<double, 6, 1> value, sd;
    scale_elements(scale, &value, &sd);
    const Eigen::Matrix<double, 6, 1> sigma_s = (value.array().square() - sd.array().square()).cwiseMax(0.0);
    if (sigma_s.any()) {
      const ScaleBlocks blocks = scale_blocks(fit.refined, refine_options);
      const Index& active = blocks.active;
      const auto p = static_cast<Eigen::Index>(active.size());
      const Eigen::MatrixXd extra = scale_pull(blocks, sigma_s);
      if (extra.allFinite()) {
        for (Eigen::Index a = 0; a < p; ++a) {
          for (Eigen::Index b = 0; b < p; ++b) result.covariance(active[a], active[b]) += extra(a, b);
        }
        fill_sigmas(&result, offset_ambiguity);
      }
    }
  }

  // Observability (Eq. 32a): the rotation block with bias and clock marginalised, and with the
  // clock held, from the fit's own information.
  Index nuisance = {3, 4, 5};
  const Index bias_only = nuisance;
  if (refine_options.estimate_offset) nuisance.push_back(6);
  if (refine_options.estimate_drift) nuisance.push_back(7);
  d.excitation = excitation_from_information(ordinary.information, nuisance, ordinary.residuals);
  d.excitation_clock_fixed = excitation_from_information(ordinary.information, bias_only, ordinary.residuals);

  // The noise the two streams predict in a window's residual (Eq. 43).
  d.optical_noise_rad = optical_noise_rad(*optical);
  const double t = std::max(d.rate_window_s, 1e-9);
  const double predicted = 2.0 * d.optical_noise_rad * d.optical_noise_rad / (t * t) +
                           d.gyro_noise_rad_s * d.gyro_noise_rad_s / std::max(t * gyro_rate_hz, 1.0);
  d.predicted_noise_rms_rad_s = std::sqrt(predicted);
  explained_shares(fit.pairs, ordinary, predicted, &d);

  // Step 8: assess. Degeneracy first: on a degenerate recording it is the reason, whether or
  // not Gauss-Newton settled.
  result.status = Status::converged;
  result.usable = true;
  const double dof_needed = options.observability.min_dof_per_parameter * (refine_options.estimate_drift ? 8.0 : 7.0);
  assess(options.observability, clock_estimated, options.gyro_scale == GyroScaleMode::automatic, &result);
  // The refusals besides the excitation's.
  auto later_gates = [&](CalibrationResult* r) {
    if (r->usable && d.covariance_dof < dof_needed && !d.covariance_model_floor &&
        fit.refined.residuals > refine_options.covariance.max_model_windows) {
      char buf[300];
      std::snprintf(buf, sizeof buf,
                    "the recording is too short to measure its own noise: %.1f effective degrees of freedom for %d "
                    "parameters; record longer",
                    d.covariance_dof, refine_options.estimate_drift ? 8 : 7);
      refuse(r, Status::insufficient_data, buf);
    }
    if (r->usable && !repeat_message.empty()) refuse(r, Status::degenerate_motion, repeat_message);
    if (r->usable && !ordinary.converged) refuse(r, Status::not_converged, ordinary.message);
  };
  later_gates(&result);
  // A result degenerate about one axis alone may become usable by the accelerometer (Eq. 65):
  // only if it would meet no other refusal.
  if (result.status == Status::degenerate_motion &&
      result.message.find("cannot be determined: the body turned away") != std::string::npos) {
    CalibrationResult probe = result;
    probe.status = Status::converged;
    probe.usable = true;
    probe.message.clear();
    assess(options.observability, clock_estimated, options.gyro_scale == GyroScaleMode::automatic, &probe, true);
    if (probe.status == Status::poorly_determined && probe.message.find("rotation is too uncertain") != std::string::npos) {
      probe.status = Status::converged;  // the accelerometer may narrow exactly that; checked again after it
      probe.usable = true;
      probe.message.clear();
    }
    later_gates(&probe);
    d.axis_degenerate_only = probe.usable;
  }
  if (result.usable && !scale.ok && !result.gyro_scale_estimated) {
    result.warnings.push_back(scale.why +
                              "; the gyro scale was not checked, and a scale error left in the gyro (an uncalibrated "
                              "MEMS gyro's 1-3 %) would move the rotation beyond its 1-sigma unseen: the result holds "
                              "only for a calibrated gyro" +
                              (options.gyro_scale == GyroScaleMode::off
                                   ? std::string("; --gyro-scale auto (the default) estimates the scale on such motion")
                                   : std::string("; the joint fit could not determine it either (--gyro-scale "
                                                 "off says the gyro is calibrated)")));
  }
  if (result.usable && scale.ok && !result.gyro_scale_estimated) {
    double departure = 0.0, sigmas = 0.0;
    scale_departure(scale, &departure, &sigmas);
    if (departure > options.observability.warn_gyro_scale_departure && sigmas > 3.0) {
      char buf[300];
      std::snprintf(buf, sizeof buf,
                    "the gyro looks mis-scaled or misaligned by up to %.2f %% (%.1f sigma; scale matrix diagonal %.4f %.4f "
                    "%.4f); that biases the rotation, and its pull is in the 1-sigma; --gyro-scale on removes it",
                    100.0 * departure, sigmas, scale.k(0, 0), scale.k(1, 1), scale.k(2, 2));
      result.warnings.push_back(buf);
    }
  }
  if (class_ambiguity.pending && !options.quaternion_class_known) {
    if (result.usable) throw ConventionError(class_ambiguity.message, ConventionError::Stream::optical);
    result.warnings.push_back(class_ambiguity.message);
  }
  return result;
}

// The last word on a usable result: every estimate and its 1-sigma is a number. Inputs within
// the series' limits cannot overflow the fit; were a NaN to arise anyway, it is refused here and
// never reported as usable.
CalibrationResult finite_or_refused(CalibrationResult r) {
  const bool finite = r.q_marker_imu.coeffs().allFinite() && r.gyro_bias_rad_s.allFinite() &&
                      std::isfinite(r.time_offset_s) && std::isfinite(r.clock_drift_ppm) &&
                      !r.rotation_std_deg.hasNaN() && !r.gyro_bias_std_rad_s.hasNaN() && !std::isnan(r.time_offset_std_s);
  if (r.usable && !finite) {
    refuse(&r, Status::not_converged, "the fit produced a value that is not a number (an internal fault; please report it)");
  }
  return r;
}

}  // namespace

// Eqs. (63)-(65): the accelerometer's information on the rotation. A result that the gyro alone
// left degenerate about one rotation axis becomes usable when the accelerometer determines that
// axis within the limit a usable result has.
static void add_accelerometer(const ImuSeries& imu, const OrientationSeries& orientation, const std::vector<Vector3d>& origin,
                              const CalibrationOptions& options, CalibrationResult* r) {
  if (options.accelerometer.mode == AccelerometerMode::off) {
    r->accelerometer.status = "off";
    return;
  }
  const bool axis_degenerate = r->status == Status::degenerate_motion && r->diagnostics.axis_degenerate_only;
  if (!r->usable && !axis_degenerate) {
    r->accelerometer.status = "not_run";
    r->accelerometer.message = "not run: the calibration is not usable for a reason the accelerometer cannot mend";
    return;
  }
  const std::string why = r->message;
  const Vector3d weak = r->diagnostics.excitation.axes_marker.col(0);  // the gyro's weakest axis
  Matrix3d before = r->covariance.topLeftCorner<3, 3>();
  const bool automatic = options.accelerometer.mode == AccelerometerMode::automatic;
  CalibrationResult gyro_only;  // auto: what stands where the accelerometer is left out
  if (automatic) gyro_only = *r;
  fit_accelerometer(imu, orientation, origin, options.accelerometer, r);
  if (r->accelerometer.status != "used") return;
  const double sd_before = before.allFinite() ? std::sqrt(std::max(weak.dot(before * weak), 0.0)) : HUGE_VAL;
  const double sd_after = std::sqrt(std::max(weak.dot(r->covariance.topLeftCorner<3, 3>() * weak), 0.0));
  // The gyro against the accelerometer (χ², Eq. 65a): where they disagree, a warning, and auto
  // keeps the gyro's result.
  AccelerometerFit& f = r->accelerometer;
  const double p = chi2_survival(f.consistency_chi2, f.consistency_dof);
  char buf[400];
  if (p < 1e-3) {
    std::snprintf(buf, sizeof buf,
                  "the accelerometer and the gyro disagree on the rotation (chi2 %.1f on %d dof, p %.1e): a lever arm "
                  "that is not rigid, a misaligned accelerometer, or optical positions of another point",
                  f.consistency_chi2, f.consistency_dof, p);
    if (automatic) {
      AccelerometerFit kept = f;
      *r = gyro_only;
      r->accelerometer = kept;
      r->accelerometer.status = "inconsistent";
      r->accelerometer.message = std::string(buf) + "; the gyro's result stands (auto)";
      return;
    }
    r->warnings.push_back(std::string("accelerometer: ") + buf);
  }
  if (automatic && !(sd_after <= sd_before / 1.1)) {
    AccelerometerFit kept = f;
    *r = gyro_only;
    r->accelerometer = kept;
    r->accelerometer.status = "not_needed";
    std::snprintf(buf, sizeof buf,
                  "not used (auto): the 1-sigma about the gyro's weakest axis would go from %.4f to %.4f deg, less than "
                  "10 %% narrower",
                  sd_before * 180.0 / M_PI, sd_after * 180.0 / M_PI);
    r->accelerometer.message = buf;
    return;
  }
  if (r->usable) return;
  // Only where the accelerometer itself determines the weak axis: its information there at least
  // that of the gyro (the 1-sigma divided by sqrt 2 or more), within the limit a usable result has.
  const double limit = options.observability.max_rotation_std_deg;
  if (p >= 1e-3 && r->rotation_std_deg.allFinite() && r->rotation_std_deg.maxCoeff() <= limit &&
      sd_after <= sd_before / std::sqrt(2.0)) {
    r->usable = true;
    r->status = Status::converged;
    r->message.clear();
    // Every check but the gyro's excitation, again, on the updated result (the rotation's and the
    // clock's 1-sigma limits).
    const bool clock_estimated = r->time_offset_std_s > 0.0;
    assess(options.observability, clock_estimated, options.gyro_scale == GyroScaleMode::automatic, r, true);
    if (!r->usable) {
      r->message = "with the accelerometer: " + r->message + "; without it: " + why;
      return;
    }
    std::snprintf(buf, sizeof buf, "the accelerometer determines what the gyro alone could not (1-sigma now %.3f %.3f %.3f deg): ",
                  r->rotation_std_deg.x(), r->rotation_std_deg.y(), r->rotation_std_deg.z());
    r->warnings.push_back(buf + why);
  } else {
    std::snprintf(buf, sizeof buf,
                  "; the accelerometer does not determine that axis either (1-sigma about it %.3f deg with it, %.3f without): "
                  "move the segment (translate it), not only turn it in one plane",
                  sd_after * 180.0 / M_PI, sd_before * 180.0 / M_PI);
    r->message += buf;
  }
}

// The principal 1-sigmas of the final rotation covariance, every source counted.
static void fill_observability(CalibrationResult* r) {
  Observability& o = r->diagnostics.observability;
  const Matrix3d c = r->covariance.topLeftCorner<3, 3>();
  if (!c.allFinite()) {
    o.std_deg.setConstant(std::numeric_limits<double>::infinity());
    o.weakest_std_deg_gyro_only = std::numeric_limits<double>::infinity();
    return;
  }
  const Eigen::SelfAdjointEigenSolver<Matrix3d> es(0.5 * (c + c.transpose()));
  for (int i = 0; i < 3; ++i) {
    o.std_deg[i] = std::sqrt(std::max(es.eigenvalues()[2 - i], 0.0)) * 180.0 / M_PI;
    o.axes_marker.col(i) = es.eigenvectors().col(2 - i);
  }
  o.accelerometer = r->accelerometer.status == "used";
  o.weakest_std_deg_gyro_only = o.std_deg[0];
  if (o.accelerometer) {  // the gyro alone's weakest 1-sigma, about its own weakest axis
    const Matrix3d& g = r->accelerometer.rotation_covariance_gyro;
    o.weakest_std_deg_gyro_only =
        g.allFinite() ? std::sqrt(std::max(Eigen::SelfAdjointEigenSolver<Matrix3d>(0.5 * (g + g.transpose())).eigenvalues().maxCoeff(), 0.0)) * 180.0 / M_PI
                      : std::numeric_limits<double>::infinity();
  }
}

// Eq. (56): q_earth_world once q_marker_imu is known, where the IMU holds an accelerometer.
static void add_world_frame(const ImuSeries& imu, const OrientationSeries& orientation, const CalibrationOptions& options,
                     CalibrationResult* r) {
  if (options.world.mode != WorldFrameMode::off && !imu.acc_imu_m_s2.empty() && !r->usable) {
    r->world.earth_frame = options.world.earth_frame;
    r->world.world_up = options.world.world_up;
    r->world.status = "not_run";
    r->world.message = "not estimated: the calibration is not usable";
    return;
  }
  Eigen::Matrix<double, 3, 5> rows;  // the rotation against [rotation, offset, drift]
  const int index[5] = {0, 1, 2, 6, 7};
  for (int k = 0; k < 5; ++k) rows.col(k) = r->covariance.block<3, 1>(0, index[k]);
  r->world = estimate_world_frame(imu, orientation, reference_alignment(*r), rows, r->gyro_bias_rad_s, options.world);
  if (r->world.status == "vertical_mismatch") r->warnings.push_back("q_earth_world: " + r->world.message);
}

CalibrationResult calibrate(const ImuSeries& imu, const OrientationSeries& optical, const CalibrationOptions& options) {
  check_series(imu);
  check_series(optical);
  CalibrationResult r = finite_or_refused(calibrate_series(imu, optical, options, false, {}, Matrix3d::Zero()));
  add_accelerometer(imu, optical, optical.origin_world_m, options, &r);
  fill_observability(&r);
  add_world_frame(imu, optical, options, &r);
  return r;
}

namespace {

// calibrate_markers; with `release`, the markers (markers_in itself) are given back once the
// cluster's orientation is known.
CalibrationResult markers_calibration(const ImuSeries& imu, const MarkerSeries& markers_in,
                                      const CalibrationOptions& options, ClusterOptions cluster, MarkerSeries* release) {
  check_series(imu);
  check_series(markers_in);
  std::vector<std::string> warnings;
  MarkerSeries subset;
  const MarkerSeries& seen = seen_markers(markers_in, "marker series", &warnings, &subset);
  check_cluster_geometry(seen);
  cluster.fit = options.method == Method::paper ? ClusterFit::triad : cluster.fit;
  cluster.threads = options.threads;
  MarkerSeries scaled;
  const MarkerSeries* markers = &seen;
  if (options.conventions != ConventionMode::off) {
    std::string why;
    const double factor = check_marker_scale(seen, &why);
    if (factor != 1.0) {
      if (options.conventions == ConventionMode::check) throw ConventionError(why, ConventionError::Stream::optical);
      scaled = seen;
      for (auto& p : scaled.positions_world_m) p *= factor;
      markers = &scaled;
      warnings.push_back("applied --auto-conventions: " + why.substr(0, why.find("; give")) + "; scaled to metres");
    }
  }
  const ClusterResult c = cluster_orientation(*markers, cluster);
  // The cluster origin's path, for the accelerometer (Eq. 63), before the markers are given back.
  const std::vector<Vector3d> origin =
      options.accelerometer.mode != AccelerometerMode::off && !imu.acc_imu_m_s2.empty()
          ? cluster_origin(*markers, c.orientation, c.geometry.p_marker_m)
          : std::vector<Vector3d>{};
  // Nothing below reads a marker: the copies, and the caller's series where it gave it up.
  subset = MarkerSeries{};
  scaled = MarkerSeries{};
  if (release != nullptr) *release = MarkerSeries{};
  CalibrationResult result =
      calibrate_series(imu, c.orientation, options, true, std::move(warnings), c.geometry.frame_covariance_rad2);
  add_accelerometer(imu, c.orientation, origin, options, &result);
  fill_observability(&result);
  add_world_frame(imu, c.orientation, options, &result);
  result.diagnostics.optical_frames_rejected = c.frames_rejected;
  result.diagnostics.marker_samples_dropped = c.markers_dropped;
  result.diagnostics.cluster_fit_rms_m = c.fit_rms_m;
  // Frames that do not fit the cluster's rigid geometry: a few are glitches the fit leaves out;
  // many are markers that swap labels (or several bodies), which also corrupt the geometry that
  // defines the frame: the result cannot be trusted, however well the rates then agree.
  // A frame counts when it is rejected whole or loses a marker sample to the fit (an upper bound).
  std::size_t tracked = 0;
  for (const auto& q : c.orientation.q_world_marker) tracked += is_missing(q) ? 0 : 1;
  const std::size_t frames = std::max<std::size_t>(1, tracked + c.frames_rejected);
  const std::size_t affected = std::min(frames, c.frames_rejected + c.markers_dropped);
  const double rejected = static_cast<double>(affected) / static_cast<double>(frames);
  if (rejected > 0.02) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "up to %zu of %zu frames (%.1f %%) do not fit the cluster's rigid geometry (%zu rejected, %zu marker "
                  "samples dropped; fit RMS %.2f mm): markers that swap labels, or markers of more than one body; "
                  "check the labelling (imualign info lists each marker's gaps) or choose the markers with --markers",
                  affected, frames, 100.0 * rejected, c.frames_rejected, c.markers_dropped, 1e3 * c.fit_rms_m);
    if (rejected > 0.2) {  // the cause of any other failure too: said first
      refuse(&result, Status::poor_fit, result.usable ? std::string(buf) : std::string(buf) + "; the fit then: " + result.message);
    } else if (result.usable) {
      result.warnings.push_back(buf);
    }
  }
  return finite_or_refused(std::move(result));
}

}  // namespace

CalibrationResult calibrate_markers(const ImuSeries& imu, const MarkerSeries& markers, const CalibrationOptions& options,
                                    ClusterOptions cluster) {
  return markers_calibration(imu, markers, options, std::move(cluster), nullptr);
}

CalibrationResult calibrate_markers(const ImuSeries& imu, MarkerSeries&& markers, const CalibrationOptions& options,
                                    ClusterOptions cluster) {
  return markers_calibration(imu, markers, options, std::move(cluster), &markers);
}

}  // namespace imualign
