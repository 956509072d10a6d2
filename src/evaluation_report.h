// What `imualign evaluate` reads besides the recordings (a calibration's JSON result, a segments
// CSV) and what it writes (the errors CSV, the summary JSON, the lines for people).
#pragma once

#include <string>
#include <vector>

#include "imualign/evaluate.h"
#include "report.h"

namespace imualign {

/// A calibration as `evaluate` needs it, from a result JSON (interface.md).
struct CalibrationFile {
  ReferenceAlignment alignment;    ///< q_earth_world identity unless the file holds one.
  bool has_q_earth_world = false;  ///< The file holds "q_earth_world".
  std::string heading_source;      ///< "magnetometer", "free", or empty (no q_earth_world).
  std::string earth_frame = "enu";  ///< The earth frame q_earth_world refers to: "enu" or "nwu".
  /// provenance.read_options: how calibrate read the optical file (empty for older results).
  std::vector<std::pair<std::string, std::string>> read_options;
  bool usable = false;
  std::string status, message, method;
  std::vector<InputFile> inputs;   ///< provenance.inputs: role, path, size, CRC-32.
  bool covariance_full = false;    ///< The 8 x 8 covariance was there (else the 1-sigmas alone).
};

/// Reads a result JSON. Throws InputError naming the file and the key that is missing or wrong.
CalibrationFile read_calibration_json(const std::string& path);

/// The identity alignment ("--calibration identity"): the optical orientation is already the
/// IMU's in the IMU's earth frame, on the IMU's clock (BROAD's opt_quat, as its authors used it).
CalibrationFile identity_calibration();

/// A segments CSV: a header row naming `label`, `start_s`, `end_s` (any order; other columns
/// ignored; `#` comment lines before it), then one segment per row, times on the IMU clock.
/// Throws InputError naming the file, row and column.
std::vector<EvaluationSegment> read_segments_csv(const std::string& path);

/// The error time series: time (IMU clock), total_deg, heading_deg, inclination_deg, movement;
/// empty fields where there is no reference. Written atomically.
void write_errors_csv(const std::string& path, const EvaluationResult& result);

/// What the summary says of where the reference came from.
struct EvaluationContext {
  std::string calibration;  ///< The calibration file's path, or "identity".
  std::string q_earth_world_source;  ///< "calibration", "option" or "identity"
  CalibrationFile calibration_file;
  Provenance provenance;
  EvaluationOptions options;
};

/// The summary JSON (README, "imualign evaluate").
std::string evaluation_json(const EvaluationResult& result, const EvaluationContext& context);

/// A few lines for people: the RMSE figures with their 1-sigma from the calibration, per segment.
std::string evaluation_brief(const EvaluationResult& result, const EvaluationContext& context);

}  // namespace imualign
