// The series' invariants, checked once at the library's entry (series.h).
#include "imualign/series.h"

#include <cmath>
#include <cstdio>

#include "imualign/errors.h"
#include "io/time_axis.h"

namespace imualign {
namespace {

// A series has samples, not rows: the messages name the sample (1-based) and its time, and the
// quantity's axis, after the series' name (a file's path when a loader checks it).
void check_time(const std::vector<double>& time_s, const std::string& name) {
  io::TimeAxis axis("", 0, true);
  try {
    for (std::size_t k = 0; k < time_s.size(); ++k) axis.check(static_cast<long>(k + 1), time_s[k]);
    axis.finish();
  } catch (const InputError& e) {
    throw InputError(name, 0, 0, "sample " + std::to_string(e.row()) + ": " + e.expected());
  }
}

void check_vectors(const std::vector<Vector3d>& v, const std::vector<double>& time_s, double limit, const std::string& name,
                   const char* quantity) {
  for (std::size_t k = 0; k < v.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      if (!(std::abs(v[k][i]) > limit)) continue;
      char buf[240];
      std::snprintf(buf, sizeof buf,
                    "sample %zu (t = %.6g s), %s %c: %.6g is beyond any %s (|value| <= %g in either unit the file may "
                    "hold): a corrupt sample",
                    k + 1, k < time_s.size() ? time_s[k] : 0.0, quantity, "xyz"[i], v[k][i], quantity, limit);
      throw InputError(name, 0, 0, buf);
    }
  }
}

void check_size(std::size_t have, std::size_t want, const std::string& name, const char* what) {
  if (have == want) return;
  throw InputError(name, 0, 0,
                   std::string(what) + ": " + std::to_string(have) + " values for " + std::to_string(want) + " samples");
}

}  // namespace

void check_series(const ImuSeries& imu, const std::string& name) {
  check_size(imu.gyro_imu_rad_s.size(), imu.size(), name, "gyro");
  if (!imu.acc_imu_m_s2.empty()) check_size(imu.acc_imu_m_s2.size(), imu.size(), name, "accelerometer");
  if (!imu.mag_imu.empty()) check_size(imu.mag_imu.size(), imu.size(), name, "magnetometer");
  check_time(imu.time_s, name);
  check_vectors(imu.gyro_imu_rad_s, imu.time_s, kMaxGyroValue, name, "gyro");
  check_vectors(imu.acc_imu_m_s2, imu.time_s, kMaxAccValue, name, "accelerometer");
  check_vectors(imu.mag_imu, imu.time_s, kMaxMagValue, name, "magnetometer");
}

void check_series(const OrientationSeries& optical, const std::string& name) {
  check_size(optical.q_world_marker.size(), optical.size(), name, "quaternions");
  check_time(optical.time_s, name);
  if (!optical.origin_world_m.empty()) {
    check_size(optical.origin_world_m.size(), optical.size(), name, "origin positions");
    for (std::size_t k = 0; k < optical.size(); ++k) {
      const Vector3d& p = optical.origin_world_m[k];
      if (!(p.array().abs() > kMaxMarkerValue).any() && (p.allFinite() || p.array().isNaN().all())) continue;
      char buf[200];
      std::snprintf(buf, sizeof buf, "origin position %.6g %.6g %.6g: expected metres within %g, or all three NaN (not tracked)",
                    p.x(), p.y(), p.z(), kMaxMarkerValue);
      throw InputError(name, 0, 0, "sample " + std::to_string(k + 1) + ": " + buf);
    }
  }
  for (std::size_t k = 0; k < optical.size(); ++k) {
    const Quaterniond& q = optical.q_world_marker[k];
    if (!q.coeffs().allFinite()) continue;  // missing
    if (!(std::abs(q.norm() - 1.0) <= 1e-3)) {
      char buf[120];
      std::snprintf(buf, sizeof buf, "quaternion of norm %.6g, expected a unit quaternion or missing (NaN)", q.norm());
      throw InputError(name, 0, 0, "sample " + std::to_string(k + 1) + ": " + buf);
    }
  }
}

void check_series(const MarkerSeries& markers, const std::string& name) {
  check_size(markers.positions_world_m.size(), markers.frames() * markers.markers(), name, "marker positions");
  for (std::size_t i = 0; i < markers.markers(); ++i) {
    for (std::size_t j = i + 1; j < markers.markers(); ++j) {
      if (markers.labels[i] == markers.labels[j]) {
        throw InputError(name, 0, 0, "marker '" + markers.labels[i] + "' is named twice: a cluster needs distinct markers");
      }
    }
  }
  check_time(markers.time_s, name);
  const std::size_t m = markers.markers();
  for (std::size_t k = 0; k < markers.positions_world_m.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      const double v = markers.positions_world_m[k][i];
      if (!(std::abs(v) > kMaxMarkerValue)) continue;
      char buf[240];
      std::snprintf(buf, sizeof buf,
                    "frame %zu (t = %.6g s), marker %s %c: %.6g is beyond any marker position (|value| <= %g in either "
                    "unit the file may hold): a corrupt sample",
                    k / m + 1, markers.time_s[k / m], markers.labels[k % m].c_str(), "xyz"[i], v, kMaxMarkerValue);
      throw InputError(name, 0, 0, buf);
    }
  }
}

}  // namespace imualign
