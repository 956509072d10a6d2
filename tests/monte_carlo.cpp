// Monte-Carlo study of accuracy and of the reported 1-sigma (not run by CI; see README and
// scripts/monte_carlo.sh). Simulates seeded recordings of a scenario, calibrates each, and
// prints per axis how often the error lies within 1 and 3 reported sigmas, and the ratio of the
// reported sigma to the actual spread. Exits 1 when a band is missed (--check).
//   imualign_monte_carlo [--runs N] [--scenario clean|realistic|walking|drift|paper] [--check]
//                        [--imu-hz F] [--optical-hz F] [--duration-s T] [--window-s W]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "imualign/calibrate.h"
#include "imualign/simulate.h"

int main(int argc, char** argv) {
  using namespace imualign;
  int runs = 200;
  std::string scenario = "realistic";
  bool check = false;
  SimulationOptions base;
  base.duration_s = 60.0;
  CalibrationOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() { return i + 1 < argc ? argv[++i] : ""; };
    if (a == "--runs") runs = std::atoi(next());
    else if (a == "--scenario") scenario = next();
    else if (a == "--check") check = true;
    else if (a == "--imu-hz") base.imu_rate_hz = std::atof(next());
    else if (a == "--optical-hz") base.optical_rate_hz = std::atof(next());
    else if (a == "--duration-s") base.duration_s = std::atof(next());
    else if (a == "--window-s") options.rates.window_s = std::atof(next());
    else {
      std::fprintf(stderr, "unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  if (scenario == "paper") options.method = Method::paper;
  if (scenario == "walking") base.motion = MotionKind::walking;
  if (scenario == "drift") base.duration_s = std::max(base.duration_s, 150.0);
  Vector3d within1 = Vector3d::Zero(), within3 = Vector3d::Zero(), sum_sq = Vector3d::Zero(),
           sum_sigma_sq = Vector3d::Zero();
  double offset_sq = 0.0, offset_sigma_sq = 0.0;
  int usable = 0;
  std::mt19937_64 rng(20261214);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < runs; ++i) {
    SimulationOptions sim = base;
    sim.seed = 1000 + static_cast<std::uint64_t>(i);
    if (scenario != "clean" && scenario != "paper") {
      sim.time_offset_s = 2.0 * u(rng);
      sim.markers = 4 + (i % 2);
      sim.marker_spike_fraction = 0.005;
      sim.marker_swaps = 5;
      sim.optical_dropouts = 5;
      sim.imu_dropouts = 3;
      if (scenario == "drift") sim.clock_drift_ppm = 50.0 * u(rng);
    }
    const SimulatedRecording rec = simulate(sim);
    const CalibrationResult r = calibrate_markers(rec.imu, rec.markers, options);
    if (!r.usable) continue;
    ++usable;
    const Vector3d e = so3_log(r.q_marker_imu * rec.truth.q_marker_imu.conjugate()) * 180.0 / M_PI;
    for (int k = 0; k < 3; ++k) {
      const double z = std::abs(e[k]) / r.rotation_std_deg[k];
      within1[k] += z <= 1.0;
      within3[k] += z <= 3.0;
      sum_sq[k] += e[k] * e[k];
      sum_sigma_sq[k] += r.rotation_std_deg[k] * r.rotation_std_deg[k];
    }
    const double de = r.time_offset_s - rec.truth.offset_at(r.clock_reference_time_s);
    offset_sq += de * de;
    offset_sigma_sq += r.time_offset_std_s * r.time_offset_std_s;
  }
  const double n = usable;
  std::printf("%d runs, %d usable; scenario %s, motion %s, imu %.0f Hz, optical %.0f Hz, %.0f s\n", runs, usable,
              scenario.c_str(), motion_name(base.motion), base.imu_rate_hz, base.optical_rate_hz, base.duration_s);
  bool ok = usable >= runs * 95 / 100;
  for (int k = 0; k < 3; ++k) {
    const double p1 = 100 * within1[k] / n, p3 = 100 * within3[k] / n;
    std::printf("axis %c: within 1 sigma %5.1f %%, within 3 sigma %5.1f %%, RMS error %.5f deg, RMS reported sigma %.5f "
                "deg (ratio %.2f)\n",
                "xyz"[k], p1, p3, std::sqrt(sum_sq[k] / n), std::sqrt(sum_sigma_sq[k] / n),
                std::sqrt(sum_sigma_sq[k] / sum_sq[k]));
    ok = ok && p1 >= 55.0 && p1 <= 80.0 && p3 >= 97.0;
  }
  if (options.method != Method::paper) {
    std::printf("time offset: RMS error %.4f ms, RMS reported sigma %.4f ms\n", 1e3 * std::sqrt(offset_sq / n),
                1e3 * std::sqrt(offset_sigma_sq / n));
  }
  if (check) std::printf("bands (55-80 %% within 1 sigma, >= 97 %% within 3 sigma, >= 95 %% usable): %s\n", ok ? "met" : "MISSED");
  return check && !ok ? 1 : 0;
}
