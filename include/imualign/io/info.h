// What a file holds, for `imualign info`, and loading any supported file as IMU or optical data
// (C3D, Nexus CSV, Motive CSV, QTM TSV 3D/6D, BROAD HDF5, Xsens text, APDM CSV, the generic CSV),
// for `calibrate`, `convert` and `perturb`.
#pragma once

#include <string>

#include "imualign/io/csv.h"

namespace imualign {

enum class FileFormat { c3d, broad_hdf5, nexus_csv, motive_csv, qtm_tsv, xsens_txt, apdm_csv, csv };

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
