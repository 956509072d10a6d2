// `imualign batch`: many recordings of a manifest (the format of calibrate-set), each calibrated on
// its own, in parallel, each result written next to the others with its provenance; a summary
// table; failures isolated per recording; results already up to date (the same input bytes, the
// same options, the same version) are kept, not recomputed.
#pragma once

#include <string>
#include <vector>

#include "imualign/combine.h"
#include "set_report.h"

namespace imualign {

/// What a report needs of a recording besides its result (html_report.h).
struct EntryData {
  ImuSeries imu;
  OrientationSeries orientation;  ///< The cluster's, for marker input.
  std::string imu_description, optical_description, optical_input;
};

/// Loads a manifest entry's files and calibrates them (the options of the entry; `threads` for the
/// readers and the fit). The readers' warnings go first in the result's warnings when
/// `with_file_warnings`. With `keep`, the series a report needs are kept there. Throws InputError
/// / ConventionError (naming the recording) / OptionsError.
TrialCalibration calibrate_entry(const ManifestEntry& entry, unsigned threads, bool with_file_warnings,
                                 EntryData* keep = nullptr);

/// One row of a batch's summary.
struct BatchRow {
  std::string name, segment, imu, optical;
  std::string result_path;  ///< out_dir/<name>.json
  /// "usable", "not_usable" (the result says why: status, message), "failed" (no result: message),
  /// "up_to_date" (the result file there already holds this calibration; its figures are read back).
  std::string outcome;
  bool usable = false;
  std::string status;   ///< The result's status ("" when failed).
  std::string message;  ///< Why not usable, or the error.
  Quaterniond q_marker_imu = Quaterniond::Identity();
  Vector3d rotation_std_deg = Vector3d::Zero();
  double time_offset_s = 0.0, time_offset_std_s = 0.0, clock_drift_ppm = 0.0;
  std::vector<std::string> warnings;
  double seconds = 0.0;  ///< Time spent on it (0 when up to date).
};

/// The file name a recording's result gets in the output folder: its name, with characters other
/// than letters, digits, '-', '_' and '.' replaced by '_', and ".json".
std::string batch_result_name(const std::string& recording_name);

/// Runs one recording: unless `force`, an existing result whose provenance names the same input
/// bytes (size and CRC-32), the same options and the same version is kept (outcome up_to_date).
/// Otherwise calibrates (threads as given) and writes the result atomically. Never throws for a
/// recording's own fault: the row says "failed" with the message.
/// With `report`, also out_dir/<name>.html (html_report.h), kept with its result when up to date.
BatchRow run_batch_entry(const ManifestEntry& entry, const std::string& out_dir, bool force, unsigned threads,
                         const std::vector<std::string>& command_line, bool report = false);

/// The summary table: CSV (one row per recording) and JSON ({"recordings": [...], "counts": {...},
/// "provenance"}).
std::string batch_summary_csv(const std::vector<BatchRow>& rows);
std::string batch_summary_json(const std::vector<BatchRow>& rows, const Provenance& provenance);

}  // namespace imualign
