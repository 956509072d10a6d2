// Real-recording faults: marker spikes and swaps, dropouts on both sides, gyro glitches, and
// starts far from the answer.
#include "imualign/calibrate.h"
#include "angular_velocity.h"
#include "gyro_integration.h"
#include "refine.h"
#include "simulate.h"
#include "triad.h"
#include "simulated_run.h"

namespace imualign {
namespace {

using Outcome = test::SimulatedRun;
using test::within_sigmas;

Outcome run_faults(const SimulationOptions& s, const CalibrationOptions& o = {}) {
  return test::simulate_and_calibrate(s, o);
}

TEST(Robustness, SpikesSwapsAndDropoutsWithFiveMarkers) {
  for (std::uint64_t seed : {1, 2}) {
    SimulationOptions s;
    s.seed = seed;
    s.duration_s = 60.0;
    s.markers = 5;
    s.marker_spike_fraction = 0.01;
    s.marker_swaps = 20;
    s.optical_dropouts = 10;
    s.imu_dropouts = 10;
    s.time_offset_s = 0.3;
    const Outcome r = run_faults(s);
    ASSERT_TRUE(r.result.usable) << r.result.status << ": " << r.result.message;
    EXPECT_TRUE(within_sigmas(r, 4.0)) << "seed " << seed;
    EXPECT_GT(r.result.diagnostics.marker_samples_dropped, 500u);  // ~600 spikes and the swapped pairs
    EXPECT_GT(r.result.diagnostics.imu_gaps, 5u);
    EXPECT_GT(r.result.diagnostics.optical_missing, 0u);
    EXPECT_LT(r.result.diagnostics.cluster_fit_rms_m, 1e-3);  // the spikes do not count in the fit RMS
  }
}

TEST(Robustness, SwapsWithFourMarkersLoseTheirFramesNotTheResult) {
  SimulationOptions s;
  s.seed = 3;
  s.duration_s = 60.0;
  s.marker_swaps = 30;  // two of four wrong: three good markers are not left
  const Outcome r = run_faults(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_GT(r.result.diagnostics.optical_frames_rejected, 100u);
  EXPECT_TRUE(within_sigmas(r, 4.0));
}

TEST(Robustness, RobustLossProtectsAgainstOrientationJumps) {
  // A vendor's rigid-body solver that jumps to a wrong orientation for single frames: no marker
  // geometry to check, so the robust loss must do it.
  SimulationOptions s;
  s.seed = 4;
  s.duration_s = 60.0;
  SimulatedRecording rec = simulate(s);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& q : rec.orientation.q_world_marker) {
    if (u(rng) < 0.01) q = canonical(q * so3_exp(test::random_vec(rng).normalized() * 5.0 * M_PI / 180.0));
  }
  const CalibrationResult robust = calibrate(rec.imu, rec.orientation);
  // Plain least squares over the rate windows (the whitened fit leaves far-out windows out on
  // its own, so it would be protected without the loss).
  CalibrationOptions plain;
  plain.refine.huber_threshold = 0.0;
  plain.whiten = false;
  const CalibrationResult ls = calibrate(rec.imu, rec.orientation, plain);
  ASSERT_TRUE(robust.usable) << robust.message;
  EXPECT_GT(robust.diagnostics.residuals_downweighted, 100u);
  const double e_robust = test::rotation_error_deg(robust.q_marker_imu, rec.truth.q_marker_imu);
  const double e_ls = test::rotation_error_deg(ls.q_marker_imu, rec.truth.q_marker_imu);
  EXPECT_LT(e_robust, 0.5 * e_ls);
  EXPECT_LT(e_robust, 4.0 * robust.rotation_std_deg.norm());
  std::printf("1 %% of frames jumping by 5 deg: error %.4f deg robust, %.4f deg least squares\n", e_robust, e_ls);
}

TEST(Robustness, GyroGlitchesDoNotBreakTheFit) {
  // Single-sample glitches are integrated over a window: small there, and the fit stays honest.
  SimulationOptions s;
  s.seed = 4;
  s.duration_s = 60.0;
  s.gyro_spike_fraction = 0.002;
  const Outcome r = run_faults(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_TRUE(within_sigmas(r, 4.0));
}

TEST(Robustness, MissingGyroSamplesAreBridgedGapsAreNot) {
  SimulationOptions s;
  s.seed = 5;
  s.duration_s = 30.0;
  SimulatedRecording rec = simulate(s);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t k = 1000; k < rec.imu.size(); k += 997) rec.imu.gyro_imu_rad_s[k].setConstant(nan);  // single holes
  const CalibrationResult r = calibrate_markers(rec.imu, rec.markers);
  ASSERT_TRUE(r.usable) << r.message;
  EXPECT_GT(r.diagnostics.imu_samples_missing, 20u);
  EXPECT_EQ(r.diagnostics.imu_gaps, 0u);
  EXPECT_LT(test::rotation_error_deg(r.q_marker_imu, rec.truth.q_marker_imu), 0.05);
}

TEST(Robustness, IncrementRefinementReachesTheOptimumFromAnyStart) {
  SimulationOptions s;
  s.seed = 6;
  s.duration_s = 20.0;
  const SimulatedRecording rec = simulate(s);
  const OrientationSeries o = cluster_orientation(rec.markers, {}).orientation;
  const RateSeries rates = angular_velocity(o, {});
  std::vector<double> bp;
  for (double t : o.time_s) bp.push_back(t);
  std::mt19937_64 rng(7);
  const CalibrationResult reference = calibrate(rec.imu, o);
  for (double start_deg : {30.0, 90.0, 170.0}) {
    const Quaterniond q0 = so3_exp(test::random_vec(rng).normalized() * start_deg * M_PI / 180.0) * rec.truth.q_marker_imu;
    RefineSettings ro;
    ro.huber_threshold = 0.0;
    const RefineResult r = refine_increments(rec.imu, o, rates, ClockModel{}, integrate_gyro(rec.imu, bp, Vector3d::Zero()),
                                             q0, Vector3d::Zero(), ro);
    EXPECT_TRUE(r.converged) << start_deg;
    EXPECT_LT(test::rotation_error_deg(r.q_marker_imu, rec.truth.q_marker_imu), 0.05) << "start " << start_deg << " deg";
  }
  EXPECT_LT(test::rotation_error_deg(reference.q_marker_imu, rec.truth.q_marker_imu), 0.05);
}

}  // namespace
}  // namespace imualign

namespace imualign {
namespace {

TEST(GyroScale, MisScaledGyroIsWarnedAboutThenEstimated) {
  SimulationOptions s;
  s.seed = 8;
  s.duration_s = 60.0;
  s.gyro_scale_matrix << 1.02, 0.005, -0.003, 0.005, 0.98, 0.004, -0.003, 0.004, 1.01;
  const Outcome plain = run_faults(s);
  bool warned = false;
  for (const auto& w : plain.result.warnings) warned = warned || w.find("--gyro-scale on") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_FALSE(plain.result.gyro_scale_estimated);
  CalibrationOptions o;
  o.gyro_scale = GyroScaleMode::on;
  const Outcome scaled = run_faults(s, o);
  ASSERT_TRUE(scaled.result.usable) << scaled.result.message;
  EXPECT_TRUE(scaled.result.gyro_scale_estimated);
  EXPECT_LT((scaled.result.gyro_scale_matrix - s.gyro_scale_matrix).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_TRUE(within_sigmas(scaled, 4.0));
  EXPECT_LT(scaled.error_deg.norm(), 0.2 * plain.error_deg.norm());
}

TEST(GyroScale, WellScaledGyroGivesIdentityAndNoWarning) {
  SimulationOptions s;
  s.seed = 9;
  s.duration_s = 60.0;
  CalibrationOptions o;
  o.gyro_scale = GyroScaleMode::on;
  const Outcome r = run_faults(s, o);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_LT((r.result.gyro_scale_matrix - Matrix3d::Identity()).cwiseAbs().maxCoeff(), 2e-3);
  const Outcome plain = run_faults(s);
  for (const auto& w : plain.result.warnings) EXPECT_EQ(w.find("mis-scaled"), std::string::npos) << w;
}

}  // namespace
}  // namespace imualign

namespace imualign {
namespace {

TEST(RestPhases, MotionIsStillDuringRestsAndTheRatesStayExact) {
  SimulationOptions s;
  s.duration_s = 30.0;
  s.rest_phases = 3;
  const SimulatedMotion m(s);
  EXPECT_LT(m.omega_marker(1.5).norm(), 1e-12);   // inside the first rest [0.5, 2.5]
  EXPECT_GT(m.omega_marker(5.0).norm(), 0.01);
  // The rate is the derivative of the orientation, also across the ramps.
  for (double t : {0.2, 0.3, 2.7, 10.3, 12.8}) {
    const double h = 1e-6;
    const Vector3d numeric = so3_log(m.q_world_marker(t - h).conjugate() * m.q_world_marker(t + h)) / (2 * h);
    EXPECT_LT((numeric - m.omega_marker(t)).norm(), 1e-6) << t;
  }
}

TEST(RestPhases, CalibrationWithRestsIsAccurate) {
  SimulationOptions s;
  s.seed = 10;
  s.duration_s = 60.0;
  s.rest_phases = 4;
  s.time_offset_s = -0.4;
  const Outcome r = run_faults(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_TRUE(within_sigmas(r, 4.0));
  EXPECT_LT(std::abs(r.result.time_offset_s - r.rec.truth.offset_at(r.result.clock_reference_time_s)), 0.3e-3);
}

}  // namespace
}  // namespace imualign
