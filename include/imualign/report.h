// The JSON result of interface.md and the truth file that `simulate` writes.
#pragma once

#include <string>

#include "imualign/calibrate.h"
#include "imualign/simulate.h"

namespace imualign {

/// The result as JSON text (interface.md, "JSON result"; extra keys under "diagnostics").
/// Non-finite numbers (an unobservable axis's 1-sigma) are written as null.
std::string result_json(const CalibrationResult& result);

/// truth.json: the result's keys with the true values, plus the simulation settings.
std::string truth_json(const SimulationTruth& truth, const SimulationOptions& options);

/// Reads the truth keys (q_marker_imu, gyro_bias_rad_s, time_offset_s) from a truth or result
/// JSON file. Throws InputError.
SimulationTruth read_truth_json(const std::string& path);

/// Lines comparing an estimate with the truth: rotation error (deg), bias error, in sigmas.
std::string truth_comparison(const CalibrationResult& result, const SimulationTruth& truth);

}  // namespace imualign
