// Xsens MT Manager text reader.
#include "io/xsens_txt.h"

#include <fast_float/fast_float.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>

#include "imualign/errors.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

using io::split_cells;

char separator_of(const std::string& header) {
  for (char c : {'\t', ',', ';'}) {
    if (header.find(c) != std::string::npos) return c;
  }
  return ' ';
}

}  // namespace

bool looks_like_xsens_txt(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("//", 0) == 0) continue;
    return line.rfind("PacketCounter", 0) == 0;
  }
  return false;
}

XsensTxtHeader read_xsens_header(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  XsensTxtHeader h;
  std::string line;
  bool columns = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("//", 0) == 0) {
      if (line.find("General information:") != std::string::npos) h.new_style = true;
      if (const std::size_t at = line.find("Update Rate:"); at != std::string::npos) {
        const std::string v = io::trim_cell(line.substr(at + 12));
        fast_float::from_chars(v.data(), v.data() + v.size(), h.rate_hz);
      }
      if (const std::size_t at = line.find("DeviceId:"); at != std::string::npos) h.device_id = io::trim_cell(line.substr(at + 9));
      continue;
    }
    if (!columns) {
      h.columns = split_cells(line, separator_of(line));
      while (!h.columns.empty() && h.columns.back().empty()) h.columns.pop_back();
      columns = true;
    } else if (!io::trim_cell(line).empty()) {
      ++h.rows;
    }
  }
  return h;
}

ImuSeries read_xsens_txt(const std::string& path, const ReadOptions& options, std::string* note) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  std::string line;
  long row = 0;
  double rate = 0.0;
  std::vector<std::string> names;
  char sep = '\t';
  while (std::getline(in, line)) {
    ++row;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("//", 0) == 0) {
      const std::size_t at = line.find("Update Rate:");
      if (at != std::string::npos) {
        const std::string v = io::trim_cell(line.substr(at + 12));
        fast_float::from_chars(v.data(), v.data() + v.size(), rate);
      }
      continue;
    }
    sep = separator_of(line);
    names = split_cells(line, sep);
    break;
  }
  std::map<std::string, std::size_t> col;
  for (std::size_t i = 0; i < names.size(); ++i) col[names[i]] = i;
  for (const char* c : {"Gyr_X", "Gyr_Y", "Gyr_Z"}) {
    if (!col.count(c)) throw InputError(path, row, 0, std::string("no column ") + c + " (the export holds no gyro data)");
  }
  const bool fine = col.count("SampleTimeFine") > 0;
  const bool counter = col.count("PacketCounter") > 0;
  if (!io::plausible_rate(rate)) rate = options.imu_rate_hz;  // an implausible stated rate is none
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ImuSeries imu;
  const bool acc = col.count("Acc_X") && col.count("Acc_Y") && col.count("Acc_Z");
  const bool mag = col.count("Mag_X") && col.count("Mag_Y") && col.count("Mag_Z");
  double unwrap_fine = 0.0, last_fine = nan, first_fine = nan, unwrap_counter = 0.0, last_counter = nan,
         first_counter = nan;
  bool used_fine = false;
  io::TimeAxis time(path, 0, options.strict_time);
  while (std::getline(in, line)) {
    ++row;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line.rfind("//", 0) == 0) continue;
    const std::vector<std::string> cells = split_cells(line, sep);
    auto number = [&](const char* name) {
      const auto it = col.find(name);
      if (it == col.end() || it->second >= cells.size()) return nan;
      const std::string& t = cells[it->second];
      return t == "NaN" || t == "nan" ? nan
                                      : io::number_cell(t, path, row, static_cast<long>(it->second + 1),
                                                        std::string(" in column ") + name);
    };
    double t = nan;
    const double f = fine ? number("SampleTimeFine") : nan;
    if (std::isfinite(f)) {
      if (std::isfinite(last_fine) && f < last_fine) unwrap_fine += 4294967296.0;  // 32-bit wrap
      last_fine = f;
      if (!std::isfinite(first_fine)) first_fine = f;
      t = (f - first_fine + unwrap_fine) * 1e-4;  // ticks counted from the first: exact in a double
      used_fine = true;
    } else if (rate > 0.0) {
      const double c = counter ? number("PacketCounter") : nan;
      if (std::isfinite(c)) {
        if (std::isfinite(last_counter) && c < last_counter) unwrap_counter += 65536.0;
        last_counter = c;
        if (!std::isfinite(first_counter)) first_counter = c;
        t = (c - first_counter + unwrap_counter) / rate;
      } else {
        t = static_cast<double>(imu.size()) / rate;
      }
    } else {
      throw InputError(path, row, 0, "the export states no update rate and has no SampleTimeFine values: give the IMU rate with --imu-rate-hz");
    }
    time.check(row, t);
    imu.time_s.push_back(t);
    // Each value within the physical limits, named by its row and column (time_axis.h).
    auto limited = [&](const char* name, double limit, const char* quantity) {
      const auto it = col.find(name);
      return io::within(number(name), limit, path, row, it == col.end() ? 0 : static_cast<long>(it->second + 1), quantity);
    };
    imu.gyro_imu_rad_s.emplace_back(limited("Gyr_X", kMaxGyroValue, "gyro"), limited("Gyr_Y", kMaxGyroValue, "gyro"),
                                    limited("Gyr_Z", kMaxGyroValue, "gyro"));
    if (acc) {
      imu.acc_imu_m_s2.emplace_back(limited("Acc_X", kMaxAccValue, "accelerometer"), limited("Acc_Y", kMaxAccValue, "accelerometer"),
                                    limited("Acc_Z", kMaxAccValue, "accelerometer"));
    }
    if (mag) {
      imu.mag_imu.emplace_back(limited("Mag_X", kMaxMagValue, "magnetometer"), limited("Mag_Y", kMaxMagValue, "magnetometer"),
                               limited("Mag_Z", kMaxMagValue, "magnetometer"));
    }
  }
  if (imu.time_s.empty()) throw InputError(path, row, 0, "no data rows");
  time.finish();
  const double t0 = imu.time_s.front();
  for (double& t : imu.time_s) t -= t0;
  *note = "Xsens MT Manager text, " + std::to_string(imu.size()) + " samples, timestamps from " +
          (used_fine ? std::string("SampleTimeFine") : "the rate (" + std::to_string(rate) + " Hz)");
  return imu;
}

}  // namespace imualign
