// What a file holds, for `imualign info`, and loading any supported file as IMU or optical data
// (C3D, BROAD HDF5, the generic CSV), for `calibrate` and `convert`.
#pragma once

#include <string>

#include "imualign/io/csv.h"

namespace imualign {

enum class FileFormat { c3d, broad_hdf5, nexus_csv, motive_csv, qtm_tsv, xsens_txt, apdm_csv, csv };

/// Decided by content: the C3D key byte, the HDF5 signature, a Nexus section title, else CSV.
FileFormat detect_format(const std::string& path);
/// options.format when given (throws OptionsError for an unknown name), else detect_format().
FileFormat resolve_format(const std::string& path, const CsvReadOptions& options);

/// A report for people: format, streams, labels, rates, duration, gaps per marker, units, and
/// anything suspicious (irregular time, constant columns, truncation). Throws InputError.
std::string describe_file(const std::string& path, const CsvReadOptions& options = {});

/// The IMU stream of a file (generic CSV, or a BROAD HDF5 file). Throws InputError.
ImuSeries load_imu(const std::string& path, const CsvReadOptions& options, std::string* note);

/// The optical stream of a file (C3D, BROAD HDF5 orientation, generic CSV). Throws InputError.
OpticalRecording load_optical(const std::string& path, const CsvReadOptions& options, std::string* note);

}  // namespace imualign
