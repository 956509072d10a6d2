// The JSON result of interface.md and the truth file that `simulate` writes.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "imualign/calibrate.h"
#include "imualign/io/load.h"
#include "simulate.h"

namespace imualign {

/// The library's version, "MAJOR.MINOR.PATCH".
const char* version();

/// One input file as the result records it: the path as given, its size and its CRC-32 (zlib's,
/// the same as Python's `zlib.crc32`), so that a result can be traced to the exact bytes it came from.
struct InputFile {
  std::string role;  ///< "imu", "optical", ...
  std::string path;
  std::uintmax_t size_bytes = 0;
  std::uint32_t crc32 = 0;
};
/// Reads the file once to checksum it. Throws InputError when it cannot be read.
InputFile describe_input(const std::string& role, const std::string& path);

/// Where a result came from: written as the JSON's "provenance" object, so that a result file can
/// be told from an older one and traced to its inputs and settings.
struct Provenance {
  std::vector<std::string> command_line;  ///< argv as given
  std::vector<InputFile> inputs;
  std::string created_utc;  ///< ISO 8601, e.g. 2026-12-16T12:00:00Z; utc_now() when empty
  /// How the optical file was read ("quat_order": "wxyz", "invert_quaternions": "false", ...):
  /// `evaluate` reads it the same way, so that its reference is the one calibrated.
  std::vector<std::pair<std::string, std::string>> read_options;
  /// A manifest entry's options as JSON text (batch): written as "options", and compared to tell
  /// whether a result is up to date. Empty: none.
  std::string options;
};
/// How an optical file was read, as a result's provenance records it (read_options) and `evaluate`
/// reads it again: format, rigid_body, markers, quat_order, invert_quaternions, marker_unit.
std::vector<std::pair<std::string, std::string>> optical_read_options(const ReadOptions& read);

/// The current time, ISO 8601 in UTC to the second.
std::string utc_now();

/// The result as JSON text (interface.md, "JSON result"; extra keys under "diagnostics"), with a
/// "provenance" object (tool, version, creation time, and the command line and inputs when given).
/// Non-finite numbers (an unobservable axis's 1-sigma) are written as null.
std::string result_json(const CalibrationResult& result, const Provenance& provenance = {});

/// truth.json: the result's keys with the true values, plus the simulation settings.
std::string truth_json(const SimulationTruth& truth, const SimulationOptions& options);

/// Reads the truth keys (q_marker_imu, gyro_bias_rad_s, time_offset_s) from a truth or result
/// JSON file. Throws InputError.
SimulationTruth read_truth_json(const std::string& path);

/// Lines comparing an estimate with the truth: rotation error (deg), bias error, in sigmas.
std::string truth_comparison(const CalibrationResult& result, const SimulationTruth& truth);

}  // namespace imualign
