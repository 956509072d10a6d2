// Issue 8: "usable" is a promise. Each test here is a recording on which the tool once returned a
// confident, usable result that was wrong (by up to 180 deg), or a 1-sigma that was too small;
// each now must be refused with a named reason, or be right within its sigma.
#include <Eigen/Cholesky>

#include "imualign/calibrate.h"
#include "imualign/errors.h"
#include "simulate.h"
#include "simulated_run.h"

namespace imualign {
namespace {

using test::SimulatedRun;

double worst_z(const SimulatedRun& r) {
  double worst = 0.0;
  for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(r.error_deg[k]) / r.result.rotation_std_deg[k]);
  return worst;
}

OrientationSeries inverted(const OrientationSeries& o) {
  OrientationSeries out = o;
  for (auto& q : out.q_world_marker) q = q.conjugate();
  return out;
}

// Item 1: tilts of a few degrees about marker x and y, exported as q_marker_world. Read as
// given, the "body" rates are minus the world rates, which near a plane is a 180 deg turn about
// its normal: the fit explained 99.5 % and was usable, 155 deg off.
TEST(NeverWrong, SmallPlanarMotionWithInvertedQuaternionsIsRefused) {
  for (std::uint64_t seed : {1, 2, 3}) {
    SimulationOptions s;
    s.seed = seed;
    s.motion = MotionKind::small_planar;
    s.duration_s = 40.0;
    const SimulatedRecording rec = simulate(s);
    // The inverse export: never a usable answer; the message names both flags.
    try {
      const CalibrationResult r = calibrate(rec.imu, inverted(rec.orientation));
      EXPECT_FALSE(r.usable) << "seed " << seed << ": " << r.message;
    } catch (const ConventionError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("--invert-quaternions"), std::string::npos) << m;
      EXPECT_NE(m.find("--quat-order"), std::string::npos) << m;
    }
    // The right export cannot be told from the inverse either: refused, unless the user says it
    // has been verified; then it is right within its sigma.
    EXPECT_THROW(calibrate(rec.imu, rec.orientation), ConventionError) << "seed " << seed;
    CalibrationOptions verified;
    verified.quaternion_class_known = true;
    const CalibrationResult ok = calibrate(rec.imu, rec.orientation, verified);
    ASSERT_TRUE(ok.usable) << ok.status << ": " << ok.message;
    const Vector3d e = so3_log(ok.q_marker_imu * rec.truth.q_marker_imu.conjugate()) * 180.0 / M_PI;
    for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(e[k]), 4.0 * ok.rotation_std_deg[k]) << "seed " << seed;
  }
}

// Rich motion separates the two classes at once: the inverse export is a clear mistake.
TEST(NeverWrong, RichMotionTellsTheQuaternionClassesApart) {
  SimulationOptions s;
  s.seed = 4;
  s.duration_s = 30.0;
  const SimulatedRecording rec = simulate(s);
  const CalibrationResult r = calibrate(rec.imu, rec.orientation);
  EXPECT_TRUE(r.usable) << r.message;
  EXPECT_GT(r.diagnostics.quaternion_class_unexplained_other, 100.0 * r.diagnostics.quaternion_class_unexplained_given);
  EXPECT_THROW(calibrate(rec.imu, inverted(rec.orientation)), ConventionError);
}

// Item 1, second half: a gyro scale far from identity is a failed fit, not advice.
TEST(NeverWrong, GyroScaleFarFromIdentityIsAPoorFit) {
  SimulationOptions s;
  s.seed = 5;
  s.duration_s = 30.0;
  s.gyro_scale_matrix = Matrix3d::Identity() * 1.0;
  s.gyro_scale_matrix(0, 0) = 1.2;  // 20 %: no real gyro
  const SimulatedRun r = test::simulate_and_calibrate(s);
  EXPECT_FALSE(r.result.usable);
  EXPECT_EQ(r.result.status, Status::poor_fit) << r.result.message;
  EXPECT_NE(r.result.message.find("scale"), std::string::npos) << r.result.message;
  // What --estimate-gyro-scale is for: it recovers the rotation.
  CalibrationOptions o;
  o.gyro_scale = GyroScaleMode::on;
  const SimulatedRun fixed = test::simulate_and_calibrate(s, o);
  ASSERT_TRUE(fixed.result.usable) << fixed.result.message;
  EXPECT_LT(fixed.error_deg.norm(), 0.1);
  EXPECT_NEAR(fixed.result.gyro_scale_matrix(0, 0), 1.2, 0.01);
}

// Item 2: coning (the rate vector sweeping round marker z at a steady |omega|). A time shift is
// a rotation about z, and |omega| gives the coarse search nothing. The IMU clock 7 ms off gave a
// usable result 141 deg wrong about marker z.
TEST(NeverWrong, ConingMotionWithAnUnknownClockIsRefused) {
  for (std::uint64_t seed : {1, 2}) {
    SimulationOptions s;
    s.seed = seed;
    s.motion = MotionKind::coning;
    s.duration_s = 40.0;
    s.time_offset_s = 0.007;
    const SimulatedRun r = test::simulate_and_calibrate(s);  // markers: no quaternion question
    EXPECT_FALSE(r.result.usable) << "seed " << seed << " error " << r.error_deg.transpose();
    EXPECT_EQ(r.result.status, Status::degenerate_motion) << r.result.message;
    // With the clock given, the same motion determines the rotation.
    CalibrationOptions o;
    o.estimate_time_offset = false;
    o.time_offset_s = 0.007;
    const SimulatedRun known = test::simulate_and_calibrate(s, o);
    ASSERT_TRUE(known.result.usable) << known.result.message;
    EXPECT_LT(worst_z(known), 4.0) << known.error_deg.transpose();
  }
}

// The observability check itself (Eq. 32a): with the clock marginalised, coning motion leaves
// no information about the rotation about its axis, marker z; with the clock held it does.
TEST(NeverWrong, ClockMarginalisedExcitationNamesTheConeAxis) {
  SimulationOptions s;
  s.seed = 3;
  s.motion = MotionKind::coning;
  s.duration_s = 40.0;
  CalibrationOptions o;
  o.time_offset_search.max_offset_s = 0.05;  // one candidate: the check, not the candidates, decides
  const SimulatedRun r = test::simulate_and_calibrate(s, o);
  EXPECT_FALSE(r.result.usable);
  const Excitation& e = r.result.diagnostics.excitation;
  const Excitation& f = r.result.diagnostics.excitation_clock_fixed;
  EXPECT_LT(e.ratio, 0.03);
  EXPECT_GT(f.ratio, 0.1);
  EXPECT_GT(std::abs(e.axes_marker.col(0).z()), 0.99);
}

// Item 3: motion that repeats every 10 s; |omega| correlates equally at 0 and +-5 s, and half a
// period negates rate components: 61-180 deg off, usable, 0.002 deg sigma.
TEST(NeverWrong, PeriodicMotionNamesThePeriodInsteadOfGuessing) {
  SimulationOptions s;
  s.seed = 3;
  s.motion = MotionKind::periodic;
  s.duration_s = 60.0;
  const SimulatedRun r = test::simulate_and_calibrate(s);
  EXPECT_FALSE(r.result.usable) << "error " << r.error_deg.norm() << " deg";
  EXPECT_EQ(r.result.status, Status::degenerate_motion);
  EXPECT_NE(r.result.message.find("repeats"), std::string::npos) << r.result.message;
  EXPECT_NE(r.result.message.find("5.000 s"), std::string::npos) << r.result.message;
  // With the offset given, right; and the convention check, which runs at the user's offset,
  // no longer claims a correct export is inverted.
  CalibrationOptions o;
  o.estimate_time_offset = false;
  const SimulatedRun known = test::simulate_and_calibrate(s, o);
  ASSERT_TRUE(known.result.usable) << known.result.message;
  EXPECT_LT(worst_z(known), 4.0);
  EXPECT_NO_THROW(calibrate(known.rec.imu, known.rec.orientation, o));
}

// Item 4: short recordings. Over 25 seeds the error / sigma had an RMS of 2.6 / 4.2 / 1.4 at
// 1.5 s; a 2 s recording was 6.7 sigma off without a warning.
TEST(NeverWrong, ShortRecordingsHaveAnHonestSigma) {
  for (double duration : {1.5, 3.0}) {
    Vector3d sum_z2 = Vector3d::Zero();
    int usable = 0;
    for (int i = 0; i < 25; ++i) {
      SimulationOptions s;
      s.seed = 300 + static_cast<std::uint64_t>(i);
      s.duration_s = duration;
      const SimulatedRun r = test::simulate_and_calibrate(s);
      if (!r.result.usable) continue;
      ++usable;
      for (int k = 0; k < 3; ++k) {
        const double z = r.error_deg[k] / r.result.rotation_std_deg[k];
        EXPECT_LT(std::abs(z), 5.0) << duration << " s, seed " << s.seed;
        sum_z2[k] += z * z;
      }
    }
    ASSERT_GE(usable, 15) << duration << " s";
    const Vector3d rms = (sum_z2 / usable).cwiseSqrt();
    std::printf("%.1f s: %d of 25 usable, RMS error / sigma %.2f %.2f %.2f\n", duration, usable, rms[0], rms[1], rms[2]);
    for (int k = 0; k < 3; ++k) EXPECT_LT(rms[k], 1.35) << duration << " s, axis " << k;
    // Nor too large: pooled over the axes (75 values, known to about 8 %). Reached: 1.06 at 1.5 s
    // (ordinary fit), 1.03 at 3 s (whitened).
    const double pooled = std::sqrt(sum_z2.sum() / (3.0 * usable));
    EXPECT_GT(pooled, 0.75) << duration << " s: the sigma is too large";
  }
}

// Item 4 again, and Eq. 36: on a 1 s recording |omega| correlated at 0.95 at a lag that overlaps
// 0.6 s of it and at 0.68 at the true offset; the fit at the first was 137 deg wrong and usable.
// Under 10 s every peak is fitted, and the fit picks the true one.
TEST(NeverWrong, OneSecondRecordingsFitEveryOffsetPeak) {
  SimulationOptions s;
  s.seed = 1000;
  s.duration_s = 1.0;
  s.time_offset_s = -0.9587;
  s.marker_spike_fraction = 0.005;
  const SimulatedRun r = test::simulate_and_calibrate(s);
  const TimeOffsetSearch& search = r.result.diagnostics.time_offset_search;
  EXPECT_GT(std::abs(search.offset_s - s.time_offset_s), 0.5) << "the coarse peak is no longer the wrong one";
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_NEAR(r.result.time_offset_s, s.time_offset_s, 1e-3);
  EXPECT_TRUE(test::within_sigmas(r, 3.0));
  EXPECT_LT(r.error_deg.norm(), 0.5);
}

// Item 7: the drift is decided by evidence. A noise-free 60 s recording with 30 ppm (which
// auto left out at under 120 s: 0.01 deg and 30 ppm off) and one without.
TEST(NeverWrong, DriftIsKeptWhereTheDataShowIt) {
  SimulationOptions s;
  s.seed = 8;
  s.duration_s = 60.0;
  s.gyro_noise_density = 0.0;
  s.marker_noise_m = 0.0;
  s.clock_drift_ppm = 30.0;
  s.time_offset_s = 0.3;
  const SimulatedRun with = test::simulate_and_calibrate(s);
  ASSERT_TRUE(with.result.usable) << with.result.message;
  EXPECT_TRUE(with.result.clock_drift_fitted) << with.result.diagnostics.clock_drift_decision;
  EXPECT_NEAR(with.result.clock_drift_ppm, 30.0, 0.1);
  EXPECT_LT(with.error_deg.norm(), 1e-4);
  EXPECT_NE(with.result.diagnostics.clock_drift_decision.find("kept"), std::string::npos);
  s.clock_drift_ppm = 0.0;
  s.marker_noise_m = 3e-4;
  s.gyro_noise_density = 2e-4;
  const SimulatedRun without = test::simulate_and_calibrate(s);
  ASSERT_TRUE(without.result.usable) << without.result.message;
  EXPECT_FALSE(without.result.clock_drift_fitted) << without.result.diagnostics.clock_drift_decision;
  EXPECT_NE(without.result.diagnostics.clock_drift_decision.find("left out"), std::string::npos);
  // Left out, the drift is 0 with the 1-sigma of the fit with it (Eq. 39b), and the covariance
  // carries it: the offset away from the reference time is no surer than the clock.
  CalibrationOptions on;
  on.clock_drift = DriftMode::on;
  const SimulatedRun forced = test::simulate_and_calibrate(s, on);
  ASSERT_TRUE(forced.result.clock_drift_fitted);
  EXPECT_NEAR(without.result.clock_drift_std_ppm, forced.result.clock_drift_std_ppm,
              0.05 * forced.result.clock_drift_std_ppm);
  EXPECT_NEAR(without.result.covariance(7, 7), forced.result.covariance(7, 7), 0.1 * forced.result.covariance(7, 7));
  EXPECT_NEAR(without.result.covariance(6, 7), forced.result.covariance(6, 7),
              0.1 * std::sqrt(forced.result.covariance(6, 6) * forced.result.covariance(7, 7)));
  EXPECT_GE(without.result.time_offset_std_s, 0.9 * forced.result.time_offset_std_s);
}

// Item 8: the paper's forward differences on 200 Hz markers with 0.3 mm noise are dominated by
// noise (65 % of the variance explained); that is noise, not a poor fit. Its sigma must cover
// its error, the forward difference's systematic errors included (Eq. 31a), and not be
// inflated: until December 2026 it was 4-7 times the error (RMS z 0.15-0.25).
TEST(NeverWrong, PaperMethodNoiseIsNotAPoorFitAndItsSigmaIsHonest) {
  int usable = 0;
  Vector3d sum_z2 = Vector3d::Zero();
  double sum_bias_z2 = 0.0;
  for (int i = 0; i < 12; ++i) {
    SimulationOptions s;
    s.seed = 500 + static_cast<std::uint64_t>(i);
    s.duration_s = 30.0;
    CalibrationOptions o;
    o.method = Method::paper;
    const SimulatedRun r = test::simulate_and_calibrate(s, o);
    EXPECT_NE(r.result.status, Status::poor_fit) << r.result.message;
    EXPECT_LT(r.result.diagnostics.explained_variance, 0.95);  // the raw share is low ...
    EXPECT_GT(r.result.diagnostics.explained_signal_variance, 0.9);  // ... the signal is explained
    if (!r.result.usable) continue;
    ++usable;
    for (int k = 0; k < 3; ++k) {
      sum_z2[k] += std::pow(r.error_deg[k] / r.result.rotation_std_deg[k], 2);
      sum_bias_z2 += std::pow((r.result.gyro_bias_rad_s[k] - r.rec.truth.gyro_bias_rad_s[k]) /
                                  r.result.gyro_bias_std_rad_s[k], 2);
    }
  }
  ASSERT_GE(usable, 10);
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::sqrt(sum_z2[k] / usable), 1.5) << "axis " << k;
  // Pooled over the axes (3 x usable estimates): neither too small nor inflated.
  const double rotation_rms_z = std::sqrt(sum_z2.sum() / (3.0 * usable));
  const double bias_rms_z = std::sqrt(sum_bias_z2 / (3.0 * usable));
  EXPECT_GT(rotation_rms_z, 0.7);
  EXPECT_LT(rotation_rms_z, 1.35);
  EXPECT_GT(bias_rms_z, 0.7);
  EXPECT_LT(bias_rms_z, 1.35);
  std::printf("paper: RMS error / sigma, rotation %.2f, bias %.2f\n", rotation_rms_z, bias_rms_z);
}

// The paper's pipeline with a given clock offset: the IMU clock 0.3 s off and said so. (Flipping
// the offset's sign in the paper branch was a 179 deg error that no test saw.)
TEST(NeverWrong, PaperMethodUsesAGivenOffset) {
  SimulationOptions s;
  s.seed = 9;
  s.duration_s = 30.0;
  s.gyro_noise_density = 0.0;
  s.marker_noise_m = 0.0;
  s.time_offset_s = 0.3;
  CalibrationOptions o;
  o.method = Method::paper;
  o.time_offset_s = 0.3;
  const SimulatedRun r = test::simulate_and_calibrate(s, o);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_LT(r.error_deg.norm(), 0.2);
  // The linear start (Bar-Itzhack on R~, which estimates R(q_imu_marker)) is already close.
  EXPECT_LT(test::rotation_error_deg(r.result.diagnostics.q_marker_imu_initial, r.rec.truth.q_marker_imu), 1.0);
  o.time_offset_s = -0.3;  // the wrong sign: a poor fit, never a usable answer
  const SimulatedRun wrong = test::simulate_and_calibrate(s, o);
  EXPECT_FALSE(wrong.result.usable && wrong.error_deg.norm() > 1.0);
}

// Item 5 / Eq. 41b: a gyro scale error the default leaves in (K = I assumed) pulls the rotation,
// and that pull (the scale's square less its noise) joins the rotation's 1-sigma. Here
// K11 = 1.0012, about 2.3 sigma on 60 s of rich motion: below the warning's 3 sigma (and the
// budget's gate until December 2026), yet without it the rotation is 2.1 of its sigmas off about
// one axis; with it, 0.9.
TEST(NeverWrong, AGyroScaleTheDataShowEntersTheRotationSigma) {
  SimulationOptions s;
  s.seed = 5;
  s.gyro_scale_matrix(0, 0) = 1.0012;
  CalibrationOptions without_budget;
  without_budget.scale_error_budget = false;
  const SimulatedRun with = test::simulate_and_calibrate(s);
  const SimulatedRun without = test::simulate_and_calibrate(s, without_budget);
  ASSERT_TRUE(with.result.usable) << with.result.message;
  ASSERT_TRUE(without.result.usable) << without.result.message;
  const auto& d = with.result.diagnostics;
  ASSERT_TRUE(d.gyro_scale_checked);
  const double z = (d.gyro_scale_check(0, 0) - 1.0) / d.gyro_scale_check_std(0, 0);
  EXPECT_GT(z, std::sqrt(2.0));
  EXPECT_LT(z, 3.0);
  const double worst_without = worst_z(without), worst_with = worst_z(with);
  std::printf("scale z %.2f: worst rotation error %.2f sigma without the budget, %.2f with it\n", z, worst_without,
              worst_with);
  EXPECT_GT(worst_without, 1.5);  // the pull is real ...
  EXPECT_LT(worst_with, 1.2);     // ... and the sigma covers it
}

// Gait with an uncalibrated gyro: 3 % scale and 2 deg misalignment (Monte-Carlo walking_scaled).
SimulationOptions uncalibrated_gait(std::uint64_t seed) {
  SimulationOptions s;
  s.seed = seed;
  s.motion = MotionKind::walking;
  s.gyro_scale_matrix << 1.03, 0.02, -0.01, 0.02, 0.985, 0.015, -0.01, 0.015, 1.02;
  return s;
}

// Gait is too nearly planar for the gyro scale check (Eq. 41): a scale error left in moves the
// rotation beyond its 1-sigma unseen (Monte-Carlo walking_scaled_fixed, 3 % and 2 deg, K = I: 16
// of 20 results beyond 5 sigma). The default estimates K there (Eq. 41d), and is right within its
// sigma; told the gyro is calibrated (off), it is not, and the warning says the scale was not
// checked.
TEST(NeverWrong, AnUncheckableGyroScaleIsEstimated) {
  const SimulationOptions s = uncalibrated_gait(1000);
  const SimulatedRun r = test::simulate_and_calibrate(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  EXPECT_FALSE(r.result.diagnostics.gyro_scale_checked);
  EXPECT_TRUE(r.result.gyro_scale_estimated) << r.result.diagnostics.gyro_scale_decision;
  EXPECT_EQ(r.result.diagnostics.gyro_scale_decision.rfind("estimated: ", 0), 0u) << r.result.diagnostics.gyro_scale_decision;
  EXPECT_LT((r.result.gyro_scale_matrix - s.gyro_scale_matrix).cwiseAbs().maxCoeff(), 0.01);
  EXPECT_LT(worst_z(r), 3.5) << r.error_deg.transpose();

  CalibrationOptions off;
  off.gyro_scale = GyroScaleMode::off;
  const SimulatedRun fixed = test::simulate_and_calibrate(s, off);
  ASSERT_TRUE(fixed.result.usable) << fixed.result.message;
  EXPECT_FALSE(fixed.result.gyro_scale_estimated);
  EXPECT_GT(worst_z(fixed), 5.0);  // what the default avoids
  bool named = false;
  for (const auto& w : fixed.result.warnings) {
    named = named || (w.find("not checked") != std::string::npos && w.find("--gyro-scale") != std::string::npos);
  }
  EXPECT_TRUE(named);
}

// Gait a little less planar than the check's limit passes the check, but the check's own
// 1-sigma of K, pulled through the fit, would move the rotation by tens of its sigmas (Eq. 41d):
// a check that weak is treated as none, and K is estimated.
TEST(NeverWrong, AGyroScaleCheckTooWeakToMatterIsTreatedAsNone) {
  const SimulationOptions s = uncalibrated_gait(2000);
  const SimulatedRun r = test::simulate_and_calibrate(s);
  ASSERT_TRUE(r.result.usable) << r.result.message;
  const std::string& why = r.result.diagnostics.gyro_scale_decision;
  EXPECT_NE(why.find("the check's own 1-sigma"), std::string::npos) << why;
  EXPECT_TRUE(r.result.gyro_scale_estimated) << why;
  EXPECT_LT((r.result.gyro_scale_matrix - s.gyro_scale_matrix).cwiseAbs().maxCoeff(), 0.01);
  EXPECT_LT(worst_z(r), 3.5) << r.error_deg.transpose();
}

// Item 10: a gyro that clips at its range. The clipped samples and their windows are left out,
// counted and warned about; the result stays right.
TEST(NeverWrong, SaturatedGyroSamplesAreLeftOut) {
  SimulationOptions s;
  s.seed = 10;
  s.duration_s = 30.0;
  SimulatedRecording rec = simulate(s);
  // The range: the 99th percentile of |omega| per axis, so that about 1 % of samples clip.
  std::vector<double> mags;
  for (const auto& g : rec.imu.gyro_imu_rad_s) mags.push_back(g.cwiseAbs().maxCoeff());
  const std::size_t at = mags.size() * 99 / 100;
  std::nth_element(mags.begin(), mags.begin() + static_cast<std::ptrdiff_t>(at), mags.end());
  const double range = mags[at];
  std::size_t clipped = 0;
  for (auto& g : rec.imu.gyro_imu_rad_s) {
    for (int a = 0; a < 3; ++a) {
      if (std::abs(g[a]) > range) g[a] = std::copysign(range, g[a]), ++clipped;
    }
  }
  ASSERT_GT(clipped, 100u);
  const CalibrationResult r = calibrate_markers(rec.imu, rec.markers);
  ASSERT_TRUE(r.usable) << r.status << ": " << r.message;
  EXPECT_GE(r.diagnostics.imu_samples_saturated, clipped / 3);
  bool warned = false;
  for (const auto& w : r.warnings) warned = warned || w.find("range limit") != std::string::npos;
  EXPECT_TRUE(warned);
  const Vector3d e = so3_log(r.q_marker_imu * rec.truth.q_marker_imu.conjugate()) * 180.0 / M_PI;
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(e[k]), 4.0 * r.rotation_std_deg[k]);
  // Without the detection the clipped rates pose as a scale error.
  CalibrationOptions off;
  off.detect_saturation = false;
  const CalibrationResult blind = calibrate_markers(rec.imu, rec.markers, off);
  EXPECT_EQ(blind.diagnostics.imu_samples_saturated, 0u);
  const Vector3d eb = so3_log(blind.q_marker_imu * rec.truth.q_marker_imu.conjugate()) * 180.0 / M_PI;
  EXPECT_GT(eb.norm(), e.norm());
}

// The Huber threshold's sigma is median|r| / 1.538 (the median of |r| for a 3-D Gaussian): on
// Gaussian residuals it equals the residual RMS per axis. (Changing 1.538 went unseen.)
TEST(NeverWrong, RobustSigmaMatchesGaussianResiduals) {
  SimulationOptions s;
  s.seed = 11;
  s.duration_s = 30.0;
  s.marker_noise_m = 0.0;
  s.gyro_noise_density = 2e-3;
  const SimulatedRun r = test::simulate_and_calibrate(s, {}, false);
  ASSERT_TRUE(r.result.usable) << r.result.status << ": " << r.result.message;
  EXPECT_NEAR(r.result.diagnostics.robust_sigma_rad_s / r.result.residual_rms_rad_s, 1.0, 0.1);
}

}  // namespace
}  // namespace imualign
