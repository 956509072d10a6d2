// What a file holds, for `imualign info`, and loading any supported file as IMU or optical data
// (C3D, Nexus CSV, Motive CSV, QTM TSV 3D/6D, BROAD HDF5, Xsens text, APDM CSV, the generic CSV),
// for `calibrate`, `convert` and `perturb`.
#pragma once

#include <string>
#include <vector>

#include "imualign/io/csv.h"

namespace imualign {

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

/// Decided by content: the HDF5 signature, the C3D key byte, a Nexus section title, Motive's
/// "Format Version", QTM's NO_OF_FRAMES/FILE_VERSION, Xsens' PacketCounter row, APDM's header,
/// else the generic CSV.
FileFormat detect_format(const std::string& path);
/// options.format when given (throws OptionsError for an unknown name), else detect_format().
FileFormat resolve_format(const std::string& path, const CsvReadOptions& options);

/// A report for people: format, streams, labels, rates, duration, gaps per marker, units, and
/// anything suspicious (irregular time, constant columns, truncation). Throws InputError.
std::string describe_file(const std::string& path, const CsvReadOptions& options = {});

/// The IMU stream of a file (generic CSV, Xsens, APDM, BROAD HDF5). Throws InputError. `note`
/// describes the file in one line; warnings follow on their own lines, each "warning: ...".
ImuSeries load_imu(const std::string& path, const CsvReadOptions& options, std::string* note);

/// The optical stream of a file: markers (restricted to options.marker_labels) or a rigid body's
/// orientation (options.rigid_body; Motive, QTM 6D, C3D ROTATION, BROAD). Throws InputError.
OpticalRecording load_optical(const std::string& path, const CsvReadOptions& options, std::string* note);

}  // namespace imualign
