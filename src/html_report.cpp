// The HTML report: the paper's Figs. 2-3 (gyro against optical rates, before and after the
// alignment), residuals, the clock's correlation curve, excitation, the half-split consistency,
// warnings and a methods paragraph.
#include "html_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "angular_velocity.h"
#include "gyro_integration.h"
#include "refine.h"
#include "svg_plot.h"

namespace imualign {

namespace {

constexpr double kDeg = 180.0 / M_PI;
const char* const kAxisColor[3] = {"#d62728", "#2ca02c", "#1f77b4"};
const char* const kAxis = "xyz";

std::string fmt(const char* f, double v) {
  if (!std::isfinite(v)) return std::isnan(v) ? "n/a" : "unbounded";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}
std::string fmt3(const char* f, const Vector3d& v, const char* sep = ", ") {
  return fmt(f, v[0]) + sep + fmt(f, v[1]) + sep + fmt(f, v[2]);
}

ClockModel clock_of(const CalibrationResult& r) {
  ClockModel c;
  c.offset_s = r.time_offset_s;
  c.drift = r.clock_drift_ppm * 1e-6;
  c.reference_time_s = r.clock_reference_time_s;
  return c;
}

// The rates the figures show: per optical window, omega_marker, the gyro at the same instant (IMU
// clock, interpolated), and the gyro turned into the marker frame.
struct Rates {
  std::vector<double> t;
  std::vector<Vector3d> optical, gyro, aligned, residual;
};

Rates rates_of(const ReportInputs& in) {
  Rates r;
  const OrientationSeries& o = *in.orientation;
  const RateSeries rs = angular_velocity(make_sign_continuous(o), in.options->rates);
  const ClockModel clock = clock_of(*in.result);
  // The gyro's mean rate over each window, as the fit sees it: its rotation between the window's
  // ends mapped to the IMU clock, bias removed (Eq. 11 with the clock of Eq. 34).
  std::vector<double> breakpoints(o.size());
  for (std::size_t k = 0; k < o.size(); ++k) breakpoints[k] = clock.imu_time(o.time_s[k]);
  const GyroPrefix prefix = integrate_gyro(*in.imu, breakpoints, in.result->gyro_bias_rad_s, in.options->gyro, false);
  const Matrix3d rot = in.result->q_marker_imu.toRotationMatrix();
  const Matrix3d k_inv = in.result->gyro_scale_matrix.inverse();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.t = rs.time_s;
  r.optical = rs.omega_marker_rad_s;
  r.gyro.assign(rs.size(), Vector3d::Constant(nan));
  r.aligned.assign(rs.size(), Vector3d::Constant(nan));
  r.residual.assign(rs.size(), Vector3d::Constant(nan));
  for (std::size_t k = 0; k < rs.size(); ++k) {
    Quaterniond dq;
    Matrix3d unused;
    const double span = rs.t_end_s[k] - rs.t_start_s[k];
    if (!(span > 0.0) || !gyro_increment(prefix, rs.index_start[k], rs.index_end[k], &dq, &unused)) continue;
    const Vector3d mean = so3_log(dq) / span;  // IMU axes, bias removed
    r.gyro[k] = mean + in.result->gyro_bias_rad_s;
    r.aligned[k] = rot * (k_inv * mean);
    r.residual[k] = r.optical[k] - r.aligned[k];
  }
  return r;
}

// Spans (optical clock) where either stream is missing: optical frames not tracked, IMU gaps.
std::vector<std::pair<double, double>> missing_spans(const ReportInputs& in) {
  std::vector<std::pair<double, double>> spans;
  const OrientationSeries& o = *in.orientation;
  for (std::size_t k = 0; k < o.size();) {
    if (!is_missing(o.q_world_marker[k])) {
      ++k;
      continue;
    }
    const std::size_t a = k;
    while (k < o.size() && is_missing(o.q_world_marker[k])) ++k;
    spans.emplace_back(o.time_s[a > 0 ? a - 1 : a], o.time_s[std::min(k, o.size() - 1)]);
  }
  const std::vector<double>& t = in.imu->time_s;
  const double dt = median_interval_s(t);
  const ClockModel c = clock_of(*in.result);
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (t[i] - t[i - 1] > 3.0 * dt) spans.emplace_back(t[i - 1] + c.offset_s, t[i] + c.offset_s);
  }
  return spans;
}

// Normalised cross-correlation of |omega| (optical) with |gyro| shifted by each lag (the coarse
// search's signal, Eq. 35), on a grid: for the figure.
void correlation_curve(const ReportInputs& in, const Rates& r, std::vector<double>* lags, std::vector<double>* corr) {
  if (r.t.size() < 10) return;
  const double span = r.t.back() - r.t.front();
  const double max_lag = std::min(in.options->time_offset_search.max_offset_s, 0.5 * span);
  const std::size_t stride = std::max<std::size_t>(1, r.t.size() / 6000);
  std::vector<double> t, a;
  for (std::size_t k = 0; k < r.t.size(); k += stride) {
    t.push_back(r.t[k]);
    a.push_back(r.optical[k].norm());
  }
  const std::size_t lag_count = 401;
  for (std::size_t l = 0; l < lag_count; ++l) {
    const double lag = -max_lag + 2.0 * max_lag * static_cast<double>(l) / static_cast<double>(lag_count - 1);
    std::vector<double> t_imu(t.size());
    for (std::size_t k = 0; k < t.size(); ++k) t_imu[k] = t[k] - lag;
    const std::vector<Vector3d> g = interpolate_gyro(*in.imu, t_imu);
    double n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (std::size_t k = 0; k < t.size(); ++k) {
      const double b = g[k].norm();
      if (!std::isfinite(b) || !std::isfinite(a[k])) continue;
      n += 1;
      sa += a[k];
      sb += b;
      saa += a[k] * a[k];
      sbb += b * b;
      sab += a[k] * b;
    }
    double c = std::numeric_limits<double>::quiet_NaN();
    if (n > 0.3 * static_cast<double>(t.size())) {
      const double va = saa - sa * sa / n, vb = sbb - sb * sb / n;
      if (va > 0 && vb > 0) c = (sab - sa * sb / n) / std::sqrt(va * vb);
    }
    lags->push_back(lag);
    corr->push_back(c);
  }
}

// The second with the most rotation (optical clock), for the zoom.
double busiest_second(const Rates& r) {
  double best = r.t.empty() ? 0.0 : r.t.front(), most = -1.0;
  std::size_t b = 0;
  double sum = 0.0;
  for (std::size_t a = 0; a < r.t.size(); ++a) {
    while (b < r.t.size() && r.t[b] < r.t[a] + 1.0) {
      if (std::isfinite(r.optical[b].norm())) sum += r.optical[b].norm();
      ++b;
    }
    if (sum > most) {
      most = sum;
      best = r.t[a];
    }
    if (std::isfinite(r.optical[a].norm())) sum -= r.optical[a].norm();
  }
  return best;
}

PlotSeries component(const std::string& label, const std::string& color, const std::vector<double>& t,
                     const std::vector<Vector3d>& v, int axis, double scale, double width = 1.1) {
  PlotSeries s;
  s.label = label;
  s.color = color;
  s.width = width;
  s.x = t;
  s.y.resize(v.size());
  for (std::size_t k = 0; k < v.size(); ++k) s.y[k] = v[k][axis] * scale;
  return s;
}

std::string nearest_marker_axis(const Vector3d& a) {
  int i = 0;
  a.cwiseAbs().maxCoeff(&i);
  return std::string("marker ") + kAxis[i];
}

const char* const kCss = R"(
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 24px auto; max-width: 1180px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ddd; padding-bottom: 4px; }
table { border-collapse: collapse; font-size: 13px; } td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
th { background: #f4f4f4; } td.l, th.l { text-align: left; }
.grid2 { display: grid; grid-template-columns: 1fr 1fr; gap: 6px 16px; }
svg.plot { background: #fff; } svg .title { font-size: 12px; font-weight: 600; } svg .tick, svg .legend { font-size: 10px; fill: #444; }
svg .label { font-size: 11px; fill: #333; } svg .grid { stroke: #eee; } svg .frame { fill: none; stroke: #999; }
svg .shade { fill: #f7d9a8; opacity: 0.6; } svg .marker { stroke: #000; stroke-dasharray: 4 3; }
.status-ok { color: #137333; font-weight: 600; } .status-bad { color: #b3261e; font-weight: 600; }
.warn li { color: #8a4b00; } .methods { background: #f8f8f8; border: 1px solid #ddd; padding: 10px 14px; font-size: 14px; line-height: 1.5; }
.note { font-size: 12px; color: #555; }
)";

}  // namespace

std::string optical_input_description(const OpticalRecording& optical, Method method) {
  if (optical.kind != OpticalRecording::Kind::markers) return "orientation quaternions q_world_marker";
  std::string labels;
  for (const auto& l : optical.markers.labels) labels += (labels.empty() ? "" : ",") + l;
  return std::to_string(optical.markers.markers()) + " markers (" + labels + "), " +
         (method == Method::paper ? "the paper's triad" : "a least-squares cluster fit");
}

std::string methods_paragraph(const ReportInputs& in) {
  const CalibrationResult& r = *in.result;
  const CalibrationDiagnostics& d = r.diagnostics;
  const Quaterniond q = canonical(r.q_marker_imu);
  std::ostringstream s;
  const bool paper = r.method == Method::paper;
  std::vector<std::string> what = {"the constant rotation between the optical marker cluster and the IMU (q_marker_imu)",
                                   "the gyroscope bias"};
  if (r.time_offset_std_s > 0.0) what.push_back("the clock offset");
  if (r.clock_drift_fitted) what.push_back("the clock drift");
  std::string list;
  for (std::size_t k = 0; k < what.size(); ++k) list += (k == 0 ? "" : k + 1 == what.size() ? " and " : ", ") + what[k];
  list[0] = 'T';
  s << list << " were estimated with imualign " << version() << " (method \"" << method_name(r.method) << "\"), ";
  if (paper) {
    s << "following the method of Podobnik and Munih [1] exactly: the marker triad's orientation, its angular velocity by "
         "numerical differentiation, linear least squares for a general 3 x 3 matrix and the bias, the nearest rotation by "
         "Bar-Itzhack's method, and Gauss-Newton on SO(3) x R^3. ";
  } else {
    const bool markers = in.optical_input.find("markers") != std::string::npos;
    s << "which implements and extends the method of Podobnik and Munih [1]: "
      << (markers ? "the cluster orientation from the markers by least squares, " : "")
      << "the angular velocity over windows of " << fmt("%.3g", d.rate_window_s)
      << " s, a linear least-squares start, the nearest rotation by Bar-Itzhack's method, "
      << "and a robust (Huber) Gauss-Newton refinement on SO(3) x R^3"
      << (r.time_offset_std_s > 0.0 ? " jointly with the clock offset" : "") << (r.clock_drift_fitted ? " and drift" : "")
      << (d.fit_weighting == "whitened" ? ", whitened for the correlated noise of successive optical samples" : "")
      << (r.gyro_scale_estimated ? ", with a symmetric gyroscope scale matrix" : "") << ". ";
  }
  s << "The optical data (" << in.optical_input << "; " << d.optical_samples << " frames, " << d.optical_missing
    << " not tracked) and the gyroscope (" << d.imu_samples << " samples, " << d.imu_samples_missing << " missing, "
    << d.imu_gaps << " gaps, " << d.imu_samples_saturated << " saturated) gave " << r.samples_used << " rate windows, of which "
    << d.residuals_downweighted << " residuals were down-weighted as outliers"
    << (d.optical_frames_rejected > 0 ? ", and " + std::to_string(d.optical_frames_rejected) + " marker frames failed the rigid-geometry check" : "")
    << ". ";
  s << "The estimate is q_marker_imu = [" << fmt("%.6f", q.w()) << ", " << fmt("%.6f", q.x()) << ", " << fmt("%.6f", q.y()) << ", "
    << fmt("%.6f", q.z()) << "] (Hamilton, scalar first; v_marker = q v_imu q*) with a 1-sigma of "
    << fmt3("%.3f", r.rotation_std_deg) << " deg about the marker axes; gyroscope bias [" << fmt3("%.5f", r.gyro_bias_rad_s)
    << "] rad/s (1-sigma " << fmt3("%.5f", r.gyro_bias_std_rad_s) << ")";
  if (r.time_offset_std_s > 0.0) {
    s << "; clock offset t_optical - t_imu = " << fmt("%.3f", r.time_offset_s * 1e3) << " ms (1-sigma "
      << fmt("%.3f", r.time_offset_std_s * 1e3) << " ms)";
  } else {
    s << "; clock offset fixed at " << fmt("%.3f", r.time_offset_s * 1e3) << " ms";
  }
  if (r.clock_drift_fitted) {
    s << ", drift " << fmt("%.2f", r.clock_drift_ppm) << " ppm (1-sigma " << fmt("%.2f", r.clock_drift_std_ppm) << ")";
  }
  if (r.accelerometer.status == "used") {
    s << "; the accelerometer (lever arm and bias estimated, its misalignment against the gyro bounded at "
      << fmt("%.2f", in.options->accelerometer.misalignment_prior_deg) << " deg) added its information on the rotation";
  }
  if (r.world.status == "estimated") {
    const Quaterniond w = canonical(r.world.q_earth_world);
    s << "; the IMU's earth frame against the optical frame, q_earth_world = [" << fmt("%.6f", w.w()) << ", " << fmt("%.6f", w.x())
      << ", " << fmt("%.6f", w.y()) << ", " << fmt("%.6f", w.z()) << "] (1-sigma " << fmt3("%.2f", r.world.std_deg)
      << " deg; heading from " << r.world.heading_source << "), from gravity at rest"
      << (r.world.heading_source == "magnetometer" ? " and the magnetometer" : "");
  }
  s << ". The residual RMS was " << fmt("%.4f", r.residual_rms_rad_s) << " rad/s per axis";
  s << "; the result is " << (r.usable ? "usable" : std::string("not usable (") + status_name(r.status) + ")") << ". ";
  s << "Settings: ";
  std::string cmd;
  for (std::size_t k = 1; k < in.provenance.command_line.size(); ++k) cmd += (k > 1 ? " " : "") + in.provenance.command_line[k];
  s << (cmd.empty() ? "the defaults" : "imualign " + cmd) << " (every other setting at its default";
  s << "; clock drift " << r.diagnostics.clock_drift_decision << "). ";
  s << "[1] J. Podobnik, M. Munih, \"Določanje transformacije med triado optičnih markerjev in inercijsko merilno enoto\". "
       "[2] D. Laidig, M. Caruso, A. Cereatti, T. Seel, \"BROAD - A Benchmark for Robust Inertial Orientation Estimation\", "
       "Data 6(7), 72 (2021), for the orientation error metrics (imualign evaluate).";
  return s.str();
}

std::string html_report(const ReportInputs& in) {
  const CalibrationResult& r = *in.result;
  const Rates rates = rates_of(in);
  const std::vector<std::pair<double, double>> gaps = missing_spans(in);
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>imualign report</title><style>" << kCss
    << "</style></head><body>\n";
  h << "<h1>imualign calibration report</h1>\n";
  h << "<p class=\"note\">imualign " << version() << "; " << html_escape(in.provenance.created_utc.empty() ? utc_now() : in.provenance.created_utc)
    << "; inputs: ";
  for (std::size_t k = 0; k < in.provenance.inputs.size(); ++k) {
    const InputFile& f = in.provenance.inputs[k];
    char crc[16];
    std::snprintf(crc, sizeof crc, "%08x", f.crc32);
    h << (k ? ", " : "") << html_escape(f.role) << " <code>" << html_escape(f.path) << "</code> (" << f.size_bytes << " bytes, CRC-32 "
      << crc << ")";
  }
  h << "</p>\n";

  // The estimate.
  const Quaterniond q = canonical(r.q_marker_imu);
  h << "<h2>Result</h2>\n<p>Status: <span class=\"" << (r.usable ? "status-ok\">usable" : "status-bad\">NOT usable") << "</span> ("
    << status_name(r.status) << ")" << (r.message.empty() ? "" : ": " + html_escape(r.message)) << "</p>\n";
  h << "<table><tr><th class=\"l\">quantity</th><th>estimate</th><th>1-sigma</th></tr>\n";
  h << "<tr><td class=\"l\">q_marker_imu [w, x, y, z]</td><td>" << fmt("%.6f", q.w()) << ", " << fmt("%.6f", q.x()) << ", "
    << fmt("%.6f", q.y()) << ", " << fmt("%.6f", q.z()) << "</td><td>" << fmt3("%.4f", r.rotation_std_deg) << " deg (marker x, y, z)</td></tr>\n";
  h << "<tr><td class=\"l\">gyro bias (deg/s, IMU axes)</td><td>" << fmt3("%.4f", r.gyro_bias_rad_s * kDeg) << "</td><td>"
    << fmt3("%.4f", r.gyro_bias_std_rad_s * kDeg) << "</td></tr>\n";
  h << "<tr><td class=\"l\">time offset (ms), t_optical = t_imu + offset</td><td>" << fmt("%.3f", r.time_offset_s * 1e3) << "</td><td>"
    << (r.time_offset_std_s > 0 ? fmt("%.3f", r.time_offset_std_s * 1e3) : std::string("fixed")) << "</td></tr>\n";
  h << "<tr><td class=\"l\">clock drift (ppm)</td><td>" << fmt("%.2f", r.clock_drift_ppm) << "</td><td>"
    << fmt("%.2f", r.clock_drift_std_ppm) << "</td></tr>\n";
  h << "<tr><td class=\"l\">residual RMS (deg/s per axis)</td><td>" << fmt("%.4f", r.residual_rms_rad_s * kDeg) << "</td><td></td></tr>\n";
  if (r.world.status == "estimated") {
    const Quaterniond w = canonical(r.world.q_earth_world);
    h << "<tr><td class=\"l\">q_earth_world [w, x, y, z]</td><td>" << fmt("%.6f", w.w()) << ", " << fmt("%.6f", w.x()) << ", "
      << fmt("%.6f", w.y()) << ", " << fmt("%.6f", w.z()) << "</td><td>" << fmt3("%.3f", r.world.std_deg) << " deg (heading "
      << html_escape(r.world.heading_source) << ")</td></tr>\n";
  }
  h << "</table>\n";

  // Figs. 2-3 of the paper: before and after the alignment, per axis.
  h << "<h2>Gyro against optical rates (the paper's Figs. 2 and 3)</h2>\n<p class=\"note\">Left: the gyro in its own axes "
       "against the optical rate in the marker axes, before the alignment (they differ by the rotation and the bias). Right: "
       "the gyro turned into the marker frame by q_marker_imu, its bias removed, on the optical clock. Shaded: stretches "
       "where a stream is missing.</p>\n<div class=\"grid2\">\n";
  for (int a = 0; a < 3; ++a) {
    Plot before;
    before.title = std::string("before: axis ") + kAxis[a];
    before.x_label = "optical time (s)";
    before.y_label = "deg/s";
    before.series = {component("optical (marker)", "#555", rates.t, rates.optical, a, kDeg),
                     component("gyro (IMU)", kAxisColor[a], rates.t, rates.gyro, a, kDeg, 0.9)};
    before.shaded_x = gaps;
    Plot after = before;
    after.title = std::string("after: marker axis ") + kAxis[a];
    after.series = {component("optical", "#555", rates.t, rates.optical, a, kDeg),
                    component("gyro aligned", kAxisColor[a], rates.t, rates.aligned, a, kDeg, 0.9)};
    h << svg_plot(before) << svg_plot(after);
  }
  h << "</div>\n";
  const double zoom = std::isfinite(in.zoom_s) ? in.zoom_s : busiest_second(rates);
  h << "<p class=\"note\">Zoom on the second from " << fmt("%.2f", zoom) << " s (optical clock)"
    << (std::isfinite(in.zoom_s) ? "" : ", the one with the most rotation; --report-zoom-s chooses another") << ".</p>\n<div class=\"grid2\">\n";
  for (int a = 0; a < 3; ++a) {
    Plot z;
    z.title = std::string("zoom: marker axis ") + kAxis[a];
    z.x_label = "optical time (s)";
    z.y_label = "deg/s";
    z.x_min = zoom;
    z.x_max = zoom + 1.0;
    z.series = {component("optical", "#555", rates.t, rates.optical, a, kDeg, 1.4),
                component("gyro aligned", kAxisColor[a], rates.t, rates.aligned, a, kDeg, 1.4)};
    h << svg_plot(z);
  }
  h << "</div>\n";

  // Residuals, down-weighted ones marked.
  {
    const double threshold = in.options->refine.huber_threshold * r.diagnostics.robust_sigma_rad_s;
    Plot p;
    p.title = "residual: optical rate minus aligned gyro, per marker axis";
    p.x_label = "optical time (s)";
    p.y_label = "deg/s";
    p.width = 1150;
    p.height = 260;
    for (int a = 0; a < 3; ++a) p.series.push_back(component(std::string("marker ") + kAxis[a], kAxisColor[a], rates.t, rates.residual, a, kDeg, 0.8));
    PlotSeries marked;
    marked.label = "beyond the Huber threshold (down-weighted)";
    marked.color = "#000";
    marked.points = true;
    marked.width = 2.0;
    std::size_t beyond = 0;
    for (std::size_t k = 0; k < rates.t.size(); ++k) {
      // The fit's Huber loss acts on |r| (Eq. 27): a window beyond it is marked on every axis.
      if (!(threshold > 0) || !(rates.residual[k].norm() > threshold)) continue;
      ++beyond;
      for (int a = 0; a < 3; ++a) {
        marked.x.push_back(rates.t[k]);
        marked.y.push_back(rates.residual[k][a] * kDeg);
      }
    }
    p.series.push_back(marked);
    p.shaded_x = gaps;
    h << "<h2>Residuals</h2>\n" << svg_plot(p);
    h << "<p class=\"note\">Huber threshold " << fmt("%.3f", threshold * kDeg) << " deg/s (" << fmt("%.1f", in.options->refine.huber_threshold)
      << " robust sigma, on |r|); " << beyond << " of these windows lie beyond it; the fit down-weighted "
      << r.diagnostics.residuals_downweighted << " of its own (its final windows and weights). Missing optical frames: " << r.diagnostics.optical_missing << "; IMU gaps: "
      << r.diagnostics.imu_gaps << "; saturated gyro samples: " << r.diagnostics.imu_samples_saturated << ".</p>\n";
  }

  // The clock.
  {
    std::vector<double> lags, corr;
    correlation_curve(in, rates, &lags, &corr);
    Plot p;
    p.title = "correlation of |omega| (optical) with |gyro| against the clock offset";
    p.x_label = "offset t_optical - t_imu (s)";
    p.y_label = "correlation";
    p.width = 1150;
    p.series.push_back(PlotSeries{"correlation", "#1f77b4", lags, corr, false, 1.3});
    p.vertical_lines = {r.time_offset_s};
    h << "<h2>Clock offset</h2>\n" << svg_plot(p);
    const TimeOffsetSearch& ts = r.diagnostics.time_offset_search;
    h << "<p class=\"note\">Dashed: the estimated offset " << fmt("%.3f", r.time_offset_s * 1e3) << " ms"
      << (ts.found ? ", coarse peak correlation " + fmt("%.3f", ts.correlation) + ", second peak " + fmt("%.3f", ts.second_peak) +
                         " at " + fmt("%.3f", ts.second_offset_s) + " s"
                   : std::string(" (the coarse search did not run: the offset was given, or the paper's method)"))
      << ". " << html_escape(r.diagnostics.clock_drift_decision) << "</p>\n";
  }

  // Excitation.
  {
    const Excitation& e = r.diagnostics.excitation;
    const Observability& ob = r.diagnostics.observability;
    h << "<h2>Excitation</h2>\n<table><tr><th class=\"l\">principal direction (marker axes)</th><th>RMS rate turning the body "
         "away from it (deg/s)</th><th>share of the best</th></tr>\n";
    const double best = e.rms_rad_s.maxCoeff();
    for (int i = 0; i < 3; ++i) {
      h << "<tr><td class=\"l\">[" << fmt3("%+.3f", e.axes_marker.col(i)) << "] (nearest " << nearest_marker_axis(e.axes_marker.col(i))
        << ")</td><td>" << fmt("%.2f", e.rms_rad_s[i] * kDeg) << "</td><td>" << fmt("%.2f", best > 0 ? e.rms_rad_s[i] / best : 0.0) << "</td></tr>\n";
    }
    h << "</table>\n";
    const Vector3d weak = ob.axes_marker.col(0);
    h << "<p>The rotation is least determined about [" << fmt3("%+.3f", weak) << "] (nearest " << nearest_marker_axis(weak)
      << "): 1-sigma " << fmt("%.4f", ob.std_deg[0]) << " deg"
      << (ob.accelerometer ? " with the accelerometer, " + fmt("%.4f", ob.weakest_std_deg_gyro_only) + " deg from the gyro alone" : "")
      << ". To improve it, turn the body away from that direction, that is, rotate it about the other two axes ("
      << (e.ratio < 0.2 ? "this recording turns little about them" : "this recording turns about them well enough") << ").</p>\n";
  }

  // Half-split consistency.
  {
    h << "<h2>Half-split consistency</h2>\n";
    const OrientationSeries& o = *in.orientation;
    if (o.size() < 40) {
      h << "<p>Too few optical frames to split.</p>\n";
    } else {
      const double mid = 0.5 * (o.time_s.front() + o.time_s.back());
      OrientationSeries half[2];
      for (std::size_t k = 0; k < o.size(); ++k) {
        OrientationSeries& part = half[o.time_s[k] < mid ? 0 : 1];
        part.time_s.push_back(o.time_s[k]);
        part.q_world_marker.push_back(o.q_world_marker[k]);
      }
      CalibrationOptions opt = *in.options;
      opt.accelerometer.mode = AccelerometerMode::off;
      opt.world.mode = WorldFrameMode::off;
      CalibrationResult part[2];
      for (int i = 0; i < 2; ++i) {
        try {
          part[i] = calibrate(*in.imu, half[i], opt);
        } catch (const std::exception& x) {
          part[i].status = Status::not_run;
          part[i].message = x.what();
        }
      }
      h << "<table><tr><th class=\"l\">part</th><th>status</th><th>rotation from the whole (deg, marker x, y, z)</th><th>1-sigma "
           "(deg)</th><th>bias (deg/s)</th></tr>\n";
      for (int i = 0; i < 2; ++i) {
        const Vector3d d = so3_log(canonical(part[i].q_marker_imu * r.q_marker_imu.conjugate())) * kDeg;
        h << "<tr><td class=\"l\">" << (i == 0 ? "first half" : "second half") << "</td><td>" << status_name(part[i].status)
          << "</td><td>" << fmt3("%+.4f", d) << "</td><td>" << fmt3("%.4f", part[i].rotation_std_deg) << "</td><td>"
          << fmt3("%.4f", part[i].gyro_bias_rad_s * kDeg) << "</td></tr>\n";
      }
      h << "</table>\n";
      if (part[0].usable && part[1].usable) {
        const Vector3d diff = so3_log(canonical(part[0].q_marker_imu * part[1].q_marker_imu.conjugate())) * kDeg;
        const Vector3d both = (part[0].rotation_std_deg.cwiseAbs2() + part[1].rotation_std_deg.cwiseAbs2()).cwiseSqrt();
        const Vector3d z = diff.cwiseQuotient(both);
        h << "<p>The halves differ by " << fmt3("%+.4f", diff) << " deg about marker x, y, z: " << fmt3("%+.2f", z)
          << " times their combined 1-sigma. " << (z.cwiseAbs().maxCoeff() < 3.0 ? "Consistent." : "<b>More than 3 sigma apart: the sigma may be too small, or the mounting moved.</b>")
          << "</p>\n";
      } else {
        h << "<p>A half alone is not usable; the split cannot be judged.</p>\n";
      }
    }
  }

  h << "<h2>Warnings</h2>\n";
  if (r.warnings.empty()) {
    h << "<p>None.</p>\n";
  } else {
    h << "<ul class=\"warn\">\n";
    for (const auto& w : r.warnings) h << "<li>" << html_escape(w) << "</li>\n";
    h << "</ul>\n";
  }
  h << "<h2>Methods paragraph</h2>\n<p class=\"note\">To paste into a paper (edit as needed).</p>\n<div class=\"methods\">"
    << html_escape(methods_paragraph(in)) << "</div>\n";
  h << "<h2>Inputs</h2>\n<p class=\"note\">" << html_escape(in.imu_description) << "<br>" << html_escape(in.optical_description)
    << "</p>\n</body></html>\n";
  return h.str();
}

}  // namespace imualign
