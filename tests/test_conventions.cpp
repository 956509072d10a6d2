// Convention mistakes are caught from the data, never silently wrong.
#include "conventions.h"

#include "imualign/calibrate.h"
#include "imualign/errors.h"
#include "simulate.h"
#include "test_util.h"

namespace imualign {
namespace {

SimulatedRecording recording(std::uint64_t seed = 1) {
  SimulationOptions s;
  s.seed = seed;
  s.duration_s = 40.0;
  s.optical_rate_hz = 100.0;
  s.imu_rate_hz = 200.0;
  s.time_offset_s = 0.1;
  return simulate(s);
}

template <class F>
std::string convention_error(F&& f) {
  try {
    f();
  } catch (const ConventionError& e) {
    return e.what();
  }
  return "";
}

TEST(Conventions, CorrectDataPassWithOneQuickFit) {
  const SimulatedRecording rec = recording();
  const ConventionCheck c = check_conventions(rec.imu, rec.orientation, false);
  EXPECT_FALSE(c.mistake);
  EXPECT_GT(c.hypotheses[0].explained, 0.99);
  EXPECT_TRUE(std::isnan(c.hypotheses[1].explained));  // not needed
}

TEST(Conventions, GyroInDegreesPerSecondIsNamed) {
  SimulatedRecording rec = recording(2);
  for (auto& g : rec.imu.gyro_imu_rad_s) g *= 180.0 / M_PI;  // exported in deg/s, read as rad/s
  const std::string msg = convention_error([&] { calibrate(rec.imu, rec.orientation); });
  EXPECT_NE(msg.find("deg/s"), std::string::npos) << msg;
  EXPECT_NE(msg.find("--gyro-unit deg/s"), std::string::npos) << msg;
  CalibrationOptions o;
  o.conventions = ConventionMode::fix;
  const CalibrationResult r = calibrate(rec.imu, rec.orientation, o);
  ASSERT_TRUE(r.usable) << r.message;
  EXPECT_LT(test::rotation_error_deg(r.q_marker_imu, rec.truth.q_marker_imu), 0.05);
  bool said = false;
  for (const auto& w : r.warnings) said = said || w.find("applied --auto-conventions") != std::string::npos;
  EXPECT_TRUE(said);
}

TEST(Conventions, WrongQuaternionReadingsAreCaughtAndNeverGuessed) {
  // Scalar-last, or the inverse: both fit poorly as given, and their two fixes fit equally well
  // while giving results 90 deg apart, so the message names both and nothing is applied.
  for (int kind = 0; kind < 2; ++kind) {
    SimulatedRecording rec = recording(3 + static_cast<std::uint64_t>(kind));
    for (auto& q : rec.orientation.q_world_marker) {
      q = kind == 0 ? quat_from_wxyz(q.x(), q.y(), q.z(), q.w()) : Quaterniond(q.conjugate());
    }
    const std::string msg = convention_error([&] { calibrate(rec.imu, rec.orientation); });
    EXPECT_NE(msg.find("--quat-order xyzw"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--invert-quaternions"), std::string::npos) << msg;
    CalibrationOptions o;
    o.conventions = ConventionMode::fix;
    EXPECT_FALSE(convention_error([&] { calibrate(rec.imu, rec.orientation, o); }).empty());
    // Given the right flag, the answer is right.
    OrientationSeries fixed = rec.orientation;
    for (auto& q : fixed.q_world_marker) {
      q = kind == 0 ? quat_from_wxyz(q.z(), q.w(), q.x(), q.y()) : Quaterniond(q.conjugate());
    }
    const CalibrationResult r = calibrate(rec.imu, fixed);
    ASSERT_TRUE(r.usable) << r.message;
    EXPECT_LT(test::rotation_error_deg(r.q_marker_imu, rec.truth.q_marker_imu), 0.05);
  }
}

TEST(Conventions, MillimetresAreNamedAndCanBeFixed) {
  SimulatedRecording rec = recording(5);
  for (auto& p : rec.markers.positions_world_m) p *= 1000.0;  // mm read as m
  const std::string msg = convention_error([&] { calibrate_markers(rec.imu, rec.markers); });
  EXPECT_NE(msg.find("--marker-unit mm"), std::string::npos) << msg;
  CalibrationOptions o;
  o.conventions = ConventionMode::fix;
  const CalibrationResult r = calibrate_markers(rec.imu, rec.markers, o);
  ASSERT_TRUE(r.usable) << r.message;
  EXPECT_LT(r.diagnostics.cluster_fit_rms_m, 1e-3);
  EXPECT_LT(test::rotation_error_deg(r.q_marker_imu, rec.truth.q_marker_imu), 0.05);
}

TEST(Conventions, OffMeansNoCheck) {
  SimulatedRecording rec = recording(6);
  for (auto& g : rec.imu.gyro_imu_rad_s) g *= 180.0 / M_PI;
  CalibrationOptions o;
  o.conventions = ConventionMode::off;
  const CalibrationResult r = calibrate(rec.imu, rec.orientation, o);
  EXPECT_FALSE(r.usable);  // but the fit itself still refuses: a deg/s gyro fits nothing
  EXPECT_EQ(r.status, Status::poor_fit);
}

}  // namespace
}  // namespace imualign
