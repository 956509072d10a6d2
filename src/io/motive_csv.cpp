// OptiTrack Motive CSV reader.
#include "io/motive_csv.h"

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

// The key/value row, the labelled rows up to "Frame,Time,...", and the columns they name.
struct MotiveHeader {
  std::map<std::string, std::string> info;
  long header_row = 0;
  std::string rotation_type;
  std::string length;  // "Length Units" as written
  double scale = 1.0;  // to metres
  std::vector<std::string> bodies;  // rigid bodies with Rotation columns, in file order
  std::map<std::string, std::map<std::string, std::size_t>> rotation;  // body -> axis -> column
  std::map<std::string, std::map<std::string, std::size_t>> body_position;  // the rigid body's origin
  std::vector<std::string> marker_labels;
  std::map<std::string, std::map<std::string, std::size_t>> marker_position;
};

std::string cell(const std::vector<std::string>& v, std::size_t c) { return c < v.size() ? v[c] : std::string(); }

MotiveHeader read_header(std::istream& in, const std::string& path, long* row_out) {
  MotiveHeader h;
  std::string line;
  long& row = *row_out;
  auto& info = h.info;
  long& header_row = h.header_row;
  // Row 1: key/value pairs.
  if (!std::getline(in, line)) throw InputError(path, 0, 0, "the file is empty");
  ++row;
  const std::vector<std::string> kv = split_cells(line, ',');
  for (std::size_t i = 0; i + 1 < kv.size(); i += 2) info[kv[i]] = kv[i + 1];
  // The labelled rows up to the "Frame" row.
  std::vector<std::string> types, names, quantities, axes;
  while (std::getline(in, line)) {
    ++row;
    std::vector<std::string> cells = split_cells(line, ',');
    if (io::blank(cells)) continue;
    if (cells[0] == "Frame") {
      axes = cells;
      header_row = row;
      break;
    }
    bool has_type = false, has_quantity = false;
    for (const auto& c : cells) {
      has_type = has_type || c == "Rigid Body" || c == "Marker" || c == "Rigid Body Marker" || c == "Bone";
      has_quantity = has_quantity || c == "Rotation" || c == "Position";
    }
    if (cells.size() > 1 && cells[1] == "Name") names = cells;
    else if (has_type && types.empty()) types = cells;
    else if (has_quantity) quantities = cells;
    else if (!types.empty() && names.empty() && !(cells.size() > 1 && (cells[1] == "ID" || cells[1] == "Parent"))) names = cells;
  }
  if (header_row == 0 || types.empty() || names.empty() || quantities.empty()) {
    throw InputError(path, row, 0, "not the Motive layout: expected rows of column types, names, quantities and a 'Frame,Time,...' row");
  }
  h.rotation_type = info.count("Rotation Type") ? info["Rotation Type"] : "Quaternion";
  h.length = info.count("Length Units") ? info["Length Units"] : "Meters";
  h.scale = h.length == "Millimeters" ? 1e-3 : h.length == "Centimeters" ? 1e-2 : 1.0;

  // Rigid bodies: their Rotation X,Y,Z,W columns.
  auto& bodies = h.bodies;
  auto& rotation = h.rotation;
  auto& marker_labels = h.marker_labels;
  auto& marker_position = h.marker_position;
  for (std::size_t c = 2; c < axes.size(); ++c) {
    const std::string type = cell(types, c), name = cell(names, c), quantity = cell(quantities, c), axis = cell(axes, c);
    if (type == "Rigid Body" && quantity == "Rotation") {
      if (!rotation.count(name)) bodies.push_back(name);
      rotation[name][axis] = c;
    }
    if (type == "Rigid Body" && quantity == "Position") h.body_position[name][axis] = c;
    if (type == "Marker" && quantity == "Position") {
      if (!marker_position.count(name)) marker_labels.push_back(name);
      marker_position[name][axis] = c;
    }
  }
  return h;
}

}  // namespace

std::vector<std::string> motive_rigid_bodies(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  long row = 0;
  return read_header(in, path, &row).bodies;
}

bool looks_like_motive_csv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  return std::getline(in, line) && trim_cell(line).rfind("Format Version", 0) == 0;
}

OpticalRecording read_motive_csv(const std::string& path, const ReadOptions& options, std::string* note) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  long row = 0;
  MotiveHeader h = read_header(in, path, &row);
  std::string line;
  const long header_row = h.header_row;
  const std::string& rotation_type = h.rotation_type;
  const double scale = h.scale;
  const std::string& length = h.length;
  auto& info = h.info;
  const auto& bodies = h.bodies;
  auto& rotation = h.rotation;
  const auto& marker_labels = h.marker_labels;
  auto& marker_position = h.marker_position;
  OpticalRecording rec;
  const bool want_markers = !options.marker_labels.empty() || bodies.empty();
  std::string body;
  if (!want_markers) {
    if (rotation_type != "Quaternion") {
      throw InputError(path, 1, 0, "rigid-body rotations are exported as '" + rotation_type +
                                       "': export quaternions from Motive (Rotation Type: Quaternion)");
    }
    body = bodies[io::choose_one(bodies, options.rigid_body, path, "rigid body", "rigid bodies", "--rigid-body")];
    for (const char* a : {"X", "Y", "Z", "W"}) {
      if (!rotation[body].count(a)) throw InputError(path, header_row, 0, "rigid body '" + body + "' has no rotation " + a + " column");
    }
    rec.kind = OpticalRecording::Kind::orientation;
  } else {
    rec.kind = OpticalRecording::Kind::markers;
    for (std::size_t j : io::select_labels(marker_labels, options.marker_labels, path)) {
      rec.markers.labels.push_back(marker_labels[j]);
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double t0 = nan;
  io::TimeAxis time(path, 2, options.strict_time);
  while (std::getline(in, line)) {
    ++row;
    const std::vector<std::string> cells = split_cells(line, ',');
    if (io::blank(cells)) continue;
    auto number = [&](std::size_t c) { return io::number_cell(cell(cells, c), path, row, static_cast<long>(c + 1)); };
    const double t = number(1);
    time.check(row, t);
    if (std::isnan(t0)) t0 = t;
    std::vector<double>& times = rec.kind == OpticalRecording::Kind::orientation ? rec.orientation.time_s : rec.markers.time_s;
    times.push_back(t - t0);
    if (rec.kind == OpticalRecording::Kind::orientation) {
      auto& cols = rotation[body];
      // Motive writes X, Y, Z, W.
      Quaterniond q = quat_from_wxyz(number(cols["W"]), number(cols["X"]), number(cols["Y"]), number(cols["Z"]));
      if (!q.coeffs().allFinite()) {
        q = missing_quat();
      } else if (std::abs(q.norm() - 1.0) > options.max_quat_norm_error) {
        throw InputError(path, row, static_cast<long>(cols["X"] + 1), "rigid-body rotation is not a unit quaternion");
      } else {
        q.normalize();
      }
      rec.orientation.q_world_marker.push_back(q);
      // The rigid body's origin (its pivot), for the accelerometer, where asked and exported.
      auto& pos = h.body_position[body];
      if (options.optical_positions && pos.count("X") && pos.count("Y") && pos.count("Z")) {
        Vector3d p;
        for (int i = 0; i < 3; ++i) {
          const std::size_t c = pos[std::string(1, "XYZ"[i])];
          p[i] = io::within(number(c), kMaxMarkerValue, path, row, static_cast<long>(c + 1), "rigid-body position");
        }
        rec.orientation.origin_world_m.push_back(p.allFinite() ? Vector3d(p * scale) : Vector3d::Constant(nan));
      }
    } else {
      for (const auto& l : rec.markers.labels) {
        auto& cols = marker_position[l];
        Vector3d p;
        for (int i = 0; i < 3; ++i) {
          const std::size_t c = cols[std::string(1, "XYZ"[i])];
          p[i] = io::within(number(c), kMaxMarkerValue, path, row, static_cast<long>(c + 1), "marker position");
        }
        if (!p.allFinite()) p.setConstant(nan);
        rec.markers.positions_world_m.push_back(p * scale);
      }
    }
  }
  const std::size_t n = rec.kind == OpticalRecording::Kind::orientation ? rec.orientation.size() : rec.markers.frames();
  if (n == 0) throw InputError(path, row, 0, "no data rows");
  time.finish();
  *note = "OptiTrack Motive CSV (format " + (info.count("Format Version") ? info["Format Version"] : "?") + "), " +
          (rec.kind == OpticalRecording::Kind::orientation ? "rigid body '" + body + "'" : std::to_string(rec.markers.markers()) + " markers") +
          ", " + std::to_string(n) + " frames, units " + length;
  return rec;
}

}  // namespace imualign
