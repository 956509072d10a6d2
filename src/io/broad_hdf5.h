// The BROAD dataset's HDF5 layout (Laidig et al. 2021): one file with gyro (imu_gyr, N x 3, rad/s),
// accelerometer (imu_acc, m/s²) and magnetometer (imu_mag, µT) where present, optical orientation
// (opt_quat, N x 4, [w x y z], NaN rows = not tracked) and the attribute sampling_rate (Hz), on one
// common time base. Both streams of a file, read at once.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "imualign/series.h"

namespace imualign {

struct BroadRecording {
  ImuSeries imu;                  ///< time = i / sampling_rate, gyro in rad/s, acc and mag when present.
  OrientationSeries orientation;  ///< opt_quat as q_world_marker, on the same time base.
  double sampling_rate_hz = 0.0;
  /// `movement`, one flag per row (1 = the movement phase of BROAD's error metrics), read with the
  /// optical stream; empty when the file has none.
  std::vector<std::uint8_t> movement;
};

/// Which of a file's streams to read; the other stays empty (its row count is checked all the same).
enum class BroadStreams { both, imu, optical };

/// Throws InputError naming the file and the dataset when it is not this layout. gyro_only: the
/// accelerometer and magnetometer are not read (they stay empty). positions: the optical stream's
/// opt_pos (m) too, where the file holds it, as orientation.origin_world_m.
BroadRecording read_broad_hdf5(const std::string& path, bool gyro_only = false, BroadStreams streams = BroadStreams::both,
                               bool positions = false);

}  // namespace imualign
