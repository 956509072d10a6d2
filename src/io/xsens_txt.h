// Xsens / Movella MT Manager text exports (one file per sensor): "//" comment lines (old style with
// "Update Rate: 100.0Hz"; new style without a rate), one column-name row, then rows separated by
// tab, comma, semicolon or single spaces (runs of separators = empty fields); empty fields or
// NaN = not recorded. Gyr_X/Y/Z in rad/s. Time from SampleTimeFine (10 kHz ticks, unwrapped), or
// PacketCounter (wraps at 65536) over the rate.
#pragma once

#include <string>
#include <vector>

#include "io/csv.h"

namespace imualign {

bool looks_like_xsens_txt(const std::string& path);

/// What the header and columns say, for `info`, also for exports that hold no gyro data.
struct XsensTxtHeader {
  bool new_style = false;            ///< "// General information:" block (MT Manager 2019+).
  double rate_hz = 0.0;              ///< "Update Rate:" (old style only; 0 = not stated).
  std::string device_id;             ///< "DeviceId:" (new style), else "".
  std::vector<std::string> columns;  ///< As named in the column row.
  std::size_t rows = 0;              ///< Data rows.
};
XsensTxtHeader read_xsens_header(const std::string& path);

/// The gyro (and Acc/Mag when present). The rate comes from the header, else options.imu_rate_hz;
/// throws InputError when neither exists and SampleTimeFine is absent.
ImuSeries read_xsens_txt(const std::string& path, const ReadOptions& options, std::string* note);

}  // namespace imualign
