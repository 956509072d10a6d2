// The files of `imualign calibrate-set`: the manifest that lists the recordings, and the joint
// result's JSON.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "imualign/combine.h"
#include "imualign/io/load.h"
#include "report.h"

namespace imualign {

/// One recording of a manifest, its paths resolved against the manifest's folder.
struct ManifestEntry {
  std::string name, imu, optical, segment, lab;
  ReadOptions read;
  CalibrationOptions calibration;
  std::string options_text = "{}";  ///< The entry's "options" object as given (JSON text, keys sorted).
};

/// Applies calibrate's options, named as its flags without the dashes (a manifest's "options", or
/// Python's keyword arguments): format, rigid_body, markers (array), imu_sensor, gyro_unit,
/// quat_order, invert_quaternions, marker_unit, time_offset_s, max_time_offset_s, clock_drift,
/// method, gyro_scale, world_frame, world_up, earth_frame, accelerometer, acc_bias_prior_mg.
/// `fail(message)` must throw; it is called for an unknown key or a bad value.
void apply_calibrate_options(const nlohmann::json& options, const std::function<void(const std::string&)>& fail,
                             ReadOptions* read, CalibrationOptions* calibration);

/// Reads a manifest (JSON): {"recordings": [{"name", "imu", "optical", "segment", "lab",
/// "options": {...}}, ...]}. Options take calibrate's flags without the dashes: format,
/// rigid_body, markers (array), imu_sensor, gyro_unit, quat_order, invert_quaternions,
/// marker_unit, time_offset_s, max_time_offset_s, clock_drift, world_frame, world_up,
/// earth_frame. Throws InputError naming the manifest, the recording and the key.
std::vector<ManifestEntry> read_manifest(const std::string& path);

/// The joint result: segments, labs and every trial's own figures, with provenance.
std::string set_json(const CombinedCalibration& set, const std::vector<ManifestEntry>& entries,
                     const std::vector<TrialCalibration>& trials, const Provenance& provenance);

/// A few lines for people.
std::string set_brief(const CombinedCalibration& set, const std::vector<TrialCalibration>& trials);

}  // namespace imualign
