// Clock offset and drift: coarse search, joint refinement, warnings.
#include "angular_velocity.h"
#include "time_offset.h"

#include "imualign/calibrate.h"
#include "simulate.h"
#include "triad.h"
#include "simulated_run.h"

namespace imualign {
namespace {

struct Outcome {
  SimulatedRecording rec;
  CalibrationResult result;
  double rotation_error_deg;
  double offset_error_s;
};

Outcome run_clock(const SimulationOptions& s, const CalibrationOptions& o = {}) {
  const test::SimulatedRun run = test::simulate_and_calibrate(s, o);
  return {run.rec, run.result, run.error_deg.norm(), run.offset_error_s};
}

TEST(TimeOffset, CoarseSearchFindsTheOffsetToASample) {
  for (double offset : {-2.5, -0.0123, 0.3, 4.2}) {
    SimulationOptions s;
    s.duration_s = 40.0;
    s.time_offset_s = offset;
    s.optical_rate_hz = 100.0;
    const SimulatedRecording rec = simulate(s);
    const RateSeries rates = angular_velocity(cluster_orientation(rec.markers, {}).orientation, {});
    const TimeOffsetSearch r = search_time_offset(rec.imu, rates);
    ASSERT_TRUE(r.found);
    EXPECT_NEAR(r.offset_s, offset, 0.003) << "offset " << offset;
    EXPECT_GT(r.correlation, 0.9);
    EXPECT_FALSE(r.weak);
    EXPECT_FALSE(r.at_edge);
  }
}

TEST(TimeOffset, JointFitRecoversOffsetToWellUnderThreeTenthsOfAMillisecond) {
  for (std::uint64_t seed : {1, 2, 3}) {
    SimulationOptions s;
    s.seed = seed;
    s.duration_s = 60.0;
    s.time_offset_s = 0.0571 * static_cast<double>(seed) - 0.1;
    const Outcome r = run_clock(s);
    ASSERT_TRUE(r.result.usable) << r.result.message;
    EXPECT_LT(std::abs(r.offset_error_s), 0.3e-3) << "seed " << seed;
    EXPECT_LT(std::abs(r.offset_error_s), 4.0 * r.result.time_offset_std_s) << "seed " << seed;
    EXPECT_GT(r.result.time_offset_std_s, 0.0);
    EXPECT_FALSE(r.result.clock_drift_fitted);  // 60 s: too short for drift by default
    EXPECT_LT(r.rotation_error_deg, 0.05);
  }
}

TEST(TimeOffset, NoiseFreeStaysExactWithTheOffsetEstimated) {
  SimulationOptions s;
  s.duration_s = 30.0;
  s.gyro_noise_density = 0.0;
  s.marker_noise_m = 0.0;
  s.time_offset_s = 0.01234;
  const Outcome r = run_clock(s);
  EXPECT_LT(r.rotation_error_deg, 1e-6);
  EXPECT_LT(std::abs(r.offset_error_s), 1e-9);
}

TEST(TimeOffset, DriftOnA400SecondRecording) {
  SimulationOptions s;
  s.seed = 9;
  s.duration_s = 400.0;
  s.imu_rate_hz = 200.0;
  s.optical_rate_hz = 100.0;
  s.time_offset_s = -1.3;
  s.clock_drift_ppm = -35.0;
  const Outcome r = run_clock(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  ASSERT_TRUE(r.result.clock_drift_fitted);
  EXPECT_NEAR(r.result.clock_drift_ppm, -35.0, 2.0);
  EXPECT_LT(std::abs(r.result.clock_drift_ppm + 35.0), 4.0 * r.result.clock_drift_std_ppm + 0.05);
  EXPECT_LT(std::abs(r.offset_error_s), 0.3e-3);
  EXPECT_LT(r.rotation_error_deg, 0.05);
}

// The gyro scale check (Eq. 41) runs on window pairs at the fitted clock. On the candidate
// offset's pairs a drift shifts the recording's ends (here 400 ppm over 200 s: +-40 ms, as 20 ppm
// does over an hour), which read as a 1-2 % scale error, a false warning and an inflated sigma.
TEST(TimeOffset, TheScaleCheckSeesNoScaleErrorInADriftingClock) {
  SimulationOptions s;
  s.seed = 4;
  s.duration_s = 200.0;
  s.time_offset_s = 0.3;
  s.clock_drift_ppm = 400.0;
  const Outcome r = run_clock(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  ASSERT_TRUE(r.result.clock_drift_fitted);
  const CalibrationDiagnostics& d = r.result.diagnostics;
  ASSERT_TRUE(d.gyro_scale_checked);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(d.gyro_scale_check(i, i) - 1.0), 4.0 * d.gyro_scale_check_std(i, i) + 1e-3) << "axis " << i;
  }
  for (const auto& w : r.result.warnings) EXPECT_EQ(w.find("mis-scaled"), std::string::npos) << w;
  EXPECT_LT(r.rotation_error_deg, 0.02);
}

TEST(TimeOffset, DriftCanBeForcedOffAndOn) {
  SimulationOptions s;
  s.duration_s = 40.0;
  s.clock_drift_ppm = 0.0;
  CalibrationOptions o;
  o.clock_drift = DriftMode::on;
  const Outcome on = run_clock(s, o);
  EXPECT_TRUE(on.result.clock_drift_fitted);
  EXPECT_LT(std::abs(on.result.clock_drift_ppm), 4.0 * on.result.clock_drift_std_ppm + 1.0);
  s.duration_s = 150.0;
  o.clock_drift = DriftMode::off;
  EXPECT_FALSE(run_clock(s, o).result.clock_drift_fitted);
}

TEST(TimeOffset, FixedOffsetIsUsedAsGiven) {
  SimulationOptions s;
  s.duration_s = 30.0;
  s.time_offset_s = 0.2;
  CalibrationOptions o;
  o.estimate_time_offset = false;
  o.time_offset_s = 0.2;
  const Outcome r = run_clock(s, o);
  EXPECT_EQ(r.result.time_offset_s, 0.2);
  EXPECT_EQ(r.result.time_offset_std_s, 0.0);
  EXPECT_LT(r.rotation_error_deg, 0.05);
}

bool warned_about(const CalibrationResult& r, const std::string& what) {
  for (const auto& w : r.warnings) {
    if (w.find(what) != std::string::npos) return true;
  }
  return false;
}

TEST(TimeOffset, RealisticGaitIsResolved) {
  for (std::uint64_t seed : {3, 4, 5}) {
    SimulationOptions s;
    s.seed = seed;
    s.motion = MotionKind::walking;  // 3 % stride variability
    s.duration_s = 60.0;
    s.time_offset_s = 0.25;
    const Outcome r = run_clock(s);
    ASSERT_TRUE(r.result.usable) << r.result.message;
    EXPECT_LT(std::abs(r.offset_error_s), 0.3e-3) << "seed " << seed;
  }
}

TEST(TimeOffset, ExactlyPeriodicGaitIsFlaggedAsAmbiguous) {
  SimulationOptions s;
  s.seed = 3;
  s.motion = MotionKind::walking;
  s.gait_variability = 0.0;
  s.duration_s = 60.0;
  s.time_offset_s = 0.25;
  const Outcome r = run_clock(s);
  EXPECT_TRUE(r.result.diagnostics.time_offset_search.ambiguous);
  EXPECT_TRUE(warned_about(r.result, "ambiguous"));
  // Shifting a periodic motion by its period changes nothing: rotation and bias are still right,
  // and the result says the offset is known only up to the period.
  EXPECT_TRUE(warned_about(r.result, "known only up to"));
  EXPECT_LT(r.rotation_error_deg, 0.2);
}

TEST(TimeOffset, OffsetBeyondTheRangeIsAPoorFit) {
  SimulationOptions s;
  s.duration_s = 40.0;
  s.time_offset_s = 7.0;
  CalibrationOptions o;
  o.time_offset_search.max_offset_s = 5.0;
  const Outcome r = run_clock(s, o);
  EXPECT_FALSE(r.result.usable);
  EXPECT_EQ(r.result.status, Status::poor_fit) << r.result.message;
  EXPECT_NE(r.result.message.find("time offset"), std::string::npos);
  o.time_offset_search.max_offset_s = 10.0;  // widened: found
  const Outcome wide = run_clock(s, o);
  EXPECT_TRUE(wide.result.usable);
  EXPECT_LT(std::abs(wide.offset_error_s), 0.3e-3);
}



// Candidate offsets that fit far worse after a few iterations are not fitted in full (docs/math.md
// Eq. 36a); the one that remains is fitted exactly as without them.
TEST(TimeOffset, FarWorseCandidatesAreScreenedOutAndTheResultIsUnchanged) {
  SimulationOptions s;
  s.duration_s = 30.0;
  s.time_offset_s = 0.2;
  s.seed = 5;
  CalibrationOptions forced;
  forced.time_offset_search.weak_correlation = 0.99999;  // every peak "weak": the best four are candidates
  const test::SimulatedRun plain = test::simulate_and_calibrate(s, {});
  const test::SimulatedRun screened = test::simulate_and_calibrate(s, forced);
  ASSERT_TRUE(plain.result.usable) << plain.result.message;
  ASSERT_TRUE(screened.result.usable) << screened.result.message;
  ASSERT_GT(screened.result.diagnostics.time_offset_search.candidates_s.size(), 1u);
  bool warned = false;
  for (const auto& w : screened.result.warnings) warned = warned || w.find("not fitted in full") != std::string::npos;
  EXPECT_TRUE(warned);
  ASSERT_EQ(screened.result.diagnostics.offset_candidates_s.size(), 1u);
  EXPECT_EQ(screened.result.q_marker_imu.coeffs(), plain.result.q_marker_imu.coeffs());
  EXPECT_EQ(screened.result.time_offset_s, plain.result.time_offset_s);
  EXPECT_EQ(screened.result.rotation_std_deg, plain.result.rotation_std_deg);
}

}  // namespace
}  // namespace imualign
