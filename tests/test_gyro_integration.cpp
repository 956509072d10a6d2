// Gyro integration over optical windows and the paper's point interpolation.
#include "gyro_integration.h"

#include "test_util.h"

namespace imualign {
namespace {

ImuSeries gyro_from(const std::function<Vector3d(double)>& w, double rate_hz, double duration_s) {
  ImuSeries imu;
  for (int k = 0; k <= static_cast<int>(duration_s * rate_hz); ++k) {
    const double t = k / rate_hz;
    imu.time_s.push_back(t);
    imu.gyro_imu_rad_s.push_back(w(t));
  }
  return imu;
}

TEST(GyroIntegration, ConstantRateIsExactBetweenArbitraryInstants) {
  const Vector3d w(1.0, -2.0, 0.5);
  const ImuSeries imu = gyro_from([&](double) { return w; }, 100.0, 2.0);
  const std::vector<double> bp = {0.0123, 0.5, 0.5071, 1.9};
  const GyroPrefix p = integrate_gyro(imu, bp, Vector3d::Zero());
  Quaterniond dq;
  Matrix3d jb;
  ASSERT_TRUE(gyro_increment(p, 0, 3, &dq, &jb));
  EXPECT_TRUE(test::same_rotation(dq, so3_exp(w * (1.9 - 0.0123)), 1e-13));
  ASSERT_TRUE(gyro_increment(p, 1, 2, &dq, &jb));
  EXPECT_TRUE(test::same_rotation(dq, so3_exp(w * 0.0071), 1e-15));
}

TEST(GyroIntegration, SmoothRotationAboutMovingAxisIsAccurateToHighOrder) {
  // Body rate of q(t) = Exp(phi(t)) is J_r(phi) dphi/dt: integrate and compare with q(a)* q(b).
  auto phi = [](double t) { return Vector3d(std::sin(2 * t), 0.5 * std::cos(3 * t), 0.4 * t); };
  auto w = [&](double t) {
    const Vector3d d(2 * std::cos(2 * t), -1.5 * std::sin(3 * t), 0.4);
    return Vector3d(right_jacobian(phi(t)) * d);
  };
  auto error_at = [&](double rate) {
    const ImuSeries imu = gyro_from(w, rate, 3.0);
    std::vector<double> bp;
    for (double t = 0.05; t < 2.9; t += 0.0371) bp.push_back(t);
    const GyroPrefix p = integrate_gyro(imu, bp, Vector3d::Zero());
    double worst = 0;
    Quaterniond dq;
    Matrix3d jb;
    for (std::size_t i = 0; i + 3 < bp.size(); ++i) {
      EXPECT_TRUE(gyro_increment(p, i, i + 3, &dq, &jb));
      worst = std::max(worst, angle_between(dq, so3_exp(phi(bp[i])).conjugate() * so3_exp(phi(bp[i + 3]))));
    }
    return worst;
  };
  const double e100 = error_at(100.0), e200 = error_at(200.0);
  EXPECT_LT(e100, 2e-7);
  EXPECT_GT(e100 / e200, 7.0);  // better than the trapezoid's factor 4
  EXPECT_LT(error_at(1000.0), 1e-10);
}

TEST(GyroIntegration, BiasJacobianMatchesFiniteDifferences) {
  auto w = [](double t) { return Vector3d(2 * std::cos(2 * t), -1.5 * std::sin(3 * t), 0.4 + std::sin(t)); };
  const ImuSeries imu = gyro_from(w, 200.0, 2.0);
  const std::vector<double> bp = {0.1, 0.25};
  const Vector3d b0(0.01, -0.02, 0.005);
  const GyroPrefix p = integrate_gyro(imu, bp, b0);
  Quaterniond dq0;
  Matrix3d jb;
  ASSERT_TRUE(gyro_increment(p, 0, 1, &dq0, &jb));
  auto f = [&](const Eigen::VectorXd& db) -> Eigen::VectorXd {
    Quaterniond dq;
    Matrix3d unused;
    gyro_increment(integrate_gyro(imu, bp, b0 + Vector3d(db)), 0, 1, &dq, &unused);
    return so3_log(dq0.conjugate() * dq);  // right perturbation
  };
  const Eigen::MatrixXd numeric = test::numeric_jacobian(f, Eigen::VectorXd::Zero(3), 1e-5);
  EXPECT_LT((numeric - jb).norm(), 2e-4 * jb.norm());
  EXPECT_NEAR(jb.norm(), std::sqrt(3.0) * 0.15, 0.05);  // ≈ -(t_b - t_a) I
}

TEST(GyroIntegration, WindowsNeverSpanGapsOrNaN) {
  ImuSeries imu = gyro_from([](double) { return Vector3d(0, 0, 1); }, 100.0, 3.0);
  imu.gyro_imu_rad_s[100] = Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 200; i < imu.size(); ++i) imu.time_s[i] += 1.0;  // 1 s dropout after sample 199
  const std::vector<double> bp = {-1.0, 0.2, 0.8, 1.2, 1.5, 2.5, 3.5, 10.0};
  const GyroPrefix p = integrate_gyro(imu, bp, Vector3d::Zero());
  EXPECT_EQ(p.stretch[0], -1);                  // before the data
  EXPECT_EQ(p.stretch[1], p.stretch[2]);        // same stretch
  EXPECT_NE(p.stretch[2], p.stretch[3]);        // across the NaN
  EXPECT_EQ(p.stretch[4], p.stretch[3]);
  EXPECT_EQ(p.stretch[5], -1);                  // inside the dropout
  EXPECT_GE(p.stretch[6], 0);
  EXPECT_EQ(p.stretch[7], -1);                  // after the data
  Quaterniond dq;
  Matrix3d jb;
  EXPECT_TRUE(gyro_increment(p, 1, 2, &dq, &jb));
  EXPECT_FALSE(gyro_increment(p, 2, 3, &dq, &jb));
  EXPECT_FALSE(gyro_increment(p, 4, 6, &dq, &jb));
}

// Integrated over disjoint spans alone (fits on every k-th window), an increment within a span,
// its bias Jacobian and the end rates are the whole integration's; a span across a gap gives none.
TEST(GyroIntegration, SpansAloneGiveTheWholeIntegrationsIncrements) {
  auto w = [](double t) { return Vector3d(std::sin(3 * t), 0.7 * std::cos(2 * t), 0.4 + 0.3 * std::sin(5 * t)); };
  ImuSeries imu = gyro_from(w, 1000.0, 4.0);
  imu.gyro_imu_rad_s[2434] = Vector3d::Constant(std::nan(""));  // a gap inside the span from breakpoint 484
  std::vector<double> bp;
  for (int i = 0; i <= 800; ++i) bp.push_back(0.0013 + i * 0.004985);  // not on the gyro's samples
  const Vector3d bias(0.01, -0.02, 0.005);
  std::vector<std::pair<std::size_t, std::size_t>> spans;
  for (std::size_t a = 3; a + 9 < bp.size(); a += 37) spans.emplace_back(a, a + 9);
  const GyroPrefix whole = integrate_gyro(imu, bp, bias);
  GyroPrefix part;
  integrate_gyro_spans_into(imu, bp, spans, bias, {}, true, &part);
  EXPECT_EQ(part.stretch, whole.stretch);
  std::size_t compared = 0, across_gap = 0;
  for (const auto& [a, e] : spans) {
    Quaterniond dq_whole, dq_part;
    Matrix3d j_whole, j_part;
    const bool ok = gyro_increment(whole, a, e, &dq_whole, &j_whole);
    ASSERT_EQ(ok, gyro_increment(part, a, e, &dq_part, &j_part)) << a;
    if (!ok) {
      ++across_gap;
      continue;
    }
    ++compared;
    EXPECT_TRUE(test::same_rotation(dq_part, dq_whole, 1e-13)) << a;
    EXPECT_LT((j_part - j_whole).norm(), 1e-12) << a;
    EXPECT_LT((part.rate[a] - whole.rate[a]).norm(), 1e-14) << a;
    EXPECT_LT((part.rate_dot[e] - whole.rate_dot[e]).norm(), 1e-12) << e;
  }
  EXPECT_GT(compared, 15u);
  EXPECT_EQ(across_gap, 1u);
}

TEST(GyroIntegration, PointInterpolationIsLinearAndRespectsGaps) {
  ImuSeries imu = gyro_from([](double t) { return Vector3d(t, 2 * t, -t); }, 10.0, 1.0);
  imu.gyro_imu_rad_s[5] = Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const std::vector<Vector3d> g = interpolate_gyro(imu, {0.0, 0.125, 0.45, 1.0, 1.01});
  EXPECT_LT((g[0] - Vector3d(0, 0, 0)).norm(), 1e-15);
  EXPECT_LT((g[1] - Vector3d(0.125, 0.25, -0.125)).norm(), 1e-14);
  EXPECT_FALSE(g[2].allFinite());  // next to the NaN sample
  EXPECT_LT((g[3] - Vector3d(1, 2, -1)).norm(), 1e-14);
  EXPECT_FALSE(g[4].allFinite());  // outside
}

}  // namespace
}  // namespace imualign
