// Bar-Itzhack's nearest rotation against the SVD polar decomposition.
#include "nearest_rotation.h"

#include <Eigen/SVD>

#include "test_util.h"

namespace imualign {
namespace {

Matrix3d polar_rotation(const Matrix3d& m) {
  const Eigen::JacobiSVD<Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3d d = Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

TEST(NearestRotation, KMatrixGivesTraceForm) {
  std::mt19937_64 rng(3);
  const Matrix3d m = Matrix3d::Random();
  const Quaterniond q = test::random_quat(rng);
  const Eigen::Vector4d v(q.w(), q.x(), q.y(), q.z());
  EXPECT_NEAR(v.dot(nearest_rotation_k_matrix(m) * v), (q.toRotationMatrix().transpose() * m).trace(), 1e-12);
}

TEST(NearestRotation, ExactRotationReturnsItself) {
  std::mt19937_64 rng(4);
  for (int i = 0; i < 50; ++i) {
    const Quaterniond q = test::random_quat(rng);
    const NearestRotation nr = nearest_rotation(q.toRotationMatrix());
    EXPECT_TRUE(test::same_rotation(nr.q, q, 1e-12));
    EXPECT_GE(nr.q.w(), 0.0);
    EXPECT_GT(nr.eigenvalue_gap, 0.5);
  }
}

TEST(NearestRotation, MatchesSvdPolarOnNoisyMatrices) {
  std::mt19937_64 rng(8);
  for (int i = 0; i < 200; ++i) {
    const Matrix3d m = test::random_quat(rng).toRotationMatrix() + 0.3 * Matrix3d::Random();
    const Matrix3d expected = polar_rotation(m);
    const Matrix3d got = nearest_rotation(m).q.toRotationMatrix();
    EXPECT_LT((got - expected).norm(), 1e-9) << "case " << i;
  }
}

TEST(NearestRotation, RotationByPiAndScaledMatrices) {
  const Matrix3d half_turn = so3_exp(Vector3d(0, M_PI, 0)).toRotationMatrix();
  EXPECT_TRUE(test::same_rotation(nearest_rotation(half_turn).q, so3_exp(Vector3d(0, M_PI, 0)), 1e-12));
  // Scale does not matter: a scaled rotation (a cross-covariance) gives the rotation.
  EXPECT_TRUE(test::same_rotation(nearest_rotation(1e-6 * half_turn).q, so3_exp(Vector3d(0, M_PI, 0)), 1e-12));
}

TEST(NearestRotation, RankOneMatrixIsReportedAmbiguous) {
  const Matrix3d m = Vector3d(1, 0, 0) * Vector3d(1, 0, 0).transpose();
  EXPECT_LT(nearest_rotation(m).eigenvalue_gap, 1e-12);
}

}  // namespace
}  // namespace imualign
