// The calibration, segments, errors and summary files of `imualign evaluate`.
#include "evaluation_report.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>
#include <sstream>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "io/file.h"
#include "json_util.h"

namespace imualign {
namespace {

using nlohmann::json;

constexpr double kPiLimit = 3.14159265358979323846;  // a world-frame 1-sigma of 180 deg: nothing known

using json_util::number;
using json_util::quat;

Quaterniond read_quat(const json& j, const std::string& path, const char* key) {
  const json* v = j.contains(key) ? &j[key] : nullptr;
  if (v == nullptr || !v->is_array() || v->size() != 4) {
    throw InputError(path, 0, 0, std::string("expected key '") + key + "' holding [w, x, y, z]");
  }
  double c[4];
  for (int i = 0; i < 4; ++i) {
    if (!(*v)[i].is_number()) throw InputError(path, 0, 0, std::string("'") + key + "' must hold 4 numbers");
    c[i] = (*v)[i].get<double>();
  }
  Quaterniond unit;
  if (!normalized_if_finite(quat_from_wxyz(c[0], c[1], c[2], c[3]), &unit)) {
    throw InputError(path, 0, 0, std::string("'") + key + "' must be a nonzero finite quaternion [w, x, y, z]");
  }
  return unit;
}

double read_number(const json& j, const std::string& path, const char* key, bool required, double otherwise) {
  if (!j.contains(key) || j[key].is_null()) {
    if (required) throw InputError(path, 0, 0, std::string("expected key '") + key + "' holding a number");
    return otherwise;
  }
  if (!j[key].is_number() || !std::isfinite(j[key].get<double>())) {
    throw InputError(path, 0, 0, std::string("'") + key + "' must be a finite number");
  }
  return j[key].get<double>();
}

std::string figures_line(const char* what, const ErrorFigures& f, bool exact) {
  char buf[400];
  if (f.samples == 0) {
    std::snprintf(buf, sizeof buf, "%-22s no compared samples\n", what);
    return buf;
  }
  if (exact) {
    std::snprintf(buf, sizeof buf, "%-22s RMSE total %.3f deg, heading %.3f, inclination %.3f (%zu samples)\n", what,
                  f.total_rmse_deg, f.heading_rmse_deg, f.inclination_rmse_deg, f.samples);
    return buf;
  }
  std::snprintf(buf, sizeof buf,
                "%-22s RMSE total %.3f ± %.3f deg, heading %.3f ± %.3f, inclination %.3f ± %.3f (%zu samples)\n", what,
                f.total_rmse_deg, f.total_rmse_std_deg, f.heading_rmse_deg, f.heading_rmse_std_deg,
                f.inclination_rmse_deg, f.inclination_rmse_std_deg, f.samples);
  return buf;
}

json figures_json(const ErrorFigures& f) {
  return {{"samples", f.samples},
          {"total_rmse_deg", number(f.total_rmse_deg)},
          {"heading_rmse_deg", number(f.heading_rmse_deg)},
          {"inclination_rmse_deg", number(f.inclination_rmse_deg)},
          {"total_rmse_std_deg", number(f.total_rmse_std_deg)},
          {"heading_rmse_std_deg", number(f.heading_rmse_std_deg)},
          {"inclination_rmse_std_deg", number(f.inclination_rmse_std_deg)},
          {"total_max_deg", number(f.total_max_deg)}};
}

}  // namespace

CalibrationFile read_calibration_json(const std::string& path) {
  const std::string text = io::read_file(path);
  const json j = json_util::parse_strict(text, path, "an imualign calibration result");
  if (!j.is_object()) throw InputError(path, 0, 0, "expected a JSON object (an imualign calibration result)");
  CalibrationFile c;
  ReferenceAlignment& a = c.alignment;
  // Quaternions as written by calibrate: unit to rounding, and q_imu_marker its inverse.
  auto unit = [&](const char* key) {
    const Quaterniond q = read_quat(j, path, key);
    const json& v = j[key];
    const double norm = std::sqrt(std::pow(v[0].get<double>(), 2) + std::pow(v[1].get<double>(), 2) +
                                  std::pow(v[2].get<double>(), 2) + std::pow(v[3].get<double>(), 2));
    if (std::abs(norm - 1.0) > 1e-6) {
      throw InputError(path, 0, 0, std::string("'") + key + "' must be a unit quaternion (its norm is " + std::to_string(norm) + ")");
    }
    return q;
  };
  a.q_marker_imu = unit("q_marker_imu");
  if (j.contains("q_imu_marker") && !j["q_imu_marker"].is_null()) {
    const Quaterniond inverse = unit("q_imu_marker");
    if (std::abs(inverse.dot(a.q_marker_imu.conjugate())) < 1.0 - 1e-9) {
      throw InputError(path, 0, 0, "'q_imu_marker' is not the inverse of 'q_marker_imu': the file has been changed by hand");
    }
  }
  auto bounded = [&](const char* key, bool required, double limit, const char* what) {
    const double v = read_number(j, path, key, required, 0.0);
    if (!(std::abs(v) <= limit)) {
      throw InputError(path, 0, 0, std::string("'") + key + "' must be " + what + " (found " + std::to_string(v) + ")");
    }
    return v;
  };
  a.time_offset_s = bounded("time_offset_s", true, 1e10, "at most 1e10 s in size");
  a.clock_drift_ppm = bounded("clock_drift_ppm", false, 1e5, "at most 1e5 ppm in size");
  a.clock_reference_time_s = bounded("clock_reference_time_s", false, 1e10, "at most 1e10 s in size");
  if (!j.contains("usable") || !j["usable"].is_boolean()) throw InputError(path, 0, 0, "expected key 'usable' (true or false)");
  c.usable = j["usable"].get<bool>();
  if (j.contains("status") && j["status"].is_string()) c.status = j["status"].get<std::string>();
  if (j.contains("message") && j["message"].is_string()) c.message = j["message"].get<std::string>();
  if (j.contains("method") && j["method"].is_string()) c.method = j["method"].get<std::string>();
  const json* d = j.contains("diagnostics") && j["diagnostics"].is_object() ? &j["diagnostics"] : nullptr;
  // A 3 x 3 or 8 x 8 matrix of numbers (null: an unobservable direction, refused as such).
  auto matrix = [&](const json* m, int size, const std::string& key, Eigen::MatrixXd* out) {
    bool ok = m != nullptr && m->is_array() && static_cast<int>(m->size()) == size;
    for (int r = 0; ok && r < size; ++r) ok = (*m)[r].is_array() && static_cast<int>((*m)[r].size()) == size;
    if (!ok) return false;
    out->resize(size, size);
    for (int r = 0; r < size; ++r) {
      for (int k = 0; k < size; ++k) {
        const json& v = (*m)[r][k];
        if (!v.is_number() || !std::isfinite(v.get<double>())) {
          throw InputError(path, 0, 0, "'" + key + "' holds a value that is not a finite number (row " + std::to_string(r + 1) +
                                           ", column " + std::to_string(k + 1) + "): an unobservable direction");
        }
        (*out)(r, k) = v.get<double>();
      }
    }
    return true;
  };
  const std::string cov_key = "diagnostics.covariance_rotation_rad_bias_rad_s_offset_s_drift";
  Eigen::MatrixXd m;
  if (matrix(d != nullptr && d->contains("covariance_rotation_rad_bias_rad_s_offset_s_drift")
                 ? &(*d)["covariance_rotation_rad_bias_rad_s_offset_s_drift"]
                 : nullptr,
             8, cov_key, &m)) {
    const int index[5] = {0, 1, 2, 6, 7};  // rotation, offset, drift of [rotation, bias, offset, drift]
    for (int r = 0; r < 5; ++r) {
      for (int k = 0; k < 5; ++k) a.covariance(r, k) = m(index[r], index[k]);
    }
    c.covariance_full = true;
  } else {
    if (d != nullptr && d->contains("covariance_rotation_rad_bias_rad_s_offset_s_drift")) {
      throw InputError(path, 0, 0, "'" + cov_key + "' must be an 8 x 8 matrix of numbers");
    }
    const double deg = 3.14159265358979323846 / 180.0;
    if (!j.contains("rotation_std_deg") || !j["rotation_std_deg"].is_array() || j["rotation_std_deg"].size() != 3) {
      throw InputError(path, 0, 0, "expected 'rotation_std_deg' [x, y, z] (or the covariance in diagnostics)");
    }
    for (int i = 0; i < 3; ++i) {
      const json& v = j["rotation_std_deg"][i];
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        throw InputError(path, 0, 0, "'rotation_std_deg' must hold 3 finite numbers: an axis without one is unobservable");
      }
      a.covariance(i, i) = std::pow(v.get<double>() * deg, 2);
    }
    a.covariance(3, 3) = std::pow(read_number(j, path, "time_offset_std_s", false, 0.0), 2);
    a.covariance(4, 4) = std::pow(read_number(j, path, "clock_drift_std_ppm", false, 0.0) * 1e-6, 2);
  }
  if (j.contains("q_earth_world") && !j["q_earth_world"].is_null()) {
    a.q_earth_world = unit("q_earth_world");
    c.has_q_earth_world = true;
    c.heading_source = j.contains("heading_source") && j["heading_source"].is_string() ? j["heading_source"].get<std::string>() : "";
    if (c.heading_source != "magnetometer" && c.heading_source != "free") {
      throw InputError(path, 0, 0, "'heading_source' must be \"magnetometer\" or \"free\" beside q_earth_world");
    }
    const json* wf = d != nullptr && d->contains("world_frame") ? &(*d)["world_frame"] : nullptr;
    Eigen::MatrixXd w, x;
    if (!matrix(wf != nullptr && wf->contains("covariance_rad2") ? &(*wf)["covariance_rad2"] : nullptr, 3,
                "diagnostics.world_frame.covariance_rad2", &w)) {
      throw InputError(path, 0, 0, "expected 'diagnostics.world_frame.covariance_rad2' (3 x 3) beside q_earth_world");
    }
    a.covariance.bottomRightCorner<3, 3>() = w;
    // The cross-covariance with the rotation is not square in general, but 3 x 3 here.
    if (wf != nullptr && wf->contains("cross_covariance_marker_imu_rad2") &&
        matrix(&(*wf)["cross_covariance_marker_imu_rad2"], 3, "diagnostics.world_frame.cross_covariance_marker_imu_rad2", &x)) {
      a.covariance.block<3, 3>(5, 0) = x;
      a.covariance.block<3, 3>(0, 5) = x.transpose();
    }
    const json* clock = wf != nullptr && wf->contains("cross_covariance_offset_s_drift") ? &(*wf)["cross_covariance_offset_s_drift"]
                                                                                        : nullptr;
    if (clock != nullptr) {
      bool ok = clock->is_array() && clock->size() == 3;
      for (int r = 0; ok && r < 3; ++r) {
        ok = (*clock)[r].is_array() && (*clock)[r].size() == 2 && (*clock)[r][0].is_number() && (*clock)[r][1].is_number();
      }
      if (!ok) throw InputError(path, 0, 0, "'diagnostics.world_frame.cross_covariance_offset_s_drift' must be 3 x 2 numbers");
      for (int r = 0; r < 3; ++r) {
        for (int k = 0; k < 2; ++k) a.covariance(5 + r, 3 + k) = a.covariance(3 + k, 5 + r) = (*clock)[r][k].get<double>();
      }
    }
    a.heading_free = c.heading_source == "free";
    c.earth_frame = j.contains("earth_frame") && j["earth_frame"].is_string() ? j["earth_frame"].get<std::string>() : "enu";
    if (c.earth_frame != "enu" && c.earth_frame != "nwu") throw InputError(path, 0, 0, "'earth_frame' must be \"enu\" or \"nwu\"");
  }
  // The covariance must be one: symmetric, with a non-negative spectrum (to rounding), and no
  // 1-sigma beyond what a usable result can have (3 deg, 1 s, 1e5 ppm, 180 deg).
  const Eigen::Matrix<double, 8, 8>& cov = a.covariance;
  const double scale = std::max(cov.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  if (!cov.allFinite() || (cov - cov.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale ||
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 8, 8>>(cov).eigenvalues().minCoeff() < -1e-9 * scale) {
    throw InputError(path, 0, 0, "the covariance is not one (not symmetric, or a negative variance): the file has been changed");
  }
  const double rad = 3.14159265358979323846 / 180.0;
  const double limit[8] = {3 * rad, 3 * rad, 3 * rad, 1.0, 0.1, kPiLimit, kPiLimit, kPiLimit};
  for (int i = 0; i < 8; ++i) {
    if (!(std::sqrt(std::max(cov(i, i), 0.0)) <= limit[i])) {
      throw InputError(path, 0, 0, "a 1-sigma of the calibration is beyond what a usable result can have (parameter " +
                                       std::to_string(i + 1) + " of rotation x/y/z, offset, drift, world x/y/z)");
    }
  }
  if (j.contains("provenance") && j["provenance"].is_object() && j["provenance"].contains("inputs") &&
      j["provenance"]["inputs"].is_array()) {
    for (const json& f : j["provenance"]["inputs"]) {
      if (!f.is_object() || !f.contains("role") || !f.contains("crc32") || !f["role"].is_string() ||
          !f["crc32"].is_string()) {
        throw InputError(path, 0, 0, "provenance.inputs must list objects with 'role', 'path', 'size_bytes', 'crc32'");
      }
      InputFile in_file;
      in_file.role = f["role"].get<std::string>();
      if (f.contains("path") && f["path"].is_string()) in_file.path = f["path"].get<std::string>();
      if (f.contains("size_bytes") && f["size_bytes"].is_number_unsigned()) in_file.size_bytes = f["size_bytes"].get<std::uintmax_t>();
      char* end = nullptr;
      const std::string crc = f["crc32"].get<std::string>();
      in_file.crc32 = static_cast<std::uint32_t>(std::strtoul(crc.c_str(), &end, 16));
      if (crc.empty() || *end != '\0') throw InputError(path, 0, 0, "provenance crc32 '" + crc + "' is not hexadecimal");
      c.inputs.push_back(in_file);
    }
  }
  if (j.contains("provenance") && j["provenance"].is_object() && j["provenance"].contains("read_options") &&
      j["provenance"]["read_options"].is_object()) {
    for (const auto& [key, value] : j["provenance"]["read_options"].items()) {
      if (!value.is_string()) throw InputError(path, 0, 0, "provenance.read_options." + key + " must be a string");
      c.read_options.emplace_back(key, value.get<std::string>());
    }
  }
  return c;
}

CalibrationFile identity_calibration() {
  CalibrationFile c;
  c.usable = true;
  c.status = "identity";
  c.method = "identity";
  return c;
}

std::vector<EvaluationSegment> read_segments_csv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, 0, "cannot open the segments file");
  std::string line;
  long row = 0;
  int c_label = -1, c_start = -1, c_end = -1;
  std::vector<EvaluationSegment> segments;
  auto split = [](const std::string& s) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream ss(s);
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (!s.empty() && s.back() == ',') cells.emplace_back();
    for (auto& x : cells) {
      const auto a = x.find_first_not_of(" \t"), b = x.find_last_not_of(" \t");
      x = a == std::string::npos ? "" : x.substr(a, b - a + 1);
    }
    return cells;
  };
  bool header = false;
  while (std::getline(in, line)) {
    ++row;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find('\0') != std::string::npos) throw InputError(path, row, 0, "a NUL byte: not a text file");
    if (!header) {
      if (line.empty() || line[0] == '#') continue;
      const std::vector<std::string> names = split(line);
      for (int i = 0; i < static_cast<int>(names.size()); ++i) {
        if (names[i] == "label") c_label = i;
        if (names[i] == "start_s") c_start = i;
        if (names[i] == "end_s") c_end = i;
      }
      if (c_start < 0 || c_end < 0) {
        throw InputError(path, row, 0, "expected a header row naming the columns label, start_s, end_s (IMU clock, s)");
      }
      header = true;
      continue;
    }
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line);
    auto cell = [&](int column, const char* name) -> double {
      if (column >= static_cast<int>(cells.size())) throw InputError(path, row, column + 1, std::string("missing ") + name);
      const std::string& t = cells[static_cast<std::size_t>(column)];
      char* end = nullptr;
      const double v = std::strtod(t.c_str(), &end);
      if (t.empty() || *end != '\0' || !std::isfinite(v)) {
        throw InputError(path, row, column + 1, std::string("expected ") + name + " in seconds, found '" + t.substr(0, 40) + "'");
      }
      return v;
    };
    EvaluationSegment g;
    g.start_s = cell(c_start, "start_s");
    g.end_s = cell(c_end, "end_s");
    g.label = c_label >= 0 && c_label < static_cast<int>(cells.size()) ? cells[static_cast<std::size_t>(c_label)]
                                                                         : "segment " + std::to_string(segments.size() + 1);
    if (g.end_s < g.start_s) throw InputError(path, row, c_end + 1, "end_s must not be before start_s");
    segments.push_back(g);
  }
  if (in.bad()) throw InputError(path, row, 0, "read error");
  if (!header) throw InputError(path, 0, 0, "no header row (label,start_s,end_s)");
  return segments;
}

void write_errors_csv(const std::string& path, const EvaluationResult& r) {
  std::string text = "time,total_deg,heading_deg,inclination_deg,movement\n";
  text.reserve(text.size() + r.time_s.size() * 48);
  char buf[160];
  auto cell = [](double v, char* out, std::size_t size) {
    if (std::isfinite(v)) {
      std::snprintf(out, size, "%.6f", v);
    } else {
      out[0] = '\0';
    }
  };
  for (std::size_t i = 0; i < r.time_s.size(); ++i) {
    char t[40], e1[40], e2[40], e3[40];
    std::snprintf(t, sizeof t, "%.9g", r.time_s[i]);
    cell(r.total_deg[i], e1, sizeof e1);
    cell(r.heading_deg[i], e2, sizeof e2);
    cell(r.inclination_deg[i], e3, sizeof e3);
    std::snprintf(buf, sizeof buf, "%s,%s,%s,%s,%d\n", t, e1, e2, e3, r.movement[i] != 0 ? 1 : 0);
    text += buf;
  }
  write_file_atomically(path, text);
}

std::string evaluation_json(const EvaluationResult& r, const EvaluationContext& c) {
  json j;
  j["ok"] = r.ok;
  j["message"] = r.message;
  j["movement"] = figures_json(r.movement_phase);
  j["movement_mask"] = r.movement_mask_given ? "file" : "all compared samples";
  j["all"] = figures_json(r.all);
  json segs = json::array();
  for (const SegmentFigures& s : r.segments) {
    json g = figures_json(s.figures);
    g["label"] = s.segment.label;
    g["start_s"] = s.segment.start_s;
    g["end_s"] = s.segment.end_s;
    segs.push_back(g);
  }
  j["segments"] = segs;
  j["heading_offset_removed_deg"] = number(r.heading_offset_removed_deg);
  j["samples"] = {{"estimate", r.time_s.size()},
                  {"compared", r.compared},
                  {"in_optical_gaps", r.in_gaps},
                  {"outside_optical", r.outside},
                  {"estimate_missing", r.estimate_missing}};
  const ReferenceAlignment& a = c.calibration_file.alignment;
  json cal;
  cal["source"] = c.calibration;
  cal["q_marker_imu"] = quat(a.q_marker_imu);
  cal["q_earth_world"] = quat(a.q_earth_world);
  cal["q_earth_world_source"] = c.q_earth_world_source;
  cal["time_offset_s"] = a.time_offset_s;
  cal["clock_drift_ppm"] = a.clock_drift_ppm;
  cal["clock_reference_time_s"] = a.clock_reference_time_s;
  cal["uncertainty_propagated"] = c.options.propagate_uncertainty && !a.covariance.isZero();
  cal["uncertainty_includes_q_earth_world"] = c.q_earth_world_source == "calibration";
  cal["heading_source"] = c.calibration_file.heading_source.empty() ? json(nullptr) : json(c.calibration_file.heading_source);
  j["calibration"] = cal;
  j["warnings"] = r.warnings;
  j["provenance"] = json_util::provenance(c.provenance);
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string evaluation_brief(const EvaluationResult& r, const EvaluationContext& c) {
  std::ostringstream s;
  char buf[300];
  std::snprintf(buf, sizeof buf, "compared %zu of %zu estimate samples (%zu in optical gaps, %zu outside the optical recording)\n",
                r.compared, r.time_s.size(), r.in_gaps, r.outside);
  s << buf;
  s << "reference: calibration " << c.calibration << ", q_earth_world from " << c.q_earth_world_source << "\n";
  if (std::isfinite(r.heading_offset_removed_deg)) {
    std::snprintf(buf, sizeof buf, "heading offset removed: %.3f deg (6D fusion)\n", r.heading_offset_removed_deg);
    s << buf;
  }
  const bool exact = c.calibration_file.alignment.covariance.isZero() || !c.options.propagate_uncertainty;
  s << figures_line(r.movement_mask_given ? "movement phase" : "all samples (no movement flags in the optical file)",
                    r.movement_phase, exact);
  if (r.movement_mask_given) s << figures_line("all samples", r.all, exact);
  for (const SegmentFigures& g : r.segments) s << figures_line(("segment " + g.segment.label).c_str(), g.figures, exact);
  if (exact) {
    s << "(the alignment taken as exact: no uncertainty from the calibration)\n";
  } else if (c.q_earth_world_source == "calibration") {
    s << "(± = 1-sigma from the calibration's uncertainty, q_earth_world's included)\n";
  } else {
    s << "(± = 1-sigma from the calibration's uncertainty; q_earth_world given, taken as exact)\n";
  }
  for (const std::string& w : r.warnings) s << "warning: " << w << "\n";
  return s.str();
}

}  // namespace imualign
