// Several trials jointly (docs/math.md Eqs. 60-62): the weighted mean per segment, a remounted
// trial named and left out, a weak trial borrowing its segment's rotation, the scatter widening the
// covariance, and a lab's world frame; through simulated recordings and by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "imualign/combine.h"
#include "simulate.h"
#include "test_util.h"

namespace imualign {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

CalibrationResult by_hand(const Quaterniond& q, double std_deg) {
  CalibrationResult r;
  r.usable = true;
  r.status = Status::converged;
  r.q_marker_imu = q;
  r.covariance.topLeftCorner<3, 3>() = Matrix3d::Identity() * std::pow(std_deg * kDeg, 2);
  r.rotation_std_deg = Vector3d::Constant(std_deg);
  return r;
}

TEST(Combine, WeightedMeanLeavesOutAChangedMounting) {
  const Quaterniond truth(Eigen::AngleAxisd(0.8, Vector3d(1, -2, 0.5).normalized()));
  std::vector<TrialCalibration> trials;
  // Errors of about 1 sigma, and one trial 2 deg off (remounted).
  const double errors[4][3] = {{0.01, -0.02, 0.0}, {-0.015, 0.01, 0.02}, {0.0, 0.012, -0.018}, {2.0, 0.0, 0.0}};
  for (int k = 0; k < 4; ++k) {
    const Vector3d e(errors[k][0], errors[k][1], errors[k][2]);
    trials.push_back({"t" + std::to_string(k), "thigh", "", by_hand(so3_exp(e * kDeg) * truth, k == 1 ? 0.04 : 0.02)});
  }
  CalibrationResult weak = by_hand(truth, 0.02);
  weak.usable = false;
  weak.status = Status::degenerate_motion;
  trials.push_back({"weak", "thigh", "", weak});
  const CombinedCalibration set = combine_calibrations(trials);
  ASSERT_EQ(set.segments.size(), 1u);
  const CombinedRotation& s = set.segments[0];
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.used, (std::vector<std::string>{"t0", "t1", "t2"}));
  ASSERT_EQ(s.left_out.size(), 2u);
  EXPECT_EQ(s.left_out[0].first, "t3");
  EXPECT_NE(s.left_out[0].second.find("changed mounting"), std::string::npos);
  EXPECT_EQ(s.left_out[1].first, "weak");
  // The mean is the information-weighted one (t1 counts a quarter as much), its sigma the
  // combined one.
  const Vector3d expected = (Vector3d(0.01, -0.02, 0.0) + 0.25 * Vector3d(-0.015, 0.01, 0.02) + Vector3d(0.0, 0.012, -0.018)) / 2.25;
  EXPECT_LT((so3_log(canonical(s.q * truth.conjugate())) / kDeg - expected).norm(), 1e-6);
  EXPECT_NEAR(s.std_deg.x(), 0.02 / std::sqrt(2.25) * std::sqrt(s.inflation), 1e-9);
  EXPECT_EQ(s.dof, 6);
}

TEST(Combine, ScatterBeyondTheSigmasWidensTheCovariance) {
  std::vector<TrialCalibration> trials;
  for (int k = 0; k < 6; ++k) {
    const double e = (k % 2 == 0 ? 1.0 : -1.0) * 0.05;  // ±2.5 sigma each, not one outlier
    trials.push_back({"t" + std::to_string(k), "s", "", by_hand(so3_exp(Vector3d(e, 0, 0) * kDeg) * Quaterniond::Identity(), 0.02)});
  }
  CombineOptions loose;
  loose.min_p_value = 1e-6;
  const CombinedRotation s = combine_calibrations(trials, loose).segments[0];
  EXPECT_EQ(s.used.size(), 6u);
  EXPECT_NEAR(s.chi2, 6 * 6.25, 1e-6);
  EXPECT_NEAR(s.inflation, 6 * 6.25 / 15.0, 1e-6);
  EXPECT_NEAR(s.std_deg.x(), 0.02 / std::sqrt(6.0) * std::sqrt(s.inflation), 1e-9);
}

// Two trials that disagree cannot say which one changed: no rotation, both named.
TEST(Combine, TwoTrialsThatDisagreeGiveNoRotation) {
  std::vector<TrialCalibration> trials = {
      {"a", "s", "", by_hand(Quaterniond::Identity(), 0.02)},
      {"b", "s", "", by_hand(so3_exp(Vector3d(0, 0, 3.0 * kDeg)) * Quaterniond::Identity(), 0.02)}};
  const CombinedCalibration set = combine_calibrations(trials);
  ASSERT_EQ(set.segments.size(), 1u);
  EXPECT_FALSE(set.segments[0].ok);
  EXPECT_NE(set.segments[0].message.find("two cannot tell which"), std::string::npos) << set.segments[0].message;
  EXPECT_EQ(set.segments[0].left_out.size(), 2u);
  trials[1].result = by_hand(so3_exp(Vector3d(0, 0, 0.01 * kDeg)) * Quaterniond::Identity(), 0.02);
  EXPECT_TRUE(combine_calibrations(trials).segments[0].ok);
}

// Simulated trials of two segments: the thigh's three (one only weakly excited), the shank's three
// (one remounted by 1.5 deg); the joint rotation is within its sigma of the truth and the remounted
// trial is named.
TEST(Combine, SimulatedSegmentsAndARemountedTrial) {
  std::mt19937_64 rng(42);
  const Quaterniond thigh = test::random_quat(rng), shank = test::random_quat(rng);
  std::vector<TrialCalibration> trials;
  const struct {
    const char* name;
    const char* segment;
    MotionKind motion;
    bool remounted;
  } plan[] = {{"thigh_1", "thigh", MotionKind::rich, false},     {"thigh_2", "thigh", MotionKind::walking, false},
              {"thigh_3", "thigh", MotionKind::single_axis, false}, {"shank_1", "shank", MotionKind::rich, false},
              {"shank_2", "shank", MotionKind::walking, false},   {"shank_3", "shank", MotionKind::rich, true}};
  std::uint64_t seed = 10;
  std::vector<SimulationTruth> truths;
  for (const auto& p : plan) {
    SimulationOptions o;
    o.seed = ++seed;
    o.motion = p.motion;
    o.duration_s = 30.0;
    o.imu_rate_hz = 400.0;
    o.optical_rate_hz = 100.0;
    const Quaterniond q = std::string(p.segment) == "thigh" ? thigh : shank;
    o.q_marker_imu = p.remounted ? Quaterniond(so3_exp(Vector3d(1.5 * kDeg, 0, 0)) * q) : q;
    const SimulatedRecording rec = simulate(o);
    truths.push_back(rec.truth);
    trials.push_back({p.name, p.segment, "lab", calibrate_markers(rec.imu, rec.markers)});
  }
  EXPECT_FALSE(trials[2].result.usable) << "a single-axis trial cannot be usable on its own";
  const CombinedCalibration set = combine_calibrations(trials);
  ASSERT_EQ(set.segments.size(), 2u);
  for (const CombinedRotation& s : set.segments) {
    ASSERT_TRUE(s.ok) << s.name << ": " << s.message;
    const Quaterniond truth = s.name == "thigh" ? thigh : shank;
    const Vector3d e = so3_log(canonical(s.q * truth.conjugate())) / kDeg;
    for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(e[i]), 3.5 * s.std_deg[i]) << s.name << " axis " << i;
  }
  const CombinedRotation& t = set.segments[0];
  EXPECT_EQ(t.used, (std::vector<std::string>{"thigh_1", "thigh_2"}));
  ASSERT_EQ(t.left_out.size(), 1u);
  EXPECT_EQ(t.left_out[0].first, "thigh_3");
  EXPECT_NE(t.left_out[0].second.find("takes the segment's rotation"), std::string::npos);
  // Two shank trials against one remounted: with three, the odd one is found.
  const CombinedRotation& s = set.segments[1];
  ASSERT_EQ(s.left_out.size(), 1u) << s.chi2;
  EXPECT_EQ(s.left_out[0].first, "shank_3");
  EXPECT_NE(s.left_out[0].second.find("changed mounting"), std::string::npos);
  EXPECT_EQ(s.used.size(), 2u);

  // Eq. (62a): every trial's bias and clock given its segment's rotation, except the remounted one
  // and the single-axis one, whose rotation about the free axis lies anywhere (158 deg off here,
  // its linearised 1-sigma some 15 deg): no linear step mends that, and it says so.
  ASSERT_EQ(set.trials.size(), trials.size());
  for (std::size_t k = 0; k < trials.size(); ++k) {
    const TrialRefit& f = set.trials[k];
    EXPECT_EQ(f.name, trials[k].name);
    EXPECT_EQ(f.refit, k != 5 && k != 2) << f.name << ": " << f.message;
    if (!f.refit) continue;
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT(std::abs(f.gyro_bias_rad_s[i] - truths[k].gyro_bias_rad_s[i]), 3.5 * f.gyro_bias_std_rad_s[i])
          << f.name << " axis " << i;
      EXPECT_LE(f.gyro_bias_std_rad_s[i], trials[k].result.gyro_bias_std_rad_s[i] * (1 + 1e-9)) << f.name;
    }
    EXPECT_LT(std::abs(f.time_offset_s - truths[k].time_offset_s), 3.5 * f.time_offset_std_s) << f.name;
  }
  EXPECT_FALSE(set.trials[5].refit);
  EXPECT_NE(set.trials[2].message.find("disagrees with the segment's"), std::string::npos) << set.trials[2].message;
  EXPECT_EQ(set.trials[5].gyro_bias_rad_s, trials[5].result.gyro_bias_rad_s);
}

// Eq. (62a) by hand: a bias that trades off against the rotation moves with the shared rotation
// and narrows to what the rotation leaves open.
TEST(Combine, BiasAndClockAreConditionedOnTheSharedRotation) {
  const Quaterniond truth(Eigen::AngleAxisd(0.3, Vector3d(0, 0, 1)));
  std::vector<TrialCalibration> trials;
  for (int k = 0; k < 3; ++k) trials.push_back({"t" + std::to_string(k), "s", "", by_hand(truth, 0.01)});
  // Trial "weak": 0.5 deg about marker z, its bias x correlated with it (rho 0.9), 0.4 deg off.
  CalibrationResult weak = by_hand(Quaterniond(so3_exp(Vector3d(0, 0, 0.4 * kDeg)) * truth), 0.01);
  const double sz = 0.5 * kDeg, sb = 1e-3, rho = 0.9;
  weak.covariance(2, 2) = sz * sz;
  weak.covariance(3, 3) = sb * sb;
  weak.covariance(2, 3) = weak.covariance(3, 2) = rho * sz * sb;
  weak.covariance(6, 6) = 1e-6;
  weak.time_offset_std_s = 1e-3;
  weak.gyro_bias_rad_s = Vector3d(0.01, 0.0, 0.0);
  weak.gyro_bias_std_rad_s = Vector3d(sb, 0, 0);
  trials.push_back({"weak", "s", "", weak});
  const CombinedCalibration set = combine_calibrations(trials);
  ASSERT_TRUE(set.segments[0].ok) << set.segments[0].message;
  const TrialRefit& f = set.trials[3];
  ASSERT_TRUE(f.refit) << f.message;
  const double d = so3_log(canonical(set.segments[0].q * weak.q_marker_imu.conjugate())).z();
  EXPECT_NEAR(d, -0.4 * kDeg, 0.01 * kDeg);
  EXPECT_NEAR(f.gyro_bias_rad_s.x(), 0.01 + rho * sb / sz * d, 1e-9);
  const double c_bar = set.segments[0].covariance(2, 2);
  const double expected_var = sb * sb * (1 - rho * rho) + std::pow(rho * sb / sz, 2) * c_bar;
  EXPECT_NEAR(f.gyro_bias_std_rad_s.x(), std::sqrt(expected_var), 1e-9);
  EXPECT_LT(f.gyro_bias_std_rad_s.x(), 0.5 * sb);
  EXPECT_DOUBLE_EQ(f.time_offset_std_s, 1e-3);  // uncorrelated with the rotation: unchanged
  EXPECT_NEAR(f.covariance(3, 2), rho * sb / sz * c_bar, 1e-15);

  // Trials that scatter beyond their sigmas (Birge's ratio > 1): the conditional part widens too.
  std::vector<TrialCalibration> scattered = trials;
  for (int k = 0; k < 3; ++k) {
    scattered[static_cast<std::size_t>(k)].result.q_marker_imu =
        Quaterniond(so3_exp(Vector3d(0.03 * kDeg * (k - 1), 0.02 * kDeg * (k % 2), 0.0)) * truth);
  }
  const CombinedCalibration wide = combine_calibrations(scattered);
  ASSERT_TRUE(wide.segments[0].ok) << wide.segments[0].message;
  const double lambda = wide.segments[0].inflation;
  EXPECT_GT(lambda, 2.0);
  const TrialRefit& g = wide.trials[3];
  ASSERT_TRUE(g.refit) << g.message;
  const double cw = wide.segments[0].covariance(2, 2);
  EXPECT_NEAR(g.gyro_bias_std_rad_s.x(), std::sqrt(lambda * sb * sb * (1 - rho * rho) + std::pow(rho * sb / sz, 2) * cw), 1e-9);
}

}  // namespace
}  // namespace imualign
