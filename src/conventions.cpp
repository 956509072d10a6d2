// Convention mistakes from the data. docs/math.md Eq. (40).
#include "imualign/conventions.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "imualign/angular_velocity.h"
#include "imualign/gyro_integration.h"
#include "imualign/nearest_rotation.h"
#include "imualign/time_offset.h"

namespace imualign {
namespace {

constexpr double kCheckSpanS = 120.0;

OrientationSeries head(const OrientationSeries& o, double span_s) {
  OrientationSeries out;
  for (std::size_t i = 0; i < o.size() && o.time_s[i] - o.time_s.front() <= span_s; ++i) {
    out.time_s.push_back(o.time_s[i]);
    out.q_world_marker.push_back(o.q_world_marker[i]);
  }
  return out;
}

// Quick fit: offset from |omega|, gyro integrated over the rate windows, Horn; the explained share.
double quick_fit(const ImuSeries& imu, const OrientationSeries& optical) {
  const RateSeries rates = angular_velocity(optical, {});
  if (rates.size() < 20) return 0.0;
  const TimeOffsetSearch search = search_time_offset(imu, rates);
  const double offset = search.found ? search.offset_s : 0.0;
  std::vector<double> bp(optical.size());
  for (std::size_t i = 0; i < optical.size(); ++i) bp[i] = optical.time_s[i] - offset;
  const GyroPrefix prefix = integrate_gyro(imu, bp, Vector3d::Zero(), {}, false);
  std::vector<Vector3d> wm, wi;
  Quaterniond dq;
  Matrix3d jb;
  for (std::size_t k = 0; k < rates.size(); ++k) {
    if (!gyro_increment(prefix, rates.index_start[k], rates.index_end[k], &dq, &jb)) continue;
    wm.push_back(rates.omega_marker_rad_s[k]);
    wi.push_back(so3_log(dq) / (rates.t_end_s[k] - rates.t_start_s[k]));
  }
  if (wm.size() < 20) return 0.0;
  Vector3d mm = Vector3d::Zero(), mi = Vector3d::Zero();
  for (std::size_t k = 0; k < wm.size(); ++k) {
    mm += wm[k];
    mi += wi[k];
  }
  mm /= static_cast<double>(wm.size());
  mi /= static_cast<double>(wm.size());
  Matrix3d m = Matrix3d::Zero();
  for (std::size_t k = 0; k < wm.size(); ++k) m.noalias() += (wm[k] - mm) * (wi[k] - mi).transpose();
  const Matrix3d r = nearest_rotation(m).q.toRotationMatrix();
  // Residuals in the marker frame, against the optical rates' spread: robust medians, so that a
  // few outliers do not decide the hypothesis.
  std::vector<double> res, spread;
  for (std::size_t k = 0; k < wm.size(); ++k) {
    res.push_back((r * (wi[k] - mi) - (wm[k] - mm)).squaredNorm());
    spread.push_back((wm[k] - mm).squaredNorm());
  }
  auto median = [](std::vector<double> v) {
    auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
  };
  const double s = median(spread);
  return s > 0.0 ? 1.0 - median(res) / s : 0.0;
}

}  // namespace

void apply_convention(const ConventionHypothesis& h, ImuSeries* imu, OrientationSeries* optical) {
  if (h.gyro_scale != 1.0) {
    for (auto& g : imu->gyro_imu_rad_s) g *= h.gyro_scale;
  }
  if (optical == nullptr) return;
  for (auto& q : optical->q_world_marker) {
    if (is_missing(q)) continue;
    if (h.swap_order) q = quat_from_wxyz(q.z(), q.w(), q.x(), q.y());  // [w x y z] held [x y z w]
    if (h.invert) q = q.conjugate();
  }
}

ConventionCheck check_conventions(const ImuSeries& imu, const OrientationSeries& optical, bool from_markers) {
  ConventionCheck check;
  const double deg = M_PI / 180.0;
  check.hypotheses.push_back({"as given", "", 1.0, false, false, 0.0});
  check.hypotheses.push_back({"the gyro is in deg/s", "--gyro-unit deg/s", deg, false, false, 0.0});
  check.hypotheses.push_back({"the gyro is in rad/s", "--gyro-unit rad/s", 1.0 / deg, false, false, 0.0});
  if (!from_markers) {
    // Scalar-last and inverse readings give body rates that differ by a fixed rotation, so one
    // fit stands for both (Eq. 40).
    ConventionHypothesis h{"the quaternions are scalar-last (x, y, z, w) or the inverse (q_marker_world)",
                           "--quat-order xyzw or --invert-quaternions", 1.0, true, false, 0.0};
    h.ambiguous = true;
    check.hypotheses.push_back(h);
  }
  const OrientationSeries part = head(optical, kCheckSpanS);
  // The IMU samples that can meet this part within the default offset search range.
  ImuSeries imu_part;
  if (part.size() > 0) {
    const double margin = TimeOffsetSearchOptions{}.max_offset_s + 1.0;
    for (std::size_t k = 0; k < imu.size(); ++k) {
      if (imu.time_s[k] < part.time_s.front() - margin || imu.time_s[k] > part.time_s.back() + margin) continue;
      imu_part.time_s.push_back(imu.time_s[k]);
      imu_part.gyro_imu_rad_s.push_back(imu.gyro_imu_rad_s[k]);
    }
  }
  for (auto& h : check.hypotheses) {
    ImuSeries g = imu_part;
    OrientationSeries o = part;
    apply_convention(h, &g, &o);
    h.explained = quick_fit(g, o);
    // The data as given explain the motion: no alternative can be far better.
    if (&h == &check.hypotheses.front() && h.explained >= 0.98) {
      for (std::size_t i = 1; i < check.hypotheses.size(); ++i) check.hypotheses[i].explained = std::nan("");
      return check;
    }
  }
  for (std::size_t i = 1; i < check.hypotheses.size(); ++i) {
    if (check.hypotheses[i].explained > check.hypotheses[static_cast<std::size_t>(check.best)].explained) {
      check.best = static_cast<int>(i);
    }
  }
  const ConventionHypothesis& given = check.hypotheses[0];
  const ConventionHypothesis& best = check.hypotheses[static_cast<std::size_t>(check.best)];
  // A mistake: its correction leaves at least 10x less of the variance unexplained.
  check.mistake = check.best != 0 && best.explained > 0.9 && 1.0 - best.explained < 0.1 * (1.0 - given.explained);
  if (check.mistake) {
    char buf[600];
    if (best.ambiguous) {
      std::snprintf(buf, sizeof buf,
                    "%s, it seems: read as given the gyro explains %.0f %% of the optical rates, read either way %.1f %%. "
                    "The data cannot tell these two apart (their results differ by a fixed 90 deg rotation), so "
                    "nothing is applied automatically: check how your software exports quaternions, then give %s",
                    best.name.c_str(), 100.0 * std::max(given.explained, 0.0), 100.0 * best.explained,
                    best.fix.c_str());
    } else {
      std::snprintf(buf, sizeof buf,
                    "%s, it seems: read as given the gyro explains %.0f %% of the optical rates, read so %.1f %%; "
                    "give %s (or --auto-conventions to apply it)",
                    best.name.c_str(), 100.0 * std::max(given.explained, 0.0), 100.0 * best.explained,
                    best.fix.c_str());
    }
    check.message = buf;
  }
  return check;
}

double check_marker_scale(const MarkerSeries& markers, std::string* message) {
  // The median distance between the first two markers over frames where both are seen.
  std::vector<double> d;
  const std::size_t stride = std::max<std::size_t>(1, markers.frames() / 2000);
  for (std::size_t f = 0; f < markers.frames() && markers.markers() >= 2; f += stride) {
    const Vector3d a = markers.at(f, 0), b = markers.at(f, 1);
    if (a.allFinite() && b.allFinite()) d.push_back((a - b).norm());
  }
  if (d.empty()) return 1.0;
  auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  char buf[300];
  if (*mid > 3.0) {
    std::snprintf(buf, sizeof buf,
                  "the marker positions look like millimetres: markers %s and %s are %.0f m apart; give "
                  "--marker-unit mm (or --auto-conventions)",
                  markers.labels[0].c_str(), markers.labels[1].c_str(), *mid);
    *message = buf;
    return 1e-3;
  }
  if (*mid < 3e-3) {
    std::snprintf(buf, sizeof buf,
                  "the marker positions look like metres read as millimetres: markers %s and %s are %.3f mm apart; "
                  "give --marker-unit m (or --auto-conventions)",
                  markers.labels[0].c_str(), markers.labels[1].c_str(), *mid * 1e3);
    *message = buf;
    return 1e3;
  }
  return 1.0;
}

}  // namespace imualign
