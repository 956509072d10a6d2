// File detection, loading by format, and `imualign info`.
#include "imualign/io/load.h"

#include "conventions.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "angular_velocity.h"
#include "imualign/errors.h"
#include "io/apdm_csv.h"
#include "io/broad_hdf5.h"
#include "io/c3d.h"
#include "io/motive_csv.h"
#include "io/nexus_csv.h"
#include "io/qtm_tsv.h"
#include "io/xsens_txt.h"
#include "io/csv.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// Timing of a series: rate from the median interval, duration, irregular intervals and gaps.
std::string timing(const std::vector<double>& t) {
  if (t.size() < 2) return "  " + std::to_string(t.size()) + " samples\n";
  const double dt = median_interval_s(t);
  std::size_t gaps = 0, irregular = 0, backwards = 0, first_backwards = 0;
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double d = t[i] - t[i - 1];
    gaps += d > 3.0 * dt ? 1 : 0;
    irregular += std::abs(d - dt) > 0.05 * dt ? 1 : 0;
    if (!(d > 0.0) && backwards++ == 0) first_backwards = i;
  }
  std::string s = "  " + std::to_string(t.size()) + " samples, " + fmt("%.6g Hz", 1.0 / dt) + " (median interval), " +
                  fmt("%.3f s", t.back() - t.front()) + "\n";
  if (backwards > 0) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "  suspicious: time does not increase %zu times, first at sample %zu (%.9g s after %.9g s); "
                  "calibrate refuses the file\n",
                  backwards, first_backwards + 1, t[first_backwards], t[first_backwards - 1]);
    s += buf;
  }
  if (gaps > 0) s += "  suspicious: " + std::to_string(gaps) + " gaps longer than 3 intervals\n";
  if (irregular > t.size() / 100) s += "  note: " + std::to_string(irregular) + " intervals differ from the median by > 5 %\n";
  return s;
}

std::string marker_report(const MarkerSeries& m) {
  std::string s = "  markers (" + std::to_string(m.markers()) + "), missing samples and longest gap:\n";
  for (std::size_t j = 0; j < m.markers(); ++j) {
    std::size_t missing = 0, run = 0, longest = 0;
    for (std::size_t f = 0; f < m.frames(); ++f) {
      if (m.at(f, j).allFinite()) {
        run = 0;
      } else {
        ++missing;
        longest = std::max(longest, ++run);
      }
    }
    // A marker that never moves while others do is frozen (a virtual or stuck marker).
    const Vector3d* first = nullptr;
    bool constant = missing + 1 < m.frames();
    for (std::size_t f = 0; f < m.frames() && constant; ++f) {
      const Vector3d& p = m.at(f, j);
      if (!p.allFinite()) continue;
      if (first == nullptr) first = &p;
      constant = p == *first;
    }
    s += "    " + m.labels[j] + ": " + std::to_string(missing) + " missing, longest gap " + std::to_string(longest) + " frames" +
         (missing == m.frames() ? "  (never seen)" : "") + (constant && first != nullptr ? "  (suspicious: constant)" : "") + "\n";
  }
  // Units, as calibrate's convention check judges them: metres read as millimetres or the reverse.
  std::string why;
  if (m.markers() >= 2 && check_marker_scale(m, &why) != 1.0) s += "  suspicious: " + why + "\n";
  return s;
}

std::string orientation_report(const OrientationSeries& o) {
  std::size_t missing = 0;
  const Quaterniond* first = nullptr;
  bool constant = true;
  for (const auto& q : o.q_world_marker) {
    if (is_missing(q)) {
      ++missing;
      continue;
    }
    if (first == nullptr) first = &q;
    constant = constant && q.coeffs() == first->coeffs();
  }
  return timing(o.time_s) + "  " + std::to_string(missing) + " samples not tracked\n" +
         (constant && missing + 1 < o.size() ? "  suspicious: the orientation never changes\n" : "");
}

std::string imu_report(const ImuSeries& imu) {
  std::string s = timing(imu.time_s);
  std::size_t missing = 0;
  Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
  for (const auto& g : imu.gyro_imu_rad_s) {
    if (!g.allFinite()) {
      ++missing;
      continue;
    }
    lo = lo.cwiseMin(g);
    hi = hi.cwiseMax(g);
  }
  s += "  gyro (rad/s): " + std::to_string(missing) + " missing samples; range x " + fmt("%.3g", lo.x()) + ".." + fmt("%.3g", hi.x()) +
       ", y " + fmt("%.3g", lo.y()) + ".." + fmt("%.3g", hi.y()) + ", z " + fmt("%.3g", lo.z()) + ".." + fmt("%.3g", hi.z()) + "\n";
  for (int i = 0; i < 3; ++i) {
    if (missing < imu.size() && hi[i] == lo[i]) s += std::string("  suspicious: gyro axis ") + "xyz"[i] + " is constant\n";
  }
  const double peak = std::max(hi.cwiseAbs().maxCoeff(), lo.cwiseAbs().maxCoeff());
  if (peak > 60.0) s += "  suspicious: gyro values up to " + fmt("%.0f", peak) + " 'rad/s': deg/s? (--gyro-unit deg/s)\n";
  // The other sensors, by their median magnitude (gravity for a resting accelerometer).
  auto sensor = [&](const std::vector<Vector3d>& v, const char* what) {
    if (v.empty()) return;
    std::vector<double> norms;
    for (const auto& x : v) {
      if (x.allFinite()) norms.push_back(x.norm());
    }
    std::string median = "none present";
    if (!norms.empty()) {
      std::nth_element(norms.begin(), norms.begin() + static_cast<std::ptrdiff_t>(norms.size() / 2), norms.end());
      median = "median magnitude " + fmt("%.4g", norms[norms.size() / 2]);
    }
    s += std::string("  ") + what + ": " + std::to_string(v.size() - norms.size()) + " missing samples; " + median + "\n";
  };
  sensor(imu.acc_imu_m_s2, "accelerometer (m/s^2)");
  sensor(imu.mag_imu, "magnetometer");
  return s;
}

// An IMU recorded by the optical system as three analog channels of a C3D (--gyro-channels).
// Units from ANALOG:UNITS: rad/s or deg/s; otherwise --gyro-unit, and the summary says so.
ImuSeries c3d_imu(const std::string& path, const ReadOptions& options, std::string* note) {
  C3dReadOptions with_analog;
  with_analog.analog = true;
  const C3dFile c3d = read_c3d(path, with_analog);
  const std::string list = io::join(c3d.analog_labels);
  if (options.gyro_channels.size() != 3) {
    throw InputError(path, 0, 0, "a C3D holds an IMU only as analog channels: name the gyro's x, y, z with --gyro-channels A,B,C" +
                                     (list.empty() ? std::string(" (this file has no analog channels)") : " (channels: " + list + ")"));
  }
  std::size_t k[3];
  std::string units;
  double scale = 0.0;
  for (int a = 0; a < 3; ++a) {
    const auto& name = options.gyro_channels[static_cast<std::size_t>(a)];
    const auto it = std::find(c3d.analog_labels.begin(), c3d.analog_labels.end(), name);
    if (it == c3d.analog_labels.end()) throw InputError(path, 0, 0, "no analog channel '" + name + "' (channels: " + list + ")");
    k[a] = static_cast<std::size_t>(it - c3d.analog_labels.begin());
    std::string u = c3d.analog_units[k[a]];
    for (char& ch : u) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    const double s = u == "rad/s" ? 1.0 : (u == "deg/s" || u == "\xC2\xB0/s") ? M_PI / 180.0 : 0.0;
    if (a > 0 && s != scale) throw InputError(path, 0, 0, "the gyro channels have different units (ANALOG:UNITS)");
    scale = s;
    units = c3d.analog_units[k[a]];
  }
  const bool stated = scale > 0.0;
  if (!stated) scale = options.gyro_unit == GyroUnit::deg_s ? M_PI / 180.0 : 1.0;
  ImuSeries imu;
  const std::size_t n = c3d.analog[k[0]].size();
  imu.time_s.resize(n);
  imu.gyro_imu_rad_s.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    imu.time_s[i] = static_cast<double>(i) / c3d.analog_rate_hz;
    imu.gyro_imu_rad_s[i] = Vector3d(c3d.analog[k[0]][i], c3d.analog[k[1]][i], c3d.analog[k[2]][i]) * scale;
  }
  *note = "C3D analog channels " + options.gyro_channels[0] + ", " + options.gyro_channels[1] + ", " + options.gyro_channels[2] +
          " at " + fmt("%.6g Hz", c3d.analog_rate_hz) + " (timestamps from the rate, the optical system's clock), " +
          (stated ? "unit " + units : "unit '" + units + "' is no rate: taken as " +
                                          (options.gyro_unit == GyroUnit::deg_s ? "deg/s" : "rad/s") + " (--gyro-unit)");
  return imu;
}


// The markers out of a file's: options.marker_labels in that order, or all (a cluster's three
// markers are calibrate's rule, not a reader's: `convert` writes what the file holds).
OpticalRecording select_markers(const std::string& path, const MarkerSeries& all, const ReadOptions& options) {
  const std::vector<std::size_t> chosen = io::select_labels(all.labels, options.marker_labels, path);
  OpticalRecording rec;
  rec.kind = OpticalRecording::Kind::markers;
  MarkerSeries& m = rec.markers;
  m.time_s = all.time_s;
  for (std::size_t j : chosen) m.labels.push_back(all.labels[j]);
  m.positions_world_m.reserve(m.time_s.size() * chosen.size());
  for (std::size_t f = 0; f < m.time_s.size(); ++f) {
    for (std::size_t j : chosen) m.positions_world_m.push_back(all.at(f, j));
  }
  return rec;
}


// A rigid body of a C3D's ROTATION group: options.rigid_body, or the only one.
OpticalRecording c3d_rigid_body(const std::string& path, const C3dFile& c3d, const ReadOptions& options, std::string* note) {
  std::vector<std::string> labels;
  for (const auto& body : c3d.rigid_bodies) labels.push_back(body.label);
  if (labels.empty()) throw InputError(path, 0, 0, "no ROTATION group: the file has no rigid bodies");
  const std::size_t chosen = io::choose_one(labels, options.rigid_body, path, "rigid body", "rigid bodies", "--rigid-body");
  OpticalRecording rec;
  rec.kind = OpticalRecording::Kind::orientation;
  rec.orientation = c3d.rigid_bodies[chosen].orientation;
  char buf[300];
  std::snprintf(buf, sizeof buf, "C3D (%s) ROTATION group, rigid body %s of %zu at %.6g Hz (timestamps from the rate)",
                c3d.processor.c_str(), labels[chosen].c_str(), labels.size(), c3d.rotation_rate_hz);
  *note = buf;
  return rec;
}

// The optical stream as the file stores it (options.invert_quaternions not applied).

// ---- The formats: each one's detection, streams, reading and description ------------------------

bool is_hdf5(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[8] = {0};
  in.read(head, 8);
  return in.gcount() == 8 && std::string(head, 8) == std::string("\x89HDF\r\n\x1a\n", 8);
}
bool any_text(const std::string&) { return true; }  // the generic CSV: whatever no other format claims

ImuSeries broad_imu(const std::string& path, const ReadOptions& options, std::string* note) {
  BroadRecording b = read_broad_hdf5(path, options.gyro_only, BroadStreams::imu);
  *note = "BROAD HDF5, " + fmt("%.6g Hz", b.sampling_rate_hz) + " (timestamps from the rate)";
  return std::move(b.imu);
}
OpticalRecording broad_optical(const std::string& path, const ReadOptions& options, std::string* note) {
  BroadRecording b = read_broad_hdf5(path, true, BroadStreams::optical, options.optical_positions);
  OpticalRecording rec;
  rec.kind = OpticalRecording::Kind::orientation;
  rec.orientation = std::move(b.orientation);
  rec.movement = std::move(b.movement);
  *note = "BROAD HDF5 orientation, " + fmt("%.6g Hz", b.sampling_rate_hz) + " (timestamps from the rate)";
  return rec;
}
void broad_describe(const std::string& path, const ReadOptions&, std::ostream& s) {
  const BroadRecording b = read_broad_hdf5(path);
  s << "  format: BROAD HDF5 (both streams on one time base; give it as --imu and --optical)\n";
  s << "  imu: gyro" << (b.imu.acc_imu_m_s2.empty() ? "" : ", accelerometer") << (b.imu.mag_imu.empty() ? "" : ", magnetometer")
    << "\n" << imu_report(b.imu);
  s << "  optical: orientation (opt_quat, [w x y z])\n" << orientation_report(b.orientation);
}

OpticalRecording c3d_optical(const std::string& path, const ReadOptions& options, std::string* note) {
  const C3dFile c3d = read_c3d(path);
  char buf[300];
  std::snprintf(buf, sizeof buf, "C3D (%s, %s), %d points at %.6g Hz (timestamps from the rate), frames %ld..%ld, units %s%s",
                c3d.processor.c_str(), c3d.float_storage ? "float" : "integer", c3d.points, c3d.point_rate_hz,
                c3d.first_frame, c3d.last_frame, c3d.units.c_str(),
                c3d.warnings.empty() ? "" : ("; " + c3d.warnings.front()).c_str());
  *note = buf;
  // A rigid body of the ROTATION group when one is named, or when the file has no points.
  if (!options.rigid_body.empty() || (c3d.points == 0 && !c3d.rigid_bodies.empty())) {
    return c3d_rigid_body(path, c3d, options, note);
  }
  return select_markers(path, c3d.markers, options);
}
void c3d_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  const C3dFile f = read_c3d(path);
  s << "  format: C3D, processor " << f.processor << ", " << (f.float_storage ? "float" : "integer")
    << " storage, POINT:SCALE " << f.point_scale << "\n";
  s << "  points: " << f.points << " at " << f.point_rate_hz << " Hz (timestamps from the rate), frames " << f.first_frame << ".." << f.last_frame
    << " (" << f.frames << " read of " << f.frames_declared << " declared), "
    << fmt("%.3f s", static_cast<double>(f.frames) / f.point_rate_hz) << ", units " << f.units << " (read as metres)\n";
  s << "  analog: " << f.analog_channels << " channels, " << f.analog_samples_per_frame << " samples per frame, "
    << fmt("%.6g Hz", f.analog_rate_hz) << "\n";
  for (std::size_t c = 0; c < f.analog_labels.size(); ++c) {
    s << "    " << f.analog_labels[c] << (f.analog_units[c].empty() ? "" : " [" + f.analog_units[c] + "]") << "\n";
  }
  if (!f.analog_labels.empty() && options.gyro_channels.empty()) {
    s << "  (a gyro recorded as analog channels is the IMU stream with --gyro-channels X,Y,Z)\n";
  }
  if (!options.gyro_channels.empty()) {  // the IMU stream they make, as calibrate would read it
    std::string note;
    const ImuSeries imu = c3d_imu(path, options, &note);
    s << "  imu: " << note << "\n" << imu_report(imu);
  }
  if (f.points > 0) s << marker_report(select_markers(path, f.markers, options).markers);
  if (!f.rigid_bodies.empty()) {
    s << "  rigid bodies (ROTATION group, " << f.rigid_bodies.size() << ", " << fmt("%.6g Hz", f.rotation_rate_hz)
      << "; choose one with --rigid-body): frames not tracked\n";
    if (!options.rigid_body.empty()) {  // the one chosen, as calibrate would read it
      std::string note;
      s << "    " << options.rigid_body << ": chosen\n" << orientation_report(c3d_rigid_body(path, f, options, &note).orientation);
    }
    for (const auto& body : f.rigid_bodies) {
      if (!options.rigid_body.empty()) break;
      std::size_t missing = 0;
      for (const auto& q : body.orientation.q_world_marker) missing += is_missing(q) ? 1 : 0;
      s << "    " << body.label << ": " << missing << " of " << body.orientation.size() << "\n";
    }
  }
  if (!f.events.empty()) {
    s << "  events (" << f.events.size() << "):\n";
    for (const auto& e : f.events) {
      s << "    " << fmt("%.4f s  ", e.time_s) << (e.context.empty() ? "" : e.context + " ") << e.label
        << (e.description.empty() ? "" : " (" + e.description + ")") << (e.from_header ? "  [header]" : "") << "\n";
    }
  }
  for (const auto& w : f.warnings) s << "  suspicious: " << w << "\n";
}

OpticalRecording nexus_optical(const std::string& path, const ReadOptions& options, std::string* note) {
  return select_markers(path, read_nexus_trajectories(path, options, note), options);
}
void nexus_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  s << "  format: Vicon Nexus CSV\n";
  bool trajectories = false;
  for (const auto& sec : nexus_sections(path)) {
    s << "  section " << sec.title << " (line " << sec.first_row << "): " << fmt("%.6g Hz", sec.rate_hz) << ", "
      << sec.names.size() << (sec.title == "Trajectories" ? " markers, " : " names, ") << sec.columns << " columns, "
      << sec.rows << " rows\n";
    if (sec.title != "Trajectories") {
      for (const auto& n : sec.names) s << "    " << n << "\n";
    }
    trajectories = trajectories || sec.title == "Trajectories";
  }
  if (!trajectories) {
    s << "  note: no Trajectories section, so no markers for calibrate (export the trajectories too)\n";
    return;
  }
  std::string note;
  const MarkerSeries m = read_nexus_trajectories(path, options, &note);
  s << "  markers: " << note << " (read as metres)\n" << timing(m.time_s) << marker_report(m);
}

OpticalRecording motive_optical(const std::string& path, const ReadOptions& options, std::string* note) {
  return read_motive_csv(path, options, note);
}
void motive_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  // Every rigid body, unless one (or markers) is chosen.
  const std::vector<std::string> bodies = options.rigid_body.empty() && options.marker_labels.empty()
                                              ? motive_rigid_bodies(path)
                                              : std::vector<std::string>{options.rigid_body};
  ReadOptions one = options;
  for (const auto& name : bodies.empty() ? std::vector<std::string>{""} : bodies) {
    one.rigid_body = name;
    std::string note;
    const OpticalRecording o = read_motive_csv(path, one, &note);
    s << "  format: " << note << "\n";
    if (o.kind == OpticalRecording::Kind::orientation) {
      s << orientation_report(o.orientation);
    } else {
      s << timing(o.markers.time_s) << marker_report(o.markers);
    }
  }
}

OpticalRecording qtm_optical(const std::string& path, const ReadOptions& options, std::string* note) {
  if (!qtm_tsv_is_6d(path)) return select_markers(path, read_qtm_tsv(path, options, note), options);
  OpticalRecording rec;
  rec.kind = OpticalRecording::Kind::orientation;
  rec.orientation = read_qtm_6d_tsv(path, options, note);
  return rec;
}
void qtm_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  for (const auto& e : qtm_events(path)) {
    s << "  event: " << e.label << " at frame " << e.frame << fmt(", %.4g s", e.time_s) << "\n";
  }
  if (qtm_tsv_is_6d(path)) {  // every rigid body, unless one is chosen
    ReadOptions one = options;
    const std::vector<std::string> bodies = options.rigid_body.empty() ? qtm_6d_bodies(path) : std::vector{options.rigid_body};
    for (const auto& name : bodies) {
      one.rigid_body = name;
      std::string note;
      const OrientationSeries o = read_qtm_6d_tsv(path, one, &note);
      s << "  format: " << note << "\n" << orientation_report(o);
    }
  } else {
    std::string note;
    const MarkerSeries m = read_qtm_tsv(path, options, &note);
    s << "  format: " << note << " (read as metres)\n" << timing(m.time_s) << marker_report(m);
  }
}

ImuSeries xsens_imu(const std::string& path, const ReadOptions& options, std::string* note) {
  return read_xsens_txt(path, options, note);
}
void xsens_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  const XsensTxtHeader h = read_xsens_header(path);
  std::string columns;
  for (const auto& c : h.columns) columns += (columns.empty() ? "" : " ") + c;
  s << "  format: Xsens MT Manager text (" << (h.new_style ? "new" : "old") << " header"
    << (h.device_id.empty() ? "" : ", device " + h.device_id) << "), "
    << (io::plausible_rate(h.rate_hz) ? fmt("update rate %.6g Hz", h.rate_hz) : std::string("no plausible update rate stated")) << ", " << h.rows
    << " rows\n  columns: " << columns << "\n";
  try {
    std::string note;
    const ImuSeries imu = read_xsens_txt(path, options, &note);
    s << "  imu: " << note << "\n" << imu_report(imu);
  } catch (const InputError& e) {
    s << "  not usable as the IMU of a calibration: " << e.what() << "\n";
  }
}

ImuSeries apdm_imu(const std::string& path, const ReadOptions& options, std::string* note) {
  return read_apdm_csv(path, options, note);
}
void apdm_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  // Every sensor, unless one is chosen.
  ReadOptions one = options;
  const std::vector<std::string> sensors = options.imu_sensor.empty() ? apdm_sensors(path) : std::vector{options.imu_sensor};
  for (const auto& name : sensors) {
    one.imu_sensor = name;
    std::string note;
    const ImuSeries imu = read_apdm_csv(path, one, &note);
    s << "  format: " << note << "\n" << imu_report(imu);
  }
}

ImuSeries csv_imu(const std::string& path, const ReadOptions& options, std::string* note) {
  *note = "generic CSV";
  return read_imu_csv(path, options);
}
OpticalRecording csv_optical(const std::string& path, const ReadOptions& options, std::string* note) {
  *note = "generic CSV";
  return read_optical_csv(path, options);
}
void csv_describe(const std::string& path, const ReadOptions& options, std::ostream& s) {
  // IMU if it has the gyro columns, else optical.
  if (csv_is_imu(path)) {
    const ImuSeries imu = read_imu_csv(path, options);
    s << "  format: generic CSV, IMU stream\n" << imu_report(imu);
    return;
  }
  const OpticalRecording o = read_optical_csv(path, options);
  if (o.kind == OpticalRecording::Kind::orientation) {
    s << "  format: generic CSV, optical orientation (qw,qx,qy,qz)\n" << orientation_report(o.orientation);
  } else {
    s << "  format: generic CSV, optical markers (metres)\n" << timing(o.markers.time_s) << marker_report(o.markers);
  }
}

// One entry per format, in the order detection tries them: everything the loaders, `info`,
// `--format` and the command line's help and warnings know about a format is here, and only here.
struct Format {
  FormatInfo info;
  bool (*detect)(const std::string& path);
  ImuSeries (*read_imu)(const std::string&, const ReadOptions&, std::string*);  // null: no IMU stream
  OpticalRecording (*read_optical)(const std::string&, const ReadOptions&, std::string*);  // null: none
  void (*describe)(const std::string&, const ReadOptions&, std::ostream&);
};

const std::vector<Format>& table() {
  //                 format                 name      title                       imu    optical both   binary
  //                 gyro unit stated, marker unit stated, rigid bodies, sensors, may lack its rate, analog
  static const std::vector<Format> t = {
      {{FileFormat::broad_hdf5, "hdf5", "BROAD HDF5", true, true, true, true, true, false, false, false, false, false},
       is_hdf5, broad_imu, broad_optical, broad_describe},
      {{FileFormat::c3d, "c3d", "C3D", true, true, false, true, false, true, true, false, false, true},
       looks_like_c3d, c3d_imu, c3d_optical, c3d_describe},
      {{FileFormat::nexus_csv, "nexus", "Vicon Nexus CSV", false, true, false, false, false, true, false, false, false, false},
       looks_like_nexus_csv, nullptr, nexus_optical, nexus_describe},
      {{FileFormat::motive_csv, "motive", "OptiTrack Motive CSV", false, true, false, false, false, true, true, false, false,
        false},
       looks_like_motive_csv, nullptr, motive_optical, motive_describe},
      {{FileFormat::qtm_tsv, "qtm", "Qualisys QTM TSV (3D or 6DOF)", false, true, false, false, false, true, true, false,
        false, false},
       looks_like_qtm_tsv, nullptr, qtm_optical, qtm_describe},
      {{FileFormat::xsens_txt, "xsens", "Xsens MT Manager text", true, false, false, false, true, false, false, false, true,
        false},
       looks_like_xsens_txt, xsens_imu, nullptr, xsens_describe},
      {{FileFormat::apdm_csv, "apdm", "APDM CSV", true, false, false, false, true, false, false, true, false, false},
       looks_like_apdm_csv, apdm_imu, nullptr, apdm_describe},
      {{FileFormat::csv, "csv", "generic CSV", true, true, false, false, false, false, false, false, false, false}, any_text,
       csv_imu, csv_optical, csv_describe},
  };
  return t;
}

const Format& entry(FileFormat f) {
  for (const auto& e : table()) {
    if (e.info.format == f) return e;
  }
  return table().back();
}

// A text file whose last line has no newline may have been cut while it was written (a recorder
// killed, a copy interrupted): its last row may be short of digits.
void warn_if_cut(const std::string& path, std::vector<std::string>* warnings) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in || in.tellg() <= 0) return;
  in.seekg(-1, std::ios::end);
  char last = '\n';
  in.get(last);
  if (last == '\n') return;
  warnings->push_back(path + " does not end with a newline: its last row may have been cut while the file was written "
                             "(check its last number)");
}

}  // namespace

const std::vector<FormatInfo>& formats() {
  static const std::vector<FormatInfo> infos = [] {
    std::vector<FormatInfo> v;
    for (const auto& e : table()) v.push_back(e.info);
    return v;
  }();
  return infos;
}

const FormatInfo& format_info(FileFormat format) { return entry(format).info; }

namespace {

// The names or titles of the formats that may hold `streams`, joined with `last` before the last.
std::string format_list(Streams streams, bool titles, const char* last) {
  std::vector<std::string> items;
  for (const auto& f : formats()) {
    if ((streams == Streams::imu && !f.imu) || (streams == Streams::optical && !f.optical)) continue;
    items.push_back(titles ? f.title : f.name);
  }
  std::string s;
  for (std::size_t i = 0; i < items.size(); ++i) s += (i == 0 ? "" : i + 1 == items.size() ? last : ", ") + items[i];
  return s;
}

}  // namespace

std::string format_names(Streams streams) { return format_list(streams, false, " or "); }
std::string format_titles(Streams streams) { return format_list(streams, true, ", "); }

FileFormat detect_format(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  char head[8] = {0};
  in.read(head, 8);
  if (in.gcount() == 0) throw InputError(path, 0, 0, "the file is empty");
  for (const auto& e : table()) {
    if (e.detect(path)) return e.info.format;
  }
  return FileFormat::csv;
}

FileFormat resolve_format(const std::string& path, const ReadOptions& options) {
  // A pipe (a shell's <(zcat x.csv.gz)) or a device gives its bytes once, but a file is looked at
  // more than once: its format, then its data (and its end, for a cut last row). The second look
  // found the data without its header and blamed the header; it is refused here, by name.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) {
    throw InputError(path, 0, 0,
                     std::string("is a ") + (S_ISFIFO(st.st_mode) ? "pipe" : "device") +
                         ", not a regular file: the readers look at a file more than once (its format, then its data); "
                         "save it to a file first (e.g. zcat imu.csv.gz > imu.csv)");
  }
  const std::string& f = options.format;
  if (f.empty()) return detect_format(path);
  for (const auto& e : table()) {
    if (f == e.info.name) return e.info.format;
  }
  if (f == "broad") return FileFormat::broad_hdf5;
  throw OptionsError("unknown --format '" + f + "' (expected " + format_names(Streams::any) + ")");
}

// Every format's series passes the same checks (series.h), with the file's name: the text readers
// name the row where they find a fault; these name the sample (frame) of any format.
LoadedImu load_imu(const std::string& path, const ReadOptions& options) {
  LoadedImu out;
  out.format = resolve_format(path, options);
  const Format& f = entry(out.format);
  if (f.read_imu == nullptr) {
    throw InputError(path, 0, 0, std::string("a ") + f.info.title + " file holds no IMU stream; give the gyro as " +
                                     "an IMU file (" + format_names(Streams::imu) + ")");
  }
  out.imu = f.read_imu(path, options, &out.description);
  if (options.strict_time) check_series(out.imu, path);
  if (!f.info.binary) warn_if_cut(path, &out.warnings);
  return out;
}

LoadedOptical load_optical(const std::string& path, const ReadOptions& options) {
  LoadedOptical out;
  out.format = resolve_format(path, options);
  const Format& f = entry(out.format);
  if (f.read_optical == nullptr) {
    throw InputError(path, 0, 0, std::string("an ") + f.info.title + " file is an IMU export and holds no optical stream");
  }
  ReadOptions as_stored = options;
  as_stored.invert_quaternions = false;
  OpticalRecording& rec = out.optical;
  rec = f.read_optical(path, as_stored, &out.description);
  if (options.invert_quaternions && rec.kind == OpticalRecording::Kind::orientation) {
    for (auto& q : rec.orientation.q_world_marker) {
      if (!is_missing(q)) q = q.conjugate();
    }
    out.description += ", conjugated (--invert-quaternions)";
  }
  if (!f.info.binary) warn_if_cut(path, &out.warnings);
  if (options.strict_time) {
    if (rec.kind == OpticalRecording::Kind::orientation) {
      check_series(rec.orientation, path);
    } else {
      check_series(rec.markers, path);
    }
  }
  return out;
}

bool file_is_imu(const std::string& path, const ReadOptions& options) {
  const FileFormat format = resolve_format(path, options);
  const FormatInfo& f = format_info(format);
  return !f.optical || (format == FileFormat::csv && csv_is_imu(path));
}

std::string describe_file(const std::string& path, const ReadOptions& given) {
  ReadOptions options = given;
  options.strict_time = false;  // time running backwards is reported, not an error, here
  std::ostringstream s;
  s << path << "\n";
  const Format& f = entry(resolve_format(path, options));
  // A format forced by --format must at least look like that format: describing another file as
  // it would print noise (the readers refuse it themselves when loading).
  if (!options.format.empty() && !f.detect(path)) {
    throw InputError(path, 0, 0, std::string("is not a ") + f.info.title + " file (by content it is " +
                                     entry(detect_format(path)).info.title + "): leave out --format " + options.format);
  }
  f.describe(path, options, s);
  return s.str();
}

}  // namespace imualign
