// The series' invariants, checked once at the library's entry (series.h).
#include "imualign/series.h"

#include <cmath>
#include <cstdio>

#include "imualign/errors.h"
#include "io/time_axis.h"

namespace imualign {
namespace {

void check_time(const std::vector<double>& time_s, const std::string& name) {
  io::TimeAxis axis(name + " (row = sample)", 0, true);
  for (std::size_t k = 0; k < time_s.size(); ++k) axis.check(static_cast<long>(k + 1), time_s[k]);
  axis.finish();
}

void check_vectors(const std::vector<Vector3d>& v, double limit, const std::string& name, const char* quantity) {
  for (std::size_t k = 0; k < v.size(); ++k) {
    for (int i = 0; i < 3; ++i) io::within(v[k][i], limit, name + " (row = sample)", static_cast<long>(k + 1), i + 1, quantity);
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
  check_vectors(imu.gyro_imu_rad_s, kMaxGyroValue, name, "gyro");
  check_vectors(imu.acc_imu_m_s2, kMaxAccValue, name, "accelerometer");
  check_vectors(imu.mag_imu, kMaxMagValue, name, "magnetometer");
}

void check_series(const OrientationSeries& optical, const std::string& name) {
  check_size(optical.q_world_marker.size(), optical.size(), name, "quaternions");
  check_time(optical.time_s, name);
  for (std::size_t k = 0; k < optical.size(); ++k) {
    const Quaterniond& q = optical.q_world_marker[k];
    if (!q.coeffs().allFinite()) continue;  // missing
    if (!(std::abs(q.norm() - 1.0) <= 1e-3)) {
      char buf[120];
      std::snprintf(buf, sizeof buf, "quaternion of norm %.6g, expected a unit quaternion or missing (NaN)", q.norm());
      throw InputError(name + " (row = sample)", static_cast<long>(k + 1), 0, buf);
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
      io::within(markers.positions_world_m[k][i], kMaxMarkerValue, name + " (row = frame, column = marker x/y/z)",
                 static_cast<long>(k / m + 1), static_cast<long>(3 * (k % m)) + i + 1, "marker position");
    }
  }
}

}  // namespace imualign
