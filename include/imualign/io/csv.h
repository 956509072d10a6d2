// The generic CSV formats of interface.md: reading (with errors that name file, row and column)
// and writing (so that `simulate` and later `convert` produce what `calibrate` reads).
#pragma once

#include <string>
#include <vector>

#include "imualign/series.h"

namespace imualign {

enum class GyroUnit { rad_s, deg_s };
enum class QuatOrder { wxyz, xyzw };
enum class LengthUnit { m, mm };

struct CsvReadOptions {
  GyroUnit gyro_unit = GyroUnit::rad_s;       ///< --gyro-unit. Default value: rad/s.
  /// --quat-order: what the columns qw,qx,qy,qz (in that order) hold. xyzw = the exporter wrote
  /// a scalar-last quaternion under our names. Default value: wxyz.
  QuatOrder quat_order = QuatOrder::wxyz;
  LengthUnit marker_unit = LengthUnit::m;     ///< --marker-unit. Default value: m.
  /// --imu-rate-hz: the IMU rate for exports that carry none (new Xsens headers). Default: 0.
  double imu_rate_hz = 0.0;
  /// --format: c3d, nexus, motive, qtm, hdf5, xsens or csv instead of detection by content. Default: "".
  std::string format;
  /// --rigid-body: which rigid body of an export with several (Motive, QTM 6DOF, C3D ROTATION).
  /// Default: the only one.
  std::string rigid_body;
  /// --imu-sensor: which sensor of an IMU export with several (APDM), by label or id. Default: the
  /// only one.
  std::string imu_sensor;
  /// --invert-quaternions: the file holds q_marker_world; conjugate to q_world_marker. Applied by
  /// load_optical for every format, and by read_optical_csv. Default: false.
  bool invert_quaternions = false;
  /// --gyro-channels: the three analog channels of a C3D that hold the gyro (x, y, z), as
  /// labelled in ANALOG:LABELS. Default: none (a C3D is then optical only).
  std::vector<std::string> gyro_channels;
  /// --markers: the labels that form the cluster (first three define the axes); empty = all.
  std::vector<std::string> marker_labels;
  /// Rows whose time does not increase are an error (InputError naming the row). false keeps
  /// them, breaking the series' invariant, so that `info` can report them. Default: true.
  bool strict_time = true;
  /// A quaternion whose norm differs from 1 by more than this is an error, not normalised
  /// (exports round to a few decimals; within the tolerance it is normalised). Default: 0.01.
  double max_quat_norm_error = 0.01;
};

/// The column names of a generic CSV's header row (after '#' comments and blank lines), trimmed;
/// empty when the file has no header row. Throws InputError when the file cannot be opened.
std::vector<std::string> csv_column_names(const std::string& path);
/// The header names gyr_x, gyr_y and gyr_z: the file is an IMU stream, else an optical one.
bool csv_is_imu(const std::string& path);

/// Columns time, gyr_x, gyr_y, gyr_z; optional acc_*, mag_*. Throws InputError.
ImuSeries read_imu_csv(const std::string& path, const CsvReadOptions& options = {});
/// The same from text in memory; `name` stands for the file in messages.
ImuSeries read_imu_csv_text(const std::string& name, std::string text, const CsvReadOptions& options = {});

/// An optical file holds either orientation (qw,qx,qy,qz) or marker trajectories.
struct OpticalRecording {
  enum class Kind { orientation, markers };
  Kind kind = Kind::orientation;
  OrientationSeries orientation;  ///< Kind::orientation.
  MarkerSeries markers;           ///< Kind::markers, restricted to the chosen cluster labels.
};

/// Columns time and qw,qx,qy,qz, or time and LABEL_x, LABEL_y, LABEL_z per marker. Throws InputError.
OpticalRecording read_optical_csv(const std::string& path, const CsvReadOptions& options = {});
OpticalRecording read_optical_csv_text(const std::string& name, std::string text, const CsvReadOptions& options = {});

/// Writers of the same formats (NaN written as empty fields). Throw InputError when the file
/// cannot be written.
void write_imu_csv(const std::string& path, const ImuSeries& imu);
void write_orientation_csv(const std::string& path, const OrientationSeries& orientation);
void write_markers_csv(const std::string& path, const MarkerSeries& markers);

/// Writes text to path atomically (a temporary file in the same folder, then rename).
void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace imualign
