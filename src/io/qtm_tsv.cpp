// Qualisys QTM TSV reader (3D and 6D).
#include "io/qtm_tsv.h"

#include <fast_float/fast_float.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>

#include "imualign/errors.h"
#include "nearest_rotation.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

using io::blank;
using io::split_cells;

bool is_key(const std::string& s) {
  if (s.empty() || !std::isupper(static_cast<unsigned char>(s[0]))) return false;
  for (char c : s) {
    if (!(std::isupper(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

// The metadata, the "Frame" header row if any, and the data rows that follow, read row by row.
class QtmFile {
 public:
  explicit QtmFile(const std::string& path) : path_(path), in_(path) {
    if (!in_) throw InputError(path, 0, 0, "cannot open the file");
    std::string line;
    while (std::getline(in_, line)) {
      ++row_;
      std::vector<std::string> cells = split_cells(line, '\t');
      if (blank(cells)) continue;
      if (cells[0] == "Frame") {
        header = std::move(cells);
        return;
      }
      if (!is_key(cells[0])) {  // no header row: this is the first data row
        pending_ = std::move(cells);
        has_pending_ = true;
        return;
      }
      if (cells[0] == "EVENT") {
        QtmEvent e;
        e.label = cells.size() > 1 ? cells[1] : "";
        if (cells.size() > 2) e.frame = std::atol(cells[2].c_str());
        if (cells.size() > 3) fast_float::from_chars(cells[3].data(), cells[3].data() + cells[3].size(), e.time_s);
        events.push_back(e);
      } else {
        meta[cells[0]] = std::vector<std::string>(cells.begin() + 1, cells.end());
      }
    }
  }
  std::string value(const char* key) const {
    const auto it = meta.find(key);
    return it != meta.end() && !it->second.empty() ? it->second[0] : std::string();
  }
  // The names listed under key as written, trailing empty cells dropped.
  std::vector<std::string> raw_names(const char* key) const {
    const auto it = meta.find(key);
    if (it == meta.end()) return {};
    std::vector<std::string> raw = it->second;
    while (!raw.empty() && raw.back().empty()) raw.pop_back();
    return raw;
  }
  // The same with duplicates made unique (A, A_2).
  std::vector<std::string> names(const char* key) const {
    std::vector<std::string> out;
    const std::vector<std::string> raw = raw_names(key);
    std::map<std::string, int> seen;
    for (const auto& n : raw) {
      const int k = ++seen[n];
      out.push_back(k == 1 ? n : n + "_" + std::to_string(k));
    }
    return out;
  }
  double rate_hz() const {
    double rate = 0.0;
    const std::string f = value("FREQUENCY");
    fast_float::from_chars(f.data(), f.data() + f.size(), rate);
    if (!io::plausible_rate(rate)) {
      throw InputError(path_, 0, 0, "no plausible FREQUENCY in the metadata (expected the frame rate in Hz, 0 < Hz <= 1e6; found '" +
                                        f.substr(0, 40) + "')");
    }
    return rate;
  }
  /// The next non-blank data row; false at the end.
  bool next(std::vector<std::string>* cells) {
    if (has_pending_) {
      has_pending_ = false;
      *cells = std::move(pending_);
      return true;
    }
    std::string line;
    while (std::getline(in_, line)) {
      ++row_;
      *cells = split_cells(line, '\t');
      if (!blank(*cells)) return true;
    }
    return false;
  }
  long row() const { return row_; }
  /// A cell as a number; empty or NaN = missing (NaN); anything else that is not a number throws.
  double number(const std::vector<std::string>& cells, std::size_t c) const {
    static const double nan = std::numeric_limits<double>::quiet_NaN();
    if (c >= cells.size()) return nan;
    const std::string& t = cells[c];
    return t == "nan" || t == "NaN" || t == "NAN" ? nan : io::number_cell(t, path_, row_, static_cast<long>(c + 1));
  }

  std::map<std::string, std::vector<std::string>> meta;
  std::vector<QtmEvent> events;
  std::vector<std::string> header;

 private:
  std::string path_;
  std::ifstream in_;
  long row_ = 0;
  std::vector<std::string> pending_;
  bool has_pending_ = false;
};

// Timestamps: the Time column (offset 2: Frame, Time) or the frame count over the rate.
struct Clock {
  std::vector<double>* times;
  double rate_hz;
  io::TimeAxis axis;
  void push(const QtmFile& f, const std::vector<std::string>& cells, bool time_column) {
    const double t = time_column ? f.number(cells, 1) : static_cast<double>(times->size()) / rate_hz;
    axis.check(f.row(), t);
    times->push_back(t);
  }
  void start_at_zero() {
    axis.finish();
    const double t0 = times->front();
    for (double& t : *times) t -= t0;
  }
};

}  // namespace

bool looks_like_qtm_tsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return false;
  return line.rfind("NO_OF_FRAMES\t", 0) == 0 || line.rfind("FILE_VERSION\t", 0) == 0;
}

bool qtm_tsv_is_6d(const std::string& path) { return QtmFile(path).value("DATA_INCLUDED") == "6D"; }

std::vector<std::string> qtm_6d_bodies(const std::string& path) { return QtmFile(path).names("BODY_NAMES"); }

std::vector<QtmEvent> qtm_events(const std::string& path) { return QtmFile(path).events; }

MarkerSeries read_qtm_tsv(const std::string& path, const ReadOptions& options, std::string* note) {
  QtmFile f(path);
  if (f.value("DATA_INCLUDED") == "6D") {
    throw InputError(path, 0, 0, "a QTM 6D (rigid body) export, not marker trajectories: read it as orientation");
  }
  const double rate = f.rate_hz();
  MarkerSeries m;
  m.labels = f.names("MARKER_NAMES");
  if (m.labels.empty()) throw InputError(path, 0, 0, "no MARKER_NAMES in the metadata");
  const std::size_t expected = 3 * m.labels.size();
  bool time_column = false;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Clock clock{&m.time_s, rate, io::TimeAxis(path, 2, options.strict_time)};
  std::vector<std::string> cells;
  while (f.next(&cells)) {
    // With Frame and Time columns, or coordinates alone.
    const std::size_t offset = cells.size() >= expected + 2 ? 2 : 0;
    if (cells.size() < expected) {
      throw InputError(path, f.row(), 0, "expected " + std::to_string(expected) + " coordinates (3 per marker), found " +
                                             std::to_string(cells.size()) + " fields");
    }
    time_column = offset == 2;
    clock.push(f, cells, time_column);
    for (std::size_t j = 0; j < m.labels.size(); ++j) {
      Vector3d p;
      for (int i = 0; i < 3; ++i) {
        const std::size_t c = offset + 3 * j + static_cast<std::size_t>(i);
        p[i] = io::within(f.number(cells, c), kMaxMarkerValue, path, f.row(), static_cast<long>(c + 1), "marker position");
      }
      if (!p.allFinite()) p.setConstant(nan);
      m.positions_world_m.push_back(p * 1e-3);  // QTM writes mm
    }
  }
  if (m.time_s.empty()) throw InputError(path, f.row(), 0, "no data rows");
  clock.start_at_zero();
  *note = "Qualisys QTM TSV (3D), " + std::to_string(m.labels.size()) + " markers at " + f.value("FREQUENCY") + " Hz" +
          (f.header.empty() ? ", no header row" : "") +
          (time_column ? ", timestamps from the Time column" : " (no Time column: timestamps from the rate)") + ", mm";
  return m;
}

OrientationSeries read_qtm_6d_tsv(const std::string& path, const ReadOptions& options, std::string* note) {
  QtmFile f(path);
  if (f.value("DATA_INCLUDED") != "6D") throw InputError(path, 0, 0, "not a QTM 6D export (DATA_INCLUDED is not 6D)");
  const double rate = f.rate_hz();
  const std::vector<std::string> bodies = f.names("BODY_NAMES");
  if (bodies.empty()) throw InputError(path, 0, 0, "no BODY_NAMES in the metadata");
  const std::string list = io::join(bodies);
  const std::size_t body = io::choose_one(bodies, options.rigid_body, path, "rigid body", "rigid bodies", "--rigid-body");
  // Rot[0] of the chosen body: by name in the header row ("NAME X" starts a body's 16 columns),
  // else at its place in the fixed layout.
  constexpr std::size_t kPerBody = 16, kRot = 7;
  std::size_t rot0 = 0;
  bool time_column = !f.header.empty();
  if (!f.header.empty()) {
    // The n-th "NAME X" column for the n-th body of that name (names may repeat).
    const std::vector<std::string> raw = f.raw_names("BODY_NAMES");
    const auto occurrence = static_cast<std::size_t>(std::count(raw.begin(), raw.begin() + static_cast<std::ptrdiff_t>(body), raw[body]));
    std::size_t start = f.header.size(), seen = 0;
    for (std::size_t c = 0; c < f.header.size() && start == f.header.size(); ++c) {
      if (f.header[c] == raw[body] + " X" && seen++ == occurrence) start = c;
    }
    if (start == f.header.size()) {
      throw InputError(path, f.row(), 0, "no column '" + raw[body] + " X' in the header row");
    }
    rot0 = start + kRot;
    for (std::size_t i = 0; i < 9; ++i) {
      const std::string want = "Rot[" + std::to_string(i) + "]";
      if (rot0 + i >= f.header.size() || f.header[rot0 + i] != want) {
        throw InputError(path, f.row(), static_cast<long>(rot0 + i + 1), "expected column " + want + " of body " + bodies[body]);
      }
    }
  }
  OrientationSeries o;
  Clock clock{&o.time_s, rate, io::TimeAxis(path, 2, options.strict_time)};
  std::vector<std::string> cells;
  std::size_t untracked = 0;
  while (f.next(&cells)) {
    if (f.header.empty()) {  // with Frame and Time columns, or the bodies' columns alone
      time_column = cells.size() >= kPerBody * bodies.size() + 2;
      rot0 = (time_column ? 2 : 0) + kPerBody * body + kRot;
    }
    if (cells.size() < rot0 + 9) {
      throw InputError(path, f.row(), 0, "expected at least " + std::to_string(rot0 + 9) + " fields (16 per rigid body), found " +
                                             std::to_string(cells.size()));
    }
    clock.push(f, cells, time_column);
    Matrix3d r;
    for (int i = 0; i < 9; ++i) r(i % 3, i / 3) = f.number(cells, rot0 + static_cast<std::size_t>(i));  // column by column
    if (!r.allFinite() || r.isZero(0.0)) {
      o.q_world_marker.push_back(missing_quat());
      ++untracked;
      continue;
    }
    if ((r.transpose() * r - Matrix3d::Identity()).norm() > 0.01 || r.determinant() < 0.0) {
      throw InputError(path, f.row(), static_cast<long>(rot0 + 1),
                       "Rot[0..8] of body " + bodies[body] + " is not a rotation matrix");
    }
    o.q_world_marker.push_back(nearest_rotation(r).q);  // exports round to 5 decimals
  }
  if (o.time_s.empty()) throw InputError(path, f.row(), 0, "no data rows");
  clock.start_at_zero();
  *note = "Qualisys QTM TSV (6D), rigid body " + bodies[body] + " of " + std::to_string(bodies.size()) + " (" + list + ") at " +
          f.value("FREQUENCY") + " Hz" + (time_column ? ", timestamps from the Time column" : " (no Time column: timestamps from the rate)") +
          ", orientation from Rot[0..8], " + std::to_string(untracked) + " frames not tracked";
  return o;
}

}  // namespace imualign
