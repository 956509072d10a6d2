// The imualign command line (interface.md). Parses arguments, calls the library, maps outcomes
// to exit codes: 0 usable, 2 bad input or arguments, 3 the data cannot determine the result.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <thread>
#include <mutex>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include "imualign/calibrate.h"
#include "imualign/errors.h"
#include "imualign/evaluate.h"
#include "imualign/io/load.h"
#include "evaluation_report.h"
#include "imualign/combine.h"
#include "batch.h"
#include "html_report.h"
#include "set_report.h"
#include "perturb.h"
#include "report.h"
#include "simulate.h"
#include "triad.h"

namespace {

using namespace imualign;

constexpr int kExitUsable = 0;
constexpr int kExitBadInput = 2;
constexpr int kExitUndetermined = 3;

// Numbers on the command line: finite (CLI11's own range checks would accept nan and print inf's
// 309 digits), and a positive one where a rate, range or length is meant.
std::string number_problem(const std::string& text, bool positive) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size()) return "expected a number, found '" + text.substr(0, 40) + "'";
  if (!std::isfinite(v)) return "expected a finite number, found '" + text.substr(0, 40) + "'";
  if (positive && !(v > 0.0)) return "expected a number > 0, found '" + text.substr(0, 40) + "'";
  return "";
}
const CLI::Validator kFinite([](std::string& s) { return number_problem(s, false); }, "FINITE", "finite");
const CLI::Validator kPositive([](std::string& s) { return number_problem(s, true); }, "POSITIVE", "positive");
const CLI::Validator kNonNegative(
    [](std::string& s) {
      const std::string problem = number_problem(s, false);
      return !problem.empty() || std::strtod(s.c_str(), nullptr) >= 0.0 ? problem : "expected a number >= 0, found '" + s + "'";
    },
    "NON-NEGATIVE", "non-negative");

// What selects and reads the input files, shared by calibrate, info, convert and perturb.
struct FileArgs {
  std::string format, rigid_body, imu_sensor;
  std::vector<std::string> markers, gyro_channels;
  double imu_rate_hz = 0.0;
  unsigned threads = 0;
};

void add_file_options(CLI::App* command, FileArgs& f, const std::string& format_help) {
  command->add_option("--format", f.format, format_help);
  command->add_option("--markers", f.markers, "cluster labels, first three define the axes (A,B,C,...)")->delimiter(',');
  command->add_option("--rigid-body", f.rigid_body, "which rigid body of an export with several (Motive, QTM 6DOF, C3D ROTATION)");
  command->add_option("--imu-sensor", f.imu_sensor, "which sensor of an IMU export with several (APDM), by label or id");
  command->add_option("--gyro-channels", f.gyro_channels, "a C3D's analog channels holding the gyro x,y,z (IMU recorded by the optical system)")
      ->delimiter(',')
      ->expected(3);
  command->add_option("--imu-rate-hz", f.imu_rate_hz, "IMU rate for exports that carry none (new Xsens headers)")
      ->check(kPositive);
  command->add_option("--threads", f.threads, "threads that parse large CSV files and, in calibrate, fit long recordings (0 = all cores); the result is the same for any number")
      ->check(CLI::Range(0u, 1024u));
}

ReadOptions read_options(const FileArgs& f) {
  for (std::size_t i = 0; i < f.markers.size(); ++i) {
    for (std::size_t j = i + 1; j < f.markers.size(); ++j) {
      if (f.markers[i] == f.markers[j]) {
        throw OptionsError("--markers names '" + f.markers[i] + "' twice: a cluster needs distinct markers");
      }
    }
  }
  ReadOptions read;
  read.threads = f.threads;
  read.format = f.format;
  read.rigid_body = f.rigid_body;
  read.imu_sensor = f.imu_sensor;
  read.marker_labels = f.markers;
  read.gyro_channels = f.gyro_channels;
  read.imu_rate_hz = f.imu_rate_hz;
  return read;
}

// Checked before any work: an output path that can be written (not a directory, in a folder that
// exists and is writable) and that is none of the inputs, through any path or link: writing there
// would destroy the recording.
void check_output(const std::string& out, const std::vector<std::string>& inputs, const std::string& option) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (out.empty()) throw OptionsError(option + " is empty: give a file name");
  if (fs::is_directory(out, ec)) throw OptionsError(option + " " + out + " is a directory: give a file name");
  for (const auto& in : inputs) {
    if (!in.empty() && fs::equivalent(out, in, ec)) {
      throw OptionsError(option + " " + out + " is the input " + in +
                         " (the same file): writing there would destroy it; choose another name");
    }
  }
  // Written by renaming a temporary file over it: a device, a FIFO or a link would be replaced.
  if (fs::is_symlink(out, ec) || (fs::exists(out, ec) && !fs::is_regular_file(out, ec))) {
    throw OptionsError(option + " " + out + " is not a regular file (a link, device or FIFO): give a plain file name");
  }
  const fs::path parent = fs::path(out).has_parent_path() ? fs::path(out).parent_path() : fs::path(".");
  if (!fs::is_directory(parent, ec)) throw OptionsError(option + " " + out + ": the folder " + parent.string() + " does not exist");
  if (::access(parent.c_str(), W_OK) != 0 || (fs::exists(out, ec) && ::access(out.c_str(), W_OK) != 0)) {
    throw OptionsError(option + " " + out + ": not writable");
  }
}

// Inputs that name a folder are refused as such, before a reader would call it empty.
void check_input(const std::string& path, const std::string& option) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw InputError(path, 0, 0, "is a directory; " + option + " takes a file");
}


struct CalibrateArgs {
  std::string imu, optical, out, truth;
  std::string report;                                              // --report FILE.html
  double report_zoom_s = std::numeric_limits<double>::quiet_NaN();  // --report-zoom-s
  std::string method = "default";
  double time_offset_s = 0.0;
  bool time_offset_given = false;
  double max_time_offset_s = TimeOffsetSearchOptions{}.max_offset_s;
  std::string clock_drift = "auto";
  std::string gyro_unit = "rad/s", quat_order = "wxyz", marker_unit = "m";
  FileArgs files;
  double rate_window_s = RateOptions{}.window_s;
  bool quiet = false;
  bool auto_conventions = false;
  bool quaternions_verified = false;
  bool invert_quaternions = false;
  bool estimate_gyro_scale = false;
  std::string gyro_scale = "auto";
  bool no_whiten = false;
  std::string world_frame = "auto", world_up = "z", earth_frame = "enu";
  double acc_bias_prior_mg = WorldFrameOptions{}.acc_bias_prior * 1e3;
  std::string accelerometer = "auto";
  std::vector<std::string> given;  // the options given on the command line, "--name"
};

struct SimulateArgs {
  std::string out_dir;
  std::string motion = "rich";
  std::string optical_kind = "markers";
  std::vector<double> q_marker_imu;
  std::vector<double> gyro_scale;
  SimulationOptions sim;
};

int run_calibrate_checked(const CalibrateArgs& a, const std::vector<std::string>& argv, const SimulationTruth* truth);

// An earlier imualign output at `out` is removed before any work, so that it cannot pass for this
// run's: a failure, or a kill, leaves no result behind. Only a file that starts with `first` and
// holds `mark` (a result: '{' and "q_marker_imu"; a report: '<' and its title). Never an input,
// never another kind of file.
bool discard_earlier_result(const std::string& out, const std::vector<std::string>& inputs, char first = '{',
                            const char* mark = "\"q_marker_imu\"") {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (out.empty() || fs::is_symlink(out, ec) || !fs::is_regular_file(out, ec)) return false;
  for (const auto& in : inputs) {
    if (!in.empty() && fs::equivalent(out, in, ec)) return false;
  }
  std::ifstream f(out, std::ios::binary);
  std::string head(1 << 20, '\0');  // a result is a few kB
  f.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(f.gcount()));
  const std::size_t at = head.find_first_not_of(" \t\r\n");
  if (at == std::string::npos || head[at] != first || head.find(mark) == std::string::npos) return false;
  f.close();
  return fs::remove(out, ec);
}

int run_calibrate(const CalibrateArgs& a, const std::vector<std::string>& argv) {
  check_input(a.imu, "--imu");
  check_input(a.optical, "--optical");
  if (!a.out.empty() || std::find(a.given.begin(), a.given.end(), "--out") != a.given.end()) {
    check_output(a.out, {a.imu, a.optical, a.truth}, "--out");
  }
  if (!a.report.empty()) {
    check_output(a.report, {a.imu, a.optical, a.truth}, "--report");
    if (!a.out.empty() && std::filesystem::weakly_canonical(a.out) == std::filesystem::weakly_canonical(a.report)) {
      throw OptionsError("--out and --report name the same file " + a.out + ": give two names");
    }
  }
  // A bad --truth is found before any work or writing; read once.
  const SimulationTruth truth = a.truth.empty() ? SimulationTruth{} : read_truth_json(a.truth);
  return run_calibrate_checked(a, argv, a.truth.empty() ? nullptr : &truth);
}

// Options that have no effect in the combination given, each named with the reason: a user who
// gives them expects them to matter.
std::vector<std::string> ignored_options(const CalibrateArgs& a, FileFormat imu_format, FileFormat optical_format,
                                         bool markers) {
  auto given = [&](const char* name) { return std::find(a.given.begin(), a.given.end(), name) != a.given.end(); };
  std::vector<std::string> w;
  auto ignored = [&](const char* name, const std::string& why) {
    if (given(name)) w.push_back(std::string(name) + " is ignored: " + why);
  };
  if (a.method == "paper") {
    for (const char* o : {"--clock-drift", "--rate-window-s", "--no-whiten", "--gyro-scale", "--estimate-gyro-scale"}) {
      ignored(o, "--method paper has no such step (forward differences, no drift, no gyro scale, ordinary least "
                 "squares)");
    }
  }
  if (a.time_offset_given) ignored("--max-time-offset-s", "--time-offset-s fixes the offset, so none is searched");
  if (markers) {
    for (const char* o : {"--quat-order", "--invert-quaternions", "--quaternions-verified"}) {
      ignored(o, "the optical file holds markers, not quaternions");
    }
  } else {
    for (const char* o : {"--markers", "--marker-unit"}) ignored(o, "the optical file holds orientations, not markers");
  }
  // What each format states or holds itself (the format table, io/load.h).
  const FormatInfo& imu = format_info(imu_format);
  const FormatInfo& optical = format_info(optical_format);
  const std::string imu_is = std::string("the IMU file is ") + imu.title + ", which ";
  const std::string optical_is = std::string("the optical file is ") + optical.title + ", which ";
  if (!optical.rigid_bodies) ignored("--rigid-body", optical_is + "holds no named rigid bodies");
  if (!imu.sensors) ignored("--imu-sensor", imu_is + "holds one sensor");
  if (!imu.may_lack_rate) ignored("--imu-rate-hz", imu_is + "states its timestamps or rate");
  if (imu.states_gyro_unit) ignored("--gyro-unit", imu_is + "states its own unit");
  if (optical.states_marker_unit && markers) ignored("--marker-unit", optical_is + "states its own unit");
  if (!imu.analog) ignored("--gyro-channels", imu_is + "holds no analog channels");
  return w;
}

int run_calibrate_checked(const CalibrateArgs& a, const std::vector<std::string>& argv, const SimulationTruth* truth) {
  ReadOptions read = read_options(a.files);
  read.gyro_unit = a.gyro_unit == "deg/s" ? GyroUnit::deg_s : GyroUnit::rad_s;
  read.quat_order = a.quat_order == "xyzw" ? QuatOrder::xyzw : QuatOrder::wxyz;
  read.marker_unit = a.marker_unit == "mm" ? LengthUnit::mm : LengthUnit::m;
  read.invert_quaternions = a.invert_quaternions;
  CalibrationOptions options;
  options.threads = a.files.threads;
  options.method = a.method == "paper" ? Method::paper : Method::standard;
  options.time_offset_s = a.time_offset_s;
  options.estimate_time_offset = !a.time_offset_given;
  options.time_offset_search.max_offset_s = a.max_time_offset_s;
  options.clock_drift = a.clock_drift == "on" ? DriftMode::on : a.clock_drift == "off" ? DriftMode::off : DriftMode::automatic;
  options.rates.window_s = a.rate_window_s;
  options.conventions = a.auto_conventions ? ConventionMode::fix : ConventionMode::check;
  options.quaternion_class_known = a.quaternions_verified;
  options.gyro_scale = a.estimate_gyro_scale || a.gyro_scale == "on" ? GyroScaleMode::on
                       : a.gyro_scale == "off"                       ? GyroScaleMode::off
                                                                     : GyroScaleMode::automatic;
  options.whiten = !a.no_whiten;
  options.world.mode = a.world_frame == "off" ? WorldFrameMode::off : WorldFrameMode::automatic;
  options.world.world_up = a.world_up == "y" ? WorldUp::y : WorldUp::z;
  options.world.earth_frame = a.earth_frame == "nwu" ? EarthFrame::nwu : EarthFrame::enu;
  options.world.acc_bias_prior = a.acc_bias_prior_mg * 1e-3;
  options.accelerometer.mode = a.accelerometer == "on"     ? AccelerometerMode::on
                               : a.accelerometer == "auto" ? AccelerometerMode::automatic
                                                           : AccelerometerMode::off;
  options.validate();

  // --format names the optical file's format; the IMU file is always detected by content.
  ReadOptions imu_read = read;
  imu_read.format.clear();
  // The rotation uses time and gyro alone; the world frame the accelerometer and magnetometer.
  imu_read.gyro_only = options.world.mode == WorldFrameMode::off && options.accelerometer.mode == AccelerometerMode::off;
  read.optical_positions = options.accelerometer.mode != AccelerometerMode::off;  // a rigid body's origin (BROAD opt_pos)
  const LoadedImu imu_file = load_imu(a.imu, imu_read);
  LoadedOptical optical_file = load_optical(a.optical, read);
  const ImuSeries& imu = imu_file.imu;
  const OpticalRecording& optical = optical_file.optical;
  const std::string& imu_note = imu_file.description;
  const std::string& format_note = optical_file.description;
  std::vector<std::string> file_warnings = imu_file.warnings;
  file_warnings.insert(file_warnings.end(), optical_file.warnings.begin(), optical_file.warnings.end());
  std::string input_note;
  // What the summary says of the markers, before the calibration gives their memory back.
  std::string labels;
  for (const auto& l : optical.markers.labels) labels += (labels.empty() ? "" : ",") + l;
  const std::size_t marker_frames = optical.markers.frames();
  const std::string optical_input = optical_input_description(optical, options.method);  // before the markers go
  CalibrationResult result;
  // The report needs the cluster's orientation: computed as calibrate computes it, before the
  // markers are given to it.
  OrientationSeries cluster_for_report;
  if (!a.report.empty() && optical.kind == OpticalRecording::Kind::markers) {
    std::vector<std::string> ignored_warnings;
    try {
      cluster_for_report = calibrated_cluster_orientation(optical.markers, options.method, a.files.threads, a.optical,
                                                          &ignored_warnings);
    } catch (const InputError&) {
      // calibrate_markers says what is wrong with the cluster, below
    }
  }
  try {
    result = optical.kind == OpticalRecording::Kind::markers
                 ? calibrate_markers(imu, std::move(optical_file.optical.markers), options)
                 : calibrate(imu, optical.orientation, options);
  } catch (const ConventionError& e) {
    // Named by the file that holds the mistake; the flags the message names may be the ones
    // given: then the file was right as it was.
    const bool in_imu = e.stream() == ConventionError::Stream::imu;
    std::string what = (in_imu ? a.imu : a.optical) + ": " + e.what();
    const bool given = a.invert_quaternions || a.quat_order == "xyzw";
    if (!in_imu && given && optical.kind == OpticalRecording::Kind::orientation) {
      what += std::string(". Note: ") + (a.invert_quaternions ? "--invert-quaternions" : "--quat-order xyzw") +
              " was given; the file may already hold q_world_marker scalar first: try without it";
    }
    throw ConventionError(what, e.stream());
  } catch (const InputError& e) {
    // The library names the series it checked; here they are files.
    if (!e.file().empty() && e.file().find(" series") != std::string::npos) {
      throw InputError(e.file().rfind("IMU", 0) == 0 ? a.imu : a.optical, e.row(), e.column(), e.expected());
    }
    throw;
  }
  if (optical.kind == OpticalRecording::Kind::markers) {
    input_note = "optical: " + std::to_string(marker_frames) + " frames of markers " + labels + "; ";
    if (options.method == Method::paper) {
      input_note += "frame from the first three (paper's triad)\n";
    } else {
      char buf[96];
      std::snprintf(buf, sizeof buf, "least-squares cluster fit RMS %.2f mm\n", result.diagnostics.cluster_fit_rms_m * 1e3);
      input_note += buf;
    }
    input_note += "optical file: " + format_note + "\n";
  } else {
    input_note = "optical: " + std::to_string(optical.orientation.size()) + " orientation samples (q_world_marker), " +
                 format_note + "\n";
  }
  input_note += "imu: " + std::to_string(imu.size()) + " gyro samples, " + imu_note + "\n";
  const std::vector<std::string> ignored =
      ignored_options(a, imu_file.format, optical_file.format, optical.kind == OpticalRecording::Kind::markers);
  for (const auto& w : ignored) std::cerr << "imualign: warning: " << w << "\n";
  file_warnings.insert(file_warnings.end(), ignored.begin(), ignored.end());
  result.warnings.insert(result.warnings.begin(), file_warnings.begin(), file_warnings.end());

  if (!a.out.empty()) {
    Provenance provenance;
    provenance.command_line = argv;
    provenance.inputs.push_back(describe_input("imu", a.imu));
    provenance.inputs.push_back(describe_input("optical", a.optical));
    provenance.read_options = optical_read_options(read);
    write_file_atomically(a.out, result_json(result, provenance));
  }
  if (!a.report.empty()) {
    ReportInputs in;
    in.imu = &imu;
    in.orientation = optical.kind == OpticalRecording::Kind::markers ? &cluster_for_report : &optical.orientation;
    in.result = &result;
    in.options = &options;
    in.imu_description = "IMU file " + a.imu + ": " + imu_note;
    in.optical_description = "optical file " + a.optical + ": " + format_note;
    in.optical_input = optical_input;
    in.provenance.command_line = argv;
    in.provenance.inputs.push_back(describe_input("imu", a.imu));
    in.provenance.inputs.push_back(describe_input("optical", a.optical));
    in.zoom_s = a.report_zoom_s;
    write_file_atomically(a.report, html_report(in));
  }
  if (!a.quiet) {
    std::cout << input_note << result.brief_report();
    if (!a.report.empty()) std::cout << "wrote " << a.report << "\n";
    if (truth != nullptr) std::cout << truth_comparison(result, *truth);
    if (!a.out.empty()) std::cout << "wrote " << a.out << "\n";
  }
  if (!result.usable) std::cerr << "imualign: result not usable: " << result.status << ": " << result.message << "\n";
  return result.usable ? kExitUsable : kExitUndetermined;
}

struct ConvertArgs {
  std::string file, out, stream;
  FileArgs files;
};

int run_convert(const ConvertArgs& a) {
  check_input(a.file, "FILE");
  check_output(a.out, {a.file}, "--out");
  const ReadOptions read = read_options(a.files);
  std::string note;
  const FileFormat format = resolve_format(a.file, read);
  const FormatInfo& f = format_info(format);
  const bool imu = a.stream == "imu" || (a.stream.empty() && file_is_imu(a.file, read));
  if (f.both_at_once && a.stream.empty()) {
    throw OptionsError(a.file + " (" + f.title + ") holds both streams: give --stream imu or --stream optical");
  }
  std::vector<std::string> warnings;
  if (imu) {
    const LoadedImu loaded = load_imu(a.file, read);
    if (loaded.imu.size() == 0) throw InputError(a.file, 0, 0, "holds no IMU samples: nothing to convert");
    write_imu_csv(a.out, loaded.imu);
    note = loaded.description;
    warnings = loaded.warnings;
  } else {
    const LoadedOptical loaded = load_optical(a.file, read);
    // What the generic CSV could not hold, or a reader could not read back: no columns, no rows.
    const bool markers = loaded.optical.kind == OpticalRecording::Kind::markers;
    if (markers && loaded.optical.markers.markers() == 0) {
      throw InputError(a.file, 0, 0, "holds no markers (and no rigid body): nothing to convert");
    }
    if ((markers ? loaded.optical.markers.frames() : loaded.optical.orientation.size()) == 0) {
      throw InputError(a.file, 0, 0, "holds no frames: nothing to convert");
    }
    if (markers) {
      write_markers_csv(a.out, loaded.optical.markers);
    } else {
      write_orientation_csv(a.out, loaded.optical.orientation);
    }
    note = loaded.description;
    warnings = loaded.warnings;
  }
  for (const auto& w : warnings) std::cerr << "imualign: warning: " << w << "\n";
  std::cout << "wrote " << a.out << " (" << (imu ? "imu" : "optical") << ", from " << note << ")\n";
  return kExitUsable;
}

struct PerturbArgs {
  std::string imu, optical, out_dir, base;
  FileArgs files;
  std::vector<double> q_delta, q_world, bias;
  double offset_s = 0.0;
};

int run_perturb(const PerturbArgs& a) {
  Perturbation p;
  if (!a.q_delta.empty()) {
    if (a.q_delta.size() != 4) throw OptionsError("--q-delta takes four numbers w,x,y,z");
    if (!normalized_if_finite(quat_from_wxyz(a.q_delta[0], a.q_delta[1], a.q_delta[2], a.q_delta[3]), &p.q_delta)) {
      throw OptionsError("--q-delta must be a nonzero finite quaternion");
    }
  }
  if (!a.q_world.empty()) {
    if (a.q_world.size() != 4) throw OptionsError("--q-world takes four numbers w,x,y,z");
    if (!normalized_if_finite(quat_from_wxyz(a.q_world[0], a.q_world[1], a.q_world[2], a.q_world[3]), &p.q_world_delta)) {
      throw OptionsError("--q-world must be a nonzero finite quaternion");
    }
  }
  if (!a.bias.empty()) {
    if (a.bias.size() != 3) throw OptionsError("--gyro-bias-rad-s takes three numbers");
    p.gyro_bias_rad_s = Vector3d(a.bias[0], a.bias[1], a.bias[2]);
  }
  p.time_offset_s = a.offset_s;
  check_input(a.imu, "--imu");
  check_input(a.optical, "--optical");
  {
    const std::filesystem::path dir(a.out_dir);
    std::error_code ec;
    if (std::filesystem::exists(dir, ec) && !std::filesystem::is_directory(dir, ec)) {
      throw OptionsError("--out-dir " + a.out_dir + " is a file, not a folder");
    }
    for (const char* name : {"imu.csv", "optical.csv", "truth.json"}) {
      const std::string out = (dir / name).string();
      for (const std::string& in : {a.imu, a.optical, a.base}) {
        if (!in.empty() && std::filesystem::equivalent(out, in, ec)) {
          throw OptionsError("--out-dir " + a.out_dir + " would overwrite the input " + in + " with its " + name +
                             ": choose another folder");
        }
      }
    }
  }
  const ReadOptions read = read_options(a.files);
  ReadOptions imu_read = read;
  imu_read.format.clear();  // as in calibrate: --format names the optical file
  const ImuSeries imu = perturb_imu(load_imu(a.imu, imu_read).imu, p);  // gyro, accelerometer, magnetometer
  const OpticalRecording optical = perturb_optical(load_optical(a.optical, read).optical, p);
  const SimulationTruth base = a.base.empty() ? SimulationTruth{} : read_truth_json(a.base);
  std::filesystem::create_directories(a.out_dir);
  const std::filesystem::path dir(a.out_dir);
  write_imu_csv((dir / "imu.csv").string(), imu);
  if (optical.kind == OpticalRecording::Kind::markers) {
    write_markers_csv((dir / "optical.csv").string(), optical.markers);
  } else {
    write_orientation_csv((dir / "optical.csv").string(), optical.orientation);
  }
  SimulationOptions none;
  write_file_atomically((dir / "truth.json").string(), truth_json(perturbed_truth(base, p), none));
  std::cout << "wrote " << (dir / "imu.csv").string() << ", " << (dir / "optical.csv").string() << ", "
            << (dir / "truth.json").string() << " (truth = " << (a.base.empty() ? "the change alone" : a.base + " changed")
            << ")\n";
  return kExitUsable;
}

int run_simulate(SimulateArgs a) {
  a.sim.motion = parse_motion(a.motion);
  if (!a.q_marker_imu.empty()) {
    if (a.q_marker_imu.size() != 4) throw OptionsError("--q-marker-imu takes four numbers w,x,y,z");
    const Quaterniond given = quat_from_wxyz(a.q_marker_imu[0], a.q_marker_imu[1], a.q_marker_imu[2], a.q_marker_imu[3]);
    if (!normalized_if_finite(given, &a.sim.q_marker_imu)) {
      throw OptionsError("--q-marker-imu must be a nonzero finite quaternion");
    }
  }
  if (!a.gyro_scale.empty()) {
    if (a.gyro_scale.size() != 9) throw OptionsError("--gyro-scale takes nine numbers, row by row");
    for (int i = 0; i < 9; ++i) a.sim.gyro_scale_matrix(i / 3, i % 3) = a.gyro_scale[static_cast<std::size_t>(i)];
  }
  const SimulatedRecording rec = simulate(a.sim);
  std::filesystem::create_directories(a.out_dir);
  const std::filesystem::path dir(a.out_dir);
  write_imu_csv((dir / "imu.csv").string(), rec.imu);
  if (a.optical_kind == "quaternion") {
    write_orientation_csv((dir / "optical.csv").string(), rec.orientation);
  } else {
    write_markers_csv((dir / "optical.csv").string(), rec.markers);
  }
  write_file_atomically((dir / "truth.json").string(), truth_json(rec.truth, a.sim));
  std::cout << "wrote " << (dir / "imu.csv").string() << ", " << (dir / "optical.csv").string() << ", "
            << (dir / "truth.json").string() << " (seed " << a.sim.seed << ")\n";
  return kExitUsable;
}

struct EvaluateArgs {
  std::string estimate, optical, calibration, imu, out, summary, segments, earth_frame;
  std::vector<double> q_earth_world;
  bool remove_heading_offset = false;
  bool invert_quaternions = false;
  std::string quat_order = "wxyz", marker_unit = "m";
  FileArgs files;
  bool quiet = false;
  std::vector<std::string> given;  // the options given on the command line, "--name"
};

// Inputs that are read twice (checksum, then content): a pipe or a device is refused by name.
void check_regular_input(const std::string& path, const std::string& option) {
  check_input(path, option);
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    throw InputError(path, 0, 0,
                     std::string("is a ") + (S_ISFIFO(st.st_mode) ? "pipe" : "device") + ", not a regular file: " + option +
                         " is read more than once (its checksum, then its content); save it to a file first");
  }
}

// The calibration must have been made from these very files: the CRC-32 and size its provenance
// recorded for `role` against the file given now.
void check_same_input(const CalibrationFile& c, const std::string& calibration, const std::string& role,
                      const std::string& path) {
  const InputFile now = describe_input(role, path);
  for (const InputFile& f : c.inputs) {
    if (f.role != role) continue;
    if (f.crc32 == now.crc32 && f.size_bytes == now.size_bytes) return;
    char buf[200];
    std::snprintf(buf, sizeof buf, " (CRC-32 %08x, %ju bytes; this file: %08x, %ju bytes)", f.crc32, f.size_bytes,
                  now.crc32, now.size_bytes);
    throw InputError(calibration, 0, 0,
                     "was made from another " + role + " file, " + f.path + buf +
                         ": a calibration holds only for the recording it came from; calibrate this one");
  }
  throw InputError(calibration, 0, 0,
                   "records no " + role + " input (provenance.inputs): cannot tell it was made from " + path +
                       "; write it with `imualign calibrate --out`");
}

int run_evaluate(const EvaluateArgs& a, const std::vector<std::string>& argv) {
  const bool identity = a.calibration == "identity";
  check_regular_input(a.estimate, "--estimate");
  check_regular_input(a.optical, "--optical");
  if (!a.imu.empty()) check_regular_input(a.imu, "--imu");
  if (!identity) check_regular_input(a.calibration, "--calibration");
  if (!a.segments.empty()) check_regular_input(a.segments, "--segments");
  const std::vector<std::string> inputs = {a.estimate, a.optical, a.imu, identity ? "" : a.calibration, a.segments};
  if (!a.out.empty()) check_output(a.out, inputs, "--out");
  if (!a.summary.empty()) check_output(a.summary, inputs, "--summary");
  if (!a.out.empty() && !a.summary.empty()) {
    std::error_code ec;
    const auto one = std::filesystem::weakly_canonical(a.out, ec), two = std::filesystem::weakly_canonical(a.summary, ec);
    if (a.out == a.summary || one == two || std::filesystem::equivalent(a.out, a.summary, ec)) {
      throw OptionsError("--out and --summary name the same file " + a.out + ": give two names");
    }
  }
  auto given = [&](const std::string& option) {
    return std::find(a.given.begin(), a.given.end(), option) != a.given.end();
  };
  EvaluationContext context;
  context.calibration = identity ? "identity" : a.calibration;
  context.calibration_file = identity ? identity_calibration() : read_calibration_json(a.calibration);
  CalibrationFile& cal = context.calibration_file;
  if (!cal.usable) {
    throw InputError(a.calibration, 0, 0,
                     "is not usable (" + cal.status + (cal.message.empty() ? "" : ": " + cal.message) +
                         "): it cannot serve as a reference; evaluate needs a calibration with \"usable\": true");
  }
  if (!identity) {
    check_same_input(cal, a.calibration, "optical", a.optical);
    if (!a.imu.empty()) check_same_input(cal, a.calibration, "imu", a.imu);
  }
  std::vector<std::string> warnings;
  if (!a.q_earth_world.empty()) {
    if (a.q_earth_world.size() != 4) throw OptionsError("--q-earth-world takes four numbers w,x,y,z");
    const Quaterniond given_q = quat_from_wxyz(a.q_earth_world[0], a.q_earth_world[1], a.q_earth_world[2], a.q_earth_world[3]);
    if (!given_q.coeffs().allFinite() || std::abs(given_q.norm() - 1.0) > 0.01) {
      throw OptionsError("--q-earth-world must be a unit quaternion w,x,y,z (its norm is " + std::to_string(given_q.norm()) + ")");
    }
    cal.alignment.q_earth_world = given_q.normalized();
    // A world frame given is taken as exact: its uncertainty is not known here.
    cal.alignment.covariance.bottomRows<3>().setZero();
    cal.alignment.covariance.rightCols<3>().setZero();
    cal.alignment.heading_free = false;
    context.q_earth_world_source = "option";
  } else if (cal.has_q_earth_world) {
    context.q_earth_world_source = "calibration";
    // The fusion's earth frame (--earth-frame) against the calibration's: ENU and NWU differ by a
    // quarter turn about the vertical, v_nwu = (v_enu.y, -v_enu.x, v_enu.z).
    if (!a.earth_frame.empty() && a.earth_frame != cal.earth_frame) {
      const Quaterniond turn(Eigen::AngleAxisd(a.earth_frame == "nwu" ? -M_PI / 2 : M_PI / 2, Vector3d::UnitZ()));
      const Matrix3d r = turn.toRotationMatrix();
      cal.alignment.q_earth_world = (turn * cal.alignment.q_earth_world).normalized();
      Eigen::Matrix<double, 8, 8> t = Eigen::Matrix<double, 8, 8>::Identity();
      t.bottomRightCorner<3, 3>() = r;
      cal.alignment.covariance = t * cal.alignment.covariance * t.transpose();
      warnings.push_back("q_earth_world turned from the calibration's " + cal.earth_frame + " earth frame to the estimate's " +
                         a.earth_frame);
    }
    if (cal.heading_source == "free" && !a.remove_heading_offset) {
      throw OptionsError(a.calibration +
                         " determines q_earth_world's inclination only (heading_source free: no usable magnetometer): "
                         "give --remove-heading-offset (6D fusion) or the world frame with --q-earth-world");
    }
  } else if (identity) {
    context.q_earth_world_source = "identity";
  } else {
    throw OptionsError(a.calibration +
                       " holds no q_earth_world (the IMU's earth frame against the optical world frame; calibrate "
                       "estimates it when the IMU file holds an accelerometer): give --q-earth-world w,x,y,z "
                       "(1,0,0,0 when the optical frame is the fusion's earth frame)");
  }

  // The estimate: the generic CSV time,qw,qx,qy,qz (q_earth_imu, IMU clock), scalar first.
  ReadOptions estimate_read;
  estimate_read.format = "csv";
  estimate_read.threads = a.files.threads;
  const LoadedOptical estimate_file = load_optical(a.estimate, estimate_read);
  if (estimate_file.optical.kind != OpticalRecording::Kind::orientation) {
    throw InputError(a.estimate, 1, 0, "expected the columns time,qw,qx,qy,qz (q_earth_imu on the IMU clock)");
  }
  // The optical file is read as calibrate read it (provenance.read_options); an option given here
  // that differs would make another reference than the one calibrated.
  ReadOptions read = read_options(a.files);
  read.quat_order = a.quat_order == "xyzw" ? QuatOrder::xyzw : QuatOrder::wxyz;
  read.marker_unit = a.marker_unit == "mm" ? LengthUnit::mm : LengthUnit::m;
  read.invert_quaternions = a.invert_quaternions;
  if (!cal.read_options.empty()) {
    const auto mine = optical_read_options(read);
    for (const auto& option_value : cal.read_options) {
      const std::string& key = option_value.first;  // not a structured binding: a lambda uses it
      const std::string& value = option_value.second;
      std::string option = "--" + key;
      std::replace(option.begin(), option.end(), '_', '-');
      const auto here = std::find_if(mine.begin(), mine.end(), [&](const auto& kv) { return kv.first == key; });
      if (here == mine.end()) continue;
      if (given(option) && here->second != value) {
        throw OptionsError(option + " " + here->second + " differs from the calibration's (" +
                           (value.empty() ? std::string("not given") : value) + ", in " + a.calibration +
                           "): the optical file must be read as it was calibrated");
      }
      if (key == "format") read.format = value;
      if (key == "rigid_body") read.rigid_body = value;
      if (key == "quat_order") read.quat_order = value == "xyzw" ? QuatOrder::xyzw : QuatOrder::wxyz;
      if (key == "invert_quaternions") read.invert_quaternions = value == "true";
      if (key == "marker_unit") read.marker_unit = value == "mm" ? LengthUnit::mm : LengthUnit::m;
      if (key == "markers") {
        read.marker_labels.clear();
        std::stringstream list(value);
        for (std::string label; std::getline(list, label, ',');) read.marker_labels.push_back(label);
      }
    }
  } else if (!identity) {
    warnings.push_back("the calibration does not record how it read the optical file (an older result): it is read with "
                       "the options given here, which must be those of the calibration");
  }
  LoadedOptical optical_file = load_optical(a.optical, read);
  warnings.insert(warnings.end(), estimate_file.warnings.begin(), estimate_file.warnings.end());
  warnings.insert(warnings.end(), optical_file.warnings.begin(), optical_file.warnings.end());
  OrientationSeries reference;
  if (optical_file.optical.kind == OpticalRecording::Kind::markers) {
    // The marker frame exactly as calibrate defines it (the paper's triad for a paper result).
    reference = calibrated_cluster_orientation(optical_file.optical.markers,
                                               cal.method == "paper" ? Method::paper : Method::standard, a.files.threads,
                                               a.optical, &warnings);
  } else {
    reference = std::move(optical_file.optical.orientation);
  }
  std::size_t tracked = 0;
  for (const auto& q : reference.q_world_marker) tracked += is_missing(q) ? 0 : 1;
  if (tracked == 0) throw InputError(a.optical, 0, 0, "holds no tracked optical frame: there is no reference to compare with");
  const std::vector<EvaluationSegment> segments =
      a.segments.empty() ? std::vector<EvaluationSegment>{} : read_segments_csv(a.segments);
  context.options.remove_heading_offset = a.remove_heading_offset;
  EvaluationResult result = evaluate_orientation(estimate_file.optical.orientation, reference, cal.alignment,
                                                 optical_file.optical.movement, segments, context.options);
  if (!result.ok) throw InputError(a.estimate, 0, 0, result.message);
  if (result.estimate_missing > 0) {
    warnings.push_back(std::to_string(result.estimate_missing) + " estimate rows hold no quaternion (empty or nan) and are not compared");
  }
  for (const SegmentFigures& g : result.segments) {
    if (g.figures.samples == 0) warnings.push_back("segment '" + g.segment.label + "' holds no compared sample");
  }
  result.warnings.insert(result.warnings.begin(), warnings.begin(), warnings.end());
  context.provenance.command_line = argv;
  context.provenance.inputs.push_back(describe_input("estimate", a.estimate));
  context.provenance.inputs.push_back(describe_input("optical", a.optical));
  if (!identity) context.provenance.inputs.push_back(describe_input("calibration", a.calibration));
  if (!a.segments.empty()) context.provenance.inputs.push_back(describe_input("segments", a.segments));
  if (!a.out.empty()) write_errors_csv(a.out, result);
  if (!a.summary.empty()) write_file_atomically(a.summary, evaluation_json(result, context));
  if (!a.quiet) {
    std::cout << evaluation_brief(result, context);
    if (!a.out.empty()) std::cout << "wrote " << a.out << "\n";
    if (!a.summary.empty()) std::cout << "wrote " << a.summary << "\n";
  }
  return kExitUsable;
}

struct SetArgs {
  std::string manifest, out;
  unsigned threads = 0;
  bool quiet = false;
};

// calibrate-set: each recording of the manifest calibrated on its own, then combined per segment
// and lab (combine.h).
int run_calibrate_set(const SetArgs& a, const std::vector<std::string>& argv) {
  check_regular_input(a.manifest, "--manifest");
  const std::vector<ManifestEntry> entries = read_manifest(a.manifest);
  std::vector<std::string> inputs = {a.manifest};
  for (const ManifestEntry& e : entries) {
    check_input(e.imu, "imu (" + e.name + ")");
    check_input(e.optical, "optical (" + e.name + ")");
    inputs.push_back(e.imu);
    inputs.push_back(e.optical);
  }
  if (!a.out.empty()) check_output(a.out, inputs, "--out");
  std::vector<TrialCalibration> trials;
  Provenance provenance;
  provenance.command_line = argv;
  provenance.inputs.push_back(describe_input("manifest", a.manifest));
  // The same recording twice would count as two independent trials and halve the variance.
  std::vector<std::pair<InputFile, InputFile>> seen;
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const InputFile imu = describe_input("imu " + entries[k].name, entries[k].imu);
    const InputFile optical = describe_input("optical " + entries[k].name, entries[k].optical);
    for (std::size_t m = 0; m < seen.size(); ++m) {
      if (seen[m].first.crc32 == imu.crc32 && seen[m].first.size_bytes == imu.size_bytes &&
          seen[m].second.crc32 == optical.crc32 && seen[m].second.size_bytes == optical.size_bytes) {
        throw InputError(a.manifest, 0, 0,
                         "recording " + std::to_string(k + 1) + " (" + entries[k].name + ") holds the same files as recording " +
                             std::to_string(m + 1) + " (" + entries[m].name +
                             "): one recording counted twice would pass for two independent trials");
      }
    }
    seen.emplace_back(imu, optical);
    provenance.inputs.push_back(imu);
    provenance.inputs.push_back(optical);
  }
  for (std::size_t k = 0; k < entries.size(); ++k) {
    try {
      trials.push_back(calibrate_entry(entries[k], a.threads, false));
    } catch (const OptionsError& x) {
      throw InputError(a.manifest, 0, 0, "recording " + std::to_string(k + 1) + " (" + entries[k].name + "): " + x.what());
    }
  }
  const CombinedCalibration set = combine_calibrations(trials);
  if (!a.out.empty()) write_file_atomically(a.out, set_json(set, entries, trials, provenance));
  if (!a.quiet) {
    std::cout << set_brief(set, trials);
    if (!a.out.empty()) std::cout << "wrote " << a.out << "\n";
  }
  bool all = true;
  for (const CombinedRotation& c : set.segments) all = all && c.ok;
  return all ? kExitUsable : kExitUndetermined;
}


struct BatchArgs {
  std::string manifest, out_dir;
  unsigned jobs = 0;
  unsigned threads = 0;
  bool force = false;
  bool quiet = false;
  bool report = false;
};

// batch: every recording of a manifest on its own, `jobs` at a time, each isolated; a progress
// line on stderr (a bar on a terminal); the summary table in the output folder.
int run_batch(const BatchArgs& a, const std::vector<std::string>& argv) {
  namespace fs = std::filesystem;
  check_regular_input(a.manifest, "MANIFEST");
  const std::vector<ManifestEntry> entries = read_manifest(a.manifest);
  const std::string dir = a.out_dir.empty() ? (fs::path(a.manifest).parent_path() / "imualign_batch").string() : a.out_dir;
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) throw OptionsError("--out-dir " + dir + " is a file, not a folder");
  fs::create_directories(dir, ec);
  if (ec) throw OptionsError("--out-dir " + dir + ": cannot create the folder (" + ec.message() + ")");
  std::vector<std::string> inputs = {a.manifest};
  for (const ManifestEntry& e : entries) {
    inputs.push_back(e.imu);
    inputs.push_back(e.optical);
  }
  std::vector<std::string> names;
  for (const ManifestEntry& e : entries) {
    const std::string n = batch_result_name(e.name);
    if (n == "summary.json") {
      throw InputError(a.manifest, 0, 0, "recording '" + e.name + "': the name 'summary' is the batch's own summary: give another");
    }
    if (std::find(names.begin(), names.end(), n) != names.end()) {
      throw InputError(a.manifest, 0, 0, "recordings '" + e.name + "' and another both write " + n + ": give them distinct names");
    }
    names.push_back(n);
    check_output((fs::path(dir) / n).string(), inputs, "--out-dir");
    if (a.report) check_output((fs::path(dir) / (n.substr(0, n.size() - 5) + ".html")).string(), inputs, "--out-dir");
  }
  check_output((fs::path(dir) / "summary.json").string(), inputs, "--out-dir");
  check_output((fs::path(dir) / "summary.csv").string(), inputs, "--out-dir");

  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const unsigned jobs = std::min<unsigned>(a.jobs == 0 ? cores : a.jobs, static_cast<unsigned>(std::max<std::size_t>(entries.size(), 1)));
  // Several at once: one thread each (more recordings per second than threads within one).
  const unsigned threads = jobs > 1 ? 1u : a.threads;
  std::vector<BatchRow> rows(entries.size());
  std::atomic<std::size_t> next{0};
  std::mutex print;
  std::size_t done = 0, failed = 0, not_usable = 0;
  const bool terminal = isatty(STDERR_FILENO) != 0;
  auto report = [&](const BatchRow& r) {
    std::lock_guard<std::mutex> lock(print);
    ++done;
    failed += r.outcome == "failed" ? 1 : 0;
    not_usable += r.outcome != "failed" && !r.usable ? 1 : 0;
    if (a.quiet) return;
    if (terminal) {
      const int width = 30;
      const int filled = static_cast<int>(width * done / std::max<std::size_t>(entries.size(), 1));
      std::cerr << "\r[" << std::string(static_cast<std::size_t>(filled), '#') << std::string(static_cast<std::size_t>(width - filled), '.')
                << "] " << done << "/" << entries.size() << "  " << not_usable << " not usable, " << failed << " failed   "
                << std::flush;
      if (done == entries.size()) std::cerr << "\n";
    } else {
      char buf[64];
      std::snprintf(buf, sizeof buf, " (%.2f s)", r.seconds);
      std::cerr << "batch: [" << done << "/" << entries.size() << "] " << r.name << ": " << r.outcome
                << (r.outcome == "failed" || r.outcome == "not_usable" ? " - " + r.message : "")
                << (r.outcome == "up_to_date" ? "" : buf) << "\n";
    }
  };
  auto worker = [&] {
    for (std::size_t k = next++; k < entries.size(); k = next++) {
      rows[k] = run_batch_entry(entries[k], dir, a.force, threads, argv, a.report);
      report(rows[k]);
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < jobs; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();

  Provenance provenance;
  provenance.command_line = argv;
  provenance.inputs.push_back(describe_input("manifest", a.manifest));
  write_file_atomically((fs::path(dir) / "summary.json").string(), batch_summary_json(rows, provenance));
  write_file_atomically((fs::path(dir) / "summary.csv").string(), batch_summary_csv(rows));
  std::size_t usable = 0, fresh = 0;
  for (const BatchRow& r : rows) {
    usable += r.usable ? 1 : 0;
    fresh += r.outcome == "up_to_date" ? 1 : 0;
  }
  if (!a.quiet) {
    std::cout << entries.size() << " recordings: " << usable << " usable, " << not_usable << " not usable, " << failed
              << " failed; " << fresh << " already up to date\n";
    for (const BatchRow& r : rows) {
      if (r.outcome == "failed" || r.outcome == "not_usable") std::cout << "  " << r.name << ": " << r.outcome << ": " << r.message << "\n";
    }
    std::cout << "wrote " << (fs::path(dir) / "summary.csv").string() << " and summary.json, one result per recording\n";
  }
  return usable == rows.size() ? kExitUsable : kExitUndetermined;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"imualign: rotation, gyro bias and time offset between an IMU and an optical marker cluster"};
  app.name("imualign");  // the usage lines read the same wherever the binary lies (docs/cli.md)
  app.option_defaults()->always_capture_default();  // --help shows every default
  app.require_subcommand(1);
  CalibrateArgs cal;
  auto* c = app.add_subcommand("calibrate", "estimate q_marker_imu and the gyro bias from a recording");
  c->add_option("--imu", cal.imu,
                "IMU file, by content: " + format_titles(Streams::imu) + " (generic CSV: time, gyr_x, gyr_y, gyr_z)")
      ->required();
  c->add_option("--optical", cal.optical,
                "optical file, by content: " + format_titles(Streams::optical) +
                    " (generic CSV: time + qw,qx,qy,qz, or LABEL_x,LABEL_y,LABEL_z)")
      ->required();
  c->add_option("--out", cal.out, "write the JSON result here (atomically)");
  c->add_option("--report", cal.report,
                "write a self-contained HTML report here: rates before and after the alignment, residuals, the clock's "
                "correlation, excitation, half-split consistency, warnings and a methods paragraph");
  c->add_option("--report-zoom-s", cal.report_zoom_s, "the report's zoomed second starts here (s, optical clock; default: "
                                                      "the second with the most rotation)")
      ->check(kFinite);
  c->add_option("--method", cal.method, "default or paper")->check(CLI::IsMember({"default", "paper"}));
  auto* offset_opt = c->add_option("--time-offset-s", cal.time_offset_s,
                                   "fix the clock offset (s), t_optical = t_imu + offset (default: estimated)")->check(kFinite);
  c->add_option("--max-time-offset-s", cal.max_time_offset_s, "offsets searched: ±this (s)")->check(kPositive);
  c->add_option("--clock-drift", cal.clock_drift, "fit a linear clock drift: auto (kept where the data show it: 1.41 sigma from 0, Akaike's criterion, and moving the clock "
                "by 1 us or more; left out, it is 0 with its 1-sigma; docs/math.md Eq. 39a-b), on, off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  c->add_option("--gyro-unit", cal.gyro_unit, "unit of gyr_*")->check(CLI::IsMember({"rad/s", "deg/s"}));
  c->add_option("--quat-order", cal.quat_order, "what columns qw,qx,qy,qz hold")->check(CLI::IsMember({"wxyz", "xyzw"}));
  c->add_option("--marker-unit", cal.marker_unit, "unit of marker positions")->check(CLI::IsMember({"m", "mm"}));
  add_file_options(c, cal.files,
                   "the optical file's format: " + format_names(Streams::optical) + ", instead of detection by content");
  c->add_option("--rate-window-s", cal.rate_window_s, "default method: rate window length (s)")
      ->check(kPositive);
  c->add_option("--truth", cal.truth, "truth.json from `simulate`: print the error next to the estimate");
  c->add_flag("--quiet", cal.quiet, "print nothing on stdout");
  CLI::Option* gyro_scale =
      c->add_option("--gyro-scale", cal.gyro_scale,
                    "fit a symmetric gyro scale/misalignment matrix (gyro_scale_matrix) with the rotation: auto (where "
                    "the motion is too nearly planar to check the gyro against identity, as in gait; docs/math.md Eq. "
                    "41d), on, off (a calibrated gyro)")
          ->check(CLI::IsMember({"auto", "on", "off"}));
  c->add_flag("--estimate-gyro-scale", cal.estimate_gyro_scale, "the same as --gyro-scale on")->excludes(gyro_scale);
  c->add_flag("--no-whiten", cal.no_whiten,
              "default method: keep the ordinary least-squares fit over rate windows, without the whitened fit over "
              "successive samples (docs/math.md Eq. 45)");
  c->add_flag("--invert-quaternions", cal.invert_quaternions, "the optical quaternions are q_marker_world (inverse)");
  c->add_option("--world-frame", cal.world_frame,
                "estimate q_earth_world (the IMU's earth frame against the optical world) from the accelerometer "
                "(quasi-static stretches) and magnetometer: auto (when the IMU file holds an accelerometer) or off")
      ->check(CLI::IsMember({"auto", "off"}));
  c->add_option("--world-up", cal.world_up, "the optical world's vertical axis (checked against gravity)")
      ->check(CLI::IsMember({"z", "y"}));
  c->add_option("--earth-frame", cal.earth_frame, "the fusion's earth frame, z up: enu (x east, y north) or nwu (x north)")
      ->check(CLI::IsMember({"enu", "nwu"}));
  c->add_option("--accelerometer", cal.accelerometer,
                "on: the accelerometer (with marker positions, or a rigid body's origin: BROAD opt_pos, Motive Position) also "
                "determines the rotation, where the gyro alone cannot (nearly planar motion); docs/math.md Eqs. 63-65. "
                "auto: only where the two agree and it narrows the gyro's weakest axis by 10 % or more. off: the gyro "
                "alone")
      ->check(CLI::IsMember({"on", "auto", "off"}));
  c->add_option("--acc-bias-prior-mg", cal.acc_bias_prior_mg,
                "the accelerometer bias assumed (1-sigma per axis, mg) where fewer than three rest poses cannot measure "
                "it: with one pose it alone bounds the inclination (10 mg: 0.57 deg)")
      ->check(kPositive);
  c->add_flag("--quaternions-verified", cal.quaternions_verified,
              "the optical quaternions are known to be q_world_marker, scalar first: accept motion on which the "
              "inverse reading fits as well (small, planar or coning motion)");
  c->add_flag("--auto-conventions", cal.auto_conventions,
              "correct a detected unit mistake (gyro deg/s against rad/s, markers mm against m) and say so in the "
              "warnings; quaternion order and direction are never changed automatically, since the data cannot tell "
              "scalar-last from inverse: those exit 2 naming the flags");

  SimulateArgs sim;
  auto* s = app.add_subcommand("simulate", "write a synthetic recording with known truth");
  s->add_option("--out-dir", sim.out_dir, "folder for imu.csv, optical.csv, truth.json")->required();
  s->add_option("--seed", sim.sim.seed, "random seed");
  s->add_option("--motion", sim.motion, "rich, walking, single_axis, coning, periodic, small_planar or planar");
  s->add_option("--duration-s", sim.sim.duration_s, "length (s)")->check(kPositive);
  s->add_option("--imu-rate-hz", sim.sim.imu_rate_hz, "IMU rate (Hz)")->check(kPositive);
  s->add_option("--optical-rate-hz", sim.sim.optical_rate_hz, "optical rate (Hz)")->check(kPositive);
  s->add_option("--gyro-noise-density", sim.sim.gyro_noise_density, "gyro white noise (rad/s/sqrt(Hz))")->check(kNonNegative);
  s->add_option("--gyro-bias-rad-s", sim.sim.gyro_bias_rad_s, "bias per axis (rad/s); negative = random")->check(kFinite);
  s->add_option("--marker-noise-m", sim.sim.marker_noise_m, "marker coordinate noise std (m)")->check(kNonNegative);
  s->add_option("--cluster-size-m", sim.sim.cluster_size_m, "cluster size (m)")->check(kPositive);
  s->add_option("--marker-count", sim.sim.markers, "markers in the cluster");
  s->add_option("--optical-jitter-s", sim.sim.optical_time_jitter_s, "optical timestamp jitter std (s)")->check(kNonNegative);
  s->add_option("--time-offset-s", sim.sim.time_offset_s, "clock offset (s), t_optical = t_imu + offset")->check(kFinite);
  s->add_option("--clock-drift-ppm", sim.sim.clock_drift_ppm, "drift (ppm): the IMU clock loses this much per optical second")->check(kFinite);
  s->add_option("--rest-phases", sim.sim.rest_phases, "still periods of 2 s, spread evenly");
  s->add_option("--translation-m", sim.sim.translation_m, "amplitude of a brisk translation of the cluster (m)")
      ->check(kNonNegative);
  s->add_flag("--accelerometer", sim.sim.accelerometer,
              "also an accelerometer (lever arm 2-5 cm, bias, scale errors) and a magnetometer, in an earth frame "
              "tilted and turned against the world (q_earth_world in truth.json)");
  s->add_option("--gait-variability", sim.sim.gait_variability, "walking: stride frequency variability (fraction)")->check(kNonNegative);
  s->add_option("--marker-spike-fraction", sim.sim.marker_spike_fraction, "fraction of marker samples with a spike")->check(kNonNegative);
  s->add_option("--marker-spike-m", sim.sim.marker_spike_m, "spike size (m)")->check(kFinite);
  s->add_option("--marker-swaps", sim.sim.marker_swaps, "events where two markers swap for 5-30 frames");
  s->add_option("--optical-dropouts", sim.sim.optical_dropouts, "gaps of 0.05-1 s in the markers");
  s->add_option("--imu-dropouts", sim.sim.imu_dropouts, "gaps of 0.02-0.5 s in the IMU");
  s->add_option("--gyro-scale", sim.gyro_scale, "gyro scale/misalignment K, 9 numbers row by row (default: identity)")
      ->delimiter(',')->check(kFinite);
  s->add_option("--gyro-spike-fraction", sim.sim.gyro_spike_fraction, "fraction of gyro samples with a ±5 rad/s spike")->check(kNonNegative);
  s->add_option("--q-marker-imu", sim.q_marker_imu, "true rotation w,x,y,z (default: random)")->delimiter(',')->check(kFinite);
  s->add_option("--optical-kind", sim.optical_kind, "markers or quaternion")
      ->check(CLI::IsMember({"markers", "quaternion"}));

  std::string info_file;
  FileArgs info_files;
  auto* info = app.add_subcommand("info", "say what a file holds: format, streams, labels, rates, gaps, units");
  info->add_option("file", info_file, "any file of: " + format_titles(Streams::any))
      ->required();
  add_file_options(info, info_files, "the format: " + format_names() + ", instead of detection by content");
  ConvertArgs conv;
  auto* convert = app.add_subcommand("convert", "write what a file holds as the generic CSV");
  convert->add_option("file", conv.file, "any file `info` reads")->required();
  convert->add_option("--out", conv.out, "the CSV to write")->required();
  convert->add_option("--stream", conv.stream, "imu or optical, for files holding both")
      ->check(CLI::IsMember({"imu", "optical"}));
  add_file_options(convert, conv.files, "the format: " + format_names() + ", instead of detection by content");
  PerturbArgs pert;
  auto* perturb = app.add_subcommand("perturb", "apply a known rotation, clock offset and gyro bias to a recording");
  perturb->add_option("--imu", pert.imu, "IMU file")->required();
  perturb->add_option("--optical", pert.optical, "optical file")->required();
  perturb->add_option("--out-dir", pert.out_dir, "folder for imu.csv, optical.csv, truth.json")->required();
  perturb->add_option("--q-delta", pert.q_delta, "turn the IMU frame by w,x,y,z: q_marker_imu becomes q ⊗ q_delta")
      ->delimiter(',')->check(kFinite);
  perturb->add_option("--q-world", pert.q_world,
                      "re-express the optical data in a new world frame w,x,y,z (new from old): q_earth_world becomes "
                      "q_earth_world ⊗ q*")
      ->delimiter(',')->check(kFinite);
  perturb->add_option("--time-offset-s", pert.offset_s, "add this to the clock offset (s)")->check(kFinite);
  perturb->add_option("--gyro-bias-rad-s", pert.bias, "add this bias x,y,z (rad/s, new IMU frame)")->delimiter(',')->check(kFinite);
  perturb->add_option("--base", pert.base, "result JSON of the original recording: truth = it, changed");
  add_file_options(perturb, pert.files,
                   "the optical file's format: " + format_names(Streams::optical) + ", instead of detection by content");
  EvaluateArgs ev;
  auto* evaluate = app.add_subcommand("evaluate", "judge an IMU orientation estimate (sensor fusion) against the optical system");
  evaluate->add_option("--estimate", ev.estimate, "the fusion's output: CSV time,qw,qx,qy,qz = q_earth_imu on the IMU clock")
      ->required();
  evaluate->add_option("--optical", ev.optical, "the optical file the calibration was made from")->required();
  evaluate->add_option("--calibration", ev.calibration,
                       "calibrate's result JSON (made from these files, usable), or 'identity' when the optical "
                       "orientation is already the IMU's in its earth frame on its clock (BROAD's opt_quat)")
      ->required();
  evaluate->add_option("--imu", ev.imu, "the IMU file: checked against the calibration's record of it");
  evaluate->add_option("--out", ev.out, "write the error time series here (CSV, atomically)");
  evaluate->add_option("--summary", ev.summary, "write the figures here (JSON, atomically)");
  evaluate->add_option("--segments", ev.segments, "CSV label,start_s,end_s (IMU clock): a table of figures per segment");
  evaluate->add_option("--q-earth-world", ev.q_earth_world,
                       "the IMU's earth frame against the optical world frame, w,x,y,z (default: the calibration's)")
      ->delimiter(',')->check(kFinite);
  evaluate->add_option("--earth-frame", ev.earth_frame,
                       "the estimate's earth frame, enu or nwu (default: the calibration's; q_earth_world is turned to it)")
      ->check(CLI::IsMember({"enu", "nwu"}));
  evaluate->add_flag("--remove-heading-offset", ev.remove_heading_offset,
                     "6D fusion: remove one constant heading offset (circular mean over the movement phase) first");
  evaluate->add_option("--quat-order", ev.quat_order, "what the optical file's columns qw,qx,qy,qz hold")
      ->check(CLI::IsMember({"wxyz", "xyzw"}));
  evaluate->add_option("--marker-unit", ev.marker_unit, "unit of marker positions")->check(CLI::IsMember({"m", "mm"}));
  evaluate->add_flag("--invert-quaternions", ev.invert_quaternions, "the optical quaternions are q_marker_world (inverse)");
  evaluate->add_flag("--quiet", ev.quiet, "print nothing on stdout");
  add_file_options(evaluate, ev.files,
                   "the optical file's format: " + format_names(Streams::optical) + ", instead of detection by content");
  SetArgs set_args;
  auto* set_cmd = app.add_subcommand("calibrate-set", "calibrate several recordings jointly: one q_marker_imu per segment, one q_earth_world per lab");
  set_cmd->add_option("--manifest", set_args.manifest,
                      "JSON {\"recordings\": [{\"name\", \"imu\", \"optical\", \"segment\", \"lab\", \"options\": {...}}]}, "
                      "paths relative to it")
      ->required();
  set_cmd->add_option("--out", set_args.out, "write the joint result here (JSON, atomically)");
  set_cmd->add_option("--threads", set_args.threads, "threads per calibration (0 = all cores)")->check(CLI::Range(0u, 1024u));
  set_cmd->add_flag("--quiet", set_args.quiet, "print nothing on stdout");
  BatchArgs batch_args;
  auto* batch_cmd = app.add_subcommand("batch", "calibrate every recording of a manifest on its own, in parallel: one result per "
                                                "recording and a summary table");
  batch_cmd->add_option("manifest", batch_args.manifest, "the manifest of calibrate-set (JSON), paths relative to it")->required();
  batch_cmd->add_option("-j,--jobs", batch_args.jobs, "recordings at once (0 = one per core; each then uses one thread)")
      ->check(CLI::Range(0u, 1024u));
  batch_cmd->add_option("--out-dir", batch_args.out_dir,
                        "folder for NAME.json per recording, summary.csv and summary.json (default: imualign_batch next "
                        "to the manifest)");
  batch_cmd->add_option("--threads", batch_args.threads, "threads per calibration when -j 1 (0 = all cores)")
      ->check(CLI::Range(0u, 1024u));
  batch_cmd->add_flag("--force", batch_args.force,
                      "recompute every result, also those up to date (the same input bytes, options and version)");
  batch_cmd->add_flag("--quiet", batch_args.quiet, "print nothing on stdout, and no progress on stderr");
  batch_cmd->add_flag("--report", batch_args.report, "also NAME.html per recording (calibrate --report)");
  // Parses and runs; every failure becomes an exit code with a message (2: input or arguments;
  // 1: an internal error only).
  auto run = [&]() -> int {
    try {
      app.parse(argc, argv);
      cal.time_offset_given = offset_opt->count() > 0;
      for (const CLI::Option* o : c->get_options()) {
        if (o->count() > 0 && !o->get_lnames().empty()) cal.given.push_back("--" + o->get_lnames().front());
      }
      for (const CLI::Option* o : evaluate->get_options()) {
        if (o->count() > 0 && !o->get_lnames().empty()) ev.given.push_back("--" + o->get_lnames().front());
      }
    } catch (const CLI::ParseError& e) {
      const int code = app.exit(e);
      return code == 0 ? 0 : kExitBadInput;
    }
    try {
      if (*c) return run_calibrate(cal, std::vector<std::string>(argv, argv + argc));
      if (*s) return run_simulate(sim);
      if (*info) {
        check_input(info_file, "FILE");
        std::cout << describe_file(info_file, read_options(info_files));
        return kExitUsable;
      }
      if (*convert) return run_convert(conv);
      if (*perturb) return run_perturb(pert);
      if (*evaluate) return run_evaluate(ev, std::vector<std::string>(argv, argv + argc));
      if (*set_cmd) return run_calibrate_set(set_args, std::vector<std::string>(argv, argv + argc));
      if (*batch_cmd) return run_batch(batch_args, std::vector<std::string>(argv, argv + argc));
    } catch (const InputError& e) {
      std::cerr << "imualign: error: " << e.what() << "\n";
      return kExitBadInput;
    } catch (const ConventionError& e) {
      std::cerr << "imualign: error: " << e.what() << "\n";
      return kExitBadInput;
    } catch (const OptionsError& e) {
      std::cerr << "imualign: invalid option: " << e.what() << "\n";
      return kExitBadInput;
    } catch (const std::filesystem::filesystem_error& e) {
      std::cerr << "imualign: error: " << e.what() << "\n";
      return kExitBadInput;
    } catch (const std::exception& e) {
      std::cerr << "imualign: internal error: " << e.what() << "\n";
      return 1;
    }
    return kExitBadInput;
  };
  // `calibrate --out F`: F as the arguments give it, even when they fail to parse.
  auto argument = [&](const char* name) {
    std::string value;
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == name && i + 1 < argc) value = argv[i + 1];
      if (arg.rfind(std::string(name) + "=", 0) == 0) value = arg.substr(std::strlen(name) + 1);
    }
    return value;
  };
  auto given = [&](const char* name) {
    for (int i = 1; i < argc; ++i) {
      if (std::strcmp(argv[i], name) == 0) return true;
    }
    return false;
  };
  const bool calibrating = argc > 1 && (std::string(argv[1]) == "calibrate" || std::string(argv[1]) == "calibrate-set") &&
                           !given("--help") && !given("-h");
  const std::string out = calibrating ? argument("--out") : "";
  const std::vector<std::string> inputs = {argument("--imu"), argument("--optical"), argument("--truth"), argument("--manifest")};
  const bool removed = discard_earlier_result(out, inputs);
  const std::string report = calibrating ? argument("--report") : "";
  const bool report_removed = discard_earlier_result(report, inputs, '<', "<title>imualign report</title>");
  const int code = run();
  std::error_code ec;
  if (!out.empty() && code != kExitUsable && code != kExitUndetermined && !std::filesystem::is_directory(out, ec)) {
    std::cerr << "imualign: no result written to " << out
              << (removed ? " (an earlier result there was removed, so that it cannot pass for this run's)" : "") << "\n";
  }
  if (!report.empty() && code != kExitUsable && code != kExitUndetermined && !std::filesystem::is_directory(report, ec)) {
    std::cerr << "imualign: no report written to " << report
              << (report_removed ? " (an earlier report there was removed, so that it cannot pass for this run's)" : "")
              << "\n";
  }
  // A summary that could not be written (a full disk, a closed pipe) is a failure too.
  std::cout.flush();
  if (!std::cout && code != kExitBadInput) {
    std::cerr << "imualign: error: cannot write to standard output\n";
    return kExitBadInput;
  }
  return code;
}
