// The one reader interface: any supported file (C3D, Nexus CSV, Motive CSV, QTM TSV 3D/6D, BROAD
// HDF5, Xsens text, APDM CSV, the generic CSV), detected by content, loaded as IMU or optical data
// with one ReadOptions, or described for `imualign info`. Each format is one entry of a table
// (src/io/info.cpp); the vendor readers behind it are internal to src/io.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "imualign/series.h"

namespace imualign {

enum class GyroUnit { rad_s, deg_s };
enum class QuatOrder { wxyz, xyzw };
enum class LengthUnit { m, mm };

struct ReadOptions {
  GyroUnit gyro_unit = GyroUnit::rad_s;       ///< --gyro-unit. Default value: rad/s.
  /// --quat-order: what the columns qw,qx,qy,qz (in that order) hold. xyzw = the exporter wrote
  /// a scalar-last quaternion under our names. Default value: wxyz.
  QuatOrder quat_order = QuatOrder::wxyz;
  LengthUnit marker_unit = LengthUnit::m;     ///< --marker-unit. Default value: m.
  /// --imu-rate-hz: the IMU rate for exports that carry none (new Xsens headers). Default: 0.
  double imu_rate_hz = 0.0;
  /// --format: a name of formats() (format_names()) instead of detection by content. Default: "".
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
  /// Threads that parse a large text file (generic CSV), in chunks split at line boundaries; the
  /// result and any error are the same for any number. 0 = all cores. Default value: 0.
  unsigned threads = 0;
  /// An IMU file's time and gyro alone: its accelerometer and magnetometer (generic CSV, BROAD
  /// HDF5) are neither read nor checked, and stay empty. What calibrate needs: in a 1 kHz CSV they
  /// are 3 of 7 columns. Default: false (every stream the file holds).
  bool gyro_only = false;
  /// An optical orientation file's rigid-body position as well (OrientationSeries::origin_world_m),
  /// where the format gives one (BROAD's opt_pos, a Motive rigid body's Position), for the
  /// accelerometer's part. Default: false.
  bool optical_positions = false;
};

/// An optical file holds either orientation (qw,qx,qy,qz) or marker trajectories.
struct OpticalRecording {
  enum class Kind { orientation, markers };
  Kind kind = Kind::orientation;
  OrientationSeries orientation;  ///< Kind::orientation.
  MarkerSeries markers;           ///< Kind::markers, restricted to the chosen cluster labels.
  /// One flag per frame where the file marks its movement phase (BROAD's `movement`: 1 = moving),
  /// for `evaluate`'s RMSE; empty when it does not.
  std::vector<std::uint8_t> movement;
};


enum class FileFormat { c3d, broad_hdf5, nexus_csv, motive_csv, qtm_tsv, xsens_txt, apdm_csv, csv };

/// What a format is, for the loaders, `info`, `--format` and the command line's help and warnings:
/// one entry per format (src/io/info.cpp's table is the only place that knows them).
struct FormatInfo {
  FileFormat format;
  const char* name;         ///< as --format takes it: "c3d", "nexus", ...
  const char* title;        ///< for people: "Vicon Nexus CSV"
  bool imu;                 ///< may hold the IMU stream
  bool optical;             ///< may hold the optical stream
  bool both_at_once;        ///< holds both streams in one file (convert must be told which)
  bool binary;              ///< not text (no last line to be cut)
  bool states_gyro_unit;    ///< the file says its gyro unit (--gyro-unit has no effect)
  bool states_marker_unit;  ///< the file says its length unit (--marker-unit has no effect)
  bool rigid_bodies;        ///< may hold named rigid bodies (--rigid-body)
  bool sensors;             ///< may hold several IMUs (--imu-sensor)
  bool may_lack_rate;       ///< may state no rate (--imu-rate-hz)
  bool analog;              ///< may hold a gyro as analog channels (--gyro-channels)
};
enum class Streams { any, imu, optical };

/// Every format, in the order detection tries them (the generic CSV last).
const std::vector<FormatInfo>& formats();
const FormatInfo& format_info(FileFormat format);
/// The --format names, "hdf5, c3d, ... or csv", of the formats that may hold `streams`.
std::string format_names(Streams streams = Streams::any);
/// Their titles for people, "BROAD HDF5, C3D, ..., generic CSV".
std::string format_titles(Streams streams = Streams::any);

/// Decided by content: the HDF5 signature, the C3D key byte, a Nexus section title, Motive's
/// "Format Version", QTM's NO_OF_FRAMES/FILE_VERSION, Xsens' PacketCounter row, APDM's header,
/// else the generic CSV.
FileFormat detect_format(const std::string& path);
/// options.format when given (throws OptionsError for an unknown name), else detect_format().
FileFormat resolve_format(const std::string& path, const ReadOptions& options);

/// A report for people: format, streams, labels, rates, duration, gaps per marker, units, and
/// anything suspicious (irregular time, constant columns, truncation). Throws InputError.
std::string describe_file(const std::string& path, const ReadOptions& options = {});

/// A loaded stream: the series, the format it came from, one line describing the file
/// ("generic CSV", "C3D (Intel, float), 4 points at 100 Hz ..."), and warnings about the file
/// (a last line without its newline, ...). Every series has passed check_series (series.h).
struct LoadedImu {
  ImuSeries imu;
  FileFormat format = FileFormat::csv;
  std::string description;
  std::vector<std::string> warnings;
};
struct LoadedOptical {
  OpticalRecording optical;
  FileFormat format = FileFormat::csv;
  std::string description;
  std::vector<std::string> warnings;
};

/// The IMU stream of a file (generic CSV, Xsens, APDM, BROAD HDF5, C3D analog channels).
/// Throws InputError naming the file, and the row and column where known.
LoadedImu load_imu(const std::string& path, const ReadOptions& options = {});

/// The optical stream of a file: markers (restricted to options.marker_labels) or a rigid body's
/// orientation (options.rigid_body; Motive, QTM 6D, C3D ROTATION, BROAD). Throws InputError.
LoadedOptical load_optical(const std::string& path, const ReadOptions& options = {});

/// Whether `convert` (and any caller that must pick one) should read the IMU stream of a file: an
/// IMU-only format, or a generic CSV with gyr_x, gyr_y, gyr_z columns. Throws InputError.
bool file_is_imu(const std::string& path, const ReadOptions& options = {});

/// The generic CSV of interface.md, written so that `calibrate` reads it back (NaN written as empty
/// fields). Throw InputError when the file cannot be written.
void write_imu_csv(const std::string& path, const ImuSeries& imu);
void write_orientation_csv(const std::string& path, const OrientationSeries& orientation);
void write_markers_csv(const std::string& path, const MarkerSeries& markers);

/// Writes text to path atomically (a temporary file in the same folder, then rename).
void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace imualign
