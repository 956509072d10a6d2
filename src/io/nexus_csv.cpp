// Vicon Nexus CSV reader (Trajectories section).
#include "io/nexus_csv.h"

#include <fast_float/fast_float.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "imualign/errors.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

using io::split_cells;
using io::trim_cell;

bool is_section_title(const std::string& line) {
  const std::string t = trim_cell(line.substr(0, line.find(',')));
  return t == "Trajectories" || t == "Devices" || t == "Model Outputs" || t == "Segments" || t == "Joints";
}

}  // namespace

bool looks_like_nexus_csv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (!trim_cell(line).empty()) return is_section_title(line);
  }
  return false;
}

std::vector<NexusSection> nexus_sections(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  std::vector<NexusSection> sections;
  std::string line;
  long row = 0;
  int header_line = 0;  // lines of the current section's 4-line header still to come
  bool in_section = false;
  while (std::getline(in, line)) {
    ++row;
    if (trim_cell(line).empty()) {
      in_section = false;
      continue;
    }
    if (!in_section && is_section_title(line)) {
      NexusSection s;
      s.title = trim_cell(line.substr(0, line.find(',')));
      s.first_row = row;
      sections.push_back(s);
      in_section = true;
      header_line = 4;
      continue;
    }
    if (sections.empty() || !in_section) continue;
    NexusSection& s = sections.back();
    if (header_line > 0) {
      const std::vector<std::string> cells = split_cells(line, ',');
      if (header_line == 4 && !cells.empty()) {
        fast_float::from_chars(cells[0].data(), cells[0].data() + cells[0].size(), s.rate_hz);
      } else if (header_line == 3) {
        for (const auto& c : cells) {
          if (!c.empty()) s.names.push_back(c);
        }
      } else if (header_line == 2) {
        s.columns = cells.size();
        while (s.columns > 0 && cells[s.columns - 1].empty()) --s.columns;
      }
      --header_line;
      continue;
    }
    ++s.rows;
  }
  return sections;
}

MarkerSeries read_nexus_trajectories(const std::string& path, const ReadOptions& options, std::string* note) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  std::string line;
  long row = 0;
  bool found = false;
  while (std::getline(in, line)) {
    ++row;
    if (trim_cell(line.substr(0, line.find(','))) == "Trajectories") {
      found = true;
      break;
    }
  }
  if (!found) throw InputError(path, 0, 0, "no 'Trajectories' section (a Vicon Nexus export without marker data)");
  auto next = [&](const char* what) {
    if (!std::getline(in, line)) throw InputError(path, row + 1, 0, std::string("the file ends before the ") + what + " row");
    ++row;
    return split_cells(line, ',');
  };
  const std::vector<std::string> rate_row = next("rate");
  double rate = 0.0;
  const std::string rate_text = rate_row.empty() ? "" : trim_cell(rate_row[0]);
  fast_float::from_chars(rate_text.data(), rate_text.data() + rate_text.size(), rate);
  if (!io::plausible_rate(rate)) {
    throw InputError(path, row, 1, "expected the frame rate (Hz, 0 < Hz <= 1e6), found '" + rate_text + "'");
  }
  const std::vector<std::string> names = next("marker names");
  const long names_row = row;
  next("Frame,Sub Frame,X,Y,Z header");
  const std::vector<std::string> units = next("units");
  MarkerSeries m;
  std::vector<std::size_t> columns;
  std::map<std::string, int> seen;
  for (std::size_t c = 2; c < names.size(); c += 3) {
    std::string name = trim_cell(names[c]);
    if (name.empty()) continue;
    const int n = ++seen[name];
    m.labels.push_back(n == 1 ? name : name + "_" + std::to_string(n));
    columns.push_back(c);
  }
  if (m.labels.empty()) throw InputError(path, names_row, 3, "no marker names in the Trajectories section");
  const std::string unit = units.size() > 2 ? trim_cell(units[2]) : "mm";
  const double scale = unit == "m" ? 1.0 : unit == "cm" ? 1e-2 : 1e-3;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  long first_frame = -1;
  io::TimeAxis time(path, 1, options.strict_time);
  while (std::getline(in, line)) {
    ++row;
    if (trim_cell(line).empty()) break;  // end of the section
    const std::vector<std::string> cells = split_cells(line, ',');
    auto number = [&](std::size_t c, bool required) {
      const std::string t = c < cells.size() ? trim_cell(cells[c]) : "";
      if (t.empty() && required) throw InputError(path, row, static_cast<long>(c + 1), "expected a number, found an empty cell");
      return io::number_cell(t, path, row, static_cast<long>(c + 1));
    };
    const double frame_number = number(0, true);
    if (!(std::abs(frame_number) < 1e15)) {
      throw InputError(path, row, 1, "expected a frame number, found " + std::to_string(frame_number));
    }
    const auto frame = static_cast<long>(frame_number);
    const double sub = cells.size() > 1 && !trim_cell(cells[1]).empty() ? number(1, true) : 0.0;
    if (first_frame < 0) first_frame = frame;
    const double t = (static_cast<double>(frame - first_frame) + sub) / rate;
    time.check(row, t);
    m.time_s.push_back(t);
    for (std::size_t c : columns) {
      Vector3d p;
      for (std::size_t i = 0; i < 3; ++i) {
        p[static_cast<Eigen::Index>(i)] =
            io::within(number(c + i, false), kMaxMarkerValue, path, row, static_cast<long>(c + i + 1), "marker position");
      }
      if (!p.allFinite()) p.setConstant(nan);
      m.positions_world_m.push_back(p * scale);
    }
  }
  if (m.time_s.empty()) throw InputError(path, row, 0, "no frames in the Trajectories section");
  time.finish();
  *note = "Vicon Nexus CSV (Trajectories), " + std::to_string(m.labels.size()) + " markers at " +
          std::to_string(static_cast<long>(std::lround(rate))) + " Hz, units " + unit;
  return m;
}

}  // namespace imualign
