// The paper's linear step (Eqs. 13-20) by accumulated normal equations.
#include "linear_fit.h"

#include "test_util.h"

namespace imualign {
namespace {

TEST(LinearFit, RecoversAGeneralMatrixAndBiasExactly) {
  std::mt19937_64 rng(1);
  const Matrix3d r_tilde = test::random_quat(rng).toRotationMatrix() * Vector3d(1.02, 0.97, 1.0).asDiagonal();
  const Vector3d b(0.01, -0.03, 0.02);
  LinearFitAccumulator acc;
  for (int i = 0; i < 500; ++i) {
    const Vector3d wm = test::random_vec(rng, 2.0);
    acc.add(wm, r_tilde * wm + b);
  }
  const LinearFitResult fit = solve_linear_fit(acc);
  ASSERT_TRUE(fit.ok);
  EXPECT_LT((fit.r_tilde - r_tilde).norm(), 1e-12);
  EXPECT_LT((fit.gyro_bias_rad_s - b).norm(), 1e-13);
  EXPECT_GT(fit.condition_number, 1.0);
  EXPECT_LT(fit.condition_number, 100.0);
}

TEST(LinearFit, NormalMatrixEqualsExplicitDesignProduct) {
  // Build the 3N x 12 design matrix for a small N (only here, in a test) and compare.
  std::mt19937_64 rng(2);
  const int n = 7;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3 * n, 12);
  Eigen::VectorXd y(3 * n);
  LinearFitAccumulator acc;
  for (int k = 0; k < n; ++k) {
    const Vector3d wm = test::random_vec(rng), wi = test::random_vec(rng);
    for (int i = 0; i < 3; ++i) {
      a.block<1, 3>(3 * k + i, 3 * i) = wm.transpose();
      a(3 * k + i, 9 + i) = 1.0;
      y(3 * k + i) = wi[i];
    }
    acc.add(wm, wi);
  }
  EXPECT_LT((acc.normal_matrix() - a.transpose() * a).norm(), 1e-12);
  EXPECT_LT((acc.right_hand_side() - a.transpose() * y).norm(), 1e-12);
  EXPECT_EQ(acc.count(), 7u);
}

TEST(LinearFit, SingleAxisMotionIsSingular) {
  LinearFitAccumulator acc;
  for (int i = 0; i < 100; ++i) {
    const Vector3d wm(0, 0, std::sin(0.1 * i));
    acc.add(wm, wm);
  }
  const LinearFitResult fit = solve_linear_fit(acc);
  EXPECT_FALSE(fit.ok);
  EXPECT_FALSE(fit.condition_number < 1e12);
}

}  // namespace
}  // namespace imualign
