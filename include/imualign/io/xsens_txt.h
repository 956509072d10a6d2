// Xsens / Movella MT Manager text exports (one file per sensor): "//" comment lines (old style with
// "Update Rate: 100.0Hz"; new style without a rate), one column-name row, then rows separated by
// tab, comma, semicolon or single spaces (runs of separators = empty fields); empty fields or
// NaN = not recorded. Gyr_X/Y/Z in rad/s. Time from SampleTimeFine (10 kHz ticks, unwrapped), or
// PacketCounter (wraps at 65536) over the rate.
#pragma once

#include <string>

#include "imualign/io/csv.h"

namespace imualign {

bool looks_like_xsens_txt(const std::string& path);

/// The gyro (and Acc/Mag when present). The rate comes from the header, else options.imu_rate_hz;
/// throws InputError when neither exists and SampleTimeFine is absent.
ImuSeries read_xsens_txt(const std::string& path, const CsvReadOptions& options, std::string* note);

}  // namespace imualign
