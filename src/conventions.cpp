// Convention mistakes from the data. docs/math.md Eq. (40).
#include "conventions.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "angular_velocity.h"
#include "gyro_integration.h"
#include "nearest_rotation.h"
#include "time_offset.h"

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

struct QuickFit {
  double explained = 0.0;  // 1 - median|r|^2 / median|omega - mean|^2
  double effective_windows = 0.0;  // windows / window length in steps: roughly independent ones
};

// Quick fit at each candidate offset: gyro integrated over the rate windows, Horn; the best
// explained share over the candidates.
QuickFit quick_fit(const ImuSeries& imu, const OrientationSeries& optical, const ConventionCheckOptions& options) {
  QuickFit best;
  const RateSeries rates = angular_velocity(optical, {});
  if (rates.size() < 20) return best;
  std::vector<double> offsets = options.offsets_s;
  if (offsets.empty()) {
    const TimeOffsetSearch search = search_time_offset(imu, rates, options.search);
    offsets = search.found ? search.candidates_s : std::vector<double>{0.0};
  }
  const double window_steps = 2.0 * central_half_window(optical, {}) + 1.0;
  for (double offset : offsets) {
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
    if (wm.size() < 20) continue;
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
    const double explained = s > 0.0 ? 1.0 - median(res) / s : 0.0;
    if (best.effective_windows == 0.0 || explained > best.explained) {
      best.explained = explained;
      best.effective_windows = static_cast<double>(wm.size()) / window_steps;
    }
  }
  return best;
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

ConventionCheck check_conventions(const ImuSeries& imu, const OrientationSeries& optical, bool from_markers,
                                  const ConventionCheckOptions& options) {
  ConventionCheck check;
  const double deg = M_PI / 180.0;
  check.hypotheses.push_back({"as given", "", 1.0, false, false, 0.0});
  check.hypotheses.push_back({"the gyro is in deg/s", "--gyro-unit deg/s", deg, false, false, 0.0});
  check.hypotheses.push_back({"the gyro is in rad/s", "--gyro-unit rad/s", 1.0 / deg, false, false, 0.0});
  if (!from_markers) {
    // Scalar-last and inverse readings give body rates that differ by a fixed rotation, so one
    // fit stands for both (Eq. 40); the inverse keeps |omega|, and with it the offset candidates.
    ConventionHypothesis h{"the quaternions are scalar-last (x, y, z, w) or the inverse (q_marker_world)",
                           "--quat-order xyzw or --invert-quaternions", 1.0, false, true, 0.0};
    h.ambiguous = true;
    check.hypotheses.push_back(h);
  }
  const OrientationSeries part = head(optical, kCheckSpanS);
  // The IMU samples that can meet this part at any of the offsets tried.
  ImuSeries imu_part;
  if (part.size() > 0) {
    double margin = options.search.max_offset_s + 1.0;
    for (double o : options.offsets_s) margin = std::max(margin, std::abs(o) + 1.0);
    for (std::size_t k = 0; k < imu.size(); ++k) {
      if (imu.time_s[k] < part.time_s.front() - margin || imu.time_s[k] > part.time_s.back() + margin) continue;
      imu_part.time_s.push_back(imu.time_s[k]);
      imu_part.gyro_imu_rad_s.push_back(imu.gyro_imu_rad_s[k]);
    }
  }
  QuickFit given_fit;
  for (auto& h : check.hypotheses) {
    const bool is_given = &h == &check.hypotheses.front();
    const bool is_class = h.invert || h.swap_order;
    // The data as given explain the motion: no other gyro unit can be far better. The other
    // quaternion class is always fitted (Eq. 40a): on small or near-planar motion it fits
    // almost as well as the right one.
    if (!is_given && !is_class && given_fit.explained >= 0.98) {
      h.explained = std::nan("");
      continue;
    }
    ImuSeries g = imu_part;
    OrientationSeries o = part;
    apply_convention(h, &g, &o);
    const QuickFit fit = quick_fit(g, o, options);
    h.explained = fit.explained;
    if (is_given) given_fit = fit;
  }
  for (std::size_t i = 1; i < check.hypotheses.size(); ++i) {
    const double e = check.hypotheses[i].explained;
    if (!std::isnan(e) && e > check.hypotheses[static_cast<std::size_t>(check.best)].explained) {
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
                    "%s, it seems: read as given the gyro explains %.1f %% of the optical rates, read either way %.1f %%. "
                    "The data cannot tell these two apart (their results differ by a fixed 90 deg rotation), so "
                    "nothing is applied automatically: check how your software exports quaternions, then give %s",
                    best.name.c_str(), 100.0 * std::max(given.explained, 0.0), 100.0 * best.explained,
                    best.fix.c_str());
    } else {
      std::snprintf(buf, sizeof buf,
                    "%s, it seems: read as given the gyro explains %.1f %% of the optical rates, read so %.1f %%; "
                    "give %s (or --auto-conventions to apply it)",
                    best.name.c_str(), 100.0 * std::max(given.explained, 0.0), 100.0 * best.explained,
                    best.fix.c_str());
    }
    check.message = buf;
  }
  if (!from_markers && !check.mistake) {
    // The two quaternion classes (Eq. 40a): as given must fit decisively better than the other,
    // by more than the noise in the two shares allows (about 6 / sqrt(effective windows),
    // relative, for medians of roughly independent windows).
    const ConventionHypothesis& other = check.hypotheses.back();
    check.unexplained_given = std::max(1.0 - given.explained, 0.0);
    check.unexplained_other = std::max(1.0 - other.explained, 0.0);
    const double margin = 1.0 + 6.0 / std::sqrt(std::max(given_fit.effective_windows, 1.0));
    const double ug = check.unexplained_given, uo = check.unexplained_other;
    const bool both_perfect = ug < 1e-9 && uo < 1e-9;
    char buf[700];
    if (both_perfect || (uo <= ug * margin && ug <= uo * margin)) {
      check.class_ambiguous = true;
      std::snprintf(buf, sizeof buf,
                    "the quaternions' direction cannot be told from this motion: read as given the gyro leaves %.3g %% "
                    "of the optical rates unexplained, read as the other class (%s) %.3g %%, within what the noise "
                    "allows; the two readings give rotations up to 180 deg apart. Check how your software exports "
                    "quaternions (q_world_marker, scalar first); if it is known, give --quaternions-verified (with "
                    "--quat-order or --invert-quaternions as needed), or record rotation about all three axes",
                    100.0 * ug, other.fix.c_str(), 100.0 * uo);
      check.class_message = buf;
    } else if (uo * margin < ug) {
      check.class_better = true;
      std::snprintf(buf, sizeof buf,
                    "%s, it seems: read as given the gyro leaves %.3f %% of the optical rates unexplained, read the other "
                    "way %.3f %%; check how your software exports quaternions, then give %s (nothing is applied "
                    "automatically: the two flags give results 90 deg apart)",
                    other.name.c_str(), 100.0 * ug, 100.0 * uo, other.fix.c_str());
      check.class_message = buf;
    }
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
