// `imualign batch`: one recording at a time, isolated, its result up to date or recomputed; the
// summary table.
#include "batch.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "html_report.h"
#include "json_util.h"
#include "triad.h"
#include "report.h"

namespace imualign {

namespace {

using nlohmann::json;

// The recording's figures from its result JSON, for a result kept as up to date.
bool read_back(const std::string& path, const std::vector<InputFile>& inputs, const std::string& options, BatchRow* row) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::stringstream text;
  text << in.rdbuf();
  json j;
  try {
    j = json_util::parse_strict(text.str(), path, "a result");
  } catch (const InputError&) {
    return false;  // not a result of ours: recomputed (and replaced)
  }
  try {
    const json& p = j.at("provenance");
    if (p.at("version").get<std::string>() != version()) return false;
    if (!p.contains("options") || p.at("options").dump() != json::parse(options).dump()) return false;
    const json& files = p.at("inputs");
    if (files.size() != inputs.size()) return false;
    for (std::size_t k = 0; k < inputs.size(); ++k) {
      char crc[16];
      std::snprintf(crc, sizeof crc, "%08x", inputs[k].crc32);
      if (files[k].at("role").get<std::string>() != inputs[k].role ||
          files[k].at("size_bytes").get<std::uintmax_t>() != inputs[k].size_bytes || files[k].at("crc32").get<std::string>() != crc) {
        return false;
      }
    }
    // What is read back must be a result as we write it; anything else is recomputed.
    const json& q = j.at("q_marker_imu");
    const json& sd = j.at("rotation_std_deg");
    if (!q.is_array() || q.size() != 4 || !sd.is_array() || sd.size() != 3) return false;
    row->usable = j.at("usable").get<bool>();
    row->status = j.at("status").get<std::string>();
    row->message = j.at("message").get<std::string>();
    bool known = false;
    for (Status s : {Status::converged, Status::not_converged, Status::degenerate_motion, Status::insufficient_data,
                     Status::poorly_determined, Status::poor_fit, Status::not_run}) {
      known = known || row->status == status_name(s);
    }
    if (!known || row->usable != (row->status == std::string(status_name(Status::converged)))) return false;
    row->q_marker_imu = quat_from_wxyz(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
    if (!(std::abs(row->q_marker_imu.norm() - 1.0) < 1e-6)) return false;
    for (int i = 0; i < 3; ++i) {
      row->rotation_std_deg[i] = sd[i].is_null() ? std::numeric_limits<double>::infinity() : sd[i].get<double>();
      if (!(row->rotation_std_deg[i] >= 0.0)) return false;
    }
    row->time_offset_s = j.at("time_offset_s").get<double>();
    row->time_offset_std_s = j.at("time_offset_std_s").is_null() ? std::numeric_limits<double>::infinity()
                                                                   : j.at("time_offset_std_s").get<double>();
    row->clock_drift_ppm = j.at("clock_drift_ppm").get<double>();
    row->warnings = j.at("warnings").get<std::vector<std::string>>();
  } catch (const json::exception&) {
    return false;
  }
  return true;
}

void fill(const CalibrationResult& r, BatchRow* row) {
  row->usable = r.usable;
  row->status = status_name(r.status);
  row->message = r.message;
  row->q_marker_imu = canonical(r.q_marker_imu);
  row->rotation_std_deg = r.rotation_std_deg;
  row->time_offset_s = r.time_offset_s;
  row->time_offset_std_s = r.time_offset_std_s;
  row->clock_drift_ppm = r.clock_drift_ppm;
  row->warnings = r.warnings;
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string num(double v, const char* format = "%.9g") {
  if (!std::isfinite(v)) return "";
  char buf[40];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

}  // namespace

TrialCalibration calibrate_entry(const ManifestEntry& e, unsigned threads, bool with_file_warnings, EntryData* keep) {
  ReadOptions read = e.read;
  read.threads = threads;
  ReadOptions imu_read = read;
  imu_read.format.clear();
  imu_read.gyro_only = e.calibration.world.mode == WorldFrameMode::off && e.calibration.accelerometer.mode == AccelerometerMode::off;
  read.optical_positions = e.calibration.accelerometer.mode != AccelerometerMode::off;
  LoadedImu imu = load_imu(e.imu, imu_read);
  LoadedOptical optical = load_optical(e.optical, read);
  CalibrationOptions options = e.calibration;
  options.threads = threads;
  TrialCalibration t{e.name, e.segment, e.lab, {}};
  const bool markers = optical.optical.kind == OpticalRecording::Kind::markers;
  if (keep != nullptr) {
    keep->imu_description = "IMU file " + e.imu + ": " + imu.description;
    keep->optical_description = "optical file " + e.optical + ": " + optical.description;
    keep->optical_input = optical_input_description(optical.optical, options.method);
    if (markers) {
      std::vector<std::string> ignored;
      try {
        keep->orientation = calibrated_cluster_orientation(optical.optical.markers, options.method, threads, e.optical, &ignored);
      } catch (const InputError&) {
        // calibrate_markers names what is wrong with the cluster
      }
    } else {
      keep->orientation = optical.optical.orientation;
    }
  }
  try {
    t.result = markers ? calibrate_markers(imu.imu, std::move(optical.optical.markers), options)
                       : calibrate(imu.imu, optical.optical.orientation, options);
  } catch (const ConventionError& x) {
    throw ConventionError(e.name + ": " + x.what(), x.stream());
  }
  if (keep != nullptr) keep->imu = std::move(imu.imu);
  if (with_file_warnings) {
    std::vector<std::string> w = imu.warnings;
    w.insert(w.end(), optical.warnings.begin(), optical.warnings.end());
    t.result.warnings.insert(t.result.warnings.begin(), w.begin(), w.end());
  }
  return t;
}

std::string batch_result_name(const std::string& name) {
  std::string out;
  for (char c : name) {
    const auto u = static_cast<unsigned char>(c);
    // Letters, digits, '-', '_', '.' and the bytes of non-ASCII (UTF-8) characters stay.
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
                    c == '.' || u >= 0x80;
    out += ok ? c : '_';
  }
  if (out.empty() || out.front() == '.') out = "_" + out;  // never hidden, never "." or ".."
  return out + ".json";
}

BatchRow run_batch_entry(const ManifestEntry& e, const std::string& out_dir, bool force, unsigned threads,
                         const std::vector<std::string>& command_line, bool report) {
  BatchRow row;
  row.name = e.name;
  row.segment = e.segment;
  row.imu = e.imu;
  row.optical = e.optical;
  row.result_path = (std::filesystem::path(out_dir) / batch_result_name(e.name)).string();
  const auto start = std::chrono::steady_clock::now();
  try {
    // Only regular files: a pipe or a device would be read for ever (the checksum reads it all).
    for (const std::string* f : {&e.imu, &e.optical}) {
      std::error_code ec;
      const auto st = std::filesystem::status(*f, ec);
      if (ec || !std::filesystem::exists(st)) throw InputError(*f, 0, 0, "cannot open the file (no such file)");
      if (std::filesystem::is_directory(st)) throw InputError(*f, 0, 0, "is a directory, not a file");
      if (!std::filesystem::is_regular_file(st)) throw InputError(*f, 0, 0, "is not a regular file (a pipe or a device?)");
    }
    Provenance provenance;
    provenance.command_line = command_line;
    provenance.inputs.push_back(describe_input("imu", e.imu));
    provenance.inputs.push_back(describe_input("optical", e.optical));
    provenance.options = e.options_text;
    ReadOptions read = e.read;
    provenance.read_options = optical_read_options(read);
    const std::string report_path = row.result_path.substr(0, row.result_path.size() - 5) + ".html";
    std::error_code ec;
    if (!force && read_back(row.result_path, provenance.inputs, e.options_text, &row) &&
        (!report || std::filesystem::last_write_time(report_path, ec) >= std::filesystem::last_write_time(row.result_path, ec))) {
      if (!ec) {
        row.outcome = "up_to_date";
        return row;
      }
    }
    EntryData data;
    const TrialCalibration t = calibrate_entry(e, threads, true, report ? &data : nullptr);
    fill(t.result, &row);
    // The result first, then its report: a report as new as its result is up to date with it.
    write_file_atomically(row.result_path, result_json(t.result, provenance));
    if (report) {
      ReportInputs in;
      in.imu = &data.imu;
      in.orientation = &data.orientation;
      in.result = &t.result;
      in.options = &e.calibration;
      in.imu_description = data.imu_description;
      in.optical_description = data.optical_description;
      in.optical_input = data.optical_input;
      in.provenance = provenance;
      write_file_atomically(report_path, html_report(in));
    }
    row.outcome = t.result.usable ? "usable" : "not_usable";
  } catch (const std::exception& x) {  // InputError, ConventionError, OptionsError, bad_alloc: this recording only
    // An earlier run's result and report for this recording must not pass for this run's.
    for (const std::string& p : {row.result_path, row.result_path.substr(0, row.result_path.size() - 5) + ".html"}) {
      std::error_code ec;
      if (std::filesystem::is_regular_file(p, ec) && !std::filesystem::is_symlink(p, ec)) std::filesystem::remove(p, ec);
    }
    BatchRow clean;
    clean.name = row.name;
    clean.segment = row.segment;
    clean.imu = row.imu;
    clean.optical = row.optical;
    clean.result_path = row.result_path;
    row = clean;
    row.outcome = "failed";
    row.message = x.what();
  }
  row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return row;
}

std::string batch_summary_csv(const std::vector<BatchRow>& rows) {
  std::string s =
      "name,segment,outcome,usable,status,qw,qx,qy,qz,rotation_std_x_deg,rotation_std_y_deg,rotation_std_z_deg,"
      "time_offset_s,time_offset_std_s,clock_drift_ppm,warnings,message,result,imu,optical\n";
  for (const BatchRow& r : rows) {
    const bool has = r.outcome != "failed";
    const Quaterniond q = canonical(r.q_marker_imu);
    std::string warnings;
    for (const auto& w : r.warnings) warnings += (warnings.empty() ? "" : " | ") + w;
    s += csv_cell(r.name) + "," + csv_cell(r.segment) + "," + r.outcome + "," + (r.usable ? "true" : "false") + "," +
         r.status + "," + (has ? num(q.w(), "%.9f") + "," + num(q.x(), "%.9f") + "," + num(q.y(), "%.9f") + "," + num(q.z(), "%.9f")
                               : std::string(",,,")) +
         "," + (has ? num(r.rotation_std_deg.x()) + "," + num(r.rotation_std_deg.y()) + "," + num(r.rotation_std_deg.z())
                    : std::string(",,")) +
         "," + (has ? num(r.time_offset_s) : "") + "," + (has ? num(r.time_offset_std_s) : "") + "," +
         (has ? num(r.clock_drift_ppm) : "") + "," + csv_cell(warnings) + "," + csv_cell(r.message) + "," +
         csv_cell(has ? r.result_path : "") + "," + csv_cell(r.imu) + "," + csv_cell(r.optical) + "\n";
  }
  return s;
}

std::string batch_summary_json(const std::vector<BatchRow>& rows, const Provenance& provenance) {
  using json_util::number;
  using json_util::quat;
  using json_util::vec;
  json list = json::array();
  std::size_t usable = 0, not_usable = 0, failed = 0, up_to_date = 0;
  for (const BatchRow& r : rows) {
    json e;
    e["name"] = r.name;
    e["segment"] = r.segment;
    e["outcome"] = r.outcome;
    e["usable"] = r.usable;
    e["status"] = r.status;
    e["message"] = r.message;
    e["imu"] = r.imu;
    e["optical"] = r.optical;
    if (r.outcome != "failed") {
      e["result"] = r.result_path;
      e["q_marker_imu"] = quat(r.q_marker_imu);
      e["rotation_std_deg"] = vec(r.rotation_std_deg);
      e["time_offset_s"] = r.time_offset_s;
      e["time_offset_std_s"] = number(r.time_offset_std_s);
      e["clock_drift_ppm"] = r.clock_drift_ppm;
    }
    e["warnings"] = r.warnings;
    e["seconds"] = r.seconds;
    list.push_back(e);
    usable += r.usable ? 1 : 0;
    not_usable += r.outcome != "failed" && !r.usable ? 1 : 0;
    failed += r.outcome == "failed" ? 1 : 0;
    up_to_date += r.outcome == "up_to_date" ? 1 : 0;
  }
  json j;
  j["recordings"] = list;
  j["counts"] = {{"recordings", rows.size()}, {"usable", usable}, {"not_usable", not_usable}, {"failed", failed},
                 {"up_to_date", up_to_date}};
  j["all_usable"] = usable == rows.size();
  j["provenance"] = json_util::provenance(provenance);
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace imualign
