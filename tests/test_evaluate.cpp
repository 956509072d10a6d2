// imualign evaluate's metrics (docs/math.md Eqs. 51-55): the error angles, the reference through
// the calibration and the clock, gaps, segments, the heading offset, the propagated 1-sigma, and
// BROAD's published Madgwick results reproduced from its raw trials.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "../tools/madgwick.h"
#include "imualign/evaluate.h"
#include "imualign/io/load.h"
#include "mat5.h"
#include "test_util.h"

namespace imualign {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

Quaterniond about(const Vector3d& axis, double angle_rad) {
  return Quaterniond(Eigen::AngleAxisd(angle_rad, axis.normalized()));
}

TEST(Evaluate, ErrorAnglesSplitHeadingFromInclination) {
  const Quaterniond ref = about(Vector3d(0.3, -1.0, 0.4), 0.8);
  // A heading error (about the earth's z, applied on the left) is heading alone.
  ErrorAngles e = error_angles(about(Vector3d::UnitZ(), 10 * kDeg) * ref, ref);
  EXPECT_NEAR(e.total_rad / kDeg, 10.0, 1e-9);
  EXPECT_NEAR(e.heading_rad / kDeg, 10.0, 1e-9);
  EXPECT_NEAR(e.inclination_rad / kDeg, 0.0, 1e-6);
  // A tilt about a horizontal earth axis is inclination alone.
  e = error_angles(about(Vector3d(1.0, 2.0, 0.0), 7 * kDeg) * ref, ref);
  EXPECT_NEAR(e.total_rad / kDeg, 7.0, 1e-9);
  EXPECT_NEAR(e.heading_rad / kDeg, 0.0, 1e-6);
  EXPECT_NEAR(e.inclination_rad / kDeg, 7.0, 1e-9);
  // The same error applied on the right (in IMU axes) is not heading: the frame matters.
  e = error_angles(ref * about(Vector3d::UnitZ(), 10 * kDeg), ref);
  EXPECT_NEAR(e.total_rad / kDeg, 10.0, 1e-9);
  EXPECT_GT(e.inclination_rad / kDeg, 1.0);
  // Signs of either quaternion do not matter; heading then inclination compose to the total.
  const Quaterniond both = about(Vector3d::UnitZ(), 20 * kDeg) * about(Vector3d::UnitX(), 15 * kDeg);
  Quaterniond minus = both * ref;
  minus.coeffs() *= -1.0;
  e = error_angles(minus, ref);
  EXPECT_NEAR(e.heading_rad / kDeg, 20.0, 1e-9);
  EXPECT_NEAR(e.inclination_rad / kDeg, 15.0, 1e-9);
  EXPECT_NEAR(std::cos(e.total_rad / 2), std::cos(10 * kDeg) * std::cos(7.5 * kDeg), 1e-12);
}

// A smooth optical orientation at 100 Hz over 20 s, frames 500-509 untracked.
OrientationSeries optical_series() {
  OrientationSeries o;
  for (int i = 0; i < 2000; ++i) {
    const double t = 0.01 * i;
    o.time_s.push_back(t);
    const Vector3d phi(0.9 * std::sin(0.7 * t), 0.5 * std::sin(1.1 * t + 0.3), 1.2 * std::sin(0.4 * t + 1.0));
    o.q_world_marker.push_back(i >= 500 && i < 510 ? missing_quat() : so3_exp(phi));
  }
  return o;
}

Quaterniond optical_at(double t) {
  const Vector3d phi(0.9 * std::sin(0.7 * t), 0.5 * std::sin(1.1 * t + 0.3), 1.2 * std::sin(0.4 * t + 1.0));
  return so3_exp(phi);
}

ReferenceAlignment some_alignment() {
  ReferenceAlignment a;
  a.q_marker_imu = about(Vector3d(1, 2, 3), 0.7);
  a.q_earth_world = about(Vector3d(0.1, -0.2, 1.0), 0.5);
  a.time_offset_s = 0.0337;
  a.clock_drift_ppm = 40.0;
  a.clock_reference_time_s = 10.0;
  return a;
}

// An estimate on the IMU clock at 250 Hz: the true reference turned by a constant earth-frame error.
OrientationSeries estimate_series(const ReferenceAlignment& a, const Quaterniond& error, double t0 = 0.0, double t1 = 19.9) {
  OrientationSeries e;
  for (double t = t0; t <= t1; t += 0.004) {
    e.time_s.push_back(t);
    e.q_world_marker.push_back(error * a.q_earth_world * optical_at(optical_time_s(a, t)) * a.q_marker_imu);
  }
  return e;
}

TEST(Evaluate, ClockModelIsEq34) {
  const ReferenceAlignment a = some_alignment();
  const double t_imu = 15.0;
  const double t_opt = optical_time_s(a, t_imu);
  const double delta = a.clock_drift_ppm * 1e-6;
  EXPECT_NEAR(t_imu, t_opt - a.time_offset_s - delta * (t_opt - a.clock_reference_time_s), 1e-13);
  EXPECT_NEAR(optical_time_s(a, a.clock_reference_time_s - a.time_offset_s), a.clock_reference_time_s, 1e-12);
}

TEST(Evaluate, RecoversAConstantErrorThroughCalibrationAndClock) {
  const ReferenceAlignment a = some_alignment();
  const Quaterniond error = about(Vector3d::UnitZ(), 3 * kDeg) * about(Vector3d::UnitY(), 2 * kDeg);
  const EvaluationResult r = evaluate_orientation(estimate_series(a, error), optical_series(), a);
  ASSERT_TRUE(r.ok) << r.message;
  // Slerp between 100 Hz frames of a smooth motion: within 0.01 deg of the exact reference.
  EXPECT_NEAR(r.all.heading_rmse_deg, 3.0, 0.01);
  EXPECT_NEAR(r.all.inclination_rmse_deg, 2.0, 0.01);
  EXPECT_NEAR(r.all.total_rmse_deg, error_angles(error, Quaterniond::Identity()).total_rad / kDeg, 0.01);
  // The frames around the gap give no reference; every other sample is compared.
  EXPECT_GT(r.in_gaps, 20u);
  EXPECT_LT(r.in_gaps, 30u);
  EXPECT_EQ(r.compared + r.in_gaps + r.outside, r.time_s.size());
  // A wrong clock offset, rotation or world frame shows as error.
  for (int k = 0; k < 3; ++k) {
    ReferenceAlignment b = a;
    if (k == 0) b.time_offset_s += 0.05;
    if (k == 1) b.q_marker_imu = a.q_marker_imu * about(Vector3d::UnitX(), 2 * kDeg);
    if (k == 2) b.q_earth_world = about(Vector3d::UnitZ(), 2 * kDeg) * a.q_earth_world;
    const EvaluationResult w = evaluate_orientation(estimate_series(a, Quaterniond::Identity()), optical_series(), b);
    EXPECT_GT(w.all.total_rmse_deg, 1.0) << k;
    if (k == 2) {
      EXPECT_NEAR(w.all.heading_rmse_deg, 2.0, 0.01);
    }
  }
}

TEST(Evaluate, ExactAtTheOpticalFramesAndNeverAcrossAGap) {
  ReferenceAlignment a;  // identity, the estimate on the optical instants
  const OrientationSeries optical = optical_series();
  OrientationSeries estimate = optical;
  for (auto& q : estimate.q_world_marker) {
    if (!is_missing(q)) q = about(Vector3d::UnitX(), 1 * kDeg) * q;
  }
  estimate.q_world_marker[500] = optical.q_world_marker[499];  // an estimate where the optics saw nothing
  const EvaluationResult r = evaluate_orientation(estimate, optical, a);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.in_gaps, 10u);
  EXPECT_EQ(r.compared, 1990u);
  EXPECT_NEAR(r.all.total_rmse_deg, 1.0, 1e-9);
  EXPECT_NEAR(r.all.total_max_deg, 1.0, 1e-9);
  EXPECT_TRUE(std::isnan(r.total_deg[500]));
}

TEST(Evaluate, MovementMaskSegmentsAndOverlap) {
  const ReferenceAlignment a = some_alignment();
  // Error 1 deg about x for t < 10 s, 4 deg after.
  OrientationSeries e = estimate_series(a, Quaterniond::Identity());
  for (std::size_t i = 0; i < e.size(); ++i) {
    e.q_world_marker[i] = about(Vector3d::UnitX(), (e.time_s[i] < 10.0 ? 1.0 : 4.0) * kDeg) * e.q_world_marker[i];
  }
  const OrientationSeries o = optical_series();
  std::vector<std::uint8_t> moving(o.size(), 0);
  for (std::size_t i = 1200; i < 1900; ++i) moving[i] = 1;  // optical 12-19 s
  const std::vector<EvaluationSegment> segments = {{"first", 1.0, 9.0}, {"second", 11.0, 19.0}, {"none", 30.0, 31.0}};
  const EvaluationResult r = evaluate_orientation(e, o, a, moving, segments);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(r.movement_mask_given);
  EXPECT_NEAR(r.movement_phase.inclination_rmse_deg, 4.0, 0.01);
  EXPECT_NEAR(r.segments[0].figures.total_rmse_deg, 1.0, 0.01);
  EXPECT_NEAR(r.segments[1].figures.total_rmse_deg, 4.0, 0.01);
  EXPECT_EQ(r.segments[2].figures.samples, 0u);
  EXPECT_NEAR(r.all.total_rmse_deg, std::sqrt((1.0 + 16.0) / 2.0), 0.05);
  EXPECT_THROW(evaluate_orientation(e, o, a, std::vector<std::uint8_t>(5, 1)), OptionsError);
  EXPECT_THROW(evaluate_orientation(e, o, a, {}, {{"back", 5.0, 4.0}}), OptionsError);
  // No overlap at all: not ok, and says why.
  ReferenceAlignment late = a;
  late.time_offset_s = 100.0;
  const EvaluationResult none = evaluate_orientation(e, o, late);
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.message.find("does not overlap"), std::string::npos) << none.message;
}

TEST(Evaluate, HeadingOffsetRemovalLeavesInclination) {
  const ReferenceAlignment a = some_alignment();
  const Quaterniond error = about(Vector3d::UnitZ(), 25 * kDeg) * about(Vector3d(1, 1, 0), 3 * kDeg);
  const OrientationSeries e = estimate_series(a, error);
  const EvaluationResult kept = evaluate_orientation(e, optical_series(), a);
  EXPECT_NEAR(kept.all.heading_rmse_deg, 25.0, 0.01);
  ASSERT_FALSE(kept.warnings.empty());  // a constant heading error is named
  EXPECT_NE(kept.warnings.back().find("heading error is nearly constant"), std::string::npos);
  EvaluationOptions six_d;
  six_d.remove_heading_offset = true;
  const EvaluationResult removed = evaluate_orientation(e, optical_series(), a, {}, {}, six_d);
  EXPECT_NEAR(removed.heading_offset_removed_deg, 25.0, 0.01);
  EXPECT_LT(removed.all.heading_rmse_deg, 0.01);
  EXPECT_NEAR(removed.all.inclination_rmse_deg, kept.all.inclination_rmse_deg, 1e-9);
  EXPECT_NEAR(removed.all.inclination_rmse_deg, 3.0, 0.01);
  // A world frame whose heading is free cannot judge heading: refused unless it is removed.
  ReferenceAlignment free = a;
  free.heading_free = true;
  EXPECT_THROW(evaluate_orientation(e, optical_series(), free), OptionsError);
  EXPECT_TRUE(evaluate_orientation(e, optical_series(), free, {}, {}, six_d).ok);
}

// Eq. (55): the propagated 1-sigma against the spread of the RMSE over alignments drawn from the
// covariance (seeded).
TEST(Evaluate, PropagatedSigmaMatchesTheSpreadOverDrawnCalibrations) {
  ReferenceAlignment a = some_alignment();
  Eigen::Matrix<double, 8, 8> c = Eigen::Matrix<double, 8, 8>::Zero();
  c.diagonal() << std::pow(0.3 * kDeg, 2), std::pow(0.2 * kDeg, 2), std::pow(0.5 * kDeg, 2), std::pow(0.002, 2),
      std::pow(5e-6, 2), std::pow(0.2 * kDeg, 2), std::pow(0.3 * kDeg, 2), std::pow(1.0 * kDeg, 2);
  c(0, 2) = c(2, 0) = 0.5 * std::sqrt(c(0, 0) * c(2, 2));
  c(7, 1) = c(1, 7) = -0.6 * std::sqrt(c(1, 1) * c(7, 7));  // the world frame's heading against the rotation
  a.covariance = c;
  // The estimate: the truth turned by an error that varies, so that the RMSE moves smoothly.
  OrientationSeries e = estimate_series(a, Quaterniond::Identity());
  for (std::size_t i = 0; i < e.size(); ++i) {
    const double t = e.time_s[i];
    e.q_world_marker[i] = about(Vector3d(std::sin(t), std::cos(0.3 * t), 0.5), 2 * kDeg) * e.q_world_marker[i];
  }
  const OrientationSeries o = optical_series();
  const EvaluationResult r = evaluate_orientation(e, o, a);
  ASSERT_TRUE(r.ok);
  EXPECT_GT(r.all.total_rmse_std_deg, 0.01);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n01;
  const Eigen::Matrix<double, 8, 8> l = c.llt().matrixL();
  EvaluationOptions fast;
  fast.propagate_uncertainty = false;
  double sum = 0.0, sum2 = 0.0, sum_i = 0.0, sum_i2 = 0.0;
  const int draws = 200;
  for (int k = 0; k < draws; ++k) {
    Eigen::Matrix<double, 8, 1> z;
    for (int i = 0; i < 8; ++i) z[i] = n01(rng);
    const Eigen::Matrix<double, 8, 1> d = l * z;
    ReferenceAlignment b = a;
    b.q_marker_imu = so3_exp(d.head<3>()) * a.q_marker_imu;
    b.time_offset_s += d[3];
    b.clock_drift_ppm += d[4] * 1e6;
    b.q_earth_world = so3_exp(d.tail<3>()) * a.q_earth_world;
    const EvaluationResult s = evaluate_orientation(e, o, b, {}, {}, fast);
    sum += s.all.total_rmse_deg;
    sum2 += s.all.total_rmse_deg * s.all.total_rmse_deg;
    sum_i += s.all.inclination_rmse_deg;
    sum_i2 += s.all.inclination_rmse_deg * s.all.inclination_rmse_deg;
  }
  const double sd = std::sqrt(sum2 / draws - std::pow(sum / draws, 2));
  const double sd_i = std::sqrt(sum_i2 / draws - std::pow(sum_i / draws, 2));
  EXPECT_NEAR(r.all.total_rmse_std_deg / sd, 1.0, 0.2) << r.all.total_rmse_std_deg << " vs " << sd;
  EXPECT_NEAR(r.all.inclination_rmse_std_deg / sd_i, 1.0, 0.2) << r.all.inclination_rmse_std_deg << " vs " << sd_i;
}

// ---- BROAD: the published Madgwick RMSE, reproduced from the raw trials -------------------------

OrientationSeries run_madgwick(const ImuSeries& imu, double beta, double rate_hz) {
  imualign_tools::Madgwick filter(beta, rate_hz);
  filter.set_state(imualign_tools::Madgwick::initial_state(imu.acc_imu_m_s2[0], imu.mag_imu[0]));
  OrientationSeries out;
  out.time_s = imu.time_s;
  out.q_world_marker.reserve(imu.size());
  for (std::size_t i = 0; i < imu.size(); ++i) {
    filter.update(imu.gyro_imu_rad_s[i], imu.acc_imu_m_s2[i], imu.mag_imu[i]);
    out.q_world_marker.push_back(imualign_tools::Madgwick::to_enu(filter.state()));
  }
  return out;
}

TEST(EvaluateBroad, ReproducesThePublishedMadgwickErrors) {
  const std::string dir = std::string(IMUALIGN_SHARED_DATA) + "/datasets/broad/";
  if (!std::filesystem::exists(dir + "example_results/results_madgwick.mat")) {
    GTEST_SKIP() << "no " << dir << "example_results/results_madgwick.mat (../shared/data is not here)";
  }
  const mat5::Variables published = mat5::read(dir + "example_results/results_madgwick.mat");
  const std::vector<double>& betas = published.at("param_values.beta");
  ASSERT_EQ(betas.size(), 30u);
  for (const char* trial : {"02_undisturbed_slow_rotation_B", "07_undisturbed_fast_rotation_B",
                            "16_undisturbed_fast_translation_B", "33_disturbed_attached_magnet_2cm"}) {
    const std::string file = dir + trial + ".hdf5";
    const LoadedImu imu = load_imu(file);
    const LoadedOptical optical = load_optical(file);
    ASSERT_FALSE(optical.optical.movement.empty());
    const double rate_hz = 1.0 / (imu.imu.time_s[1] - imu.imu.time_s[0]);
    for (std::size_t k : {std::size_t{0}, std::size_t{11}, std::size_t{29}}) {  // beta 0.01, 0.12, 0.30
      const OrientationSeries estimate = run_madgwick(imu.imu, betas[k], rate_hz);
      const EvaluationResult r =
          evaluate_orientation(estimate, optical.optical.orientation, ReferenceAlignment{}, optical.optical.movement);
      ASSERT_TRUE(r.ok) << r.message;
      const std::string key = std::string(".trial_") + trial;
      const double total = published.at("total_rmse_deg" + key)[k];
      const double heading = published.at("heading_rmse_deg" + key)[k];
      const double inclination = published.at("inclination_rmse_deg" + key)[k];
      auto tolerance = [](double v) { return std::max(0.005 * v, 0.02); };
      EXPECT_NEAR(r.movement_phase.total_rmse_deg, total, tolerance(total)) << trial << " beta " << betas[k];
      EXPECT_NEAR(r.movement_phase.heading_rmse_deg, heading, tolerance(heading)) << trial << " beta " << betas[k];
      EXPECT_NEAR(r.movement_phase.inclination_rmse_deg, inclination, tolerance(inclination)) << trial << " beta " << betas[k];
      std::printf("%s beta %.2f: total %.5f (published %.5f), heading %.5f (%.5f), inclination %.5f (%.5f)\n", trial,
                  betas[k], r.movement_phase.total_rmse_deg, total, r.movement_phase.heading_rmse_deg, heading,
                  r.movement_phase.inclination_rmse_deg, inclination);
    }
  }
}

}  // namespace
}  // namespace imualign
