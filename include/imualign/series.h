// The recordings the stages pass to each other. All times in seconds, all rates in rad/s,
// all positions in metres. A missing sample is NaN (never dropped, never guessed).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "imualign/quaternion.h"

namespace imualign {

/// Gyroscope (and optional accelerometer/magnetometer) samples on the IMU clock.
/// Invariant: time_s strictly increasing; gyro_imu_rad_s.size() == time_s.size();
/// acc/mag either empty or of the same size.
struct ImuSeries {
  std::vector<double> time_s;             ///< IMU clock (s).
  std::vector<Vector3d> gyro_imu_rad_s;   ///< Angular velocity in the IMU frame (rad/s); NaN = missing.
  std::vector<Vector3d> acc_imu_m_s2;     ///< Optional specific force (m/s²).
  std::vector<Vector3d> mag_imu;          ///< Optional magnetic field (any unit).
  std::size_t size() const { return time_s.size(); }
};

/// Cluster orientation on the optical clock. Invariant: time_s strictly increasing.
struct OrientationSeries {
  std::vector<double> time_s;               ///< Optical clock (s).
  std::vector<Quaterniond> q_world_marker;  ///< Unit quaternions; missing_quat() = not tracked.
  /// The marker frame's origin in the world (m), per sample, where the file gives it (a rigid
  /// body's position: BROAD's opt_pos); NaN = not tracked. Empty when not given. Only the
  /// accelerometer's part uses it (docs/math.md Eq. 63).
  std::vector<Vector3d> origin_world_m;
  std::size_t size() const { return time_s.size(); }
};

/// Raw marker trajectories on the optical clock, frame-major.
/// Invariant: positions_world_m.size() == time_s.size() * labels.size().
struct MarkerSeries {
  std::vector<double> time_s;                 ///< Optical clock (s).
  std::vector<std::string> labels;            ///< One per marker, unique.
  std::vector<Vector3d> positions_world_m;    ///< [frame * labels.size() + marker], NaN = occluded.
  std::size_t frames() const { return time_s.size(); }
  std::size_t markers() const { return labels.size(); }
  const Vector3d& at(std::size_t frame, std::size_t marker) const {
    return positions_world_m[frame * labels.size() + marker];
  }
};

/// Magnitudes beyond any physical sensor (docs/conventions.md, "What the readers refuse"): a
/// corrupt sample. Each covers both units a file may hold, so that a file in deg/s or mm read with
/// the default unit still reaches the convention check that names the flag.
inline constexpr double kMaxGyroValue = 11459.0;  ///< 200 rad/s written in deg/s (gyros reach ~70 rad/s)
inline constexpr double kMaxMarkerValue = 1e5;    ///< 100 m written in mm
inline constexpr double kMaxAccValue = 1e5;       ///< 10^4 g in m/s²
inline constexpr double kMaxMagValue = 1e7;       ///< 100 Earth fields in nT

/// Throw InputError naming `name` and the 1-based sample where a series breaks its invariant:
/// sizes; finite, strictly increasing time without an absurd jump (one step longer than 100 times
/// the rest of the span together, and than 60 s); values within the limits above; quaternions of
/// unit norm or missing. calibrate() and calibrate_markers() check their inputs with them first,
/// so that no buffer is ever sized by a corrupt timestamp and no overflow reaches a result.
void check_series(const ImuSeries& imu, const std::string& name = "IMU series");
void check_series(const OrientationSeries& optical, const std::string& name = "optical series");
void check_series(const MarkerSeries& markers, const std::string& name = "marker series");

/// Angular velocity estimated from orientation over windows [t_start_s, t_end_s].
/// Only windows that lie wholly inside tracked, gap-free stretches are present.
struct RateSeries {
  std::vector<double> time_s;                ///< Instant the rate is assigned to (s, optical clock).
  std::vector<double> t_start_s;             ///< Window start (s, optical clock).
  std::vector<double> t_end_s;               ///< Window end (s, optical clock).
  std::vector<std::size_t> index_start;      ///< Orientation sample at the window start.
  std::vector<std::size_t> index_end;        ///< Orientation sample at the window end.
  std::vector<Vector3d> omega_marker_rad_s;  ///< Rate of the marker frame, in the marker frame.
  std::size_t step = 1;                      ///< Samples between the starts of consecutive windows.
  std::size_t size() const { return time_s.size(); }
  /// Room for `windows` windows in every vector at once (a long series grown by doubling holds
  /// twice its size at the peak).
  void reserve(std::size_t windows) {
    time_s.reserve(windows);
    t_start_s.reserve(windows);
    t_end_s.reserve(windows);
    index_start.reserve(windows);
    index_end.reserve(windows);
    omega_marker_rad_s.reserve(windows);
  }
};

}  // namespace imualign
