// The manifest and the joint result of `imualign calibrate-set`.
#include "set_report.h"

#include <functional>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "imualign/errors.h"
#include "io/file.h"
#include "json_util.h"

namespace imualign {
namespace {

using nlohmann::json;

using json_util::matrix;
using json_util::number;
using json_util::quat;
using json_util::vec;

json combined_json(const CombinedRotation& c, const char* key, const char* std_key) {
  json j;
  j["name"] = c.name;
  j["ok"] = c.ok;
  j["message"] = c.message;
  j[key] = c.ok ? quat(c.q) : json(nullptr);
  j[std_key] = c.ok ? vec(c.std_deg) : json(nullptr);
  j["covariance_rad2"] = c.ok ? matrix(c.covariance) : json(nullptr);
  j["trials"] = c.used;
  json out = json::array();
  for (const auto& [trial, why] : c.left_out) out.push_back({{"trial", trial}, {"reason", why}});
  j["left_out"] = out;
  j["chi2"] = c.chi2;
  j["dof"] = c.dof;
  j["inflation"] = c.inflation;
  if (!c.heading_source.empty()) j["heading_source"] = c.heading_source;
  return j;
}

}  // namespace

void apply_calibrate_options(const json& o, const std::function<void(const std::string&)>& fail, ReadOptions* read,
                             CalibrationOptions* calibration) {
  for (const auto& item : o.items()) {
    const std::string key = item.key();  // not a structured binding: lambdas below use it
    const json& v = item.value();
    auto str = [&]() {
      if (!v.is_string()) fail("option '" + key + "' must be a string");
      return v.get<std::string>();
    };
    auto num = [&]() {
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        fail("option '" + key + "' must be a finite number");
      }
      return v.get<double>();
    };
    auto one_of = [&](std::initializer_list<const char*> allowed) {
      const std::string s = str();
      for (const char* a : allowed) {
        if (s == a) return s;
      }
      fail("option '" + key + "' has no value '" + s + "'");
      return s;
    };
    if (key == "format") {
      read->format = str();
    } else if (key == "rigid_body") {
      read->rigid_body = str();
    } else if (key == "imu_sensor") {
      read->imu_sensor = str();
    } else if (key == "markers") {
      if (!v.is_array()) fail("option 'markers' must be an array of labels");
      for (const json& m : v) {
        if (!m.is_string()) fail("option 'markers' must be an array of labels");
        read->marker_labels.push_back(m.get<std::string>());
      }
    } else if (key == "gyro_unit") {
      read->gyro_unit = one_of({"rad/s", "deg/s"}) == "deg/s" ? GyroUnit::deg_s : GyroUnit::rad_s;
    } else if (key == "quat_order") {
      read->quat_order = one_of({"wxyz", "xyzw"}) == "xyzw" ? QuatOrder::xyzw : QuatOrder::wxyz;
    } else if (key == "invert_quaternions") {
      if (!v.is_boolean()) fail("option 'invert_quaternions' must be true or false");
      read->invert_quaternions = v.get<bool>();
    } else if (key == "marker_unit") {
      read->marker_unit = one_of({"m", "mm"}) == "mm" ? LengthUnit::mm : LengthUnit::m;
    } else if (key == "time_offset_s") {
      calibration->time_offset_s = num();
      calibration->estimate_time_offset = false;
    } else if (key == "max_time_offset_s") {
      calibration->time_offset_search.max_offset_s = num();
    } else if (key == "clock_drift") {
      const std::string d = one_of({"auto", "on", "off"});
      calibration->clock_drift = d == "on" ? DriftMode::on : d == "off" ? DriftMode::off : DriftMode::automatic;
    } else if (key == "world_frame") {
      calibration->world.mode = one_of({"auto", "off"}) == "off" ? WorldFrameMode::off : WorldFrameMode::automatic;
    } else if (key == "world_up") {
      calibration->world.world_up = one_of({"z", "y"}) == "y" ? WorldUp::y : WorldUp::z;
    } else if (key == "earth_frame") {
      calibration->world.earth_frame = one_of({"enu", "nwu"}) == "nwu" ? EarthFrame::nwu : EarthFrame::enu;
    } else if (key == "auto_conventions") {
      if (!v.is_boolean()) fail("option 'auto_conventions' must be true or false");
      calibration->conventions = v.get<bool>() ? ConventionMode::fix : ConventionMode::check;
    } else if (key == "quaternions_verified") {
      if (!v.is_boolean()) fail("option 'quaternions_verified' must be true or false");
      calibration->quaternion_class_known = v.get<bool>();
    } else if (key == "method") {
      calibration->method = one_of({"default", "paper"}) == "paper" ? Method::paper : Method::standard;
    } else if (key == "gyro_scale") {
      const std::string m = one_of({"auto", "on", "off"});
      calibration->gyro_scale = m == "on" ? GyroScaleMode::on : m == "off" ? GyroScaleMode::off : GyroScaleMode::automatic;
    } else if (key == "acc_bias_prior_mg") {
      calibration->world.acc_bias_prior = num() * 1e-3;
    } else if (key == "accelerometer") {
      const std::string m = one_of({"auto", "on", "off"});
      calibration->accelerometer.mode = m == "on"    ? AccelerometerMode::on
                                         : m == "off" ? AccelerometerMode::off
                                                      : AccelerometerMode::automatic;
    } else {
      fail("unknown option '" + key + "'");
    }
  }
}

std::vector<ManifestEntry> read_manifest(const std::string& path) {
  const std::string text = io::read_file(path);
  const json j = json_util::parse_strict(text, path, "a manifest");
  if (!j.is_object() || !j.contains("recordings") || !j["recordings"].is_array() || j["recordings"].empty()) {
    throw InputError(path, 0, 0, "expected {\"recordings\": [{\"name\", \"imu\", \"optical\", \"segment\", ...}, ...]}");
  }
  for (const auto& [key, value] : j.items()) {
    if (key != "recordings") throw InputError(path, 0, 0, "unknown key '" + key + "' (a manifest holds \"recordings\")");
    (void)value;
  }
  const std::filesystem::path folder = std::filesystem::path(path).has_parent_path() ? std::filesystem::path(path).parent_path()
                                                                                      : std::filesystem::path(".");
  std::vector<ManifestEntry> entries;
  std::set<std::string> names;
  std::size_t index = 0;
  for (const json& r : j["recordings"]) {
    ++index;
    const std::string where = "recording " + std::to_string(index);
    if (!r.is_object()) throw InputError(path, 0, 0, where + " must be an object");
    auto text_key = [&](const char* key, bool required) -> std::string {
      if (!r.contains(key)) {
        if (required) throw InputError(path, 0, 0, where + ": expected the key '" + key + "' (a string)");
        return "";
      }
      if (!r[key].is_string() || r[key].get<std::string>().empty()) {
        throw InputError(path, 0, 0, where + ": '" + key + "' must be a non-empty string");
      }
      return r[key].get<std::string>();
    };
    for (const auto& [key, value] : r.items()) {
      static const std::set<std::string> known = {"name", "imu", "optical", "segment", "lab", "options"};
      if (!known.count(key)) throw InputError(path, 0, 0, where + ": unknown key '" + key + "'");
      (void)value;
    }
    ManifestEntry e;
    e.name = r.contains("name") ? text_key("name", true) : "trial " + std::to_string(index);
    if (!names.insert(e.name).second) throw InputError(path, 0, 0, where + ": the name '" + e.name + "' appears twice");
    auto resolve = [&](const std::string& p) {
      const std::filesystem::path f(p);
      return (f.is_absolute() ? f : folder / f).lexically_normal().string();
    };
    e.imu = resolve(text_key("imu", true));
    e.optical = resolve(text_key("optical", true));
    e.segment = text_key("segment", true);
    e.lab = r.contains("lab") ? text_key("lab", true) : "";
    if (r.contains("options")) {
      const json& o = r["options"];
      if (!o.is_object()) throw InputError(path, 0, 0, where + ": 'options' must be an object");
      e.options_text = o.dump(-1, ' ', false, json::error_handler_t::replace);
      apply_calibrate_options(
          o, [&](const std::string& m) { throw InputError(path, 0, 0, where + ": " + m); }, &e.read, &e.calibration);
    }
    try {
      e.calibration.validate();
    } catch (const OptionsError& x) {
      throw InputError(path, 0, 0, where + ": " + x.what());
    }
    entries.push_back(std::move(e));
  }
  return entries;
}

std::string set_json(const CombinedCalibration& set, const std::vector<ManifestEntry>& entries,
                     const std::vector<TrialCalibration>& trials, const Provenance& provenance) {
  json j;
  json segments = json::array(), labs = json::array(), list = json::array();
  for (const CombinedRotation& s : set.segments) segments.push_back(combined_json(s, "q_marker_imu", "rotation_std_deg"));
  for (const CombinedRotation& l : set.labs) labs.push_back(combined_json(l, "q_earth_world", "q_earth_world_std_deg"));
  for (std::size_t k = 0; k < trials.size(); ++k) {
    const TrialCalibration& t = trials[k];
    const CalibrationResult& r = t.result;
    json e;
    e["name"] = t.name;
    e["segment"] = t.segment;
    e["lab"] = t.lab;
    e["imu"] = entries[k].imu;
    e["optical"] = entries[k].optical;
    e["usable"] = r.usable;
    e["status"] = status_name(r.status);
    e["message"] = r.message;
    e["q_marker_imu"] = quat(r.q_marker_imu);
    e["rotation_std_deg"] = vec(r.rotation_std_deg);
    e["gyro_bias_rad_s"] = vec(r.gyro_bias_rad_s);
    e["gyro_bias_std_rad_s"] = vec(r.gyro_bias_std_rad_s);
    e["time_offset_s"] = r.time_offset_s;
    e["time_offset_std_s"] = number(r.time_offset_std_s);
    e["clock_drift_ppm"] = r.clock_drift_ppm;
    e["clock_reference_time_s"] = r.clock_reference_time_s;
    e["q_earth_world"] = r.world.status == "estimated" ? quat(r.world.q_earth_world) : json(nullptr);
    // Which q_marker_imu this trial should use: its segment's, unless it was left out as changed.
    std::string use = "segment";
    for (const CombinedRotation& c : set.segments) {
      if (c.name != t.segment) continue;
      for (const auto& [trial, why] : c.left_out) {
        if (trial == t.name && why.find("changed mounting") != std::string::npos) use = "own";
      }
      if (!c.ok) use = "none";
    }
    e["q_marker_imu_from"] = use;
    // Eq. (62a): bias and clock given the segment's rotation.
    for (const TrialRefit& f : set.trials) {
      if (f.name != t.name) continue;
      json g;
      g["refit"] = f.refit;
      if (!f.refit) g["message"] = f.message;
      g["gyro_bias_rad_s"] = vec(f.gyro_bias_rad_s);
      g["gyro_bias_std_rad_s"] = vec(f.gyro_bias_std_rad_s);
      g["time_offset_s"] = f.time_offset_s;
      g["time_offset_std_s"] = number(f.time_offset_std_s);
      g["clock_drift_ppm"] = f.clock_drift_ppm;
      g["clock_drift_std_ppm"] = number(f.clock_drift_std_ppm);
      e["with_segment_rotation"] = g;
    }
    e["warnings"] = r.warnings;
    list.push_back(e);
  }
  j["segments"] = segments;
  j["labs"] = labs;
  j["trials"] = list;
  j["warnings"] = set.warnings;
  j["provenance"] = json_util::provenance(provenance);
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string set_brief(const CombinedCalibration& set, const std::vector<TrialCalibration>& trials) {
  std::ostringstream s;
  char buf[400];
  for (const TrialCalibration& t : trials) {
    const Vector3d& sd = t.result.rotation_std_deg;
    std::snprintf(buf, sizeof buf, "trial %-16s segment %-10s %s, 1-sigma (deg) %.4f %.4f %.4f\n", t.name.c_str(),
                  t.segment.c_str(), t.result.usable ? "usable" : status_name(t.result.status), sd[0], sd[1], sd[2]);
    s << buf;
  }
  for (const CombinedRotation& c : set.segments) {
    if (!c.ok) {
      s << "segment " << c.name << ": " << c.message << "\n";
      continue;
    }
    const Quaterniond q = canonical(c.q);
    std::snprintf(buf, sizeof buf,
                  "segment %s: q_marker_imu [w x y z] %.6f %.6f %.6f %.6f, 1-sigma (deg) %.4f %.4f %.4f from %zu trials "
                  "(chi2 %.1f on %d dof, covariance x %.2f)\n",
                  c.name.c_str(), q.w(), q.x(), q.y(), q.z(), c.std_deg[0], c.std_deg[1], c.std_deg[2], c.used.size(), c.chi2,
                  c.dof, c.inflation);
    s << buf;
  }
  for (const CombinedRotation& c : set.labs) {
    if (!c.ok) {
      s << "lab " << c.name << ": " << c.message << "\n";
      continue;
    }
    const Quaterniond q = canonical(c.q);
    std::snprintf(buf, sizeof buf,
                  "lab %s: q_earth_world [w x y z] %.6f %.6f %.6f %.6f, 1-sigma (deg) %.3f %.3f %.3f, heading %s, from %zu "
                  "trials\n",
                  c.name.c_str(), q.w(), q.x(), q.y(), q.z(), c.std_deg[0], c.std_deg[1], c.std_deg[2],
                  c.heading_source.c_str(), c.used.size());
    s << buf;
  }
  for (const std::string& w : set.warnings) s << "warning: " << w << "\n";
  return s.str();
}

}  // namespace imualign
