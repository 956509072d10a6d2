// Simulate a recording, calibrate it, and measure the errors against its truth: the step that
// the end-to-end tests share.
#pragma once

#include "imualign/calibrate.h"
#include "simulate.h"
#include "test_util.h"

namespace imualign::test {

struct SimulatedRun {
  SimulatedRecording rec;
  CalibrationResult result;
  Vector3d error_deg;         ///< q_est = Exp(e) q_true, marker axes (deg).
  double offset_error_s = 0;  ///< Estimated minus true offset at the result's reference time.
};

/// From the markers (the cluster fit; the paper's triad for Method::paper), or from the true
/// orientation series when from_markers is false.
inline SimulatedRun simulate_and_calibrate(const SimulationOptions& sim, const CalibrationOptions& options = {},
                                           bool from_markers = true) {
  SimulatedRun run;
  run.rec = simulate(sim);
  run.result = from_markers ? calibrate_markers(run.rec.imu, run.rec.markers, options)
                            : calibrate(run.rec.imu, run.rec.orientation, options);
  run.error_deg = so3_log(run.result.q_marker_imu * run.rec.truth.q_marker_imu.conjugate()) * 180.0 / M_PI;
  run.offset_error_s = run.result.time_offset_s - run.rec.truth.offset_at(run.result.clock_reference_time_s);
  return run;
}

/// Passes when every axis's error is within k reported sigmas.
inline ::testing::AssertionResult within_sigmas(const SimulatedRun& r, double k) {
  for (int i = 0; i < 3; ++i) {
    if (!(std::abs(r.error_deg[i]) < k * r.result.rotation_std_deg[i])) {
      return ::testing::AssertionFailure() << "axis " << i << ": error " << r.error_deg[i] << " deg, sigma "
                                           << r.result.rotation_std_deg[i];
    }
  }
  return ::testing::AssertionSuccess();
}

}  // namespace imualign::test
