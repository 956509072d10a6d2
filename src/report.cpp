// JSON result and truth files.
#include "report.h"

#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "imualign/errors.h"
#include "json_util.h"

namespace imualign {
namespace {

using nlohmann::json;

using json_util::number;
using json_util::quat;
using json_util::vec;

Quaterniond read_quat(const json& j, const std::string& path, const char* key) {
  if (!j.contains(key) || !j[key].is_array() || j[key].size() != 4) {
    throw InputError(path, 0, 0, std::string("expected key '") + key + "' holding [w, x, y, z]");
  }
  for (const auto& c : j[key]) {
    if (!c.is_number()) throw InputError(path, 0, 0, std::string("'") + key + "' must hold 4 numbers");
  }
  Quaterniond unit;
  if (!normalized_if_finite(quat_from_wxyz(j[key][0].get<double>(), j[key][1].get<double>(), j[key][2].get<double>(),
                                           j[key][3].get<double>()),
                            &unit)) {
    throw InputError(path, 0, 0, std::string("'") + key + "' must be a nonzero finite quaternion [w, x, y, z]");
  }
  return unit;
}

}  // namespace

const char* version() { return IMUALIGN_VERSION; }

InputFile describe_input(const std::string& role, const std::string& path) {
  InputFile f;
  f.role = role;
  f.path = path;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, 0, std::string("cannot open the file (") + std::strerror(errno) + ")");
  std::vector<char> buf(1 << 20);
  uLong crc = crc32(0L, Z_NULL, 0);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    crc = crc32(crc, reinterpret_cast<const Bytef*>(buf.data()), static_cast<uInt>(got));
    f.size_bytes += got;
  }
  if (in.bad()) throw InputError(path, 0, 0, "read error");
  f.crc32 = static_cast<std::uint32_t>(crc);
  return f;
}

std::vector<std::pair<std::string, std::string>> optical_read_options(const ReadOptions& read) {
  std::string markers;
  for (const auto& m : read.marker_labels) markers += (markers.empty() ? "" : ",") + m;
  return {{"format", read.format},
          {"rigid_body", read.rigid_body},
          {"markers", markers},
          {"quat_order", read.quat_order == QuatOrder::xyzw ? "xyzw" : "wxyz"},
          {"invert_quaternions", read.invert_quaternions ? "true" : "false"},
          {"marker_unit", read.marker_unit == LengthUnit::mm ? "mm" : "m"}};
}

std::string utc_now() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string result_json(const CalibrationResult& r, const Provenance& provenance) {
  json j;
  j["q_marker_imu"] = quat(r.q_marker_imu);
  j["q_imu_marker"] = quat(r.q_marker_imu.conjugate());
  j["gyro_bias_rad_s"] = vec(r.gyro_bias_rad_s);
  j["time_offset_s"] = r.time_offset_s;
  j["rotation_std_deg"] = vec(r.rotation_std_deg);
  j["gyro_bias_std_rad_s"] = vec(r.gyro_bias_std_rad_s);
  j["time_offset_std_s"] = number(r.time_offset_std_s);
  j["clock_drift_ppm"] = r.clock_drift_ppm;
  j["clock_drift_std_ppm"] = number(r.clock_drift_std_ppm);
  j["clock_drift_fitted"] = r.clock_drift_fitted;
  j["clock_reference_time_s"] = r.clock_reference_time_s;
  json scale = json::array();
  for (int i = 0; i < 3; ++i) scale.push_back(vec(r.gyro_scale_matrix.row(i).transpose()));
  j["gyro_scale_matrix"] = scale;
  j["gyro_scale_estimated"] = r.gyro_scale_estimated;
  j["residual_rms_rad_s"] = number(r.residual_rms_rad_s);
  j["samples_used"] = r.samples_used;
  j["method"] = method_name(r.method);
  j["usable"] = r.usable;
  j["status"] = status_name(r.status);
  j["message"] = r.message;
  j["warnings"] = r.warnings;
  j["provenance"] = json_util::provenance(provenance);
  const CalibrationDiagnostics& g = r.diagnostics;
  json d;
  d["q_marker_imu_initial"] = quat(g.q_marker_imu_initial);
  d["gyro_bias_initial_rad_s"] = vec(g.gyro_bias_initial_rad_s);
  d["euler_zyx_deg"] = vec(r.euler_zyx_deg());
  auto excitation = [&](const Excitation& e, const char* prefix) {
    d[std::string(prefix) + "_rad_s"] = vec(e.rms_rad_s);
    json axes = json::array();
    for (int i = 0; i < 3; ++i) axes.push_back(vec(e.axes_marker.col(i)));
    d[std::string(prefix) + "_axes_marker"] = axes;
    d[std::string(prefix) + "_ratio"] = number(e.ratio);
  };
  excitation(g.excitation, "excitation");
  excitation(g.excitation_clock_fixed, "excitation_clock_fixed");
  {
    json o;
    o["sources"] = g.observability.accelerometer ? "gyro+accelerometer" : "gyro";
    o["std_deg"] = vec(g.observability.std_deg);
    json axes = json::array();
    for (int i = 0; i < 3; ++i) axes.push_back(vec(g.observability.axes_marker.col(i)));
    o["axes_marker"] = axes;
    o["weakest_std_deg_gyro_only"] = number(g.observability.weakest_std_deg_gyro_only);
    d["observability"] = o;
  }
  d["explained_variance"] = number(g.explained_variance);
  d["explained_signal_variance"] = number(g.explained_signal_variance);
  d["predicted_noise_rms_rad_s"] = number(g.predicted_noise_rms_rad_s);
  d["optical_noise_rad"] = number(g.optical_noise_rad);
  d["gyro_noise_rad_s"] = number(g.gyro_noise_rad_s);
  d["linear_fit_condition_number"] = number(g.linear_fit_condition_number);
  d["iterations"] = g.iterations;
  d["rate_window_s"] = g.rate_window_s;
  d["optical_samples"] = g.optical_samples;
  d["optical_missing"] = g.optical_missing;
  d["imu_samples"] = g.imu_samples;
  d["rate_samples"] = g.rate_samples;
  d["imu_samples_missing"] = g.imu_samples_missing;
  d["imu_gaps"] = g.imu_gaps;
  d["imu_samples_saturated"] = g.imu_samples_saturated;
  d["optical_frames_rejected"] = g.optical_frames_rejected;
  d["marker_samples_dropped"] = g.marker_samples_dropped;
  d["cluster_fit_rms_m"] = g.cluster_fit_rms_m;
  d["marker_frame_std_deg"] = vec(g.marker_frame_std_deg);
  d["fit_weighting"] = g.fit_weighting;
  d["whitened_windows"] = g.whitened_windows;
  d["whitening_optical_noise_rad"] = vec(g.whitening_optical_noise_rad);
  d["whitening_gyro_noise_rad_s"] = vec(g.whitening_gyro_noise_rad_s);
  d["residuals_downweighted"] = g.residuals_downweighted;
  d["clock_drift_decision"] = g.clock_drift_decision;
  d["gyro_scale_decision"] = g.gyro_scale_decision;
  d["clock_drift_measured_ppm"] = number(g.clock_drift_measured_ppm);
  d["clock_drift_measured_std_ppm"] = number(g.clock_drift_measured_std_ppm);
  d["covariance_bandwidth_windows"] = g.covariance_bandwidth_windows;
  d["covariance_dof"] = number(g.covariance_dof);
  d["covariance_model_floor"] = g.covariance_model_floor;
  d["covariance_dispersion"] = number(g.covariance_dispersion);
  d["robust_sigma_rad_s"] = number(g.robust_sigma_rad_s);
  json offsets = json::array(), costs = json::array();
  for (double o : g.offset_candidates_s) offsets.push_back(number(o));
  for (double c : g.offset_candidate_costs) costs.push_back(number(c));
  d["offset_candidates_s"] = offsets;
  d["offset_candidate_costs"] = costs;
  if (g.gyro_scale_checked) {
    json k = json::array(), ks = json::array();
    for (int i = 0; i < 3; ++i) {
      k.push_back(vec(g.gyro_scale_check.row(i).transpose()));
      ks.push_back(vec(g.gyro_scale_check_std.row(i).transpose()));
    }
    d["gyro_scale_check"] = k;
    d["gyro_scale_check_std"] = ks;
  }
  d["quaternion_class_unexplained"] = {{"as_given", number(g.quaternion_class_unexplained_given)},
                                       {"other", number(g.quaternion_class_unexplained_other)}};
  json cov = json::array();
  for (int i = 0; i < 8; ++i) {
    json row = json::array();
    for (int k = 0; k < 8; ++k) row.push_back(number(r.covariance(i, k)));
    cov.push_back(row);
  }
  d["covariance_rotation_rad_bias_rad_s_offset_s_drift"] = cov;
  const TimeOffsetSearch& ts = g.time_offset_search;
  d["time_offset_search"] = {{"run", ts.found || !ts.warnings.empty()},
                             {"offset_s", ts.offset_s},
                             {"correlation", ts.correlation},
                             {"second_peak", ts.second_peak},
                             {"second_offset_s", ts.second_offset_s},
                             {"weak", ts.weak},
                             {"ambiguous", ts.ambiguous},
                             {"at_edge", ts.at_edge}};
  // The world frame (docs/math.md Eq. 56): q_earth_world where it was estimated, else null.
  const WorldAlignment& w = r.world;
  const bool world = w.status == "estimated";
  using json_util::matrix;
  j["q_earth_world"] = world ? quat(w.q_earth_world) : json(nullptr);
  j["q_earth_world_std_deg"] = world ? vec(w.std_deg) : json(nullptr);
  j["heading_source"] = world ? json(w.heading_source) : json(nullptr);
  j["magnetometer_disturbance_deg"] = world ? number(w.magnetometer_disturbance_deg) : json(nullptr);
  j["earth_frame"] = w.earth_frame == EarthFrame::enu ? "enu" : "nwu";
  j["world_up"] = w.world_up == WorldUp::z ? "z" : "y";
  json wf;
  wf["status"] = w.status;
  wf["message"] = w.message;
  if (world) {
    wf["covariance_rad2"] = matrix(w.covariance);
    wf["cross_covariance_marker_imu_rad2"] = matrix(w.cross_covariance_marker_imu);
    json clock = json::array();
    for (int i = 0; i < 3; ++i) clock.push_back({number(w.cross_covariance_clock(i, 0)), number(w.cross_covariance_clock(i, 1))});
    wf["cross_covariance_offset_s_drift"] = clock;
    wf["world_tilt_deg"] = number(w.world_tilt_deg);
    wf["static_windows"] = w.static_windows;
    wf["static_poses"] = w.static_poses;
    wf["gravity"] = number(w.gravity);
    wf["acc_bias"] = vec(w.acc_bias);
    wf["acc_bias_std"] = vec(w.acc_bias_std);
    wf["magnetometer_disturbed_fraction"] = number(w.magnetometer_disturbed_fraction);
    wf["magnetic_dip_deg"] = number(w.magnetic_dip_deg);
    wf["magnetometer_offset"] = vec(w.magnetometer_offset);
    wf["magnetometer_samples"] = w.magnetometer_blocks;
    wf["heading_dispersion"] = number(w.heading_dispersion);
  }
  d["world_frame"] = wf;
  const AccelerometerFit& af = r.accelerometer;
  json acc;
  acc["status"] = af.status;
  acc["message"] = af.message;
  if (af.status == "used" || af.status == "not_needed" || af.status == "inconsistent") {
    acc["lever_arm_marker_m"] = vec(af.lever_arm_marker_m);
    acc["lever_arm_std_m"] = vec(af.lever_arm_std_m);
    acc["acc_bias"] = vec(af.acc_bias);
    acc["acc_bias_std"] = vec(af.acc_bias_std);
    acc["rotation_std_deg_gyro_only"] = vec(af.rotation_std_deg_gyro);
    acc["rotation_change_deg"] = vec(af.rotation_change_deg);
    acc["windows"] = af.windows;
    acc["noise_m_s2"] = number(af.noise_m_s2);
    acc["consistency_chi2"] = number(af.consistency_chi2);
    acc["consistency_dof"] = af.consistency_dof;
  }
  d["accelerometer"] = acc;
  j["diagnostics"] = d;
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string truth_json(const SimulationTruth& truth, const SimulationOptions& o) {
  json j;
  j["q_marker_imu"] = quat(truth.q_marker_imu);
  j["q_imu_marker"] = quat(truth.q_marker_imu.conjugate());
  j["gyro_bias_rad_s"] = vec(truth.gyro_bias_rad_s);
  j["time_offset_s"] = truth.time_offset_s;
  j["clock_drift_ppm"] = truth.clock_drift_ppm;
  j["clock_reference_time_s"] = truth.clock_reference_time_s;
  if (truth.q_earth_world_known) j["q_earth_world"] = quat(truth.q_earth_world);
  if (truth.lever_arm_marker_m.allFinite()) j["lever_arm_marker_m"] = vec(truth.lever_arm_marker_m);
  j["simulation"] = {{"seed", o.seed},
                     {"motion", motion_name(o.motion)},
                     {"duration_s", o.duration_s},
                     {"imu_rate_hz", o.imu_rate_hz},
                     {"optical_rate_hz", o.optical_rate_hz},
                     {"gyro_noise_density_rad_s_sqrt_hz", o.gyro_noise_density},
                     {"marker_noise_m", o.marker_noise_m},
                     {"cluster_size_m", o.cluster_size_m},
                     {"markers", o.markers},
                     {"optical_time_jitter_s", o.optical_time_jitter_s},
                     {"time_offset_s", o.time_offset_s},
                     {"clock_drift_ppm", o.clock_drift_ppm},
                     {"marker_spike_fraction", o.marker_spike_fraction},
                     {"marker_spike_m", o.marker_spike_m},
                     {"marker_swaps", o.marker_swaps},
                     {"optical_dropouts", o.optical_dropouts},
                     {"imu_dropouts", o.imu_dropouts},
                     {"gyro_spike_fraction", o.gyro_spike_fraction},
                     {"gait_variability", o.gait_variability},
                     {"rest_phases", o.rest_phases},
                     {"accelerometer", o.accelerometer},
                     {"translation_m", o.translation_m}};
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

SimulationTruth read_truth_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  json j;
  try {
    in >> j;
  } catch (const json::exception& e) {
    throw InputError(path, 0, 0, std::string("not valid JSON: ") + e.what());
  }
  SimulationTruth t;
  t.q_marker_imu = read_quat(j, path, "q_marker_imu");
  if (j.contains("gyro_bias_rad_s") && j["gyro_bias_rad_s"].is_array() && j["gyro_bias_rad_s"].size() == 3) {
    for (int i = 0; i < 3; ++i) t.gyro_bias_rad_s[i] = j["gyro_bias_rad_s"][i].get<double>();
  }
  if (j.contains("time_offset_s") && j["time_offset_s"].is_number()) t.time_offset_s = j["time_offset_s"].get<double>();
  if (j.contains("clock_drift_ppm") && j["clock_drift_ppm"].is_number()) {
    t.clock_drift_ppm = j["clock_drift_ppm"].get<double>();
  }
  if (j.contains("clock_reference_time_s") && j["clock_reference_time_s"].is_number()) {
    t.clock_reference_time_s = j["clock_reference_time_s"].get<double>();
  }
  if (j.contains("q_earth_world") && j["q_earth_world"].is_array()) {
    t.q_earth_world = read_quat(j, path, "q_earth_world");
    t.q_earth_world_known = true;
  }
  return t;
}

std::string truth_comparison(const CalibrationResult& r, const SimulationTruth& truth) {
  std::ostringstream s;
  char buf[256];
  const Quaterniond qt = canonical(truth.q_marker_imu);
  std::snprintf(buf, sizeof buf, "truth    q_marker_imu [w x y z]  %.6f %.6f %.6f %.6f\n", qt.w(), qt.x(), qt.y(),
                qt.z());
  s << buf;
  // Error as a rotation vector in marker axes: q_est = Exp(e) q_true.
  const Vector3d e = so3_log(canonical(r.q_marker_imu) * qt.conjugate()) * 180.0 / M_PI;
  std::snprintf(buf, sizeof buf, "error    rotation %.5f deg (marker x y z: %.5f %.5f %.5f", e.norm(), e[0], e[1], e[2]);
  s << buf;
  // In sigmas where the sigma is a number: an unbounded axis has none.
  std::string z;
  for (int i = 0; i < 3; ++i) {
    const double v = e[i] / r.rotation_std_deg[i];
    char b[32];
    std::snprintf(b, sizeof b, "%s%.2f", i ? " " : "", v);
    z += std::isfinite(v) ? b : (i ? " n/a" : "n/a");
  }
  s << " = " << z << " sigma)\n";
  const Vector3d tb = truth.gyro_bias_rad_s * 180.0 / M_PI;
  const Vector3d eb = (r.gyro_bias_rad_s - truth.gyro_bias_rad_s) * 180.0 / M_PI;
  std::snprintf(buf, sizeof buf, "truth    gyro bias (deg/s) %.4f %.4f %.4f; error %.5f %.5f %.5f\n", tb[0], tb[1],
                tb[2], eb[0], eb[1], eb[2]);
  s << buf;
  const double offset_true = truth.offset_at(r.clock_reference_time_s);
  std::snprintf(buf, sizeof buf, "truth    time offset %.3f ms; error %.4f ms", offset_true * 1e3,
                (r.time_offset_s - offset_true) * 1e3);
  s << buf;
  if (r.clock_drift_fitted) {
    std::snprintf(buf, sizeof buf, "; drift %.2f ppm, error %.2f ppm", truth.clock_drift_ppm,
                  r.clock_drift_ppm - truth.clock_drift_ppm);
    s << buf;
  }
  s << "\n";
  return s.str();
}

}  // namespace imualign
