// Qualisys QTM TSV reader (3D).
#include "imualign/io/qtm_tsv.h"

#include <fast_float/fast_float.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>

#include "imualign/errors.h"
#include "text_cells.h"

namespace imualign {
namespace {

using io::split_cells;
using io::trim_cell;

bool is_key(const std::string& s) {
  if (s.empty() || !std::isupper(static_cast<unsigned char>(s[0]))) return false;
  for (char c : s) {
    if (!(std::isupper(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

}  // namespace

bool looks_like_qtm_tsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return false;
  return line.rfind("NO_OF_FRAMES\t", 0) == 0 || line.rfind("FILE_VERSION\t", 0) == 0;
}

MarkerSeries read_qtm_tsv(const std::string& path, std::string* note) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  std::map<std::string, std::vector<std::string>> meta;
  std::string line;
  long row = 0;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> first_data;  // a data row met while reading metadata
  while (std::getline(in, line)) {
    ++row;
    std::vector<std::string> cells = split_cells(line, '\t');
    if (cells.empty() || (cells.size() == 1 && cells[0].empty())) continue;
    if (cells[0] == "Frame") {
      header = cells;
      break;
    }
    if (!is_key(cells[0])) {  // no header row: this is the first data row
      first_data.push_back(cells);
      break;
    }
    meta[cells[0]] = std::vector<std::string>(cells.begin() + 1, cells.end());
  }
  auto value = [&](const char* key) { return meta.count(key) && !meta[key].empty() ? meta[key][0] : std::string(); };
  if (value("DATA_INCLUDED") == "6D") {
    throw InputError(path, 0, 0, "a QTM 6DOF export: not read yet (export 3D marker data, or convert the rigid body)");
  }
  double rate = 0.0;
  const std::string f = value("FREQUENCY");
  fast_float::from_chars(f.data(), f.data() + f.size(), rate);
  if (!(rate > 0.0)) throw InputError(path, 0, 0, "no FREQUENCY in the metadata (expected the frame rate in Hz)");
  MarkerSeries m;
  std::vector<std::string> names = meta.count("MARKER_NAMES") ? meta["MARKER_NAMES"] : std::vector<std::string>{};
  while (!names.empty() && names.back().empty()) names.pop_back();
  if (names.empty()) throw InputError(path, 0, 0, "no MARKER_NAMES in the metadata");
  std::map<std::string, int> seen;
  for (const auto& n : names) {
    const int k = ++seen[n];
    m.labels.push_back(k == 1 ? n : n + "_" + std::to_string(k));
  }
  const std::size_t expected = 3 * names.size();
  bool time_column = false;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto parse_row = [&](const std::vector<std::string>& cells) {
    // With Frame and Time columns, or coordinates alone.
    const std::size_t offset = cells.size() >= expected + 2 ? 2 : 0;
    if (cells.size() < expected + offset || (offset == 0 && cells.size() < expected)) {
      throw InputError(path, row, 0, "expected " + std::to_string(expected) + " coordinates (3 per marker), found " +
                                         std::to_string(cells.size()) + " fields");
    }
    auto number = [&](std::size_t c) {
      const std::string& t = cells[c];
      if (t.empty() || t == "nan" || t == "NaN" || t == "NAN") return nan;  // missing
      double v = 0.0;
      const auto r = fast_float::from_chars(t.data(), t.data() + t.size(), v);
      if (r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(v)) {
        throw InputError(path, row, static_cast<long>(c + 1), "expected a number, found '" + t.substr(0, 40) + "'");
      }
      return v;
    };
    time_column = offset == 2;
    const double t = offset == 2 ? number(1) : static_cast<double>(m.time_s.size()) / rate;
    if (!std::isfinite(t)) throw InputError(path, row, 2, "the time is missing");
    if (!m.time_s.empty() && !(t > m.time_s.back())) throw InputError(path, row, 2, "time is not strictly increasing");
    m.time_s.push_back(t);
    for (std::size_t j = 0; j < names.size(); ++j) {
      Vector3d p(number(offset + 3 * j), number(offset + 3 * j + 1), number(offset + 3 * j + 2));
      if (!p.allFinite()) p.setConstant(nan);
      m.positions_world_m.push_back(p * 1e-3);  // QTM writes mm
    }
  };
  for (const auto& cells : first_data) parse_row(cells);
  while (std::getline(in, line)) {
    ++row;
    const std::vector<std::string> cells = split_cells(line, '\t');
    if (cells.empty() || (cells.size() == 1 && cells[0].empty())) continue;
    parse_row(cells);
  }
  if (m.time_s.empty()) throw InputError(path, row, 0, "no data rows");
  const double t0 = m.time_s.front();
  for (double& t : m.time_s) t -= t0;
  *note = "Qualisys QTM TSV (3D), " + std::to_string(names.size()) + " markers at " + f + " Hz" +
          (header.empty() ? ", no header row" : "") +
          (time_column ? ", timestamps from the Time column" : " (no Time column: timestamps from the rate)") + ", mm";
  return m;
}

}  // namespace imualign
