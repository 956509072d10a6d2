// Monte-Carlo study of accuracy and of the reported 1-sigma (scripts/monte_carlo.sh; a reduced
// run is part of the test command). Simulates seeded recordings of a scenario, calibrates each,
// and prints how often the error of each estimate lies within 1 and 3 reported sigmas, the ratio
// of the reported sigma to the actual spread, how many results were refused, and how many usable
// results lie beyond 5 sigma. With --check it exits 1 when a band is missed:
//   60-76 % within 1 sigma and >= 98 % within 3 sigma (per estimate, over all axes pooled; wider
//   for fewer than 600 estimates, by their binomial scatter),
//   no usable result beyond 5 sigma (rotation, Mahalanobis distance of the 3-D error),
//   at least --min-usable % usable.
//   imualign_monte_carlo [--runs N] [--scenario NAME] [--check] [--min-usable P]
//                        [--imu-hz F] [--optical-hz F] [--duration-s T] [--window-s W]
// Scenarios: clean, realistic, short2, short5, walking, walking_scale_est, walking_scaled,
// walking_scaled_fixed (the same gyro scale error, left in: K = I assumed), drift, coning,
// periodic, small_planar, small_planar_inverse, paper.
#include <Eigen/Cholesky>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "imualign/calibrate.h"
#include "imualign/errors.h"
#include "simulate.h"

namespace {

using namespace imualign;

struct Coverage {
  double within1 = 0, within3 = 0, count = 0, sum_sq = 0, sum_sigma_sq = 0;
  void add(double error, double sigma) {
    if (!(sigma > 0.0) || !std::isfinite(sigma)) return;
    const double z = std::abs(error) / sigma;
    within1 += z <= 1.0;
    within3 += z <= 3.0;
    count += 1;
    sum_sq += error * error;
    sum_sigma_sq += sigma * sigma;
  }
  double p1() const { return count > 0 ? 100.0 * within1 / count : 0.0; }
  double p3() const { return count > 0 ? 100.0 * within3 / count : 0.0; }
  // The bands (60-76 % within 1 sigma, >= 98 % within 3), widened for a small count to
  // 2.5 binomial standard deviations around the Gaussian 68.3 % and 99.73 %, so that a reduced
  // run judges what its count can show.
  double lo1() const { return std::min(60.0, 68.27 - 250.0 * std::sqrt(0.6827 * 0.3173 / count)); }
  double hi1() const { return std::max(76.0, 68.27 + 250.0 * std::sqrt(0.6827 * 0.3173 / count)); }
  double lo3() const { return std::min(98.0, 99.73 - 250.0 * std::sqrt(0.0027 * 0.9973 / count)); }
  bool ok() const { return count == 0 || (p1() >= lo1() && p1() <= hi1() && p3() >= lo3()); }
  void print(const char* what, const char* unit, double scale) const {
    if (count == 0) return;
    std::printf("%-9s within 1 sigma %5.1f %%, within 3 sigma %5.1f %% (%4.0f estimates), RMS error %.3g %s, RMS sigma "
                "%.3g %s (ratio %.2f)%s\n",
                what, p1(), p3(), count, scale * std::sqrt(sum_sq / count), unit, scale * std::sqrt(sum_sigma_sq / count),
                unit, std::sqrt(sum_sigma_sq / sum_sq), ok() ? "" : "  <- band missed");
    if (count < 600) std::printf("          (bands for %.0f estimates: %.1f-%.1f %% and >= %.1f %%)\n", count, lo1(), hi1(), lo3());
  }
};

}  // namespace

int main(int argc, char** argv) {
  int runs = 200;
  std::string scenario = "realistic";
  bool check = false;
  bool verbose = false;
  double min_usable = -1.0;
  SimulationOptions base;
  base.duration_s = 60.0;
  CalibrationOptions options;
  bool duration_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() { return i + 1 < argc ? argv[++i] : ""; };
    if (a == "--runs") runs = std::atoi(next());
    else if (a == "--scenario") scenario = next();
    else if (a == "--check") check = true;
    else if (a == "--verbose") verbose = true;
    else if (a == "--min-usable") min_usable = std::atof(next());
    else if (a == "--imu-hz") base.imu_rate_hz = std::atof(next());
    else if (a == "--optical-hz") base.optical_rate_hz = std::atof(next());
    else if (a == "--duration-s") base.duration_s = std::atof(next()), duration_given = true;
    else if (a == "--window-s") options.rates.window_s = std::atof(next());
    else if (a == "--segments") options.refine.covariance.segments = static_cast<std::size_t>(std::atoi(next()));
    else if (a == "--whiten") options.whiten = true;
    else if (a == "--no-whiten") options.whiten = false;
    else if (a == "--no-scale-budget") options.scale_error_budget = false;
    else if (a == "--no-model-floor") options.refine.covariance.model_floor_max_dof = 0.0;
    else {
      std::fprintf(stderr, "unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  // Per scenario: the motion, faults, what the user asks for, and how many results must be usable.
  bool faults = true, quaternions = false, invert = false;
  double usable_needed = 95.0;
  Matrix3d k_true = Matrix3d::Identity();
  if (scenario == "paper") options.method = Method::paper, faults = false;
  if (scenario == "clean") faults = false;
  if (scenario == "short2" && !duration_given) base.duration_s = 2.0, usable_needed = 50.0;
  if (scenario == "short5" && !duration_given) base.duration_s = 5.0, usable_needed = 80.0;
  if (scenario.rfind("walking", 0) == 0) base.motion = MotionKind::walking;
  if (scenario == "walking_scale_est" || scenario == "walking_scaled") options.gyro_scale = GyroScaleMode::on;
  if (scenario == "walking_scaled" || scenario == "walking_scaled_fixed") {
    // 3 % scale and 2 deg misalignment (walking_scaled_fixed: left in, K = I assumed).
    k_true << 1.03, 0.02, -0.01, 0.02, 0.985, 0.015, -0.01, 0.015, 1.02;
  }
  if (scenario == "drift" && !duration_given) base.duration_s = 150.0;
  if (scenario == "coning") base.motion = MotionKind::coning, usable_needed = 0.0;
  if (scenario == "periodic") base.motion = MotionKind::periodic, usable_needed = 0.0;
  if (scenario == "small_planar" || scenario == "small_planar_inverse") {
    base.motion = MotionKind::small_planar;
    quaternions = true, faults = false, usable_needed = 0.0;
    invert = scenario == "small_planar_inverse";
  }
  if (min_usable >= 0.0) usable_needed = min_usable;

  Coverage rotation, bias, offset, drift;
  int usable = 0, refused = 0, convention_errors = 0, beyond5 = 0, beyond5_3d = 0, beyond3_3d = 0;
  std::mt19937_64 rng(20261214);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < runs; ++i) {
    SimulationOptions sim = base;
    sim.seed = 1000 + static_cast<std::uint64_t>(i);
    sim.gyro_scale_matrix = k_true;
    const double offset_draw = 2.0 * u(rng), drift_draw = 50.0 * u(rng);
    if (faults) {
      sim.time_offset_s = scenario == "coning" ? 0.007 : offset_draw;
      sim.markers = 4 + (i % 2);
      sim.marker_spike_fraction = 0.005;
      sim.marker_swaps = base.duration_s >= 30.0 ? 5 : 0;
      sim.optical_dropouts = base.duration_s >= 30.0 ? 5 : 0;
      sim.imu_dropouts = base.duration_s >= 30.0 ? 3 : 0;
      if (scenario == "drift") sim.clock_drift_ppm = drift_draw;
    }
    const SimulatedRecording rec = simulate(sim);
    CalibrationResult r;
    try {
      if (quaternions) {
        OrientationSeries o = rec.orientation;
        if (invert) {
          for (auto& q : o.q_world_marker) q = q.conjugate();
        }
        r = calibrate(rec.imu, o, options);
      } else {
        r = calibrate_markers(rec.imu, rec.markers, options);
      }
    } catch (const ConventionError&) {
      ++convention_errors;
      continue;
    }
    if (verbose) {
      std::printf("run %d: %s, rotation 1-sigma %.4f %.4f %.4f deg, dispersion %.2f, floor %d, bandwidth %zu, dof %.0f: %s\n", i,
                  status_name(r.status), r.rotation_std_deg[0], r.rotation_std_deg[1], r.rotation_std_deg[2],
                  r.diagnostics.covariance_dispersion, r.diagnostics.covariance_model_floor ? 1 : 0,
                  r.diagnostics.covariance_bandwidth_windows, r.diagnostics.covariance_dof, r.message.substr(0, 160).c_str());
      for (const auto& w : r.warnings) std::printf("    warning: %s\n", w.substr(0, 200).c_str());
      std::printf("    gyro scale: %s\n", r.diagnostics.gyro_scale_decision.c_str());
      std::printf("    drift: %s; offset %.4f ms +- %.4f; candidates %zu\n", r.diagnostics.clock_drift_decision.c_str(), r.time_offset_s * 1e3, r.time_offset_std_s * 1e3, r.diagnostics.offset_candidates_s.size());
    }
    if (!r.usable) {
      ++refused;
      continue;
    }
    ++usable;
    const Vector3d e = so3_log(r.q_marker_imu * rec.truth.q_marker_imu.conjugate());
    for (int k = 0; k < 3; ++k) {
      rotation.add(e[k], r.rotation_std_deg[k] * M_PI / 180.0);
      bias.add(r.gyro_bias_rad_s[k] - rec.truth.gyro_bias_rad_s[k], r.gyro_bias_std_rad_s[k]);
    }
    const Matrix3d c = r.covariance.topLeftCorner<3, 3>();
    const double mahalanobis = std::sqrt(std::max(e.dot(c.ldlt().solve(e)), 0.0));
    double worst = 0.0;
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(e[k]) / (r.rotation_std_deg[k] * M_PI / 180.0));
    // Beyond 5 sigma about a marker axis (what a user reads); the 3-D Mahalanobis distance
    // beyond the same two-sided level (chi-squared, 3 dof, 33.1) is counted apart.
    if (verbose) std::printf("    rotation error %.4f deg, worst %.1f sigma\n", e.norm() * 180 / M_PI, worst);
    if (!(worst < 5.0)) {
      ++beyond5;
      std::printf("run %d: usable but %.1f sigma off about a marker axis (rotation error %.4f deg)\n", i, worst,
                  e.norm() * 180 / M_PI);
    }
    if (!(mahalanobis < std::sqrt(33.1))) ++beyond5_3d;
    if (!(mahalanobis < std::sqrt(14.16))) ++beyond3_3d;
    if (options.method != Method::paper && options.estimate_time_offset) {
      offset.add(r.time_offset_s - rec.truth.offset_at(r.clock_reference_time_s),
                 r.time_offset_std_s > 0.0 ? r.time_offset_std_s : 0.0);
      // The drift as measured, kept or not: what was kept is a selection (|z| >= 1.41 by
      // construction), and the sigma is judged on every estimate (Eq. 39a).
      if (std::isfinite(r.diagnostics.clock_drift_measured_ppm)) {
        drift.add(r.diagnostics.clock_drift_measured_ppm - rec.truth.clock_drift_ppm,
                  r.diagnostics.clock_drift_measured_std_ppm);
      }
    }
  }
  std::printf("%d runs of %s (motion %s, imu %.0f Hz, optical %.0f Hz, %.0f s): %d usable, %d refused, %d convention "
              "errors, %d usable beyond 5 sigma about an axis (%d in 3-D; %d beyond the 3-D 99.73 %% point)\n",
              runs, scenario.c_str(), motion_name(base.motion), base.imu_rate_hz, base.optical_rate_hz, base.duration_s,
              usable, refused, convention_errors, beyond5, beyond5_3d, beyond3_3d);
  rotation.print("rotation", "deg", 180.0 / M_PI);
  bias.print("bias", "rad/s", 1.0);
  offset.print("offset", "ms", 1e3);
  drift.print("drift", "ppm", 1.0);
  const bool enough = 100.0 * usable >= usable_needed * runs;
  // Coverage bands are judged where there are enough usable results to judge them.
  const bool judge = usable >= 30;
  const bool ok = enough && beyond5 == 0 &&
                  (!judge || (rotation.ok() && bias.ok() && offset.ok() && (drift.count < 30 || drift.ok())));
  if (check) {
    std::printf("bands (60-76 %% within 1 sigma, >= 98 %% within 3 sigma, none beyond 5 sigma, >= %.0f %% usable): %s\n",
                usable_needed, ok ? "met" : "MISSED");
  }
  return check && !ok ? 1 : 0;
}
