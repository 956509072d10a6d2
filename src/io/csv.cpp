// Generic CSV reader and writer (interface.md, "CSV input").
#include "io/csv.h"

#include <fast_float/fast_float.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string_view>
#include <unistd.h>

#include "imualign/errors.h"
#include "io/file.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

const double kNan = std::numeric_limits<double>::quiet_NaN();

std::string read_whole_file(const std::string& path) { return io::read_file(path); }

std::string_view trim(std::string_view s) { return io::trim_view(s); }

// Bytes a UTF-8 byte-order mark takes at the start of a file (Excel writes one), else 0.
std::size_t bom_size(std::string_view text) { return text.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0; }

// The header's separator: the most frequent of ',', ';' and tab (spreadsheets in many locales
// write ';' or tabs, and then often decimal commas).
char separator_of(std::string_view header) {
  const auto count = [&](char c) { return std::count(header.begin(), header.end(), c); };
  char best = ',';
  for (char c : {';', '\t'}) {
    if (count(c) > count(best)) best = c;
  }
  return best;
}

// A table of numbers with named columns; rows are kept as they come (line numbers kept).
class CsvTable {
 public:
  CsvTable(std::string path, std::string text) : path_(std::move(path)), text_(std::move(text)) {
    if (text_.rfind("\xFF\xFE", 0) == 0 || text_.rfind("\xFE\xFF", 0) == 0) {
      throw InputError(path_, 0, 0, "is UTF-16 text (as some Windows tools save it): save it as UTF-8 or ASCII");
    }
    std::size_t pos = bom_size(text_);
    long line = 0;
    std::string_view header;
    if (next_content_line(&pos, &line, &header)) header_line_ = line;
    if (header_line_ == 0) {
      throw InputError(path_, 0, 0, text_.empty() ? "the file is empty (expected a header row)"
                                                  : "no header row (only comments or blank lines)");
    }
    separator_ = separator_of(header);
    split(header, &fields_);
    for (std::size_t i = 0; i < fields_.size(); ++i) {
      const std::string name(trim(fields_[i]));
      if (name.empty()) continue;
      if (!columns_.emplace(name, i).second) {
        throw InputError(path_, header_line_, static_cast<long>(i + 1), "column '" + name + "' appears twice");
      }
      names_.push_back(name);
    }
    first_data_pos_ = pos;
    first_data_line_ = line;
    // Decimal commas: with ';' or tabs between the cells, a ',' in the first data row's cells.
    std::string_view first;
    std::size_t p = pos;
    long l = line;
    if (separator_ != ',' && next_content_line(&p, &l, &first)) decimal_comma_ = first.find(',') != std::string_view::npos;
  }

  const std::string& path() const { return path_; }
  long header_line() const { return header_line_; }
  bool has(const std::string& name) const { return columns_.count(name) > 0; }
  const std::vector<std::string>& names() const { return names_; }  // in file order
  std::size_t index(const std::string& name) const {
    const auto it = columns_.find(name);
    if (it == columns_.end()) {
      if (header_is_numbers()) {
        throw InputError(path_, header_line_, 0, "the first row holds numbers, not column names: expected a header row "
                                                 "naming the columns (time, ...); an export without its header cannot be read");
      }
      throw InputError(path_, header_line_, 0, "missing column '" + name + "' (header has: " + joined_names() + ")");
    }
    return it->second;
  }
  // Every cell of the header row (split at commas, tabs and spaces) is a number: data, not names.
  bool header_is_numbers() const {
    std::size_t numbers = 0;
    for (const auto& n : names_) {
      std::size_t i = 0;
      while (i < n.size()) {
        const std::size_t j = n.find_first_of(" \t", i);
        const std::string token = n.substr(i, j == std::string::npos ? std::string::npos : j - i);
        i = j == std::string::npos ? n.size() : j + 1;
        if (token.empty()) continue;
        double v = 0.0;
        const auto r = fast_float::from_chars(token.data(), token.data() + token.size(), v);
        if (r.ec != std::errc() || r.ptr != token.data() + token.size()) return false;
        ++numbers;
      }
    }
    return numbers > 0;
  }
  std::string joined_names() const {
    std::string s;
    for (const auto& n : names_) s += (s.empty() ? "" : ",") + n;
    return io::printable(s.substr(0, 300));
  }


  // Calls f(line_number, values) for each data row; values parsed only for the wanted columns.
  template <class F>
  void for_each_row(const std::vector<std::size_t>& wanted, F&& f) {
    std::vector<double> values(wanted.size());
    std::size_t pos = first_data_pos_;
    long line = first_data_line_;
    std::vector<std::string_view> cells;
    std::size_t rows = 0;
    std::string_view row;
    while (next_content_line(&pos, &line, &row)) {
      split(row, &cells);
      if (cells.size() != fields_.size()) {
        throw InputError(path_, line, 0,
                         "expected " + std::to_string(fields_.size()) + " fields as in the header, found " +
                             std::to_string(cells.size()));
      }
      for (std::size_t i = 0; i < wanted.size(); ++i) {
        values[i] = parse(cells[wanted[i]], line, static_cast<long>(wanted[i] + 1));
      }
      f(line, values);
      ++rows;
    }
    if (rows == 0) throw InputError(path_, header_line_, 0, "no data rows after the header");
  }

 private:
  // The next line at or after *pos that is neither blank nor a '#' comment; *line counts lines
  // (1-based: it is the number of the line returned).
  bool next_content_line(std::size_t* pos, long* line, std::string_view* row) const {
    while (*pos < text_.size()) {
      std::size_t end = text_.find('\n', *pos);
      if (end == std::string::npos) end = text_.size();
      *row = std::string_view(text_).substr(*pos, end - *pos);
      *pos = end + 1;
      ++*line;
      const std::string_view t = trim(*row);
      if (!t.empty() && t.front() != '#') return true;
    }
    return false;
  }
  void split(std::string_view row, std::vector<std::string_view>* out) const {
    out->clear();
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = row.find(separator_, start);
      if (comma == std::string_view::npos) {
        out->push_back(row.substr(start));
        return;
      }
      out->push_back(row.substr(start, comma - start));
      start = comma + 1;
    }
  }
  double parse(std::string_view cell, long line, long column) const {
    std::string_view s = trim(cell);
    if (s.empty()) return kNan;
    char decimal[64];
    if (decimal_comma_ && s.size() < sizeof decimal) {
      std::copy(s.begin(), s.end(), decimal);
      std::replace(decimal, decimal + s.size(), ',', '.');
      s = std::string_view(decimal, s.size());
    }
    if (s.size() == 3 && (s[0] == 'n' || s[0] == 'N') && (s[1] == 'a' || s[1] == 'A') && (s[2] == 'n' || s[2] == 'N')) {
      return kNan;
    }
    double v = 0.0;
    const auto r = fast_float::from_chars(s.data(), s.data() + s.size(), v);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) {
      throw InputError(path_, line, column,
                       "expected a number (or empty/nan for missing) in column '" + io::printable(column_name(column)) +
                           "', found '" + io::printable(std::string(s.substr(0, 40))) + "'");
    }
    return v;
  }
  std::string column_name(long column) const {
    const auto i = static_cast<std::size_t>(column - 1);
    return i < fields_.size() ? std::string(trim(fields_[i])) : std::string();
  }

  std::string path_;
  std::string text_;
  std::vector<std::string_view> fields_;
  std::map<std::string, std::size_t> columns_;
  std::vector<std::string> names_;
  long header_line_ = 0;
  std::size_t first_data_pos_ = 0;
  long first_data_line_ = 0;  // lines before the first data row
  char separator_ = ',';
  bool decimal_comma_ = false;
};


std::string shortest(double v) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

}  // namespace

std::vector<std::string> csv_column_names(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    std::string_view t = trim(line);
    if (first) t.remove_prefix(bom_size(t));
    first = false;
    t = trim(t);
    if (t.empty() || t.front() == '#') continue;
    const char separator = separator_of(t);
    std::vector<std::string> names;
    std::size_t start = 0;
    while (true) {
      const std::size_t at = t.find(separator, start);
      names.emplace_back(trim(t.substr(start, at == std::string_view::npos ? std::string_view::npos : at - start)));
      if (at == std::string_view::npos) return names;
      start = at + 1;
    }
  }
  return {};
}

bool csv_is_imu(const std::string& path) {
  const std::vector<std::string> names = csv_column_names(path);
  for (const char* c : {"gyr_x", "gyr_y", "gyr_z"}) {
    if (std::find(names.begin(), names.end(), c) == names.end()) return false;
  }
  return true;
}

ImuSeries read_imu_csv(const std::string& path, const ReadOptions& options) {
  return read_imu_csv_text(path, read_whole_file(path), options);
}

ImuSeries read_imu_csv_text(const std::string& path, std::string text, const ReadOptions& options) {
  CsvTable table(path, std::move(text));
  std::vector<std::size_t> cols = {table.index("time"), table.index("gyr_x"), table.index("gyr_y"),
                                   table.index("gyr_z")};
  const bool has_acc = table.has("acc_x") && table.has("acc_y") && table.has("acc_z");
  const bool has_mag = table.has("mag_x") && table.has("mag_y") && table.has("mag_z");
  for (const char* axis : {"x", "y", "z"}) {
    if (has_acc) cols.push_back(table.index(std::string("acc_") + axis));
  }
  for (const char* axis : {"x", "y", "z"}) {
    if (has_mag) cols.push_back(table.index(std::string("mag_") + axis));
  }
  const double scale = options.gyro_unit == GyroUnit::deg_s ? M_PI / 180.0 : 1.0;
  ImuSeries imu;
  io::TimeAxis time(path, static_cast<long>(cols[0] + 1), options.strict_time);
  table.for_each_row(cols, [&](long line, const std::vector<double>& v) {
    time.check(line, v[0]);
    auto value = [&](std::size_t i, double limit, const char* quantity) {
      return io::within(v[i], limit, path, line, static_cast<long>(cols[i] + 1), quantity);
    };
    imu.time_s.push_back(v[0]);
    imu.gyro_imu_rad_s.emplace_back(scale * value(1, kMaxGyroValue, "gyro"),
                                    scale * value(2, kMaxGyroValue, "gyro"),
                                    scale * value(3, kMaxGyroValue, "gyro"));
    std::size_t i = 4;
    if (has_acc) {
      imu.acc_imu_m_s2.emplace_back(value(i, kMaxAccValue, "accelerometer"),
                                    value(i + 1, kMaxAccValue, "accelerometer"),
                                    value(i + 2, kMaxAccValue, "accelerometer"));
      i += 3;
    }
    if (has_mag) {
      imu.mag_imu.emplace_back(value(i, kMaxMagValue, "magnetometer"), value(i + 1, kMaxMagValue, "magnetometer"),
                               value(i + 2, kMaxMagValue, "magnetometer"));
    }
  });
  time.finish();
  return imu;
}

OpticalRecording read_optical_csv(const std::string& path, const ReadOptions& options) {
  return read_optical_csv_text(path, read_whole_file(path), options);
}

OpticalRecording read_optical_csv_text(const std::string& path, std::string text, const ReadOptions& options) {
  CsvTable table(path, std::move(text));
  OpticalRecording rec;
  const std::size_t time_col = table.index("time");
  io::TimeAxis time(path, static_cast<long>(time_col + 1), options.strict_time);
  const bool has_quat = table.has("qw") && table.has("qx") && table.has("qy") && table.has("qz");
  if (has_quat && options.marker_labels.empty()) {
    rec.kind = OpticalRecording::Kind::orientation;
    const std::vector<std::size_t> cols = {time_col, table.index("qw"), table.index("qx"), table.index("qy"),
                                           table.index("qz")};
    auto& out = rec.orientation;
    table.for_each_row(cols, [&](long line, const std::vector<double>& v) {
      time.check(line, v[0]);
      out.time_s.push_back(v[0]);
      if (!(std::isfinite(v[1]) && std::isfinite(v[2]) && std::isfinite(v[3]) && std::isfinite(v[4]))) {
        out.q_world_marker.push_back(missing_quat());
        return;
      }
      Quaterniond q = options.quat_order == QuatOrder::wxyz ? quat_from_wxyz(v[1], v[2], v[3], v[4])
                                                             : quat_from_wxyz(v[4], v[1], v[2], v[3]);
      const double norm = q.norm();
      if (!(std::abs(norm - 1.0) <= options.max_quat_norm_error)) {
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "quaternion (columns qw,qx,qy,qz) has norm %.6g, expected a unit quaternion (within %.3g)", norm,
                      options.max_quat_norm_error);
        throw InputError(path, line, static_cast<long>(cols[1] + 1), buf);
      }
      q.coeffs() /= norm;
      out.q_world_marker.push_back(options.invert_quaternions ? q.conjugate() : q);
    });
    time.finish();
    return rec;
  }
  if (table.has("gyr_x") && table.has("gyr_y") && table.has("gyr_z")) {
    throw InputError(path, table.header_line(), 0,
                     "holds IMU columns (gyr_x, gyr_y, gyr_z), not markers or orientation: it is an IMU file; give it "
                     "as --imu, and the optical recording as --optical");
  }
  // Marker trajectories: every LABEL with LABEL_x, LABEL_y, LABEL_z, in file order.
  std::vector<std::string> labels;
  for (const auto& name : table.names()) {
    if (name.size() > 2 && name.compare(name.size() - 2, 2, "_x") == 0) {
      const std::string label = name.substr(0, name.size() - 2);
      if (table.has(label + "_y") && table.has(label + "_z")) labels.push_back(label);
    }
  }
  if (labels.empty()) {
    throw InputError(path, table.header_line(), 0,
                     "expected orientation columns qw,qx,qy,qz or marker columns LABEL_x,LABEL_y,LABEL_z (header "
                     "has: " + table.joined_names() + ")");
  }
  std::vector<std::string> chosen;
  for (std::size_t j : io::select_labels(labels, options.marker_labels, path, table.header_line())) chosen.push_back(labels[j]);
  std::vector<std::size_t> cols = {time_col};
  for (const auto& label : chosen) {
    for (const char* axis : {"_x", "_y", "_z"}) cols.push_back(table.index(label + axis));
  }
  const double scale = options.marker_unit == LengthUnit::mm ? 1e-3 : 1.0;
  rec.kind = OpticalRecording::Kind::markers;
  auto& out = rec.markers;
  out.labels = chosen;
  table.for_each_row(cols, [&](long line, const std::vector<double>& v) {
    time.check(line, v[0]);
    out.time_s.push_back(v[0]);
    for (std::size_t j = 0; j < chosen.size(); ++j) {
      for (std::size_t i = 1 + 3 * j; i < 4 + 3 * j; ++i) {
        io::within(v[i], kMaxMarkerValue, path, line, static_cast<long>(cols[i] + 1), "marker position");
      }
      Vector3d p(v[1 + 3 * j], v[2 + 3 * j], v[3 + 3 * j]);
      if (!p.allFinite()) p.setConstant(kNan);  // a marker is present only with all three coordinates
      out.positions_world_m.push_back(scale * p);
    }
  });
  time.finish();
  return rec;
}

void write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(path, 0, 0, std::string("cannot write the file (") + std::strerror(errno) + ")");
    out << text;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw InputError(path, 0, 0, "write failed (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, 0, 0, std::string("cannot replace the file (") + std::strerror(errno) + ")");
  }
}

void write_imu_csv(const std::string& path, const ImuSeries& imu) {
  std::string s = "# imualign IMU: time [s, IMU clock], gyr [rad/s, IMU frame]";
  const bool acc = imu.acc_imu_m_s2.size() == imu.size() && imu.size() > 0;
  const bool mag = imu.mag_imu.size() == imu.size() && imu.size() > 0;
  s += acc ? ", acc [m/s^2]" : "";
  s += mag ? ", mag" : "";
  s += "\ntime,gyr_x,gyr_y,gyr_z";
  s += acc ? ",acc_x,acc_y,acc_z" : "";
  s += mag ? ",mag_x,mag_y,mag_z" : "";
  s += "\n";
  for (std::size_t k = 0; k < imu.size(); ++k) {
    s += shortest(imu.time_s[k]);
    for (int i = 0; i < 3; ++i) s.append(1, ',').append(shortest(imu.gyro_imu_rad_s[k][i]));
    for (int i = 0; i < 3 && acc; ++i) s.append(1, ',').append(shortest(imu.acc_imu_m_s2[k][i]));
    for (int i = 0; i < 3 && mag; ++i) s.append(1, ',').append(shortest(imu.mag_imu[k][i]));
    s += "\n";
  }
  write_file_atomically(path, s);
}

void write_orientation_csv(const std::string& path, const OrientationSeries& orientation) {
  std::string s = "# imualign optical orientation: time [s, optical clock], q_world_marker [w x y z]\n";
  s += "time,qw,qx,qy,qz\n";
  for (std::size_t k = 0; k < orientation.size(); ++k) {
    const auto q = quat_to_wxyz(orientation.q_world_marker[k]);
    s += shortest(orientation.time_s[k]);
    for (double c : q) s.append(1, ',').append(shortest(c));
    s += "\n";
  }
  write_file_atomically(path, s);
}

void write_markers_csv(const std::string& path, const MarkerSeries& markers) {
  std::string s = "# imualign optical markers: time [s, optical clock], positions [m, world frame]\ntime";
  for (const auto& label : markers.labels) {
    for (const char* axis : {"_x", "_y", "_z"}) s.append(1, ',').append(label).append(axis);
  }
  s += "\n";
  for (std::size_t k = 0; k < markers.frames(); ++k) {
    s += shortest(markers.time_s[k]);
    for (std::size_t j = 0; j < markers.markers(); ++j) {
      const Vector3d& p = markers.at(k, j);
      for (int i = 0; i < 3; ++i) s.append(1, ',').append(shortest(p[i]));
    }
    s += "\n";
  }
  write_file_atomically(path, s);
}

}  // namespace imualign
