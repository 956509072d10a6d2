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
#include <exception>
#include <map>
#include <string_view>
#include <thread>
#include <unistd.h>

#include "imualign/errors.h"
#include "io/file.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

const double kNan = std::numeric_limits<double>::quiet_NaN();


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

// The wanted columns of a table, column by column, in row order.
struct Columns {
  std::vector<std::vector<double>> values;  // values[i][k]: wanted column i, data row k
  std::size_t rows = 0;
  long first_line = 0;      // the first data row's line in the file
  std::vector<long> lines;  // each row's line when blank or comment lines lie among them; else empty
  long line(std::size_t row) const { return lines.empty() ? first_line + static_cast<long>(row) : lines[row]; }
};

// A table of numbers with named columns; rows are kept as they come (line numbers kept).
class CsvTable {
 public:
  CsvTable(std::string path, std::string bytes) : path_(std::move(path)), bytes_(std::move(bytes)), text_(bytes_) {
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

  CsvTable(const CsvTable&) = delete;  // text_ views bytes_
  CsvTable& operator=(const CsvTable&) = delete;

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


  // The wanted columns of every data row, parsed on `threads` threads (0 = all cores) in chunks
  // split at line boundaries; the values and any error are the same for any number of threads.
  Columns read_columns(const std::vector<std::size_t>& wanted, unsigned threads) const {
    std::vector<int> slot(fields_.size(), -1);
    for (std::size_t i = 0; i < wanted.size(); ++i) slot[wanted[i]] = static_cast<int>(i);
    // A header on the last line without its newline leaves the data's start past the end.
    const std::size_t end = text_.size(), begin = std::min(first_data_pos_, end);
    if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
    // Chunks of at least 4 MB: below that a thread costs more than it saves.
    const std::size_t chunks = std::clamp<std::size_t>((end - begin) / (std::size_t{4} << 20), 1, threads);
    std::vector<std::size_t> cut = {begin};
    for (std::size_t c = 1; c < chunks; ++c) {
      std::size_t at = begin + (end - begin) * c / chunks;
      const std::size_t nl = text_.find('\n', std::max(at, cut.back()));
      cut.push_back(nl == std::string_view::npos ? end : nl + 1);
    }
    cut.push_back(end);
    // Each chunk's lines bound its rows: every chunk parses straight into its own stretch of the
    // output columns (no per-chunk vectors to merge), and the stretches close up afterwards
    // where blank or comment lines left rows out.
    auto on_every_chunk = [chunks](auto&& f) {  // f(c) for each chunk, chunk 0 on this thread
      std::vector<std::thread> pool;
      for (std::size_t c = 1; c < chunks; ++c) pool.emplace_back(f, c);
      f(std::size_t{0});
      for (auto& t : pool) t.join();
    };
    std::vector<std::size_t> first_row(chunks + 1, 0);
    on_every_chunk([&](std::size_t c) {
      first_row[c + 1] = static_cast<std::size_t>(std::count(text_.begin() + static_cast<long>(cut[c]),
                                                             text_.begin() + static_cast<long>(cut[c + 1]), '\n'));
    });
    if (end > begin && text_[end - 1] != '\n') ++first_row[chunks];  // a last line without its newline
    for (std::size_t c = 0; c < chunks; ++c) first_row[c + 1] += first_row[c];
    Columns out;
    out.values.resize(wanted.size());
    for (auto& v : out.values) v.resize(first_row[chunks]);
    std::vector<Chunk> parts(chunks);
    on_every_chunk([&](std::size_t c) {
      try {
        std::vector<double*> into(wanted.size());
        for (std::size_t i = 0; i < wanted.size(); ++i) into[i] = out.values[i].data() + first_row[c];
        parse_chunk(cut[c], cut[c + 1], slot, into, &parts[c]);
      } catch (...) {
        parts[c].error = std::current_exception();
      }
    });
    // The first error in file order: its row is counted from the chunk's start.
    for (std::size_t c = 0; c < chunks; ++c) {
      if (!parts[c].error) continue;
      try {
        std::rethrow_exception(parts[c].error);
      } catch (const ChunkError& e) {
        const long base = first_data_line_ + static_cast<long>(std::count(text_.begin() + static_cast<long>(begin),
                                                                          text_.begin() + static_cast<long>(cut[c]), '\n'));
        throw InputError(path_, base + e.line, e.column, e.what);
      }
    }
    std::size_t rows = 0;
    bool skipped = false;
    for (std::size_t c = 0; c < chunks; ++c) {
      if (first_row[c] != rows) {  // close up behind rows a chunk left out
        for (auto& v : out.values) {
          std::copy(v.begin() + static_cast<long>(first_row[c]),
                    v.begin() + static_cast<long>(first_row[c] + parts[c].rows), v.begin() + static_cast<long>(rows));
        }
      }
      rows += parts[c].rows;
      skipped = skipped || parts[c].skipped;
    }
    if (rows == 0) throw InputError(path_, header_line_, 0, "no data rows after the header");
    for (auto& v : out.values) v.resize(rows);
    out.rows = rows;
    out.first_line = first_data_line_ + 1;
    if (skipped) {  // blank or comment lines among the data: every row's line, for messages
      out.lines.reserve(rows);
      std::size_t pos = first_data_pos_;
      long line = first_data_line_;
      std::string_view row;
      while (next_content_line(&pos, &line, &row)) out.lines.push_back(line);
    }
    return out;
  }

 private:
  // An error in a chunk, its line counted from the chunk's start (1 = its first line).
  struct ChunkError {
    long line;
    long column;
    std::string what;
  };
  struct Chunk {
    std::size_t rows = 0;
    bool skipped = false;  // blank or comment lines
    std::exception_ptr error;
  };

  // Parses the rows in [begin, end) (whole lines): wanted column i of the chunk's r-th row into
  // into[i][r] (room for one per line).
  void parse_chunk(std::size_t begin, std::size_t end, const std::vector<int>& slot, const std::vector<double*>& into,
                   Chunk* chunk) const {
    const std::size_t wanted = into.size();
    const char* p = text_.data() + begin;
    const char* const stop = text_.data() + end;
    long line = 0;
    std::vector<double> row_values(wanted);
    while (p < stop) {
      const char* eol = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(stop - p)));
      if (eol == nullptr) eol = stop;
      ++line;
      const char* row_end = eol;
      if (row_end > p && row_end[-1] == '\r') --row_end;
      const std::string_view row(p, static_cast<std::size_t>(row_end - p));
      p = eol + 1;
      const std::string_view t = trim(row);
      if (t.empty() || t.front() == '#') {
        chunk->skipped = true;
        continue;
      }
      parse_row(row, slot, row_values.data(), line);
      for (std::size_t i = 0; i < wanted; ++i) into[i][chunk->rows] = row_values[i];
      ++chunk->rows;
    }
  }

  // One row: every field walked once, the wanted ones parsed (fast_float straight from the
  // text; a cell it cannot take whole goes to parse(), which handles blanks, nan, decimal
  // commas and the messages).
  void parse_row(std::string_view row, const std::vector<int>& slot, double* values, long line) const {
    const char* p = row.data();
    const char* const end = row.data() + row.size();
    const std::size_t fields = fields_.size();
    for (std::size_t col = 0; col < fields; ++col) {
      if (col > 0) {
        if (p >= end) throw ChunkError{line, 0, field_count_message(row)};
        ++p;  // the separator
      }
      const int k = slot[col];
      if (k >= 0 && !decimal_comma_) {
        double v = 0.0;
        const auto r = fast_float::from_chars(p, end, v);
        if (r.ec == std::errc() && (r.ptr == end || *r.ptr == separator_) && std::isfinite(v)) {
          values[k] = v;
          p = r.ptr;
          continue;
        }
      }
      const char* cell_end = static_cast<const char*>(std::memchr(p, separator_, static_cast<std::size_t>(end - p)));
      if (cell_end == nullptr) cell_end = end;
      if (k >= 0) {
        try {
          values[k] = parse(std::string_view(p, static_cast<std::size_t>(cell_end - p)), 0, static_cast<long>(col + 1));
        } catch (const InputError& e) {
          throw ChunkError{line, e.column(), e.expected()};
        }
      }
      p = cell_end;
    }
    if (p != end) throw ChunkError{line, 0, field_count_message(row)};
  }
  std::string field_count_message(std::string_view row) const {
    std::vector<std::string_view> cells;
    split(row, &cells);
    return "expected " + std::to_string(fields_.size()) + " fields as in the header, found " + std::to_string(cells.size());
  }

  // The next line at or after *pos that is neither blank nor a '#' comment; *line counts lines
  // (1-based: it is the number of the line returned).
  bool next_content_line(std::size_t* pos, long* line, std::string_view* row) const {
    while (*pos < text_.size()) {
      std::size_t end = text_.find('\n', *pos);
      if (end == std::string::npos) end = text_.size();
      *row = text_.substr(*pos, end - *pos);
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
  std::string bytes_;  // never moved after text_ views it (the table is not movable)
  std::string_view text_;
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

// The first row (from 0) where one of the columns [from, to) holds a value beyond `limit`;
// c.rows when none does.
std::size_t first_beyond(const Columns& c, std::size_t from, std::size_t to, double limit) {
  std::size_t first = c.rows;
  for (std::size_t i = from; i < to; ++i) {
    const std::vector<double>& v = c.values[i];
    for (std::size_t k = 0; k < first; ++k) {
      if (std::abs(v[k]) > limit) {
        first = k;
        break;
      }
    }
  }
  return first;
}

// Three coordinates of columns i, i+1, i+2 as vectors (checked before).
std::vector<Vector3d> triples(const Columns& c, std::size_t i, double scale) {
  std::vector<Vector3d> out(c.rows);
  for (std::size_t axis = 0; axis < 3; ++axis) {
    const std::vector<double>& v = c.values[i + axis];
    for (std::size_t k = 0; k < c.rows; ++k) out[k][static_cast<Eigen::Index>(axis)] = scale * v[k];
  }
  return out;
}

// The rows' checks in file order, as if row by row: each row's time (TimeAxis), then its values;
// `first_bad` is the first row whose values fail (c->rows if none) and fail(k) throws its error.
// Returns the time column, moved out of c.
template <class Fail>
std::vector<double> checked_time(Columns* c, const std::string& path, long column, bool strict, std::size_t first_bad,
                                 Fail&& fail) {
  io::TimeAxis time(path, column, strict);
  const std::vector<double>& t = c->values[0];
  const std::size_t last = std::min(first_bad + 1, c->rows);
  for (std::size_t k = 0; k < last; ++k) time.check(c->line(k), t[k]);
  if (first_bad < c->rows) fail(first_bad);
  time.finish();
  return std::move(c->values[0]);
}

ImuSeries read_imu_csv_table(const CsvTable& table, const ReadOptions& options) {
  const std::string& path = table.path();
  std::vector<std::size_t> cols = {table.index("time"), table.index("gyr_x"), table.index("gyr_y"),
                                   table.index("gyr_z")};
  const bool has_acc = !options.gyro_only && table.has("acc_x") && table.has("acc_y") && table.has("acc_z");
  const bool has_mag = !options.gyro_only && table.has("mag_x") && table.has("mag_y") && table.has("mag_z");
  for (const char* axis : {"x", "y", "z"}) {
    if (has_acc) cols.push_back(table.index(std::string("acc_") + axis));
  }
  for (const char* axis : {"x", "y", "z"}) {
    if (has_mag) cols.push_back(table.index(std::string("mag_") + axis));
  }
  const double scale = options.gyro_unit == GyroUnit::deg_s ? M_PI / 180.0 : 1.0;
  Columns c = table.read_columns(cols, options.threads);
  const std::size_t first_bad = std::min({first_beyond(c, 1, 4, kMaxGyroValue),
                                          has_acc ? first_beyond(c, 4, 7, kMaxAccValue) : c.rows,
                                          has_mag ? first_beyond(c, has_acc ? 7 : 4, cols.size(), kMaxMagValue) : c.rows});
  ImuSeries imu;
  imu.time_s = checked_time(&c, path, static_cast<long>(cols[0] + 1), options.strict_time, first_bad, [&](std::size_t k) {
    for (std::size_t i = 1; i < cols.size(); ++i) {
      const bool gyro = i < 4, acc = !gyro && has_acc && i < 7;
      io::within(c.values[i][k], gyro ? kMaxGyroValue : acc ? kMaxAccValue : kMaxMagValue, path, c.line(k),
                 static_cast<long>(cols[i] + 1), gyro ? "gyro" : acc ? "accelerometer" : "magnetometer");
    }
  });
  imu.gyro_imu_rad_s = triples(c, 1, scale);
  if (has_acc) imu.acc_imu_m_s2 = triples(c, 4, 1.0);
  if (has_mag) imu.mag_imu = triples(c, has_acc ? 7 : 4, 1.0);
  return imu;
}

OpticalRecording read_optical_csv_table(const CsvTable& table, const ReadOptions& options) {
  const std::string& path = table.path();
  OpticalRecording rec;
  const std::size_t time_col = table.index("time");
  const bool has_quat = table.has("qw") && table.has("qx") && table.has("qy") && table.has("qz");
  if (has_quat && options.marker_labels.empty()) {
    rec.kind = OpticalRecording::Kind::orientation;
    const std::vector<std::size_t> cols = {time_col, table.index("qw"), table.index("qx"), table.index("qy"),
                                           table.index("qz")};
    Columns c = table.read_columns(cols, options.threads);
    auto& out = rec.orientation;
    out.q_world_marker.resize(c.rows);
    std::size_t first_bad = c.rows;
    for (std::size_t k = 0; k < c.rows; ++k) {
      const double a = c.values[1][k], b = c.values[2][k], x = c.values[3][k], y = c.values[4][k];
      if (!(std::isfinite(a) && std::isfinite(b) && std::isfinite(x) && std::isfinite(y))) {
        out.q_world_marker[k] = missing_quat();
        continue;
      }
      Quaterniond q = options.quat_order == QuatOrder::wxyz ? quat_from_wxyz(a, b, x, y) : quat_from_wxyz(y, a, b, x);
      const double norm = q.norm();
      if (!(std::abs(norm - 1.0) <= options.max_quat_norm_error)) {
        first_bad = k;
        break;
      }
      q.coeffs() /= norm;
      out.q_world_marker[k] = options.invert_quaternions ? q.conjugate() : q;
    }
    out.time_s = checked_time(&c, path, static_cast<long>(time_col + 1), options.strict_time, first_bad, [&](std::size_t k) {
      const double norm = std::sqrt(c.values[1][k] * c.values[1][k] + c.values[2][k] * c.values[2][k] +
                                    c.values[3][k] * c.values[3][k] + c.values[4][k] * c.values[4][k]);
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "quaternion (columns qw,qx,qy,qz) has norm %.6g, expected a unit quaternion (within %.3g)", norm,
                    options.max_quat_norm_error);
      throw InputError(path, c.line(k), static_cast<long>(cols[1] + 1), buf);
    });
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
  Columns c = table.read_columns(cols, options.threads);
  rec.kind = OpticalRecording::Kind::markers;
  auto& out = rec.markers;
  out.labels = chosen;
  const std::size_t m = chosen.size();
  const std::size_t first_bad = first_beyond(c, 1, cols.size(), kMaxMarkerValue);
  out.time_s = checked_time(&c, path, static_cast<long>(time_col + 1), options.strict_time, first_bad, [&](std::size_t k) {
    for (std::size_t i = 1; i < cols.size(); ++i) {
      io::within(c.values[i][k], kMaxMarkerValue, path, c.line(k), static_cast<long>(cols[i] + 1), "marker position");
    }
  });
  out.positions_world_m.resize(c.rows * m);
  for (std::size_t k = 0; k < c.rows; ++k) {
    for (std::size_t j = 0; j < m; ++j) {
      Vector3d p(c.values[1 + 3 * j][k], c.values[2 + 3 * j][k], c.values[3 + 3 * j][k]);
      if (!p.allFinite()) p.setConstant(kNan);  // a marker is present only with all three coordinates
      out.positions_world_m[k * m + j] = scale * p;
    }
  }
  return rec;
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
  return read_imu_csv_table(CsvTable(path, io::read_file(path)), options);
}

ImuSeries read_imu_csv_text(const std::string& path, std::string text, const ReadOptions& options) {
  return read_imu_csv_table(CsvTable(path, std::move(text)), options);
}

OpticalRecording read_optical_csv(const std::string& path, const ReadOptions& options) {
  return read_optical_csv_table(CsvTable(path, io::read_file(path)), options);
}

OpticalRecording read_optical_csv_text(const std::string& path, std::string text, const ReadOptions& options) {
  return read_optical_csv_table(CsvTable(path, std::move(text)), options);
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
