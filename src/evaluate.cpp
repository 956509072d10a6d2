// Error metrics of an IMU orientation estimate against the optical reference (docs/math.md,
// "Judging an orientation estimate", Eqs. 51-55).
#include "imualign/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "imualign/errors.h"
#include "orientation_lookup.h"

namespace imualign {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;

// The error quaternion's signed heading (rad, about the earth's z), in (-pi, pi].
double signed_heading(const Quaterniond& q_error) {
  const double s = q_error.w() < 0.0 ? -1.0 : 1.0;
  return 2.0 * std::atan2(s * q_error.z(), s * q_error.w());
}

// One pass: the error quaternions of every estimate sample under one alignment.
struct ErrorSeries {
  std::vector<Quaterniond> q_error;  // missing_quat() where there is no reference
  std::vector<std::uint8_t> movement;
  std::size_t in_gaps = 0, outside = 0, estimate_missing = 0;
};

ErrorSeries error_series(const OrientationSeries& estimate, const OrientationSeries& optical,
                         const ReferenceAlignment& a, const std::vector<std::uint8_t>& mask, double max_gap_s) {
  ErrorSeries s;
  const std::size_t n = estimate.size();
  s.q_error.assign(n, missing_quat());
  s.movement.assign(n, mask.empty() ? 1 : 0);
  OrientationLookup lookup(optical, max_gap_s);
  const Quaterniond q_earth_world = a.q_earth_world.normalized();
  const Quaterniond q_marker_imu = a.q_marker_imu.normalized();
  for (std::size_t i = 0; i < n; ++i) {
    Quaterniond q_world_marker;
    std::size_t nearest = 0;
    const OrientationLookup::Found found = lookup.at(optical_time_s(a, estimate.time_s[i]), &q_world_marker, &nearest);
    if (found == OrientationLookup::Found::outside) {
      ++s.outside;
      s.movement[i] = 0;
      continue;
    }
    if (!mask.empty()) s.movement[i] = mask[nearest] != 0 ? 1 : 0;
    if (found == OrientationLookup::Found::gap) {
      ++s.in_gaps;
      continue;
    }
    const Quaterniond& q_est = estimate.q_world_marker[i];
    if (is_missing(q_est)) {
      ++s.estimate_missing;
      continue;
    }
    const Quaterniond q_ref = q_earth_world * q_world_marker.normalized() * q_marker_imu;
    Quaterniond e = q_est.normalized() * q_ref.normalized().conjugate();
    e.normalize();
    s.q_error[i] = e;
  }
  return s;
}

// Eq. (54): the circular mean of the signed heading error over the movement phase, and the
// circular spread about it (rad). NaN when no sample is compared.
void heading_offset(const ErrorSeries& s, double* mean_rad, double* spread_rad) {
  double sx = 0.0, sy = 0.0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < s.q_error.size(); ++i) {
    if (is_missing(s.q_error[i]) || s.movement[i] == 0) continue;
    const double h = signed_heading(s.q_error[i]);
    sx += std::cos(h);
    sy += std::sin(h);
    ++count;
  }
  if (count == 0) {
    *mean_rad = *spread_rad = std::numeric_limits<double>::quiet_NaN();
    return;
  }
  *mean_rad = std::atan2(sy, sx);
  const double r = std::min(1.0, std::hypot(sx, sy) / static_cast<double>(count));
  *spread_rad = std::sqrt(-2.0 * std::log(std::max(r, 1e-300)));
}

void remove_heading(ErrorSeries* s, double offset_rad) {
  const Quaterniond turn(Eigen::AngleAxisd(-offset_rad, Vector3d::UnitZ()));
  for (Quaterniond& e : s->q_error) {
    if (!is_missing(e)) e = (turn * e).normalized();
  }
}

// RMSE over one set: the movement phase, every compared sample, or a segment.
struct Rmse {
  std::size_t samples = 0;
  double total = 0.0, heading = 0.0, inclination = 0.0, total_max = 0.0;  // degrees
};

Rmse rmse_over(const ErrorSeries& s, const std::vector<std::uint8_t>& member) {
  Rmse r;
  double st = 0.0, sh = 0.0, si = 0.0;
  for (std::size_t i = 0; i < s.q_error.size(); ++i) {
    if (member[i] == 0 || is_missing(s.q_error[i])) continue;
    const ErrorAngles e = error_angles(s.q_error[i], Quaterniond::Identity());
    st += e.total_rad * e.total_rad;
    sh += e.heading_rad * e.heading_rad;
    si += e.inclination_rad * e.inclination_rad;
    r.total_max = std::max(r.total_max, e.total_rad * kDeg);
    ++r.samples;
  }
  if (r.samples == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    r.total = r.heading = r.inclination = r.total_max = nan;
    return r;
  }
  const double n = static_cast<double>(r.samples);
  r.total = std::sqrt(st / n) * kDeg;
  r.heading = std::sqrt(sh / n) * kDeg;
  r.inclination = std::sqrt(si / n) * kDeg;
  return r;
}

// Everything one alignment gives: the error series (heading offset removed when asked) and the
// RMSE of each set.
struct Pass {
  ErrorSeries series;
  double heading_offset_rad = std::numeric_limits<double>::quiet_NaN();
  double heading_spread_rad = std::numeric_limits<double>::quiet_NaN();
  std::vector<Rmse> rmse;
};

Pass run_pass(const OrientationSeries& estimate, const OrientationSeries& optical, const ReferenceAlignment& a,
              const std::vector<std::uint8_t>& mask, const std::vector<EvaluationSegment>& segments,
              const EvaluationOptions& options, double max_gap_s) {
  Pass p;
  p.series = error_series(estimate, optical, a, mask, max_gap_s);
  heading_offset(p.series, &p.heading_offset_rad, &p.heading_spread_rad);
  if (options.remove_heading_offset && std::isfinite(p.heading_offset_rad)) remove_heading(&p.series, p.heading_offset_rad);
  const std::size_t n = estimate.size();
  p.rmse.push_back(rmse_over(p.series, p.series.movement));
  p.rmse.push_back(rmse_over(p.series, std::vector<std::uint8_t>(n, 1)));
  for (const EvaluationSegment& g : segments) {
    std::vector<std::uint8_t> member(n, 0);
    for (std::size_t i = 0; i < n; ++i) member[i] = estimate.time_s[i] >= g.start_s && estimate.time_s[i] <= g.end_s;
    p.rmse.push_back(rmse_over(p.series, member));
  }
  return p;
}

ErrorFigures figures(const Rmse& r) {
  ErrorFigures f;
  f.samples = r.samples;
  f.total_rmse_deg = r.total;
  f.heading_rmse_deg = r.heading;
  f.inclination_rmse_deg = r.inclination;
  f.total_max_deg = r.total_max;
  return f;
}

ReferenceAlignment perturbed(const ReferenceAlignment& a, int parameter, double step) {
  ReferenceAlignment b = a;
  if (parameter < 3) {
    Vector3d d = Vector3d::Zero();
    d[parameter] = step;
    b.q_marker_imu = (so3_exp(d) * a.q_marker_imu).normalized();
  } else if (parameter == 3) {
    b.time_offset_s += step;
  } else if (parameter == 4) {
    b.clock_drift_ppm += step * 1e6;
  } else {
    Vector3d d = Vector3d::Zero();
    d[parameter - 5] = step;
    b.q_earth_world = (so3_exp(d) * a.q_earth_world).normalized();
  }
  return b;
}

}  // namespace

ReferenceAlignment reference_alignment(const CalibrationResult& c) {
  ReferenceAlignment a;
  a.q_marker_imu = c.q_marker_imu;
  a.time_offset_s = c.time_offset_s;
  a.clock_drift_ppm = c.clock_drift_ppm;
  a.clock_reference_time_s = c.clock_reference_time_s;
  const int index[5] = {0, 1, 2, 6, 7};  // rotation, offset, drift of [rotation, bias, offset, drift]
  for (int i = 0; i < 5; ++i) {
    for (int k = 0; k < 5; ++k) a.covariance(i, k) = c.covariance(index[i], index[k]);
  }
  if (c.world.status == "estimated") {
    a.q_earth_world = c.world.q_earth_world;
    a.covariance.bottomRightCorner<3, 3>() = c.world.covariance;
    a.covariance.block<3, 3>(5, 0) = c.world.cross_covariance_marker_imu;
    a.covariance.block<3, 3>(0, 5) = c.world.cross_covariance_marker_imu.transpose();
    a.covariance.block<3, 2>(5, 3) = c.world.cross_covariance_clock;
    a.covariance.block<2, 3>(3, 5) = c.world.cross_covariance_clock.transpose();
    a.heading_free = c.world.heading_source == "free";
  }
  return a;
}

double optical_time_s(const ReferenceAlignment& a, double t_imu_s) {
  // Eq. (34): t_imu = t_optical - tau - delta (t_optical - t_ref), solved for t_optical.
  const double delta = a.clock_drift_ppm * 1e-6;
  return (t_imu_s + a.time_offset_s - delta * a.clock_reference_time_s) / (1.0 - delta);
}

ErrorAngles error_angles(const Quaterniond& q_estimate, const Quaterniond& q_reference) {
  Quaterniond e = q_estimate.normalized() * q_reference.normalized().conjugate();
  e.normalize();
  const double w = std::abs(e.w()), z = std::abs(e.z());
  ErrorAngles r;
  r.total_rad = 2.0 * std::acos(std::clamp(w, 0.0, 1.0));                            // Eq. (52)
  r.heading_rad = 2.0 * std::atan2(z, w);                                             // Eq. (53)
  r.inclination_rad = 2.0 * std::acos(std::clamp(std::sqrt(w * w + z * z), 0.0, 1.0));
  return r;
}

EvaluationResult evaluate_orientation(const OrientationSeries& estimate, const OrientationSeries& optical,
                                      const ReferenceAlignment& alignment, const std::vector<std::uint8_t>& mask,
                                      const std::vector<EvaluationSegment>& segments, const EvaluationOptions& options) {
  if (!(options.max_gap_intervals >= 1.0) || !std::isfinite(options.max_gap_intervals)) {
    throw OptionsError("EvaluationOptions::max_gap_intervals must be a finite number >= 1");
  }
  if (!mask.empty() && mask.size() != optical.size()) {
    throw OptionsError("the movement mask has " + std::to_string(mask.size()) + " flags for " +
                       std::to_string(optical.size()) + " optical frames");
  }
  for (const EvaluationSegment& g : segments) {
    if (!std::isfinite(g.start_s) || !std::isfinite(g.end_s) || g.end_s < g.start_s) {
      throw OptionsError("segment '" + g.label + "' must have finite start_s <= end_s");
    }
  }
  if (!alignment.covariance.allFinite()) throw OptionsError("the alignment's covariance must be finite");
  if (alignment.heading_free && !options.remove_heading_offset) {
    throw OptionsError("the alignment's q_earth_world has a free heading (no usable magnetometer): its heading is "
                       "arbitrary, so that a heading error would be meaningless; set remove_heading_offset "
                       "(--remove-heading-offset) or give the world frame");
  }
  if (!(std::abs(alignment.clock_drift_ppm) < 1e5) || !std::isfinite(alignment.time_offset_s) ||
      !std::isfinite(alignment.clock_reference_time_s)) {
    throw OptionsError("the alignment's clock (offset, drift below 1e5 ppm, reference time) must be finite");
  }
  EvaluationResult r;
  r.movement_mask_given = !mask.empty();
  const double max_gap_s = options.max_gap_intervals * median_interval_s(optical.time_s) * (1.0 + 1e-9);
  Pass p = run_pass(estimate, optical, alignment, mask, segments, options, max_gap_s);
  r.time_s = estimate.time_s;
  r.movement = p.series.movement;
  r.in_gaps = p.series.in_gaps;
  r.outside = p.series.outside;
  r.estimate_missing = p.series.estimate_missing;
  const std::size_t n = estimate.size();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.total_deg.assign(n, nan);
  r.heading_deg.assign(n, nan);
  r.inclination_deg.assign(n, nan);
  for (std::size_t i = 0; i < n; ++i) {
    if (is_missing(p.series.q_error[i])) continue;
    const ErrorAngles e = error_angles(p.series.q_error[i], Quaterniond::Identity());
    r.total_deg[i] = e.total_rad * kDeg;
    r.heading_deg[i] = e.heading_rad * kDeg;
    r.inclination_deg[i] = e.inclination_rad * kDeg;
    ++r.compared;
  }
  if (r.compared == 0) {
    r.message = n == 0 ? "the estimate has no samples"
                : r.outside == n
                    ? "the estimate's time range does not overlap the optical recording's (after the clock offset)"
                    : "no estimate sample has an optical reference (every one falls in an optical gap or is missing)";
    return r;
  }
  r.ok = true;
  std::vector<ErrorFigures> out;
  for (const Rmse& m : p.rmse) out.push_back(figures(m));

  // Eq. (55): each RMSE's 1-sigma from the alignment's covariance, by central differences at
  // plus and minus one sigma of each parameter.
  if (options.propagate_uncertainty) {
    const Eigen::Matrix<double, 8, 8>& c = alignment.covariance;
    std::vector<Eigen::Matrix<double, 8, 3>> gradient(p.rmse.size(), Eigen::Matrix<double, 8, 3>::Zero());
    for (int k = 0; k < 8; ++k) {
      const double h = std::sqrt(std::max(c(k, k), 0.0));
      if (!(h > 0.0)) continue;
      const Pass up = run_pass(estimate, optical, perturbed(alignment, k, h), mask, segments, options, max_gap_s);
      const Pass down = run_pass(estimate, optical, perturbed(alignment, k, -h), mask, segments, options, max_gap_s);
      for (std::size_t s = 0; s < p.rmse.size(); ++s) {
        if (p.rmse[s].samples == 0) continue;
        gradient[s](k, 0) = (up.rmse[s].total - down.rmse[s].total) / (2.0 * h);
        gradient[s](k, 1) = (up.rmse[s].heading - down.rmse[s].heading) / (2.0 * h);
        gradient[s](k, 2) = (up.rmse[s].inclination - down.rmse[s].inclination) / (2.0 * h);
      }
    }
    for (std::size_t s = 0; s < p.rmse.size(); ++s) {
      if (p.rmse[s].samples == 0) continue;
      if (!gradient[s].allFinite()) {  // never a confident 0: the figure's uncertainty is unknown
        out[s].total_rmse_std_deg = out[s].heading_rmse_std_deg = out[s].inclination_rmse_std_deg = nan;
        continue;
      }
      const Eigen::Matrix3d v = gradient[s].transpose() * c * gradient[s];
      out[s].total_rmse_std_deg = std::sqrt(std::max(v(0, 0), 0.0));
      out[s].heading_rmse_std_deg = std::sqrt(std::max(v(1, 1), 0.0));
      out[s].inclination_rmse_std_deg = std::sqrt(std::max(v(2, 2), 0.0));
    }
  }
  r.movement_phase = out[0];
  r.all = out[1];
  for (std::size_t g = 0; g < segments.size(); ++g) r.segments.push_back({segments[g], out[2 + g]});
  if (options.remove_heading_offset) r.heading_offset_removed_deg = p.heading_offset_rad * kDeg;

  char buf[400];
  if (r.movement_mask_given && r.movement_phase.samples == 0) {
    r.warnings.push_back("no compared sample lies in the movement phase: its RMSE is empty");
  }
  if (r.in_gaps > 0) {
    std::snprintf(buf, sizeof buf, "%zu of %zu estimate samples fall in optical gaps (untracked frames) and are not compared",
                  r.in_gaps, n);
    r.warnings.push_back(buf);
  }
  if (r.outside > n / 10) {
    std::snprintf(buf, sizeof buf, "%zu of %zu estimate samples lie outside the optical recording", r.outside, n);
    r.warnings.push_back(buf);
  }
  const double offset_deg = p.heading_offset_rad * kDeg, spread_deg = p.heading_spread_rad * kDeg;
  if (!options.remove_heading_offset && std::abs(offset_deg) > 5.0 && spread_deg < std::abs(offset_deg) / 3.0) {
    std::snprintf(buf, sizeof buf,
                  "the heading error is nearly constant (%.1f deg, spread %.1f deg): the earth frame's heading against the "
                  "optical frame may be misaligned (q_earth_world); for 6D fusion, remove the heading offset",
                  offset_deg, spread_deg);
    r.warnings.push_back(buf);
  }
  return r;
}

}  // namespace imualign
