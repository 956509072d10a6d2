// End to end on simulated recordings: exact recovery without noise, the Cramér-Rao bound with
// gyro noise, honest 1-sigma with marker noise, the paper's pipeline, degenerate motion.
#include "imualign/calibrate.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "imualign/errors.h"
#include "simulate.h"
#include "triad.h"
#include "simulated_run.h"

namespace imualign {
namespace {

using Outcome = test::SimulatedRun;

Outcome run_pipeline(const SimulationOptions& sim, Method method = Method::standard, bool from_markers = true) {
  CalibrationOptions options;
  options.method = method;
  return test::simulate_and_calibrate(sim, options, from_markers);
}

SimulationOptions noise_free(std::uint64_t seed) {
  SimulationOptions s;
  s.seed = seed;
  s.duration_s = 30.0;
  s.gyro_noise_density = 0.0;
  s.marker_noise_m = 0.0;
  return s;
}

TEST(Calibrate, NoiseFreeRecoversTruthToMicroDegrees) {
  for (std::uint64_t seed : {1, 2, 3}) {
    for (bool from_markers : {true, false}) {
      const Outcome r = run_pipeline(noise_free(seed), Method::standard, from_markers);
      ASSERT_TRUE(r.result.usable) << r.result.status << ": " << r.result.message;
      EXPECT_EQ(r.result.status, Status::converged);
      EXPECT_LT(r.error_deg.norm(), 1e-6) << "seed " << seed;
      EXPECT_LT((r.result.gyro_bias_rad_s - r.rec.truth.gyro_bias_rad_s).norm(), 1e-8);
      EXPECT_GE(r.result.q_marker_imu.w(), 0.0);
      EXPECT_LT(r.result.residual_rms_rad_s, 1e-6);
    }
  }
}

// Given up (an rvalue), the markers' memory goes back once the cluster's orientation is known,
// and the result is the one from the markers kept.
TEST(Calibrate, MarkersGivenUpGiveTheSameResult) {
  SimulationOptions s;
  s.seed = 5;
  s.duration_s = 20.0;
  const SimulatedRecording rec = simulate(s);
  const CalibrationResult kept = calibrate_markers(rec.imu, rec.markers);
  MarkerSeries given = rec.markers;
  const CalibrationResult taken = calibrate_markers(rec.imu, std::move(given));
  ASSERT_TRUE(kept.usable) << kept.message;
  EXPECT_EQ(taken.q_marker_imu.coeffs(), kept.q_marker_imu.coeffs());
  EXPECT_EQ(taken.gyro_bias_rad_s, kept.gyro_bias_rad_s);
  EXPECT_EQ(taken.time_offset_s, kept.time_offset_s);
  EXPECT_EQ(taken.diagnostics.cluster_fit_rms_m, kept.diagnostics.cluster_fit_rms_m);
  EXPECT_EQ(given.frames(), 0u);
  EXPECT_EQ(given.positions_world_m.capacity(), 0u);
}

TEST(Calibrate, NoiseFreeWithDifferentRatesAndJitter) {
  SimulationOptions s = noise_free(4);
  s.imu_rate_hz = 1000.0;
  s.optical_rate_hz = 100.0;
  s.optical_time_jitter_s = 0.0005;
  const Outcome a = run_pipeline(s);
  EXPECT_LT(a.error_deg.norm(), 1e-6);
  s.imu_rate_hz = 400.0;  // gyro slower than the cameras
  s.optical_rate_hz = 500.0;
  s.optical_time_jitter_s = 0.0002;
  const Outcome b = run_pipeline(s);
  EXPECT_LT(b.error_deg.norm(), 1e-5);
}

// Cramér-Rao bound for the gyro-noise-only case: sigma^2 (sum J^T J)^-1 over the gyro samples,
// J = [-R^T [w_marker]x, -I], with the true rates.
Vector3d cramer_rao_std_deg(const SimulationOptions& sim, const Quaterniond& q_marker_imu) {
  const SimulatedMotion motion(sim);
  const Matrix3d rt = q_marker_imu.toRotationMatrix().transpose();
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  const double sigma = sim.gyro_noise_density * std::sqrt(sim.imu_rate_hz);
  for (int k = 0; k <= static_cast<int>(sim.duration_s * sim.imu_rate_hz); ++k) {
    Eigen::Matrix<double, 3, 6> j;
    j.leftCols<3>() = -rt * skew(motion.omega_marker(k / sim.imu_rate_hz));
    j.rightCols<3>() = -Matrix3d::Identity();
    info += j.transpose() * j / (sigma * sigma);
  }
  const Eigen::Matrix<double, 6, 6> cov = info.inverse();
  return Vector3d(std::sqrt(cov(0, 0)), std::sqrt(cov(1, 1)), std::sqrt(cov(2, 2))) * 180.0 / M_PI;
}

TEST(Calibrate, GyroNoiseOnlyIsWithinThreeTimesCramerRao) {
  double sum_sq = 0;
  int n = 0;
  for (std::uint64_t seed = 10; seed < 18; ++seed) {
    SimulationOptions s;
    s.seed = seed;
    s.duration_s = 30.0;
    s.marker_noise_m = 0.0;
    s.gyro_noise_density = 2e-3;  // a noisy gyro, so that its noise is what limits
    const Outcome r = run_pipeline(s);
    ASSERT_TRUE(r.result.usable) << r.result.message;
    const Vector3d bound = cramer_rao_std_deg(s, r.rec.truth.q_marker_imu);
    for (int i = 0; i < 3; ++i) {
      const double z = r.error_deg[i] / bound[i];
      EXPECT_LT(std::abs(z), 5.0) << "seed " << seed << " axis " << i;
      sum_sq += z * z;
      ++n;
      // The reported sigma agrees with the bound when the gyro is all the noise there is.
      EXPECT_NEAR(r.result.rotation_std_deg[i] / bound[i], 1.0, 0.6);
    }
  }
  const double rms_z = std::sqrt(sum_sq / n);
  EXPECT_LT(rms_z, 3.0);
  std::printf("gyro noise only: RMS error / Cramér-Rao std = %.2f over %d axis estimates\n", rms_z, n);
}

// The bands are sized from the seed count: with n seeds the ratio of RMS sigma to RMS error
// scatters by about 1/sqrt(2n) (0.10 per axis for 48 seeds, 0.06 pooled over the three axes; the pooled band is [0.85, 1.15]),
// so a sigma 1.3x too large or too small fails (the bands are 2.5 of those scatters wide).
TEST(Calibrate, MarkerNoiseReportedSigmaIsHonest) {
  const int seeds = 48;
  Vector3d sum_err_sq = Vector3d::Zero(), sum_sigma_sq = Vector3d::Zero();
  double bias_err_sq = 0, bias_sigma_sq = 0, offset_err_sq = 0, offset_sigma_sq = 0;
  double cr_ratio = 0;
  int outside_3d = 0;
  for (int i = 0; i < seeds; ++i) {
    SimulationOptions s;  // realistic defaults: 0.3 mm marker noise, MEMS gyro, 1000/200 Hz
    s.seed = 100 + static_cast<std::uint64_t>(i);
    s.duration_s = 30.0;
    const Outcome r = run_pipeline(s);
    ASSERT_TRUE(r.result.usable) << r.result.message;
    // The 3-D rotation error against the full covariance. The covariance is estimated from the
    // residuals (about 110 effective degrees of freedom at 30 s), so the squared distance follows
    // Hotelling's T^2, not chi-squared: its 99.73 % point is about 14.9 (chi-squared: 14.16) and
    // its 99.99 % point about 23. At most 2 of 48 seeds beyond the first, none beyond the second.
    const Vector3d e_rad = r.error_deg * M_PI / 180.0;
    const Matrix3d cov = r.result.covariance.topLeftCorner<3, 3>();
    const double m2 = e_rad.dot(cov.ldlt().solve(e_rad));
    outside_3d += m2 > 14.9;
    if (m2 > 14.9) std::printf("seed %llu: squared Mahalanobis distance %.2f\n", static_cast<unsigned long long>(s.seed), m2);
    EXPECT_LT(m2, 23.0) << "seed " << s.seed;
    for (int k = 0; k < 3; ++k) {
      sum_err_sq[k] += r.error_deg[k] * r.error_deg[k];
      sum_sigma_sq[k] += r.result.rotation_std_deg[k] * r.result.rotation_std_deg[k];
      bias_err_sq += std::pow(r.result.gyro_bias_rad_s[k] - r.rec.truth.gyro_bias_rad_s[k], 2);
      bias_sigma_sq += std::pow(r.result.gyro_bias_std_rad_s[k], 2);
    }
    offset_err_sq += r.offset_error_s * r.offset_error_s;
    offset_sigma_sq += r.result.time_offset_std_s * r.result.time_offset_std_s;
    if (i == 0) cr_ratio = r.result.rotation_std_deg.norm() / cramer_rao_std_deg(s, r.rec.truth.q_marker_imu).norm();
  }
  EXPECT_LE(outside_3d, 2);
  for (int k = 0; k < 3; ++k) {
    const double ratio = std::sqrt(sum_sigma_sq[k] / sum_err_sq[k]);
    EXPECT_GT(ratio, 0.75) << "axis " << k;
    EXPECT_LT(ratio, 1.30) << "axis " << k;
    std::printf("axis %d: RMS error %.5f deg, RMS reported sigma %.5f deg (ratio %.2f)\n", k,
                std::sqrt(sum_err_sq[k] / seeds), std::sqrt(sum_sigma_sq[k] / seeds), ratio);
  }
  const double pooled = std::sqrt(sum_sigma_sq.sum() / sum_err_sq.sum());
  EXPECT_GT(pooled, 0.85);
  EXPECT_LT(pooled, 1.15);
  // The bias (pooled over its axes) and the offset, from both sides: an inflated sigma fails too.
  const double bias_ratio = std::sqrt(bias_sigma_sq / bias_err_sq);
  const double offset_ratio = std::sqrt(offset_sigma_sq / offset_err_sq);
  std::printf("pooled rotation ratio %.2f, bias %.2f, offset %.2f; 3-D beyond T^2 99.73 %%: %d of %d\n", pooled,
              bias_ratio, offset_ratio, outside_3d, seeds);
  EXPECT_GT(bias_ratio, 0.85);
  EXPECT_LT(bias_ratio, 1.25);
  EXPECT_GT(offset_ratio, 0.75);
  EXPECT_LT(offset_ratio, 1.35);
  // Optical noise dominates: the gyro-only bound is far too optimistic.
  EXPECT_GT(cr_ratio, 3.0);
  std::printf("reported sigma / gyro-only Cramér-Rao std: %.1f\n", cr_ratio);
}

TEST(Calibrate, PaperMethodRecoversRichMotion) {
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    SimulationOptions s;
    s.seed = seed;
    s.duration_s = 30.0;
    const Outcome r = run_pipeline(s, Method::paper);
    ASSERT_TRUE(r.result.usable) << r.result.message;
    EXPECT_EQ(r.result.method, Method::paper);
    EXPECT_LT(r.error_deg.norm(), 0.5) << "seed " << seed;
    EXPECT_GT(r.result.diagnostics.linear_fit_condition_number, 1.0);
    const Outcome noiseless = run_pipeline(noise_free(seed), Method::paper);
    EXPECT_LT(noiseless.error_deg.norm(), 0.2);
  }
}

TEST(Calibrate, DefaultBeatsPaperUnderRealisticNoise) {
  double err_default = 0, err_paper = 0;
  for (std::uint64_t seed = 40; seed < 48; ++seed) {
    SimulationOptions s;
    s.seed = seed;
    s.duration_s = 30.0;
    err_default += run_pipeline(s).error_deg.squaredNorm();
    err_paper += run_pipeline(s, Method::paper).error_deg.squaredNorm();
  }
  EXPECT_LT(err_default, 0.25 * err_paper);
}

TEST(Calibrate, WalkingAndDifferentRatesWork) {
  struct Case {
    MotionKind motion;
    double imu_hz, optical_hz;
  };
  for (const Case c : {Case{MotionKind::walking, 1000.0, 100.0}, Case{MotionKind::rich, 100.0, 250.0}}) {
    SimulationOptions s;
    s.seed = 7;
    s.motion = c.motion;
    s.imu_rate_hz = c.imu_hz;
    s.optical_rate_hz = c.optical_hz;
    const Outcome r = run_pipeline(s);
    ASSERT_TRUE(r.result.usable) << r.result.message;
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::abs(r.error_deg[k]), 4.0 * r.result.rotation_std_deg[k]) << motion_name(c.motion) << " axis " << k;
    }
  }
}

TEST(Calibrate, SingleAxisMotionIsFlaggedAndNamesTheAxis) {
  for (Method method : {Method::standard, Method::paper}) {
    SimulationOptions s;
    s.seed = 5;
    s.motion = MotionKind::single_axis;
    s.duration_s = 30.0;
    const Outcome r = run_pipeline(s, method);
    EXPECT_FALSE(r.result.usable);
    EXPECT_EQ(r.result.status, Status::degenerate_motion) << r.result.message;
    EXPECT_NE(r.result.message.find("cannot be determined"), std::string::npos);
    // The axis named is the motion's axis (in marker coordinates).
    const Vector3d motion_axis = SimulatedMotion(s).omega_marker(1.234).normalized();
    EXPECT_GT(std::abs(r.result.diagnostics.excitation.axes_marker.col(0).dot(motion_axis)), std::cos(2.0 * M_PI / 180.0));
    EXPECT_LT(r.result.diagnostics.excitation.ratio, 0.03);
  }
}

TEST(Calibrate, TooLittleOverlapIsInsufficientData) {
  SimulationOptions s = noise_free(1);
  s.duration_s = 5.0;
  SimulatedRecording rec = simulate(s);
  CalibrationOptions o;
  o.estimate_time_offset = false;
  o.time_offset_s = 100.0;  // optical clock far from the IMU's: no overlap
  const CalibrationResult r = calibrate(rec.imu, rec.orientation, o);
  EXPECT_FALSE(r.usable);
  EXPECT_EQ(r.status, Status::insufficient_data);
}

TEST(Calibrate, InvalidOptionsThrowBeforeWork) {
  CalibrationOptions o;
  o.rates.window_s = -1.0;
  EXPECT_THROW(calibrate(ImuSeries{}, OrientationSeries{}, o), OptionsError);
}

}  // namespace
}  // namespace imualign
