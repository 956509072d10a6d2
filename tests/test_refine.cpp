// Gauss-Newton on SO(3) x R^3: Jacobians against finite differences on the manifold, and
// convergence from poor starts.
#include "refine.h"

#include <random>

#include "angular_velocity.h"
#include "simulate.h"
#include "test_util.h"

namespace imualign {
namespace {

// Perturbs parameters x = [d_theta, d_bias] the way the solver does: R = Exp(d) R0, b = b0 + db.
struct Params {
  Matrix3d r0;
  Vector3d b0;
  Matrix3d r(const Eigen::VectorXd& x) const { return so3_exp(Vector3d(x.head<3>())).toRotationMatrix() * r0; }
  Vector3d b(const Eigen::VectorXd& x) const { return b0 + Vector3d(x.tail<3>()); }
};

TEST(Refine, RateResidualJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 10; ++trial) {
    const Params p{test::random_quat(rng).toRotationMatrix(), test::random_vec(rng, 0.1)};
    const Vector3d wm = test::random_vec(rng, 2.0), wi = test::random_vec(rng, 2.0);
    Vector3d r;
    Matrix38d j;
    rate_residual(wm, wi, p.r0, p.b0, &r, &j);
    auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Vector3d rr;
      Matrix38d unused;
      rate_residual(wm, wi, p.r(x), p.b(x), &rr, &unused);
      return rr;
    };
    EXPECT_LT((test::numeric_jacobian(f, Eigen::VectorXd::Zero(6)) - j.leftCols<6>()).norm(), 1e-8);
    EXPECT_EQ(j.rightCols<2>().norm(), 0.0);  // no clock parameters in the paper's model
  }
}

TEST(Refine, IncrementResidualJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(2);
  for (int trial = 0; trial < 10; ++trial) {
    const Params p{test::random_quat(rng).toRotationMatrix(), test::random_vec(rng, 0.02)};
    const Quaterniond dq = so3_exp(test::random_vec(rng, 0.3));
    const Matrix3d jb = -0.1 * (Matrix3d::Identity() + 0.1 * Matrix3d::Random());
    const Vector3d b_lin = test::random_vec(rng, 0.02);
    const Vector3d phi_m = test::random_vec(rng, 0.3);
    Vector3d r;
    Matrix38d j;
    const Vector3d wa = test::random_vec(rng), wb = test::random_vec(rng);
    increment_residual(dq, jb, b_lin, wa, wb, -3.0, 4.0, phi_m, 0.1, p.r0, p.b0, &r, &j);
    auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Vector3d rr;
      Matrix38d unused;
      increment_residual(dq, jb, b_lin, wa, wb, -3.0, 4.0, phi_m, 0.1, p.r(x), p.b(x), &rr, &unused);
      return rr;
    };
    const Eigen::MatrixXd numeric = test::numeric_jacobian(f, Eigen::VectorXd::Zero(6));
    EXPECT_LT((numeric.leftCols(3) - j.leftCols<3>()).norm(), 1e-7);
    // The bias block uses J_r^-1(phi) J, first order in the bias change: close, not exact.
    const Matrix3d jb_analytic = j.block<3, 3>(0, 3);
    EXPECT_LT((numeric.rightCols(3) - jb_analytic).norm(), 1e-2 * jb_analytic.norm());
  }
}

// An analytic IMU motion: q_start_imu(t) = Exp(psi(t)), body rate J_r(psi) psi'.
Quaterniond imu_at(double t) { return so3_exp(Vector3d(std::sin(2 * t), 0.5 * std::cos(3 * t), 0.4 * t)); }
Vector3d imu_rate(double t) {
  const Vector3d psi(std::sin(2 * t), 0.5 * std::cos(3 * t), 0.4 * t);
  return right_jacobian(psi) * Vector3d(2 * std::cos(2 * t), -1.5 * std::sin(3 * t), 0.4);
}

TEST(Refine, IncrementClockJacobianMatchesFiniteDifferences) {
  // Window [ta, tb] (optical clock); the IMU clock reads t - offset - drift (t - t_ref).
  const double ta = 1.30, tb = 1.42, t_ref = 0.5;
  const Matrix3d r0 = so3_exp(Vector3d(0.3, -0.2, 1.0)).toRotationMatrix();
  const Vector3d b(0.0, 0.0, 0.0);
  const Vector3d phi_m(0.05, -0.1, 0.2);
  auto residual = [&](double offset, double drift, Matrix38d* j) {
    const double sa = offset + drift * (ta - t_ref), sb = offset + drift * (tb - t_ref);
    const Quaterniond dq = imu_at(ta - sa).conjugate() * imu_at(tb - sb);
    Vector3d res;
    increment_residual(dq, -0.12 * Matrix3d::Identity(), b, imu_rate(ta - sa), imu_rate(tb - sb), ta - t_ref,
                       tb - t_ref, phi_m, tb - ta, r0, b, &res, j);
    return res;
  };
  Matrix38d j;
  residual(0.004, 2e-5, &j);
  auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
    Matrix38d unused;
    return residual(0.004 + x[0], 2e-5 + x[1], &unused);
  };
  const Eigen::MatrixXd numeric = test::numeric_jacobian(f, Eigen::VectorXd::Zero(2), 1e-7);
  EXPECT_LT((numeric.col(0) - j.col(6)).norm(), 1e-6 * j.col(6).norm());
  EXPECT_LT((numeric.col(1) - j.col(7)).norm(), 1e-6 * j.col(7).norm());
}

TEST(Refine, ShiftRotationMovesAnIncrementToHigherOrder) {
  // The increment between t_a - s_a and t_b - s_b from the one at t_a, t_b and the rates there.
  const double ta = 0.7, tb = 0.8;
  const Quaterniond dq = imu_at(ta).conjugate() * imu_at(tb);
  auto rate_dot = [](double t) { return Vector3d((imu_rate(t + 1e-6) - imu_rate(t - 1e-6)) / 2e-6); };
  for (double s : {1e-4, 1e-3}) {
    const Quaterniond moved = so3_exp(shift_rotation(imu_rate(ta), rate_dot(ta), Vector3d::Zero(), s)) * dq *
                              so3_exp(-shift_rotation(imu_rate(tb), rate_dot(tb), Vector3d::Zero(), s));
    const Quaterniond exact = imu_at(ta - s).conjugate() * imu_at(tb - s);
    EXPECT_LT(angle_between(moved, exact), 20.0 * s * s * s) << "shift " << s;  // third order
  }
}

TEST(Refine, ConvergesFromFarStartsOnRates) {
  std::mt19937_64 rng(3);
  const Quaterniond q_true = test::random_quat(rng);
  const Vector3d b_true(0.02, -0.01, 0.015);
  std::vector<Vector3d> wm, wi;
  std::vector<double> t;
  for (int k = 0; k < 2000; ++k) {
    const Vector3d w = test::random_vec(rng, 2.0);
    wm.push_back(w);
    wi.push_back(q_true.toRotationMatrix().transpose() * w + b_true + test::random_vec(rng, 0.01));
    t.push_back(0.01 * k);
  }
  for (double start_deg : {5.0, 30.0, 60.0}) {
    const Quaterniond q0 = so3_exp(test::random_vec(rng).normalized() * start_deg * M_PI / 180.0) * q_true;
    RefineSettings o;
    const RefineResult r = refine_rates(wm, wi, t, q0, Vector3d::Zero(), o);
    EXPECT_TRUE(r.converged) << r.message;
    EXPECT_TRUE(test::same_rotation(r.q_marker_imu, q_true, 1e-3)) << "start " << start_deg << " deg";
    EXPECT_LT((r.gyro_bias_rad_s - b_true).norm(), 1e-3);
    EXPECT_LT(r.iterations, 20);
    EXPECT_NEAR(r.residual_rms_rad_s, 0.01, 0.001);
    // Covariance: positive, about sigma^2 (J^T J)^-1 for independent residuals.
    const Eigen::Matrix<double, 6, 6> expected = 1e-4 * r.information.topLeftCorner<6, 6>().inverse();
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(r.covariance(i, i) / expected(i, i), 1.0, 0.25) << i;
  }
}

// The Huber cost's own Hessian near the solution (Newton, not IRLS): with heavy-tailed optical
// noise (a third of the samples at three times the sigma; a sixth of the windows beyond the
// threshold), IRLS leaves a fraction of each step and needs 6 iterations to a 1e-6 sigma
// tolerance; Newton's step, once within a few sigma, converges quadratically to the same minimum.
// The gyro integrated between the optical samples at a clock and a bias.
GyroPrefix integrated_at(const ImuSeries& imu, const OrientationSeries& optical, const ClockModel& clock,
                         const Vector3d& bias) {
  std::vector<double> breakpoints(optical.size());
  for (std::size_t i = 0; i < optical.size(); ++i) breakpoints[i] = clock.imu_time(optical.time_s[i]);
  return integrate_gyro(imu, breakpoints, bias);
}

TEST(Refine, HuberFitConvergesQuadraticallyNearTheSolution) {
  SimulationOptions sim;
  sim.seed = 21;
  sim.duration_s = 30.0;
  const SimulatedRecording rec = simulate(sim);
  OrientationSeries optical = rec.orientation;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0.0, 1e-3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (auto& q : optical.q_world_marker) {
    q = q * so3_exp(Vector3d(n(rng), n(rng), n(rng)));
    if (u(rng) < 0.3) q = q * so3_exp(Vector3d(3.0 * n(rng), 3.0 * n(rng), 3.0 * n(rng)));  // heavy tails
  }
  const RateSeries windows = successive_increments(optical);
  ClockModel clock;
  clock.offset_s = rec.truth.time_offset_s;
  const Vector3d b0 = rec.truth.gyro_bias_rad_s + Vector3d(1e-3, -1e-3, 5e-4);
  const Quaterniond q0 = so3_exp(Vector3d(0.002, -0.003, 0.002)) * rec.truth.q_marker_imu;
  auto fit = [&](double tolerance) {
    RefineSettings o;
    o.relative_step_tolerance = tolerance;
    o.with_covariance = false;
    return refine_increments(rec.imu, optical, windows, clock, integrated_at(rec.imu, optical, clock, b0), q0, b0, o);
  };
  const RefineResult tight = fit(1e-6);
  ASSERT_TRUE(tight.converged) << tight.message;
  EXPECT_GT(tight.downweighted, tight.residuals / 20);
  // Newton: 3 iterations to 1e-6 sigma; IRLS: 6.
  EXPECT_LE(tight.iterations, 4) << "IRLS's linear convergence, not Newton's";
  // The default tolerance stops at the same minimum, to a hundredth of a sigma.
  const RefineResult normal = fit(0.01);
  ASSERT_TRUE(normal.converged);
  const Eigen::Matrix<double, 6, 6> c = normal.information.topLeftCorner<6, 6>().inverse() *
                                        (normal.residual_rms_rad_s * normal.residual_rms_rad_s);
  const Vector3d e = so3_log(normal.q_marker_imu * tight.q_marker_imu.conjugate());
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(e[i]), 0.01 * std::sqrt(c(i, i))) << i;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(normal.gyro_bias_rad_s[i] - tight.gyro_bias_rad_s[i]), 0.01 * std::sqrt(c(3 + i, 3 + i))) << i;
  }
}

// A fit hands its integration on (GyroPrefix::source): the next fit on the same gyro samples
// corrects it from where it was integrated, to within the fits' own tolerance of a fresh
// integration; one on other samples, or given a prefix whose storage moved away, integrates
// afresh and gives exactly the fresh result.
TEST(Refine, AFitTakesOverOnlyAnIntegrationOfItsOwnSamples) {
  SimulationOptions sim;
  sim.seed = 23;
  sim.duration_s = 30.0;
  const SimulatedRecording rec = simulate(sim);
  const RateSeries windows = successive_increments(rec.orientation);
  ClockModel clock;
  clock.offset_s = rec.truth.time_offset_s + 0.004;
  clock.reference_time_s = 15.0;
  const Vector3d b0 = rec.truth.gyro_bias_rad_s + Vector3d(2e-3, -1e-3, 1e-3);
  const Quaterniond q0 = so3_exp(Vector3d(0.01, -0.01, 0.02)) * rec.truth.q_marker_imu;
  RefineSettings o;
  o.estimate_offset = true;
  o.with_covariance = false;
  GyroPrefix handed = integrated_at(rec.imu, rec.orientation, clock, b0);
  const RefineResult first = refine_increments(rec.imu, rec.orientation, windows, clock, &handed, q0, b0, o);
  ASSERT_TRUE(first.converged) << first.message;
  ASSERT_EQ(handed.source.gyro, rec.imu.gyro_imu_rad_s.data());
  ASSERT_TRUE(handed.source.whole);
  // From the solution, with the bias a little off: the first fit's integration (its last, some
  // microseconds from there) is taken over, and gives the fresh integration's result to a small
  // fraction of a sigma.
  const Vector3d b1 = first.gyro_bias_rad_s + Vector3d(2e-4, 0.0, -2e-4);
  auto fresh = [&](const ImuSeries& imu, const ClockModel& start) {
    return refine_increments(imu, rec.orientation, windows, start, integrated_at(imu, rec.orientation, start, b1),
                             first.q_marker_imu, b1, o);
  };
  auto handed_on = [&](const ImuSeries& imu, const ClockModel& start, GyroPrefix prefix) {
    return refine_increments(imu, rec.orientation, windows, start, &prefix, first.q_marker_imu, b1, o);
  };
  const ClockModel near = first.clock;
  ASSERT_LT(std::abs(handed.source.offset_s - near.offset_s), 1e-4);
  const RefineResult taken = handed_on(rec.imu, near, handed);
  const RefineResult own = fresh(rec.imu, near);
  ASSERT_TRUE(taken.converged && own.converged);
  EXPECT_NE(taken.q_marker_imu.coeffs(), own.q_marker_imu.coeffs()) << "not taken over";
  const Eigen::Matrix<double, 7, 7> c = own.information.topLeftCorner<7, 7>().inverse() *
                                        (own.residual_rms_rad_s * own.residual_rms_rad_s);
  const Vector3d e = so3_log(taken.q_marker_imu * own.q_marker_imu.conjugate());
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(e[i]), 0.02 * std::sqrt(c(i, i))) << i;
  EXPECT_LT(std::abs(taken.clock.offset_s - own.clock.offset_s), 0.02 * std::sqrt(c(6, 6)));
  // From 0.5 ms away: a fit would keep the correction's error from there (here 0.3 us, a third of
  // this naive sigma), so it integrates afresh, exactly as with a fresh integration.
  ClockModel far = first.clock;
  far.offset_s += 5e-4;
  EXPECT_EQ(handed_on(rec.imu, far, handed).clock.offset_s, fresh(rec.imu, far).clock.offset_s);
  // Other samples (a scaled copy): the prefix of the first is not theirs.
  ImuSeries scaled = rec.imu;
  for (auto& g : scaled.gyro_imu_rad_s) g *= 1.01;
  EXPECT_EQ(handed_on(scaled, near, handed).q_marker_imu.coeffs(), fresh(scaled, near).q_marker_imu.coeffs());
  // A prefix moved away keeps its source but no samples: integrated afresh, never read.
  GyroPrefix moved = handed;
  GyroPrefix away = std::move(moved);
  EXPECT_EQ(moved.source.gyro, nullptr);  // NOLINT(bugprone-use-after-move): what a move leaves
  EXPECT_EQ(away.source.gyro, rec.imu.gyro_imu_rad_s.data());
  const RefineResult from_moved = handed_on(rec.imu, near, moved);
  EXPECT_EQ(from_moved.q_marker_imu.coeffs(), own.q_marker_imu.coeffs());
}

// The last pass is made together with the step that is likely the last (src/refine.cpp): what a
// fit reports must then be what a pass at its reported solution gives, not what a pass at an
// earlier iterate gave. On rate windows (least squares; no gyro integration between the two fits).
TEST(Refine, WhatAFitReportsIsMeasuredAtItsSolution) {
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Quaterniond q_true = so3_exp(Vector3d(0.3, -0.2, 0.5));
  const Vector3d b_true(0.01, -0.02, 0.005);
  std::vector<Vector3d> wm, wi;
  std::vector<double> t;
  for (int k = 0; k < 6000; ++k) {
    const Vector3d w(2.0 * n(rng), 1.5 * n(rng), 1.0 * n(rng));
    Vector3d noise(n(rng), n(rng), n(rng));
    noise *= u(rng) < 0.2 ? 0.05 : 0.01;
    wm.push_back(w);
    wi.push_back(q_true.toRotationMatrix().transpose() * w + b_true + noise);
    t.push_back(0.005 * k);
  }
  RefineSettings o;
  o.with_covariance = false;
  // From a fifth of a sigma off the solution: the first step is likely the last, so the last
  // pass is made with it.
  RefineSettings tight = o;
  tight.relative_step_tolerance = 1e-9;
  const RefineResult solution = refine_rates(wm, wi, t, so3_exp(Vector3d(0.05, 0.04, -0.03)) * q_true, Vector3d::Zero(), tight);
  ASSERT_TRUE(solution.converged) << solution.message;
  const Eigen::Matrix<double, 6, 6> c = solution.information.topLeftCorner<6, 6>().inverse() *
                                        (solution.residual_rms_rad_s * solution.residual_rms_rad_s);
  const Vector3d d_rot(0.2 * std::sqrt(c(0, 0)), -0.2 * std::sqrt(c(1, 1)), 0.2 * std::sqrt(c(2, 2)));
  const Vector3d d_bias(0.2 * std::sqrt(c(3, 3)), 0.2 * std::sqrt(c(4, 4)), -0.2 * std::sqrt(c(5, 5)));
  const RefineResult fit = refine_rates(wm, wi, t, so3_exp(d_rot) * solution.q_marker_imu,
                                        solution.gyro_bias_rad_s + d_bias, o);
  ASSERT_TRUE(fit.converged) << fit.message;
  ASSERT_EQ(fit.iterations, 2);  // a step, and the step within the tolerance that ends the fit
  // No iteration: the last pass alone, at the fit's own solution.
  RefineSettings at = o;
  at.max_iterations = 0;
  at.residual_sigma_rad_s = fit.residual_sigma_rad_s;
  const RefineResult there = refine_rates(wm, wi, t, fit.q_marker_imu, fit.gyro_bias_rad_s, at);
  const double scale = fit.information.cwiseAbs().maxCoeff();
  EXPECT_LT((fit.information - there.information).cwiseAbs().maxCoeff(), 1e-12 * scale);
  EXPECT_NEAR(fit.final_sigma_rad_s, there.final_sigma_rad_s, 1e-12 * fit.final_sigma_rad_s);
  EXPECT_NEAR(fit.robust_cost, there.robust_cost, 1e-12 * fit.robust_cost);
}

TEST(Refine, UnobservableDirectionGetsInfiniteVariance) {
  std::vector<Vector3d> wm, wi;
  std::vector<double> t;
  for (int k = 0; k < 500; ++k) {
    const Vector3d w(0, 0, std::sin(0.05 * k) + 0.5);
    wm.push_back(w);
    wi.push_back(w);
    t.push_back(0.01 * k);
  }
  const RefineResult r = refine_rates(wm, wi, t, Quaterniond::Identity(), Vector3d::Zero());
  EXPECT_TRUE(std::isinf(r.covariance(2, 2)));
}

// The whitener (Eq. 45a) on residuals drawn from its own model: windows between successive
// samples that turn by phi_k, orientation noise u_k (anisotropic S) and gyro noise v_k. Whitened,
// they must be white with covariance s^2 I: lag 0 = s^2 I, lag 1 = 0. A sign or index slip in
// Theta_k or C_k leaves the telescoping correlation (-0.5 at lag 1) in.
TEST(Refine, WhitenerMakesSharedSampleNoiseWhite) {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> n(0.0, 1.0);
  IncrementNoise noise;
  Matrix3d l;
  l << 3e-3, 0, 0, 1e-3, 2e-3, 0, -5e-4, 4e-4, 1e-3;
  noise.orientation = l * l.transpose();
  noise.gyro = 0.02 * 0.02 * Matrix3d::Identity();
  noise.windows = 1;
  const double dt = 0.005;
  const std::size_t count = 40000;
  Whitener whitener(noise);
  std::vector<Vector3d> white(count);
  Vector3d u_previous = l * Vector3d(n(rng), n(rng), n(rng));
  for (std::size_t k = 0; k < count; ++k) {
    const double t = static_cast<double>(k) * dt;
    const Vector3d phi = dt * Vector3d(3.0 * std::sin(t), 2.0 * std::cos(0.7 * t), 4.0 * std::sin(1.3 * t + 1.0));
    const Matrix3d a = right_jacobian_inverse(phi);
    const Vector3d u_next = l * Vector3d(n(rng), n(rng), n(rng));
    Vector3d r = (a.transpose() * u_previous - a * u_next) / dt + 0.02 * Vector3d(n(rng), n(rng), n(rng));
    u_previous = u_next;
    Matrix314d j = Matrix314d::Zero();
    whitener.apply(k > 0, phi, dt, &r, &j);
    white[k] = r;
  }
  Matrix3d lag0 = Matrix3d::Zero(), lag1 = Matrix3d::Zero();
  for (std::size_t k = 100; k < count; ++k) {
    lag0 += white[k] * white[k].transpose();
    lag1 += white[k] * white[k - 1].transpose();
  }
  lag0 /= static_cast<double>(count - 100);
  lag1 /= static_cast<double>(count - 100);
  const double s2 = lag0.trace() / 3.0;
  // 40000 samples: correlations scatter by 0.005.
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(lag0(i, k) / s2, i == k ? 1.0 : 0.0, 0.03) << i << k;
      EXPECT_NEAR(lag1(i, k) / s2, 0.0, 0.03) << i << k;
    }
  }
}

// The noise model is measured from the windows' own residuals (Eq. 45b): on a simulated recording
// with white orientation noise of 3e-3 rad per axis and gyro noise of 2e-3 rad/s/sqrt(Hz), at the
// true parameters, the orientation share comes out within 5 %. Given the gyro's white noise as the
// floor (as calibrate does, Eq. 43), the gyro share stays within 20 % of it: the orientation noise
// must not be taken for gyro noise. (The significance gate alone already holds it there on this
// recording; the correction for what the turn keeps from telescoping is not isolated by this test.)
TEST(Refine, IncrementNoiseIsMeasuredFromTheResiduals) {
  SimulationOptions sim;
  sim.seed = 5;
  sim.duration_s = 60.0;
  sim.gyro_noise_density = 2e-3;
  const SimulatedRecording rec = simulate(sim);
  OrientationSeries optical = rec.orientation;
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 3e-3);
  for (auto& q : optical.q_world_marker) q = q * so3_exp(Vector3d(n(rng), n(rng), n(rng)));
  const RateSeries windows = successive_increments(optical);
  ClockModel clock;
  clock.offset_s = rec.truth.time_offset_s;
  GyroPrefix prefix = integrated_at(rec.imu, optical, clock, rec.truth.gyro_bias_rad_s);
  const std::size_t integrated = prefix.p.size();
  const double gyro_true = 2e-3 / std::sqrt(0.005);  // of one 5 ms window's mean rate
  const IncrementNoise noise = measure_increment_noise(rec.imu, optical, windows, clock, &prefix, rec.truth.q_marker_imu,
                                                       rec.truth.gyro_bias_rad_s, gyro_true * gyro_true);
  ASSERT_TRUE(noise.valid());
  EXPECT_EQ(prefix.p.size(), integrated) << "the integration lent to the measurement comes back";
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::sqrt(noise.orientation(i, i)), 3e-3, 1.5e-4) << i;
  for (int i = 0; i < 3; ++i) {
    EXPECT_GE(std::sqrt(noise.gyro(i, i)), gyro_true * 0.999) << i;
    EXPECT_LT(std::sqrt(noise.gyro(i, i)), 1.2 * gyro_true) << i;
  }
}

// A spike in one optical sample makes both windows that share it large (Eq. 45): the measurement
// names both as outliers for the whitened fit, and no more than a few others (5.5 sigma).
TEST(Refine, IncrementNoiseNamesTheWindowsAroundASpike) {
  SimulationOptions sim;
  sim.seed = 6;
  sim.duration_s = 30.0;
  const SimulatedRecording rec = simulate(sim);
  OrientationSeries optical = rec.orientation;
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0.0, 3e-3);
  for (auto& q : optical.q_world_marker) q = q * so3_exp(Vector3d(n(rng), n(rng), n(rng)));
  std::vector<std::size_t> spiked;
  for (std::size_t i = 500; i + 1 < optical.size(); i += 400) {
    optical.q_world_marker[i] = optical.q_world_marker[i] * so3_exp(Vector3d(0.03, -0.03, 0.02));  // 15 sigma
    spiked.push_back(i);
  }
  const RateSeries windows = successive_increments(optical);
  ClockModel clock;
  clock.offset_s = rec.truth.time_offset_s;
  GyroPrefix prefix = integrated_at(rec.imu, optical, clock, rec.truth.gyro_bias_rad_s);
  const IncrementNoise noise =
      measure_increment_noise(rec.imu, optical, windows, clock, &prefix, rec.truth.q_marker_imu, rec.truth.gyro_bias_rad_s, 0.0);
  ASSERT_TRUE(noise.valid());
  for (std::size_t sample : spiked) {
    for (std::size_t k = 0; k < windows.size(); ++k) {
      if (windows.index_start[k] != sample && windows.index_end[k] != sample) continue;
      EXPECT_NE(std::find(noise.outliers.begin(), noise.outliers.end(), k), noise.outliers.end())
          << "window " << k << " shares the spiked sample " << sample;
    }
  }
  EXPECT_LE(noise.outliers.size(), 2 * spiked.size() + 5);
}

}  // namespace
}  // namespace imualign
