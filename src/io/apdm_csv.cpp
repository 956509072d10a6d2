// APDM CSV reader (the "Test Name:/Sample Rate:" layout and "Format=7").
#include "io/apdm_csv.h"

#include <fast_float/fast_float.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>

#include "imualign/errors.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

using io::split_cells;

// Both layouts have one Time column, the first, for every sensor.
constexpr long kTimeColumn = 0;

struct Sensor {
  std::string id, label;
  std::array<long, 3> acc{-1, -1, -1}, gyro{-1, -1, -1}, mag{-1, -1, -1};
  double gyro_to_rad_s = 1.0, acc_to_m_s2 = 1.0;
  std::string name() const { return id.empty() ? label : label.empty() ? id : label + " (" + id + ")"; }
};

struct Layout {
  bool format7 = false;
  double declared_rate_hz = 0.0;
  double time_to_s = 1.0;
  std::vector<Sensor> sensors;
  std::vector<std::string> first_data;  // the first data row, when the units row is absent
  bool has_first_data = false;
};

bool is_number(const std::string& s) {
  double v = 0.0;
  const auto r = fast_float::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::vector<std::string> split_slash(const std::string& s) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= s.size(); ++i) {
    if (i == s.size() || s[i] == '/') {
      parts.push_back(s.substr(start, i - start));
      start = i + 1;
    }
  }
  return parts;
}

int axis_of(const std::string& a) { return a == "X" ? 0 : a == "Y" ? 1 : a == "Z" ? 2 : -1; }

std::array<long, 3>* quantity(Sensor& s, const std::string& q) {
  if (q == "Angular Velocity" || q == "Gyroscope") return &s.gyro;
  if (q == "Acceleration" || q == "Accelerometer") return &s.acc;
  if (q == "Magnetic Field" || q == "Magnetometer") return &s.mag;
  return nullptr;
}

// The "Time,<Sensor>/<Quantity>/<Axis>,..." layout: name row, then an optional units row.
void read_named_layout(std::istream& in, const std::string& path, long& row, const std::vector<std::string>& names,
                       Layout& layout) {
  for (std::size_t c = 1; c < names.size(); ++c) {
    const std::vector<std::string> p = split_slash(names[c]);
    if (p.size() != 3) continue;  // not a sensor column
    std::size_t k = 0;
    while (k < layout.sensors.size() && layout.sensors[k].label != p[0]) ++k;
    if (k == layout.sensors.size()) {
      layout.sensors.push_back({});
      layout.sensors.back().label = p[0];
    }
    std::array<long, 3>* q = quantity(layout.sensors[k], p[1]);
    const int axis = axis_of(p[2]);
    if (q != nullptr && axis >= 0) (*q)[axis] = static_cast<long>(c);
  }
  if (layout.sensors.empty()) {
    throw InputError(path, row, 0, "no <Sensor>/<Quantity>/<Axis> columns in the name row");
  }
  std::string line;
  if (!std::getline(in, line)) return;
  ++row;
  std::vector<std::string> units = split_cells(line, ',');
  if (!units.empty() && is_number(units[0])) {  // no units row: this is data
    layout.first_data = std::move(units);
    layout.has_first_data = true;
    return;
  }
  auto unit = [&](long c) { return c >= 0 && static_cast<std::size_t>(c) < units.size() ? units[c] : std::string(); };
  const std::string tu = unit(0);
  if (tu == "ms") layout.time_to_s = 1e-3;
  else if (tu == "us" || tu == "\xC2\xB5s") layout.time_to_s = 1e-6;
  else if (!(tu.empty() || tu == "s")) throw InputError(path, row, 1, "expected the time unit s, ms or us, found '" + tu + "'");
  for (Sensor& s : layout.sensors) {
    for (long c : s.gyro) {
      const std::string u = unit(c);
      if (u.empty() || u == "rad/s") continue;
      if (u == "deg/s" || u == "\xC2\xB0/s") s.gyro_to_rad_s = std::numbers::pi / 180.0;
      else throw InputError(path, row, c + 1, "expected the gyro unit rad/s or deg/s, found '" + u + "'");
    }
    for (long c : s.acc) {
      const std::string u = unit(c);
      if (u == "g") s.acc_to_m_s2 = 9.80665;
    }
  }
}

// "Format=7": row of ids and labels, row of quantities, row of axes.
void read_format7(std::istream& in, const std::string& path, long& row, const std::vector<std::string>& ids,
                  Layout& layout) {
  layout.format7 = true;
  layout.time_to_s = 1e-6;  // microseconds since the Unix epoch
  std::string line;
  if (!std::getline(in, line)) throw InputError(path, row, 0, "the quantity row after Format=7 is missing");
  ++row;
  const std::vector<std::string> quantities = split_cells(line, ',');
  if (!std::getline(in, line)) throw InputError(path, row, 0, "the axis row after Format=7 is missing");
  ++row;
  const std::vector<std::string> axes = split_cells(line, ',');
  // One Time column (the first) serves every sensor; a sensor's block starts where a quantity
  // of the block before appears again.
  if (quantities.empty() || quantities[0] != "Time") {
    throw InputError(path, row - 1, 1, "expected Time in the first column of the quantity row");
  }
  std::vector<std::size_t> starts{1};
  std::vector<std::string> seen;
  for (std::size_t c = 1; c < quantities.size(); ++c) {
    if (quantities[c].empty()) continue;
    if (std::find(seen.begin(), seen.end(), quantities[c]) != seen.end()) {
      starts.push_back(c);
      seen.clear();
    }
    seen.push_back(quantities[c]);
  }
  for (std::size_t k = 0; k < starts.size(); ++k) {
    const std::size_t end = k + 1 < starts.size() ? starts[k + 1] : quantities.size();
    Sensor s;
    for (std::size_t c = starts[k]; c < end && c < ids.size(); ++c) {
      if (ids[c].empty() || ids[c].rfind("Format=", 0) == 0) continue;
      if (s.id.empty()) s.id = ids[c];  // the sensor's number, then its label
      else if (s.label.empty()) s.label = ids[c];
    }
    for (std::size_t c = starts[k]; c < end; ++c) {
      std::array<long, 3>* q = quantity(s, quantities[c]);
      if (q == nullptr) continue;
      for (int a = 0; a < 3; ++a) {
        const std::size_t cc = c + static_cast<std::size_t>(a);
        if (cc >= axes.size() || axis_of(axes[cc]) != a) {
          throw InputError(path, row, static_cast<long>(cc + 1),
                           "expected axis " + std::string(1, "XYZ"[a]) + " under " + quantities[c]);
        }
        (*q)[a] = static_cast<long>(cc);
      }
    }
    if (s.label.empty() && s.id.empty()) s.label = "sensor " + std::to_string(k + 1);
    layout.sensors.push_back(s);
  }
}

Layout read_layout(std::istream& in, const std::string& path, long& row) {
  Layout layout;
  std::string line;
  while (std::getline(in, line)) {
    ++row;
    const std::vector<std::string> cells = split_cells(line, ',');
    if (io::blank(cells)) continue;
    if (cells[0].rfind("Format=", 0) == 0) {
      read_format7(in, path, row, cells, layout);
      return layout;
    }
    if (cells[0] == "Time") {
      read_named_layout(in, path, row, cells, layout);
      return layout;
    }
    if (!cells[0].empty() && cells[0].back() == ':') {  // metadata such as "Sample Rate:,128,Hz"
      if (cells[0] == "Sample Rate:" && cells.size() > 1) {
        fast_float::from_chars(cells[1].data(), cells[1].data() + cells[1].size(), layout.declared_rate_hz);
      }
      continue;
    }
    throw InputError(path, row, 1, "expected APDM metadata ('Name:,value'), a 'Time,...' name row or 'Format=7'; found '" +
                                       cells[0].substr(0, 40) + "'");
  }
  throw InputError(path, row, 0, "no APDM name row (Time,<Sensor>/<Quantity>/<Axis>,...) or Format=7 header");
}

}  // namespace

bool looks_like_apdm_csv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return false;
  const std::string first = io::trim_cell(line.substr(0, line.find(',')));
  if (first.rfind("Format=", 0) == 0) return true;
  if (first == "Test Name:" || first == "Sample Rate:") return true;
  return first == "Time" && line.find("/Angular Velocity/") != std::string::npos;
}

std::vector<std::string> apdm_sensors(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  long row = 0;
  std::vector<std::string> names;
  for (const Sensor& s : read_layout(in, path, row).sensors) names.push_back(s.label.empty() ? s.id : s.label);
  return names;
}

ImuSeries read_apdm_csv(const std::string& path, const ReadOptions& options, std::string* note) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  long row = 0;
  const Layout layout = read_layout(in, path, row);
  std::vector<std::string> names, labels, ids;
  for (const Sensor& s : layout.sensors) names.push_back(s.name()), labels.push_back(s.label), ids.push_back(s.id);
  const std::string list = io::join(names);
  // By label or by id; the list shows both (Sensor::name()).
  std::size_t k = 0;
  if (options.imu_sensor.empty()) {
    k = io::choose_one(names, "", path, "sensor", "sensors", "--imu-sensor");
  } else {
    try {
      k = io::choose_one(labels, options.imu_sensor, path, "sensor", "sensors", "--imu-sensor", ids);
    } catch (const InputError&) {
      throw InputError(path, 0, 0, "no sensor '" + options.imu_sensor + "' (sensors in the file: " + list + ")");
    }
  }
  const Sensor& s = layout.sensors[k];
  for (long c : s.gyro) {
    if (c < 0) throw InputError(path, 0, 0, "sensor " + s.name() + " has no angular velocity (gyroscope) columns");
  }
  const bool acc = s.acc[0] >= 0 && s.acc[1] >= 0 && s.acc[2] >= 0;
  const bool mag = s.mag[0] >= 0 && s.mag[1] >= 0 && s.mag[2] >= 0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ImuSeries imu;
  double t0 = nan;
  io::TimeAxis time(path, kTimeColumn + 1, options.strict_time);
  auto parse = [&](const std::vector<std::string>& cells) {
    auto number = [&](long c) {
      if (static_cast<std::size_t>(c) >= cells.size()) return nan;
      const std::string& t = cells[static_cast<std::size_t>(c)];
      return t == "NaN" || t == "nan" ? nan : io::number_cell(t, path, row, c + 1);
    };
    const double raw = number(kTimeColumn);
    if (!std::isfinite(raw)) throw InputError(path, row, kTimeColumn + 1, "the time is missing");
    if (!std::isfinite(t0)) t0 = raw;
    const double t = (raw - t0) * layout.time_to_s;  // relative first: epoch microseconds stay exact
    time.check(row, t);
    imu.time_s.push_back(t);
    // Each value within the physical limits, named by its row and column (time_axis.h).
    auto limited = [&](const std::array<long, 3>& c, double limit, const char* quantity) {
      return Vector3d(io::within(number(c[0]), limit, path, row, c[0] + 1, quantity),
                      io::within(number(c[1]), limit, path, row, c[1] + 1, quantity),
                      io::within(number(c[2]), limit, path, row, c[2] + 1, quantity));
    };
    imu.gyro_imu_rad_s.push_back(limited(s.gyro, kMaxGyroValue, "gyro") * s.gyro_to_rad_s);
    if (acc) imu.acc_imu_m_s2.push_back(limited(s.acc, kMaxAccValue, "accelerometer") * s.acc_to_m_s2);
    if (mag) imu.mag_imu.push_back(limited(s.mag, kMaxMagValue, "magnetometer"));
  };
  if (layout.has_first_data) parse(layout.first_data);
  std::string line;
  while (std::getline(in, line)) {
    ++row;
    const std::vector<std::string> cells = split_cells(line, ',');
    if (io::blank(cells)) continue;
    parse(cells);
  }
  if (imu.time_s.empty()) throw InputError(path, row, 0, "no data rows");
  time.finish();
  char rate[64] = "";
  if (layout.declared_rate_hz > 0.0) std::snprintf(rate, sizeof rate, ", %.6g Hz declared", layout.declared_rate_hz);
  *note = std::string("APDM CSV") + (layout.format7 ? " (Format=7)" : "") + ", sensor " + s.name() + " of " +
          std::to_string(layout.sensors.size()) + " (" + list + ")" + rate + ", " + std::to_string(imu.size()) +
          " samples, timestamps from the Time column" + (layout.format7 ? " (us since the epoch)" : "") +
          (layout.format7 ? ", units not stated: rad/s assumed" : s.gyro_to_rad_s != 1.0 ? ", gyro deg/s converted" : ", gyro rad/s");
  return imu;
}

}  // namespace imualign
