// Monte-Carlo check of accuracy and of the reported 1-sigma (not run by CI: see README).
// Simulates many seeded recordings, calibrates each, and prints per axis how often the error
// lies within 1 and 3 reported sigmas, and the ratio of the reported sigma to the actual spread.
//   imualign_monte_carlo [runs] [default|paper] [rich|walking] [imu_hz] [optical_hz] [duration_s]
//                        [window_step_s] [estimate|fixed (time offset)] [window_s]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "imualign/calibrate.h"
#include "imualign/simulate.h"
#include "imualign/triad.h"

int main(int argc, char** argv) {
  using namespace imualign;
  const int runs = argc > 1 ? std::atoi(argv[1]) : 200;
  const std::string method = argc > 2 ? argv[2] : "default";
  SimulationOptions sim;
  sim.motion = parse_motion(argc > 3 ? argv[3] : "rich");
  sim.imu_rate_hz = argc > 4 ? std::atof(argv[4]) : 1000.0;
  sim.optical_rate_hz = argc > 5 ? std::atof(argv[5]) : 200.0;
  sim.duration_s = argc > 6 ? std::atof(argv[6]) : 60.0;
  CalibrationOptions options;
  options.method = method == "paper" ? Method::paper : Method::standard;
  if (argc > 7) options.rates.window_step_s = std::atof(argv[7]);
  if (argc > 8) options.estimate_time_offset = std::string(argv[8]) != "fixed";
  if (argc > 9) options.rates.window_s = std::atof(argv[9]);
  ClusterOptions cluster;
  cluster.fit = options.method == Method::paper ? ClusterFit::triad : ClusterFit::least_squares;
  Vector3d within1 = Vector3d::Zero(), within3 = Vector3d::Zero(), sum_sq = Vector3d::Zero(),
           sum_sigma_sq = Vector3d::Zero(), sum = Vector3d::Zero();
  int usable = 0;
  for (int i = 0; i < runs; ++i) {
    sim.seed = 1000 + static_cast<std::uint64_t>(i);
    const SimulatedRecording rec = simulate(sim);
    const ClusterResult c = cluster_orientation(rec.markers, cluster);
    const CalibrationResult r = calibrate(rec.imu, c.orientation, options);
    if (!r.usable) continue;
    ++usable;
    const Vector3d e = so3_log(r.q_marker_imu * rec.truth.q_marker_imu.conjugate()) * 180.0 / M_PI;
    for (int k = 0; k < 3; ++k) {
      const double z = std::abs(e[k]) / r.rotation_std_deg[k];
      within1[k] += z <= 1.0;
      within3[k] += z <= 3.0;
      sum_sq[k] += e[k] * e[k];
      sum[k] += e[k];
      sum_sigma_sq[k] += r.rotation_std_deg[k] * r.rotation_std_deg[k];
    }
  }
  const double n = usable;
  std::printf("%d runs, %d usable, method %s, motion %s, imu %.0f Hz, optical %.0f Hz, %.0f s\n", runs, usable,
              method.c_str(), motion_name(sim.motion), sim.imu_rate_hz, sim.optical_rate_hz, sim.duration_s);
  for (int k = 0; k < 3; ++k) {
    std::printf("axis %c: within 1 sigma %5.1f %%, within 3 sigma %5.1f %%, RMS error %.5f deg, mean error %+.5f deg, "
                "RMS reported sigma %.5f deg (ratio %.2f)\n",
                "xyz"[k], 100 * within1[k] / n, 100 * within3[k] / n, std::sqrt(sum_sq[k] / n), sum[k] / n,
                std::sqrt(sum_sigma_sq[k] / n), std::sqrt(sum_sigma_sq[k] / sum_sq[k]));
  }
  return 0;
}
