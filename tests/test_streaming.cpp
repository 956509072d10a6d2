// The live estimate (include/imualign/streaming.h, docs/math.md Eq. 50) against truth and against
// the batch calibration on the same recordings; arrival order, degenerate motion, bad samples.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "imualign/calibrate.h"
#include "imualign/errors.h"
#include "imualign/streaming.h"
#include "simulate.h"
#include "test_util.h"
#include "triad.h"

namespace imualign {
namespace {

struct Live {
  SimulationOptions sim;
  SimulatedRecording rec;
  OrientationSeries optical;  // from the noisy markers, as a user's cluster gives it
};

Live record(std::uint64_t seed, double duration_s, MotionKind motion = MotionKind::rich) {
  SimulationOptions s;
  s.seed = seed;
  s.duration_s = duration_s;
  s.motion = motion;
  s.time_offset_s = 0.25;
  Live live{s, simulate(s), {}};
  live.optical = cluster_orientation(live.rec.markers, {}).orientation;
  return live;
}

StreamingOptions options_for(const Live& live) {
  StreamingOptions o;
  o.time_offset_s = live.rec.truth.time_offset_s;
  return o;
}

// Feeds both streams in the order they would arrive on one clock, the optical frames `optical_lag_s`
// late (negative: the gyro late).
StreamingEstimate stream(const Live& live, const StreamingOptions& o, double optical_lag_s = 0.0) {
  StreamingCalibrator c(o);
  const ImuSeries& imu = live.rec.imu;
  std::size_t i = 0, k = 0;
  while (i < imu.size() || k < live.optical.size()) {
    // Arrival times on the optical clock.
    const double gyro_at = i < imu.size() ? imu.time_s[i] + o.time_offset_s : INFINITY;
    const double optical_at = k < live.optical.size() ? live.optical.time_s[k] + optical_lag_s : INFINITY;
    if (gyro_at <= optical_at) {
      c.add_gyro(imu.time_s[i], imu.gyro_imu_rad_s[i]);
      ++i;
    } else {
      c.add_orientation(live.optical.time_s[k], live.optical.q_world_marker[k]);
      ++k;
    }
  }
  return c.estimate();
}

Vector3d error_marker_rad(const Quaterniond& estimate, const Quaterniond& truth) {
  return so3_log(estimate * truth.conjugate());
}

TEST(Streaming, RecoversTheTruthWithinItsSigmaAndAgreesWithTheBatch) {
  const Live live = record(31, 30.0);
  const StreamingEstimate e = stream(live, options_for(live));
  ASSERT_TRUE(e.ok) << e.message;
  EXPECT_GT(e.windows, 250u);
  EXPECT_EQ(e.windows_dropped, 0u);
  const Vector3d err_deg = error_marker_rad(e.q_marker_imu, live.rec.truth.q_marker_imu) * 180.0 / M_PI;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(err_deg[i]), 3.0 * e.rotation_std_deg[i]) << "axis " << i;
    EXPECT_LT(std::abs(e.gyro_bias_rad_s[i] - live.rec.truth.gyro_bias_rad_s[i]), 3.0 * e.gyro_bias_std_rad_s[i]);
  }
  EXPECT_LT(err_deg.norm(), 0.1);
  // The batch on the same data, with the clock as the stream knows it.
  CalibrationOptions batch_options;
  batch_options.estimate_time_offset = false;
  batch_options.time_offset_s = live.rec.truth.time_offset_s;
  batch_options.clock_drift = DriftMode::off;
  const CalibrationResult batch = calibrate(live.rec.imu, live.optical, batch_options);
  ASSERT_TRUE(batch.usable) << batch.message;
  const Vector3d diff_deg = error_marker_rad(e.q_marker_imu, batch.q_marker_imu) * 180.0 / M_PI;
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(diff_deg[i]), 3.0 * e.rotation_std_deg[i]) << "axis " << i;
  // The batch is the more precise (overlapping windows, whitened); the stream's sigma says less.
  EXPECT_LT(batch.rotation_std_deg.maxCoeff(), e.rotation_std_deg.maxCoeff());
}

// Over seeds the reported sigma is honest: 90 estimates (20 rich recordings of 15 s, 10 walking of
// 30 s), so the RMS of error / sigma is known to about 8 % and the share within 1 sigma to about
// 5 points. Reached: 72 % / 100 % and RMS 0.93 on rich motion, 68 % / 100 % and 0.97 walking;
// with the lag-1 correlation ignored (o = 0, g = gamma0: the sigma twice too large) 93 % and 0.53.
TEST(Streaming, SigmaCoversTheErrorOverSeeds) {
  int within1 = 0, within3 = 0, total = 0;
  double sum_z2 = 0.0;
  for (std::uint64_t seed = 100; seed < 130; ++seed) {
    const Live live = seed < 120 ? record(seed, 15.0) : record(seed, 30.0, MotionKind::walking);
    const StreamingEstimate e = stream(live, options_for(live));
    ASSERT_TRUE(e.ok) << e.message;
    const Vector3d err_deg = error_marker_rad(e.q_marker_imu, live.rec.truth.q_marker_imu) * 180.0 / M_PI;
    for (int i = 0; i < 3; ++i) {
      const double z = err_deg[i] / e.rotation_std_deg[i];
      within1 += std::abs(z) <= 1.0;
      within3 += std::abs(z) <= 3.0;
      sum_z2 += z * z;
      ++total;
    }
  }
  const double rms_z = std::sqrt(sum_z2 / total);
  std::printf("streaming: %d of %d within 1 sigma, %d within 3 sigma, RMS z %.2f\n", within1, total, within3, rms_z);
  EXPECT_GE(within1, total * 55 / 100);
  EXPECT_LE(within1, total * 82 / 100);
  EXPECT_GE(within3, total * 97 / 100);
  EXPECT_LT(rms_z, 1.25);
  EXPECT_GT(rms_z, 0.75);
}

// The same samples give the same estimate, to the last bit, whichever stream arrives late.
TEST(Streaming, ArrivalOrderDoesNotMatter) {
  const Live live = record(32, 12.0);
  const StreamingOptions o = options_for(live);
  const StreamingEstimate a = stream(live, o, 0.0);
  const StreamingEstimate b = stream(live, o, 3.0);   // optical 3 s late
  const StreamingEstimate c = stream(live, o, -2.0);  // gyro 2 s late
  ASSERT_TRUE(a.ok) << a.message;
  for (const StreamingEstimate* x : {&b, &c}) {
    EXPECT_EQ(x->windows, a.windows);
    EXPECT_EQ(x->q_marker_imu.coeffs(), a.q_marker_imu.coeffs());
    EXPECT_EQ(x->gyro_bias_rad_s, a.gyro_bias_rad_s);
    EXPECT_EQ(x->rotation_std_deg, a.rotation_std_deg);
  }
  // Beyond max_latency_s, windows are dropped, and counted.
  StreamingOptions short_memory = o;
  short_memory.max_latency_s = 1.0;
  const StreamingEstimate d = stream(live, short_memory, -2.0);
  EXPECT_GT(d.windows_dropped, 0u);
  EXPECT_LT(d.windows, a.windows);
}

// Rotation about one fixed axis cannot determine the rotation about that axis: the weakest axis
// is it, and its sigma is far beyond the others (or there is no estimate).
TEST(Streaming, SingleAxisMotionNamesTheAxis) {
  const Live live = record(33, 20.0, MotionKind::single_axis);
  const StreamingEstimate e = stream(live, options_for(live));
  const Vector3d axis = SimulatedMotion(live.sim).omega_marker(3.7).normalized();
  EXPECT_GT(std::abs(e.weakest_axis_marker.dot(axis)), 0.99) << e.weakest_axis_marker.transpose();
  if (e.ok) {
    EXPECT_GT(e.weakest_axis_std_deg, 1.0);
    EXPECT_LT(e.excitation.ratio, 0.05);
  } else {
    EXPECT_NE(e.message.find("undetermined"), std::string::npos) << e.message;
  }
}

TEST(Streaming, TooFewWindowsGiveNoEstimateYet) {
  StreamingCalibrator c;
  const StreamingEstimate e = c.estimate();
  EXPECT_FALSE(e.ok);
  EXPECT_NE(e.message.find("0 windows so far"), std::string::npos) << e.message;
}

TEST(Streaming, BadSamplesAreNamedOrSkipped) {
  StreamingCalibrator c;
  c.add_gyro(0.0, Vector3d(0.1, 0.2, 0.3));
  try {
    c.add_gyro(0.0, Vector3d(0.1, 0.2, 0.3));
    FAIL() << "a repeated time was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "gyro stream");
    EXPECT_EQ(e.row(), 2);
    EXPECT_EQ(e.column(), 1);
  }
  c.add_orientation(0.0, Quaterniond::Identity());
  EXPECT_THROW(c.add_orientation(-1.0, Quaterniond::Identity()), InputError);
  EXPECT_THROW(c.add_orientation(NAN, Quaterniond::Identity()), InputError);
  // Missing samples are gaps, not errors.
  EXPECT_NO_THROW(c.add_gyro(0.001, Vector3d(NAN, 0.0, 0.0)));
  EXPECT_NO_THROW(c.add_orientation(0.01, Quaterniond(0.0, 0.0, 0.0, 0.0)));
  StreamingOptions bad;
  bad.window_s = 0.0;
  EXPECT_THROW(StreamingCalibrator{bad}, OptionsError);
}

// A gap in the gyro leaves out the windows across it and nothing else.
TEST(Streaming, GyroGapsDropOnlyTheWindowsAcrossThem) {
  Live live = record(34, 10.0);
  const StreamingOptions o = options_for(live);
  const StreamingEstimate full = stream(live, o);
  for (std::size_t i = 4000; i < 4300; ++i) live.rec.imu.gyro_imu_rad_s[i] = Vector3d::Constant(NAN);
  const StreamingEstimate gap = stream(live, o);
  ASSERT_TRUE(gap.ok) << gap.message;
  EXPECT_GE(full.windows - gap.windows, 3u);
  EXPECT_LE(full.windows - gap.windows, 5u);
  EXPECT_EQ(gap.windows_dropped, full.windows - gap.windows);
}

}  // namespace
}  // namespace imualign
