// Gauss-Newton on SO(3) x R^3: Jacobians against finite differences on the manifold, and
// convergence from poor starts.
#include "imualign/refine.h"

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
    Matrix36d j;
    rate_residual(wm, wi, p.r0, p.b0, &r, &j);
    auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Vector3d rr;
      Matrix36d unused;
      rate_residual(wm, wi, p.r(x), p.b(x), &rr, &unused);
      return rr;
    };
    EXPECT_LT((test::numeric_jacobian(f, Eigen::VectorXd::Zero(6)) - j).norm(), 1e-8);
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
    Matrix36d j;
    increment_residual(dq, jb, b_lin, phi_m, 0.1, p.r0, p.b0, &r, &j);
    auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Vector3d rr;
      Matrix36d unused;
      increment_residual(dq, jb, b_lin, phi_m, 0.1, p.r(x), p.b(x), &rr, &unused);
      return rr;
    };
    const Eigen::MatrixXd numeric = test::numeric_jacobian(f, Eigen::VectorXd::Zero(6));
    EXPECT_LT((numeric.leftCols(3) - j.leftCols<3>()).norm(), 1e-7);
    // The bias block uses J_r^-1(phi) J, first order in the bias change: close, not exact.
    EXPECT_LT((numeric.rightCols(3) - j.rightCols<3>()).norm(), 1e-2 * j.rightCols<3>().norm());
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
    RefineOptions o;
    o.covariance_block_s = 0.05;  // independent residuals: short blocks, many of them
    const RefineResult r = refine_rates(wm, wi, t, q0, Vector3d::Zero(), o);
    EXPECT_TRUE(r.converged) << r.message;
    EXPECT_TRUE(test::same_rotation(r.q_marker_imu, q_true, 1e-3)) << "start " << start_deg << " deg";
    EXPECT_LT((r.gyro_bias_rad_s - b_true).norm(), 1e-3);
    EXPECT_LT(r.iterations, 20);
    EXPECT_NEAR(r.residual_rms_rad_s, 0.01, 0.001);
    // Covariance: positive, about sigma^2 (J^T J)^-1 for independent residuals.
    const Matrix6d expected = 1e-4 * r.information.inverse();
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(r.covariance(i, i) / expected(i, i), 1.0, 0.25) << i;
  }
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

}  // namespace
}  // namespace imualign
