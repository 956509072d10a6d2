// The Python module `imualign` (pybind11): NumPy arrays in, result objects out, whose to_dict()
// is the command line's JSON (the same code writes both). Quaternions are scalar first [w, x, y, z]
// everywhere. The GIL is released while a calibration runs.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "imualign/calibrate.h"
#include "imualign/evaluate.h"
#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "imualign/quaternion.h"
#include "imualign/series.h"
#include "imualign/streaming.h"
#include "evaluation_report.h"
#include "report.h"
#include "set_report.h"

namespace py = pybind11;
using nlohmann::json;

namespace imualign {
namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Text for Python: bytes that are not UTF-8 (a Latin-1 label, a message quoting a file's bad cell)
// are replaced, never an error.
py::str text(const std::string& s) {
  return py::reinterpret_steal<py::str>(PyUnicode_DecodeUTF8(s.data(), static_cast<Py_ssize_t>(s.size()), "replace"));
}
py::list texts(const std::vector<std::string>& v) {
  py::list out;
  for (const auto& s : v) out.append(text(s));
  return out;
}

// ---- Arrays in --------------------------------------------------------------------------------

// float64, C order: a copy only where the array is not that already (and one into the library's
// series, whose layout is its own).
Array as_array(const py::object& o, const char* name) {
  if (o.is_none()) throw py::value_error(std::string(name) + ": expected an array, got None");
  Array a = Array::ensure(o);
  if (!a) throw py::value_error(std::string(name) + ": expected an array of numbers (float64)");
  return a;
}

// A sample or a series: the array reshaped to `shape` (-1: as many rows as it holds).
py::object reshaped(const py::object& o, const char* name, std::vector<py::ssize_t> shape) {
  Array a = as_array(o, name);
  try {
    return a.reshape(shape);
  } catch (const py::error_already_set&) {
    throw py::value_error(std::string(name) + ": cannot be read as " + (shape.size() == 1 ? "(N,)" : "(N, " + std::to_string(shape[1]) + ")"));
  }
}

std::string shape_of(const Array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

std::vector<double> vector_1d(const py::object& o, const char* name) {
  const Array a = as_array(o, name);
  if (a.ndim() != 1) throw py::value_error(std::string(name) + ": expected shape (N,), got " + shape_of(a));
  const double* p = a.data();
  return std::vector<double>(p, p + a.shape(0));
}

std::vector<Vector3d> rows_3(const py::object& o, const char* name, std::size_t n) {
  const Array a = as_array(o, name);
  if (a.ndim() != 2 || a.shape(1) != 3 || static_cast<std::size_t>(a.shape(0)) != n) {
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(n) + ", 3), got " + shape_of(a));
  }
  std::vector<Vector3d> v(n);
  const double* p = a.data();
  for (std::size_t i = 0; i < n; ++i) v[i] = Vector3d(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
  return v;
}

ImuSeries imu_from(const py::object& t, const py::object& gyr, const py::object& acc, const py::object& mag) {
  ImuSeries imu;
  imu.time_s = vector_1d(t, "t_imu");
  imu.gyro_imu_rad_s = rows_3(gyr, "gyr", imu.time_s.size());
  if (!acc.is_none()) imu.acc_imu_m_s2 = rows_3(acc, "acc", imu.time_s.size());
  if (!mag.is_none()) imu.mag_imu = rows_3(mag, "mag", imu.time_s.size());
  return imu;
}

// ---- Errors -----------------------------------------------------------------------------------

py::handle input_error_type, convention_error_type, options_error_type;  // owned by the module

[[noreturn]] void raise_input(const InputError& e) {
  py::object err = input_error_type(text(e.what()));
  err.attr("file") = text(e.file());
  err.attr("row") = e.row();
  err.attr("column") = e.column();
  err.attr("expected") = text(e.expected());
  PyErr_SetObject(input_error_type.ptr(), err.ptr());
  throw py::error_already_set();
}

// Runs `f` with the GIL released, turning the library's errors into Python's.
template <class F>
auto released(F&& f) {
  std::exception_ptr error;
  decltype(f()) out{};
  {
    py::gil_scoped_release unlock;
    try {
      out = f();
    } catch (...) {
      error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
  return out;
}

// ---- Options ----------------------------------------------------------------------------------

// Keyword arguments as the JSON a manifest's "options" holds: bools, finite numbers (NumPy scalars
// too), strings, lists of strings; anything else is an OptionsError naming the option.
json options_json(const py::kwargs& kwargs) {
  json o = json::object();
  for (const auto& item : kwargs) {
    const std::string key = py::cast<std::string>(item.first);
    py::object v = py::reinterpret_borrow<py::object>(item.second);
    if (py::hasattr(v, "item") && py::hasattr(v, "dtype") && py::cast<py::ssize_t>(v.attr("size")) == 1) v = v.attr("item")();
    if (v.is_none()) {
      o[key] = nullptr;
    } else if (py::isinstance<py::bool_>(v)) {
      o[key] = py::cast<bool>(v);
    } else if (py::isinstance<py::int_>(v)) {
      try {
        o[key] = py::cast<long long>(v);
      } catch (const py::cast_error&) {
        throw OptionsError("option '" + key + "' is out of range");
      }
    } else if (py::isinstance<py::float_>(v)) {
      const double x = py::cast<double>(v);
      if (!std::isfinite(x)) throw OptionsError("option '" + key + "' must be a finite number");
      o[key] = x;
    } else if (py::isinstance<py::str>(v)) {
      o[key] = py::cast<std::string>(v);
    } else if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
      json list = json::array();
      for (const py::handle e : v) {
        if (!py::isinstance<py::str>(e)) throw OptionsError("option '" + key + "' must be a list of strings");
        list.push_back(py::cast<std::string>(e));
      }
      o[key] = list;
    } else {
      throw OptionsError("option '" + key + "' must be a number, a string, a bool or a list of strings, not " +
                         py::cast<std::string>(py::str(v.get_type().attr("__name__"))));
    }
  }
  return o;
}

void apply(const py::kwargs& kwargs, ReadOptions* read, CalibrationOptions* calibration) {
  json o = options_json(kwargs);
  if (o.contains("threads")) {
    if (!o["threads"].is_number_integer() || o["threads"].get<long long>() < 0 || o["threads"].get<long long>() > 1024) {
      throw OptionsError("option 'threads' must be an integer from 0 (all cores) to 1024");
    }
    calibration->threads = o["threads"].get<unsigned>();
    read->threads = calibration->threads;
    o.erase("threads");
  }
  if (o.contains("time_offset_s") && o["time_offset_s"].is_null()) o.erase("time_offset_s");
  apply_calibrate_options(
      o, [](const std::string& m) { throw OptionsError(m); }, read, calibration);
  calibration->validate();
}

// ---- Results ----------------------------------------------------------------------------------

py::array_t<double> quat_array(const Quaterniond& q) {
  py::array_t<double> a(4);
  auto m = a.mutable_unchecked<1>();
  m(0) = q.w();
  m(1) = q.x();
  m(2) = q.y();
  m(3) = q.z();
  return a;
}
py::array_t<double> vec_array(const Vector3d& v) {
  py::array_t<double> a(3);
  auto m = a.mutable_unchecked<1>();
  for (int i = 0; i < 3; ++i) m(i) = v[i];
  return a;
}
template <int R, int C>
py::array_t<double> mat_array(const Eigen::Matrix<double, R, C>& x) {
  py::array_t<double> a({R, C});
  auto m = a.mutable_unchecked<2>();
  for (int i = 0; i < R; ++i) {
    for (int k = 0; k < C; ++k) m(i, k) = x(i, k);
  }
  return a;
}

struct Result {
  CalibrationResult r;
  std::string json_text;
};

Result make_result(CalibrationResult r) {
  Result out;
  out.json_text = result_json(r);
  out.r = std::move(r);
  return out;
}

// (M, 4) quaternions as given (scalar first, or xyzw / inverted as the read options say); NaN
// rows are missing; within the tolerance normalised, but not where they are unit already (the
// same bits as a reader's).
OrientationSeries orientation_from(const py::object& t, const py::object& q, const char* t_name, const char* q_name,
                                   const ReadOptions& read = {}) {
  OrientationSeries o;
  o.time_s = vector_1d(t, t_name);
  const Array a = as_array(q, q_name);
  if (a.ndim() != 2 || a.shape(1) != 4 || static_cast<std::size_t>(a.shape(0)) != o.time_s.size()) {
    throw py::value_error(std::string(q_name) + ": expected shape (" + std::to_string(o.time_s.size()) +
                          ", 4) [w, x, y, z], got " + shape_of(a));
  }
  o.q_world_marker.resize(o.time_s.size());
  const double* p = a.data();
  for (std::size_t i = 0; i < o.time_s.size(); ++i) {
    const double* c = p + 4 * i;
    Quaterniond x = read.quat_order == QuatOrder::xyzw ? quat_from_wxyz(c[3], c[0], c[1], c[2])
                                                       : quat_from_wxyz(c[0], c[1], c[2], c[3]);
    if (!x.coeffs().allFinite()) {
      x = missing_quat();
    } else if (std::abs(x.norm() - 1.0) > 1e-12 && std::abs(x.norm() - 1.0) <= read.max_quat_norm_error) {
      x.normalize();
    }
    if (read.invert_quaternions && !is_missing(x)) x = x.conjugate();
    o.q_world_marker[i] = x;
  }
  return o;
}

Result calibrate_py(const py::object& t_imu, const py::object& gyr, const py::object& t_optical,
                    const py::object& q_world_marker, const py::object& markers, const py::object& marker_labels,
                    const py::object& acc, const py::object& mag, const py::object& origin_world_m, const py::kwargs& kwargs) {
  ReadOptions read;
  CalibrationOptions options;
  apply(kwargs, &read, &options);
  if (!read.format.empty() || !read.rigid_body.empty() || !read.imu_sensor.empty() || !read.marker_labels.empty()) {
    throw OptionsError("format, rigid_body, imu_sensor and markers are file options: give them to load()");
  }
  ImuSeries imu = imu_from(t_imu, gyr, acc, mag);
  if (read.gyro_unit == GyroUnit::deg_s) {
    for (Vector3d& g : imu.gyro_imu_rad_s) g *= M_PI / 180.0;
  }
  if (!markers.is_none() && !origin_world_m.is_none()) {
    throw py::value_error("origin_world_m goes with q_world_marker (a rigid body's origin); markers give their own");
  }
  if (q_world_marker.is_none() == markers.is_none()) {
    throw py::value_error("give either q_world_marker (M, 4) [w, x, y, z] or markers (M, K, 3), not both or neither");
  }
  if (!q_world_marker.is_none()) {
    OrientationSeries o = orientation_from(t_optical, q_world_marker, "t_optical", "q_world_marker", read);
    if (!origin_world_m.is_none()) o.origin_world_m = rows_3(origin_world_m, "origin_world_m", o.size());
    check_series(imu, "t_imu/gyr");
    check_series(o, "t_optical/q_world_marker");
    return released([&] { return make_result(calibrate(imu, o, options)); });
  }
  const std::vector<double> t_opt = vector_1d(t_optical, "t_optical");
  const Array a = as_array(markers, "markers");
  if (a.ndim() != 3 || a.shape(2) != 3 || static_cast<std::size_t>(a.shape(0)) != t_opt.size() || a.shape(1) < 3) {
    throw py::value_error("markers: expected shape (" + std::to_string(t_opt.size()) + ", K, 3) with K >= 3 (metres), got " +
                          shape_of(a));
  }
  MarkerSeries m;
  m.time_s = t_opt;
  const auto k = static_cast<std::size_t>(a.shape(1));
  if (marker_labels.is_none()) {
    for (std::size_t j = 0; j < k; ++j) m.labels.push_back("M" + std::to_string(j + 1));
  } else {
    try {
      m.labels = py::cast<std::vector<std::string>>(marker_labels);
    } catch (const py::cast_error&) {
      throw py::type_error("marker_labels: expected a list of strings, one per marker");
    }
    if (m.labels.size() != k) throw py::value_error("marker_labels: expected " + std::to_string(k) + " labels");
  }
  const double scale = read.marker_unit == LengthUnit::mm ? 1e-3 : 1.0;
  m.positions_world_m.resize(t_opt.size() * k);
  const double* p = a.data();
  for (std::size_t i = 0; i < m.positions_world_m.size(); ++i) {
    m.positions_world_m[i] = scale * Vector3d(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
  }
  check_series(imu, "t_imu/gyr");
  check_series(m, "t_optical/markers");
  return released([&] { return make_result(calibrate_markers(imu, std::move(m), options)); });
}

struct Evaluation {
  EvaluationResult e;
  std::string json_text;
};

py::array_t<double> doubles(const std::vector<double>& v) {
  return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
}

Evaluation evaluate_py(const py::object& t_estimate, const py::object& q_earth_imu, const py::object& t_optical,
                       const py::object& q_world_marker, const py::object& calibration, const py::object& movement,
                       bool remove_heading_offset, const py::object& q_earth_world) {
  const OrientationSeries estimate = orientation_from(t_estimate, q_earth_imu, "t_estimate", "q_earth_imu");
  const OrientationSeries optical = orientation_from(t_optical, q_world_marker, "t_optical", "q_world_marker");
  check_series(estimate, "t_estimate/q_earth_imu");
  check_series(optical, "t_optical/q_world_marker");
  EvaluationContext context;
  CalibrationFile& cal = context.calibration_file;
  if (calibration.is_none()) {
    cal = identity_calibration();
    context.calibration = "identity";
    context.q_earth_world_source = "identity";
  } else {
    if (!py::isinstance<Result>(calibration)) {
      throw py::type_error("calibration: expected a Result of imualign.calibrate(), or None for the identity alignment");
    }
    const Result& r = py::cast<const Result&>(calibration);
    if (!r.r.usable) {
      throw OptionsError(std::string("the calibration is not usable (") + status_name(r.r.status) +
                         (r.r.message.empty() ? "" : ": " + r.r.message) + "): it cannot serve as a reference");
    }
    cal.alignment = reference_alignment(r.r);
    cal.usable = true;
    cal.status = status_name(r.r.status);
    cal.method = method_name(r.r.method);
    cal.covariance_full = true;
    cal.has_q_earth_world = r.r.world.status == "estimated";
    cal.heading_source = cal.has_q_earth_world ? r.r.world.heading_source : "";
    cal.earth_frame = r.r.world.earth_frame == EarthFrame::nwu ? "nwu" : "enu";
    context.calibration = "calibrate()";
    context.q_earth_world_source = "calibration";
  }
  if (!q_earth_world.is_none()) {
    const Array a = as_array(q_earth_world, "q_earth_world");
    if (a.ndim() != 1 || a.shape(0) != 4) throw py::value_error("q_earth_world: expected shape (4,) [w, x, y, z]");
    const Quaterniond q = quat_from_wxyz(a.data()[0], a.data()[1], a.data()[2], a.data()[3]);
    if (!q.coeffs().allFinite() || std::abs(q.norm() - 1.0) > 0.01) {
      throw py::value_error("q_earth_world: expected a unit quaternion [w, x, y, z]");
    }
    cal.alignment.q_earth_world = q.normalized();
    cal.alignment.covariance.bottomRows<3>().setZero();  // given: taken as exact
    cal.alignment.covariance.rightCols<3>().setZero();
    cal.alignment.heading_free = false;
    context.q_earth_world_source = "option";
  } else if (!calibration.is_none() && !cal.has_q_earth_world) {
    throw OptionsError("the calibration holds no q_earth_world (the IMU file had no accelerometer): give q_earth_world "
                       "[w, x, y, z] ([1, 0, 0, 0] when the optical frame is the fusion's earth frame)");
  } else if (cal.heading_source == "free" && !remove_heading_offset) {
    throw OptionsError("the calibration determines q_earth_world's inclination only (heading_source free): give "
                       "remove_heading_offset=True (6D fusion) or q_earth_world");
  }
  std::vector<std::uint8_t> flags;
  if (!movement.is_none()) {
    const py::array_t<bool, py::array::c_style | py::array::forcecast> m = py::cast<py::array>(movement);
    if (m.ndim() != 1 || static_cast<std::size_t>(m.shape(0)) != optical.size()) {
      throw py::value_error("movement: expected shape (" + std::to_string(optical.size()) + ",), one flag per optical frame");
    }
    for (py::ssize_t i = 0; i < m.shape(0); ++i) flags.push_back(m.data()[i] ? 1 : 0);
  }
  context.options.remove_heading_offset = remove_heading_offset;
  Evaluation out;
  out.e = released([&] { return evaluate_orientation(estimate, optical, cal.alignment, flags, {}, context.options); });
  out.json_text = evaluation_json(out.e, context);
  return out;
}

py::dict load_py(const py::object& path_like, const std::string& stream, const py::kwargs& kwargs) {
  const std::string path = py::cast<std::string>(py::module_::import("os").attr("fsdecode")(path_like));
  ReadOptions read;
  CalibrationOptions unused;
  apply(kwargs, &read, &unused);
  py::dict out;
  if (stream == "imu") {
    const LoadedImu f = released([&] { return load_imu(path, read); });
    const auto n = static_cast<py::ssize_t>(f.imu.size());
    out["t_imu"] = py::array_t<double>(n, f.imu.time_s.data());
    out["gyr"] = py::array_t<double>({n, py::ssize_t{3}}, f.imu.gyro_imu_rad_s.data()->data());
    out["acc"] = f.imu.acc_imu_m_s2.empty() ? py::object(py::none())
                                            : py::array_t<double>({n, py::ssize_t{3}}, f.imu.acc_imu_m_s2.data()->data());
    out["mag"] = f.imu.mag_imu.empty() ? py::object(py::none())
                                       : py::array_t<double>({n, py::ssize_t{3}}, f.imu.mag_imu.data()->data());
    out["description"] = text(f.description);
    out["warnings"] = texts(f.warnings);
    out["format"] = format_info(f.format).name;
    return out;
  }
  if (stream != "optical") throw py::value_error("stream: expected 'imu' or 'optical', got '" + stream + "'");
  read.optical_positions = true;
  const LoadedOptical f = released([&] { return load_optical(path, read); });
  const OpticalRecording& o = f.optical;
  if (o.kind == OpticalRecording::Kind::orientation) {
    const auto n = static_cast<py::ssize_t>(o.orientation.size());
    out["t_optical"] = py::array_t<double>(n, o.orientation.time_s.data());
    py::array_t<double> q({n, py::ssize_t{4}});
    auto m = q.mutable_unchecked<2>();
    for (py::ssize_t i = 0; i < n; ++i) {
      const Quaterniond& x = o.orientation.q_world_marker[static_cast<std::size_t>(i)];
      m(i, 0) = x.w();
      m(i, 1) = x.x();
      m(i, 2) = x.y();
      m(i, 3) = x.z();
    }
    out["q_world_marker"] = q;
    out["origin_world_m"] = o.orientation.origin_world_m.empty()
                                ? py::object(py::none())
                                : py::array_t<double>({n, py::ssize_t{3}}, o.orientation.origin_world_m.data()->data());
  } else {
    const auto n = static_cast<py::ssize_t>(o.markers.frames());
    const auto k = static_cast<py::ssize_t>(o.markers.markers());
    out["t_optical"] = py::array_t<double>(n, o.markers.time_s.data());
    out["markers"] = py::array_t<double>({n, k, py::ssize_t{3}}, o.markers.positions_world_m.data()->data());
    out["marker_labels"] = texts(o.markers.labels);
  }
  if (!o.movement.empty()) {
    py::array_t<bool> mv(static_cast<py::ssize_t>(o.movement.size()));
    auto m = mv.mutable_unchecked<1>();
    for (std::size_t i = 0; i < o.movement.size(); ++i) m(static_cast<py::ssize_t>(i)) = o.movement[i] != 0;
    out["movement"] = mv;
  }
  out["description"] = text(f.description);
  out["warnings"] = texts(f.warnings);
  out["format"] = format_info(f.format).name;
  return out;
}

}  // namespace
}  // namespace imualign

PYBIND11_MODULE(imualign, m) {
  using namespace imualign;
  m.doc() =
      "imualign: the rotation between an optical marker cluster and an IMU, the gyro bias and the clock offset.\n\n"
      "Quaternions are Hamilton, scalar first [w, x, y, z]; q_a_b maps frame b into frame a.\n"
      "Gyro model: omega_imu = R(q_marker_imu)^T omega_marker + gyro_bias; t_optical = t_imu + time_offset_s.";
  m.attr("__version__") = version();

  input_error_type = py::exception<InputError>(m, "InputError", PyExc_ValueError).release();
  input_error_type.attr("__doc__") =
      "Bad input data. Attributes: file (the file or the arrays' names), row and column (1-based; 0 = not applicable), "
      "expected (what was expected).";
  convention_error_type = py::exception<ConventionError>(m, "ConventionError", PyExc_ValueError).release();
  convention_error_type.attr("__doc__") =
      "The data look read with the wrong convention (units, quaternion order or direction); the message names the fix.";
  options_error_type = py::exception<OptionsError>(m, "OptionsError", PyExc_ValueError).release();
  options_error_type.attr("__doc__") = "An invalid option or keyword argument.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      raise_input(e);
    } catch (const ConventionError& e) {
      PyErr_SetObject(convention_error_type.ptr(), text(e.what()).ptr());
    } catch (const OptionsError& e) {
      PyErr_SetObject(options_error_type.ptr(), text(e.what()).ptr());
    }
  });

  py::class_<Result>(m, "Result",
                     "A calibration's result. Attributes as the JSON's keys; to_dict() is exactly the command line's "
                     "JSON (without the files' provenance).")
      .def_property_readonly("q_marker_imu", [](const Result& r) { return quat_array(r.r.q_marker_imu); },
                             "q_marker_imu [w, x, y, z]: v_marker = q v_imu q*")
      .def_property_readonly("q_imu_marker", [](const Result& r) { return quat_array(r.r.q_marker_imu.conjugate()); },
                             "q_imu_marker [w, x, y, z] (the paper's q_MI)")
      .def_property_readonly("gyro_bias_rad_s", [](const Result& r) { return vec_array(r.r.gyro_bias_rad_s); },
                             "gyro bias (rad/s, IMU frame)")
      .def_property_readonly("time_offset_s", [](const Result& r) { return r.r.time_offset_s; },
                             "t_optical = t_imu + time_offset_s, at clock_reference_time_s")
      .def_property_readonly("rotation_std_deg", [](const Result& r) { return vec_array(r.r.rotation_std_deg); },
                             "1-sigma about the marker axes (deg)")
      .def_property_readonly("gyro_bias_std_rad_s", [](const Result& r) { return vec_array(r.r.gyro_bias_std_rad_s); },
                             "1-sigma of the bias (rad/s)")
      .def_property_readonly("time_offset_std_s", [](const Result& r) { return r.r.time_offset_std_s; }, "1-sigma (s)")
      .def_property_readonly("clock_drift_ppm", [](const Result& r) { return r.r.clock_drift_ppm; },
                             "the IMU clock's loss on the optical clock (ppm)")
      .def_property_readonly("clock_drift_std_ppm", [](const Result& r) { return r.r.clock_drift_std_ppm; }, "1-sigma (ppm)")
      .def_property_readonly("clock_reference_time_s", [](const Result& r) { return r.r.clock_reference_time_s; },
                             "optical time at which time_offset_s holds")
      .def_property_readonly("covariance", [](const Result& r) { return mat_array(r.r.covariance); },
                             "8 x 8: [rotation (rad, left increments about the marker axes), bias, offset (s), drift]")
      .def_property_readonly("usable", [](const Result& r) { return r.r.usable; },
                             "True only when the truth lies within the reported sigma as far as the data can tell")
      .def_property_readonly("status", [](const Result& r) { return std::string(status_name(r.r.status)); },
                             "converged, degenerate_motion, poorly_determined, ...")
      .def_property_readonly("message", [](const Result& r) { return text(r.r.message); }, "why a result is not usable")
      .def_property_readonly("warnings", [](const Result& r) { return texts(r.r.warnings); }, "warnings, for people")
      .def("summary", [](const Result& r) { return text(r.r.brief_report()); }, "the command line's summary lines")
      .def("to_json", [](const Result& r) { return r.json_text; }, "the JSON text, as `imualign calibrate --out` writes it")
      .def(
          "to_dict", [](const Result& r) { return py::module_::import("json").attr("loads")(r.json_text); },
          "the JSON as a dict: exactly the keys of `imualign calibrate --out`")
      .def("__repr__", [](const Result& r) {
        const Quaterniond q = canonical(r.r.q_marker_imu);
        char buf[200];
        std::snprintf(buf, sizeof buf, "<imualign.Result %s, q_marker_imu [%.6f, %.6f, %.6f, %.6f]>",
                      status_name(r.r.status), q.w(), q.x(), q.y(), q.z());
        return std::string(buf);
      });

  py::class_<Evaluation>(m, "Evaluation",
                         "An orientation estimate judged against the optical reference (BROAD's metrics). Arrays per "
                         "estimate sample; to_dict() is exactly `imualign evaluate --summary`'s JSON.")
      .def_property_readonly("ok", [](const Evaluation& e) { return e.e.ok; }, "some estimate sample had a reference")
      .def_property_readonly("message", [](const Evaluation& e) { return e.e.message; }, "why not, when not ok")
      .def_property_readonly("time_s", [](const Evaluation& e) { return doubles(e.e.time_s); }, "IMU clock (s)")
      .def_property_readonly("total_deg", [](const Evaluation& e) { return doubles(e.e.total_deg); },
                             "total error (deg), NaN where there is no reference")
      .def_property_readonly("heading_deg", [](const Evaluation& e) { return doubles(e.e.heading_deg); },
                             "heading error (deg)")
      .def_property_readonly("inclination_deg", [](const Evaluation& e) { return doubles(e.e.inclination_deg); },
                             "inclination error (deg)")
      .def("to_json", [](const Evaluation& e) { return e.json_text; }, "the summary JSON text")
      .def(
          "to_dict", [](const Evaluation& e) { return py::module_::import("json").attr("loads")(e.json_text); },
          "the summary as a dict: the keys of `imualign evaluate --summary`");

  m.def("evaluate", &evaluate_py, py::arg("t_estimate"), py::arg("q_earth_imu"), py::arg("t_optical"),
        py::arg("q_world_marker"), py::arg("calibration") = py::none(), py::kw_only(), py::arg("movement") = py::none(),
        py::arg("remove_heading_offset") = false, py::arg("q_earth_world") = py::none(),
        "evaluate(t_estimate, q_earth_imu, t_optical, q_world_marker, calibration=None, *, movement=None,\n"
        "         remove_heading_offset=False, q_earth_world=None) -> Evaluation\n\n"
        "Judges a fusion's q_earth_imu (N, 4) [w, x, y, z] on the IMU clock against the optical q_world_marker\n"
        "(M, 4) [w, x, y, z] through a calibrate() Result (None: the identity alignment, BROAD's own), with\n"
        "BROAD's total, heading and inclination errors and their RMSE over the movement phase (movement: one\n"
        "flag per optical frame). The calibration's 1-sigma is propagated into each RMSE.");

  py::class_<StreamingCalibrator>(m, "StreamingCalibrator",
                                  "A live estimate while recording, with the clock offset known: add samples as they "
                                  "arrive (either stream may run ahead), ask estimate() at any moment (microseconds).")
      .def(py::init([](double time_offset_s, double window_s, double max_gap_s, double max_latency_s, std::size_t min_windows) {
             StreamingOptions o;
             o.time_offset_s = time_offset_s;
             o.window_s = window_s;
             o.max_gap_s = max_gap_s;
             o.max_latency_s = max_latency_s;
             o.min_windows = min_windows;
             o.validate();
             return StreamingCalibrator(o);
           }),
           py::kw_only(), py::arg("time_offset_s") = 0.0, py::arg("window_s") = 0.1, py::arg("max_gap_s") = 0.05,
           py::arg("max_latency_s") = 10.0, py::arg("min_windows") = 20,
           "StreamingCalibrator(*, time_offset_s=0.0, window_s=0.1, max_gap_s=0.05, max_latency_s=10.0, min_windows=20)")
      .def(
          "add_gyro",
          [](StreamingCalibrator& s, const py::object& t, const py::object& omega) {
            const std::vector<double> ts = vector_1d(reshaped(t, "t_imu", {-1}), "t_imu");
            const std::vector<Vector3d> w = rows_3(reshaped(omega, "omega_imu_rad_s", {-1, 3}),
                                                   "omega_imu_rad_s", ts.size());
            for (std::size_t i = 0; i < ts.size(); ++i) s.add_gyro(ts[i], w[i]);
          },
          py::arg("t_imu"), py::arg("omega_imu_rad_s"),
          "add_gyro(t_imu, omega_imu_rad_s): one sample (a float and 3 rates, rad/s, IMU axes) or many ((N,), (N, 3))")
      .def(
          "add_orientation",
          [](StreamingCalibrator& s, const py::object& t, const py::object& q) {
            const std::vector<double> ts = vector_1d(reshaped(t, "t_optical", {-1}), "t_optical");
            const py::object a = reshaped(q, "q_world_marker", {-1, 4});
            const OrientationSeries o = orientation_from(py::cast<py::object>(py::array_t<double>(ts.size(), ts.data())),
                                                         a, "t_optical", "q_world_marker");
            for (std::size_t i = 0; i < ts.size(); ++i) s.add_orientation(ts[i], o.q_world_marker[i]);
          },
          py::arg("t_optical"), py::arg("q_world_marker"),
          "add_orientation(t_optical, q_world_marker): one frame (a float and [w, x, y, z]) or many ((M,), (M, 4))")
      .def(
          "estimate",
          [](const StreamingCalibrator& s) {
            const StreamingEstimate e = s.estimate();
            py::dict d;
            d["ok"] = e.ok;
            d["message"] = e.message;
            d["q_marker_imu"] = quat_array(canonical(e.q_marker_imu));
            d["gyro_bias_rad_s"] = vec_array(e.gyro_bias_rad_s);
            d["rotation_std_deg"] = vec_array(e.rotation_std_deg);
            d["gyro_bias_std_rad_s"] = vec_array(e.gyro_bias_std_rad_s);
            d["weakest_axis_marker"] = vec_array(e.weakest_axis_marker);
            d["weakest_axis_std_deg"] = e.weakest_axis_std_deg;
            d["residual_rms_rad_s"] = e.residual_rms_rad_s;
            d["windows"] = e.windows;
            d["windows_dropped"] = e.windows_dropped;
            return d;
          },
          "estimate() -> dict: ok, message, q_marker_imu [w, x, y, z], gyro_bias_rad_s, rotation_std_deg, "
          "gyro_bias_std_rad_s, weakest_axis_marker, weakest_axis_std_deg, residual_rms_rad_s, windows, windows_dropped");

  m.def("calibrate", &calibrate_py, py::arg("t_imu"), py::arg("gyr"), py::arg("t_optical"),
        py::arg("q_world_marker") = py::none(), py::kw_only(), py::arg("markers") = py::none(),
        py::arg("marker_labels") = py::none(), py::arg("acc") = py::none(), py::arg("mag") = py::none(),
        py::arg("origin_world_m") = py::none(),
        "calibrate(t_imu, gyr, t_optical, q_world_marker=None, *, markers=None, marker_labels=None, acc=None, mag=None,\n"
        "          origin_world_m=None, **options) -> Result\n\n"
        "t_imu (N,) s on the IMU clock; gyr (N, 3) rad/s in the IMU frame; t_optical (M,) s on the optical clock;\n"
        "q_world_marker (M, 4) scalar first [w, x, y, z] (NaN rows = not tracked), or markers (M, K, 3) metres\n"
        "(NaN = occluded); acc (N, 3) m/s^2 and mag (N, 3) optional; origin_world_m (M, 3): a rigid body's origin,\n"
        "for the accelerometer. Options are calibrate's flags without the dashes, with the same defaults:\n"
        "method, time_offset_s, max_time_offset_s, clock_drift, gyro_scale, world_frame, world_up, earth_frame,\n"
        "accelerometer, acc_bias_prior_mg, gyro_unit, quat_order, invert_quaternions, marker_unit, threads.\n"
        "The GIL is released while it runs. Raises InputError, ConventionError or OptionsError (all ValueError).");
  m.def("load", &load_py, py::arg("path"), py::arg("stream") = "imu",
        "load(path, stream='imu', **file_options) -> dict\n\n"
        "Reads any file the command line reads (generic CSV, BROAD HDF5, C3D, Vicon Nexus, Motive, QTM, Xsens, APDM).\n"
        "stream='imu': t_imu, gyr, acc, mag (None where absent); stream='optical': t_optical and q_world_marker\n"
        "(M, 4) [w, x, y, z] with origin_world_m where the file gives it, or markers (M, K, 3) and marker_labels;\n"
        "movement where the file marks it. Also description, warnings, format. File options: format, rigid_body,\n"
        "markers, imu_sensor, gyro_unit, quat_order, invert_quaternions, marker_unit, threads.");
}
