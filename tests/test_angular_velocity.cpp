// Angular velocity from orientation: both methods, order of accuracy, gaps, signs, timestamps.
#include "angular_velocity.h"

#include "test_util.h"

namespace imualign {
namespace {

// Rotation at a constant body rate w: q(t) = q0 Exp(w t).
OrientationSeries constant_rate(const Vector3d& w, const std::vector<double>& t) {
  OrientationSeries s;
  const Quaterniond q0 = so3_exp(Vector3d(0.4, -1.2, 2.0));
  for (double ti : t) {
    s.time_s.push_back(ti);
    s.q_world_marker.push_back(canonical(q0 * so3_exp(w * ti)));  // canonical: signs jump
  }
  return s;
}

std::vector<double> uniform_times(std::size_t n, double dt) {
  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = dt * static_cast<double>(i);
  return t;
}

TEST(AngularVelocity, CentralLogIsExactForConstantRateInBodyFrame) {
  const Vector3d w(3.0, -2.0, 5.0);  // fast: 35 deg per sample at 100 Hz is fine
  const RateSeries r = angular_velocity(constant_rate(w, uniform_times(200, 0.01)), {});
  ASSERT_GT(r.size(), 150u);
  for (std::size_t k = 0; k < r.size(); ++k) EXPECT_LT((r.omega_marker_rad_s[k] - w).norm(), 1e-12);
}

TEST(AngularVelocity, CentralWindowIsCentredOnItsSample) {
  RateOptions o;
  o.window_s = 0.02;  // h = 1 at 100 Hz: samples k-1, k+1
  const RateSeries r = angular_velocity(constant_rate(Vector3d(0, 0, 1), uniform_times(10, 0.01)), o);
  ASSERT_EQ(r.size(), 8u);
  EXPECT_EQ(r.index_start[0], 0u);
  EXPECT_EQ(r.index_end[0], 2u);
  EXPECT_NEAR(r.time_s[0], 0.01, 1e-15);
}

TEST(AngularVelocity, PaperForwardDifferenceHasTheFactorTwoAndBodyFrame) {
  // Small steps: 2 vec(q_k* q_{k+1}) / dt = 2 sin(|w| dt / 2) w/|w| / dt -> w
  const Vector3d w(0.5, 0.2, -0.3);
  RateOptions o;
  o.method = RateMethod::forward_difference;
  const RateSeries r = angular_velocity(constant_rate(w, uniform_times(50, 0.001)), o);
  ASSERT_EQ(r.size(), 49u);
  const double expected_scale = 2.0 * std::sin(0.5 * w.norm() * 0.001) / (w.norm() * 0.001);
  EXPECT_LT((r.omega_marker_rad_s[10] - expected_scale * w).norm(), 1e-12);
  EXPECT_NEAR(r.time_s[10], 0.010, 1e-15);  // assigned to t_k, as in the paper
}

TEST(AngularVelocity, CentralIsSecondOrderForwardIsFirstOrder) {
  // Rate varying in time about a varying axis: phi(t) = (sin t, 0.5 sin 2t, 0.3 t).
  auto q_at = [](double t) { return so3_exp(Vector3d(std::sin(t), 0.5 * std::sin(2 * t), 0.3 * t)); };
  auto w_at = [](double t) {
    const Vector3d phi(std::sin(t), 0.5 * std::sin(2 * t), 0.3 * t);
    const Vector3d dphi(std::cos(t), std::cos(2 * t), 0.3);
    return Vector3d(right_jacobian(phi) * dphi);
  };
  auto max_error = [&](double dt, RateMethod method) {
    OrientationSeries s;
    for (int i = 0; i * dt <= 2.0; ++i) {
      s.time_s.push_back(i * dt);
      s.q_world_marker.push_back(q_at(i * dt));
    }
    RateOptions o;
    o.method = method;
    o.window_s = 2 * dt;
    const RateSeries r = angular_velocity(s, o);
    double e = 0;
    for (std::size_t k = 0; k < r.size(); ++k) e = std::max(e, (r.omega_marker_rad_s[k] - w_at(r.time_s[k])).norm());
    return e;
  };
  const double c1 = max_error(0.01, RateMethod::central_log), c2 = max_error(0.005, RateMethod::central_log);
  const double f1 = max_error(0.01, RateMethod::forward_difference), f2 = max_error(0.005, RateMethod::forward_difference);
  EXPECT_NEAR(c1 / c2, 4.0, 0.4);  // O(dt^2)
  EXPECT_NEAR(f1 / f2, 2.0, 0.2);  // O(dt)
  EXPECT_LT(c1, 0.1 * f1);
}

TEST(AngularVelocity, NeverDifferencesAcrossAMissingSample) {
  OrientationSeries s = constant_rate(Vector3d(0, 1, 0), uniform_times(20, 0.01));
  s.q_world_marker[10] = missing_quat();
  for (RateMethod m : {RateMethod::central_log, RateMethod::forward_difference}) {
    RateOptions o;
    o.method = m;
    o.window_s = 0.02;
    const RateSeries r = angular_velocity(s, o);
    for (std::size_t k = 0; k < r.size(); ++k) {
      EXPECT_FALSE(r.index_start[k] <= 10 && r.index_end[k] >= 10) << "window " << r.index_start[k] << "-" << r.index_end[k];
    }
    EXPECT_EQ(r.size(), m == RateMethod::central_log ? 18u - 3u : 19u - 2u);
  }
}

TEST(AngularVelocity, NeverDifferencesAcrossATimeGap) {
  std::vector<double> t = uniform_times(20, 0.01);
  for (std::size_t i = 10; i < t.size(); ++i) t[i] += 0.5;  // half a second lost
  const RateSeries r = angular_velocity(constant_rate(Vector3d(1, 0, 0), t), {});
  for (std::size_t k = 0; k < r.size(); ++k) EXPECT_LT(r.t_end_s[k] - r.t_start_s[k], 0.1);
}

TEST(AngularVelocity, NonUniformTimestampsStayExact) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-0.003, 0.003);
  std::vector<double> t = uniform_times(300, 0.01);
  for (std::size_t i = 1; i < t.size(); ++i) t[i] += u(rng);
  const Vector3d w(1.0, 2.0, -0.5);
  const RateSeries r = angular_velocity(constant_rate(w, t), {});
  for (std::size_t k = 0; k < r.size(); ++k) EXPECT_LT((r.omega_marker_rad_s[k] - w).norm(), 1e-11);
}

TEST(AngularVelocity, SignContinuityFlipsOnlyWhatIsNeeded) {
  OrientationSeries s = constant_rate(Vector3d(0, 0, 4.0), uniform_times(200, 0.01));
  s.q_world_marker[50] = missing_quat();
  const OrientationSeries c = make_sign_continuous(s);
  const Quaterniond* prev = nullptr;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (is_missing(c.q_world_marker[i])) continue;
    EXPECT_TRUE(test::same_rotation(c.q_world_marker[i], s.q_world_marker[i], 1e-15));
    if (prev) {
      EXPECT_GE(prev->dot(c.q_world_marker[i]), 0.0);
    }
    prev = &c.q_world_marker[i];
  }
}

}  // namespace
}  // namespace imualign
