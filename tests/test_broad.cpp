// Real recordings: BROAD trials (CC BY 4.0, ../shared/data/datasets/broad/SOURCES.md) with a
// known rotation, clock offset and bias applied, recovered. Skipped when the data are absent.
#include <filesystem>

#include "imualign/calibrate.h"
#include "imualign/errors.h"
#include "io/broad_hdf5.h"
#include "test_util.h"

namespace imualign {
namespace {

const std::string kBroad = std::string(IMUALIGN_SHARED_DATA) + "/datasets/broad/";

class Broad : public ::testing::TestWithParam<const char*> {};

TEST_P(Broad, RecoversAnAppliedRotationOffsetAndBias) {
  const std::string path = kBroad + GetParam() + ".hdf5";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path << " (../shared/data is not here)";
  const BroadRecording raw = read_broad_hdf5(path);
  ASSERT_GT(raw.imu.size(), 10000u);
  // Every trial holds the accelerometer and magnetometer too (io/test_broad_hdf5.cpp checks values).
  ASSERT_EQ(raw.imu.acc_imu_m_s2.size(), raw.imu.size());
  ASSERT_EQ(raw.imu.mag_imu.size(), raw.imu.size());
  // The dataset's optical orientation is of the IMU frame already: near identity.
  const CalibrationResult base = calibrate(raw.imu, raw.orientation);
  ASSERT_TRUE(base.usable) << base.status << ": " << base.message;
  EXPECT_LT(angle_between(base.q_marker_imu, Quaterniond::Identity()) * 180.0 / M_PI, 0.5);
  EXPECT_LT(base.residual_rms_rad_s, 0.05);

  // Apply: q_marker_imu = qa (opt_quat ⊗ qa*), t_optical shifted by +0.8765 s, a gyro bias.
  const Quaterniond qa = quat_from_wxyz(0.8, 0.2, -0.4, 0.4).normalized();
  const Vector3d added_bias(0.01, -0.02, 0.015);
  const double added_offset = 0.8765;
  ImuSeries imu = raw.imu;
  for (auto& g : imu.gyro_imu_rad_s) g += added_bias;
  OrientationSeries opt = raw.orientation;
  for (auto& t : opt.time_s) t += added_offset;
  for (auto& q : opt.q_world_marker) {
    if (!is_missing(q)) q = q * qa.conjugate();
  }
  const CalibrationResult r = calibrate(imu, opt);
  ASSERT_TRUE(r.usable) << r.status << ": " << r.message;
  const Quaterniond expected = qa * base.q_marker_imu;
  EXPECT_LT(angle_between(r.q_marker_imu, expected) * 180.0 / M_PI, 0.02) << GetParam();
  EXPECT_LT(angle_between(r.q_marker_imu, qa) * 180.0 / M_PI, 0.5);
  EXPECT_NEAR(r.time_offset_s, base.time_offset_s + added_offset, 0.3e-3);
  EXPECT_LT((r.gyro_bias_rad_s - (base.gyro_bias_rad_s + added_bias)).norm(), 2e-4);
  std::printf("%s: offset %.3f ms (raw %.3f ms), rotation %.4f deg from qa * raw estimate\n", GetParam(),
              r.time_offset_s * 1e3, base.time_offset_s * 1e3,
              angle_between(r.q_marker_imu, expected) * 180.0 / M_PI);
}

INSTANTIATE_TEST_SUITE_P(Trials, Broad,
                         ::testing::Values("02_undisturbed_slow_rotation_B", "07_undisturbed_fast_rotation_B",
                                           "09_undisturbed_fast_rotation_with_breaks_B",
                                           "16_undisturbed_fast_translation_B", "25_disturbed_tapping_B",
                                           "33_disturbed_attached_magnet_2cm"));

// Eqs. (63)-(65a) on real data: BROAD's rigid-body origin (opt_pos) gives the accelerations. On
// every trial the accelerometer agrees with the gyro (chi2), moves the rotation by less than the
// gyro's 3 sigma, and finds one lever arm: the same IMU in the same case throughout.
TEST(BroadAccelerometer, AgreesWithTheGyroAndFindsOneLeverArm) {
  std::vector<Vector3d> arms;
  for (const char* trial : {"02_undisturbed_slow_rotation_B", "07_undisturbed_fast_rotation_B",
                            "09_undisturbed_fast_rotation_with_breaks_B", "11_undisturbed_slow_translation_B",
                            "16_undisturbed_fast_translation_B", "25_disturbed_tapping_B",
                            "33_disturbed_attached_magnet_2cm"}) {
    const std::string path = kBroad + trial + ".hdf5";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path << " (../shared/data is not here)";
    const BroadRecording raw = read_broad_hdf5(path, false, BroadStreams::both, true);
    ASSERT_EQ(raw.orientation.origin_world_m.size(), raw.orientation.size()) << trial;
    CalibrationOptions on;
    on.accelerometer.mode = AccelerometerMode::on;
    const CalibrationResult r = calibrate(raw.imu, raw.orientation, on);
    ASSERT_TRUE(r.usable) << trial << ": " << r.message;
    const AccelerometerFit& f = r.accelerometer;
    ASSERT_EQ(f.status, "used") << trial << ": " << f.message;
    EXPECT_EQ(f.consistency_dof, 3) << trial;
    EXPECT_LT(f.consistency_chi2, 16.3) << trial << " (p 0.001 on 3 dof)";
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT(std::abs(f.rotation_change_deg[i]), 3.0 * f.rotation_std_deg_gyro[i]) << trial << " axis " << i;
      EXPECT_LE(r.rotation_std_deg[i], f.rotation_std_deg_gyro[i] * (1 + 1e-9)) << trial;
    }
    EXPECT_LT(f.lever_arm_std_m.maxCoeff(), 0.01) << trial;
    arms.push_back(f.lever_arm_marker_m);
    // auto: these trials rotate richly, the accelerometer narrows nothing by 10 %, the gyro's result stands.
    const CalibrationResult a = calibrate(raw.imu, raw.orientation);
    EXPECT_EQ(a.accelerometer.status, "not_needed") << trial << ": " << a.accelerometer.message;
    CalibrationOptions off;
    off.accelerometer.mode = AccelerometerMode::off;
    const CalibrationResult g = calibrate(raw.imu, raw.orientation, off);
    EXPECT_EQ(a.q_marker_imu.coeffs(), g.q_marker_imu.coeffs()) << trial;
    EXPECT_EQ(a.gyro_bias_rad_s, g.gyro_bias_rad_s) << trial;
    EXPECT_EQ(a.covariance, g.covariance) << trial;
    EXPECT_FALSE(a.diagnostics.observability.accelerometer);
    EXPECT_TRUE(r.diagnostics.observability.accelerometer);
  }
  Vector3d mean = Vector3d::Zero();
  for (const Vector3d& v : arms) mean += v / static_cast<double>(arms.size());
  for (const Vector3d& v : arms) EXPECT_LT((v - mean).norm(), 0.005) << v.transpose() << " against " << mean.transpose();
  std::printf("BROAD lever arm (cm): %.2f %.2f %.2f over %zu trials\n", 100 * mean.x(), 100 * mean.y(), 100 * mean.z(),
              arms.size());
}

}  // namespace
}  // namespace imualign
