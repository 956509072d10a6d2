// APDM (Motion Studio / Mobility Lab) CSV exports, two layouts, several sensors per file:
//  - "Test Name:"/"Sample Rate:" rows, a name row Time,<Sensor>/<Quantity>/<Axis>,... (quantities
//    Acceleration, Angular Velocity, Magnetic Field, Orientation, ...), a units row, data; time in s;
//  - "Format=7": a row of sensor ids and labels, a row of quantities (Time, Accelerometer,
//    Gyroscope, Magnetometer, Barometer, Orientation) per sensor, a row of axes, data; time in
//    microseconds since the Unix epoch; units not stated (rad/s, m/s², µT by APDM's convention).
// Only the time, gyro, accelerometer and magnetometer columns of the chosen sensor are parsed;
// others (Barometer holds garbage in real files) are not looked at.
#pragma once

#include <string>
#include <vector>

#include "io/csv.h"

namespace imualign {

bool looks_like_apdm_csv(const std::string& path);

/// The sensors of an APDM CSV in file order, by the name --imu-sensor takes (label, else id).
/// Throws InputError.
std::vector<std::string> apdm_sensors(const std::string& path);

/// The IMU stream of one sensor: options.imu_sensor (its label or id), or the only one. Throws
/// InputError naming row and column, or listing the sensors when the choice is missing or wrong.
ImuSeries read_apdm_csv(const std::string& path, const ReadOptions& options, std::string* note);

}  // namespace imualign
