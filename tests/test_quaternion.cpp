// SO(3) helpers, with the hard cases: identity, pi, tiny angles, w < 0, long products.
#include "imualign/quaternion.h"

#include "test_util.h"

namespace imualign {
namespace {

TEST(Quaternion, WxyzBoundaryIsScalarFirst) {
  const Quaterniond q = quat_from_wxyz(0.1, 0.2, 0.3, 0.4);
  EXPECT_EQ(q.w(), 0.1);
  EXPECT_EQ(q.x(), 0.2);
  EXPECT_EQ(q.z(), 0.4);
  const auto c = quat_to_wxyz(q);
  EXPECT_EQ(c[0], 0.1);
  EXPECT_EQ(c[3], 0.4);
}

TEST(Quaternion, MapsFrameBIntoFrameA) {
  // q_a_b: 90 deg about z. The b-frame x axis is the a-frame y axis.
  const Quaterniond q_a_b = so3_exp(Vector3d(0, 0, M_PI / 2));
  const Vector3d v_a = q_a_b * Vector3d::UnitX();
  EXPECT_NEAR(v_a.x(), 0.0, 1e-15);
  EXPECT_NEAR(v_a.y(), 1.0, 1e-15);
  // The same as q ⊗ v ⊗ q*.
  const Quaterniond v_q = q_a_b * Quaterniond(0, 1, 0, 0) * q_a_b.conjugate();
  EXPECT_NEAR((v_q.vec() - v_a).norm(), 0.0, 1e-15);
}

TEST(Quaternion, CanonicalMakesWNonNegative) {
  EXPECT_GE(canonical(quat_from_wxyz(-0.5, 0.5, 0.5, 0.5)).w(), 0.0);
  EXPECT_EQ(canonical(quat_from_wxyz(-0.5, 0.5, 0.5, 0.5)).x(), -0.5);
  const Quaterniond half_turn = canonical(quat_from_wxyz(0.0, -1.0, 0.0, 0.0));
  EXPECT_EQ(half_turn.x(), 1.0);
}

TEST(Quaternion, ExpLogRoundTripOverAllAngles) {
  std::mt19937_64 rng(11);
  for (double angle : {0.0, 1e-12, 1e-8, 1e-4, 0.1, 1.0, 3.0, M_PI - 1e-6, M_PI - 1e-10}) {
    for (int i = 0; i < 20; ++i) {
      const Vector3d axis = test::random_vec(rng).normalized();
      const Vector3d phi = angle * axis;
      const Vector3d back = so3_log(so3_exp(phi));
      EXPECT_LT((back - phi).norm(), 1e-9 * std::max(1.0, angle) + 1e-15) << "angle " << angle;
      EXPECT_NEAR(so3_exp(phi).norm(), 1.0, 1e-15);
    }
  }
}

TEST(Quaternion, LogIgnoresSign) {
  const Quaterniond q = so3_exp(Vector3d(0.3, -0.2, 0.1));
  const Quaterniond neg(-q.w(), -q.x(), -q.y(), -q.z());
  EXPECT_LT((so3_log(q) - so3_log(neg)).norm(), 1e-15);
}

TEST(Quaternion, LogAtPiHasAngleExactlyPi) {
  const Vector3d phi = so3_log(quat_from_wxyz(0.0, 0.0, 1.0, 0.0));
  EXPECT_NEAR(phi.norm(), M_PI, 1e-15);
  EXPECT_NEAR(std::abs(phi.y()), M_PI, 1e-15);
  // w = 1e-12 (just short of pi)
  const Quaterniond q = quat_from_wxyz(1e-12, std::sqrt(1 - 1e-24), 0, 0);
  EXPECT_NEAR(so3_log(q).norm(), M_PI - 2e-12, 1e-14);
}

TEST(Quaternion, TinyAnglesAreExact) {
  const Vector3d phi(1e-10, -2e-10, 3e-10);
  const Quaterniond q = so3_exp(phi);
  EXPECT_NEAR(q.x(), 0.5e-10, 1e-26);
  EXPECT_LT((so3_log(q) - phi).norm(), 1e-25);
}

TEST(Quaternion, ThousandChainedProductsStayUnit) {
  std::mt19937_64 rng(5);
  Quaterniond q = Quaterniond::Identity();
  for (int i = 0; i < 1000; ++i) q = q * so3_exp(test::random_vec(rng, 0.5));
  EXPECT_NEAR(q.norm(), 1.0, 1e-13);
}

TEST(Quaternion, RightJacobiansMatchFiniteDifferences) {
  std::mt19937_64 rng(7);
  for (double angle : {1e-5, 0.3, 2.5}) {
    const Vector3d phi = angle * test::random_vec(rng).normalized();  // below pi: Log stays on one branch
    // Exp(phi + d) ≈ Exp(phi) Exp(J_r d)  =>  J_r = d/dd Log(Exp(phi)^-1 Exp(phi + d))
    auto f = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
      return so3_log(so3_exp(phi).conjugate() * so3_exp(phi + Vector3d(d)));
    };
    const Eigen::MatrixXd jr = test::numeric_jacobian(f, Eigen::VectorXd::Zero(3));
    EXPECT_LT((jr - right_jacobian(phi)).norm(), 1e-8) << "angle " << angle;
    auto g = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
      return so3_log(so3_exp(phi) * so3_exp(Vector3d(d)));
    };
    const Eigen::MatrixXd jri = test::numeric_jacobian(g, Eigen::VectorXd::Zero(3));
    EXPECT_LT((jri - right_jacobian_inverse(phi)).norm(), 1e-7) << "angle " << angle;
    EXPECT_LT((right_jacobian(phi) * right_jacobian_inverse(phi) - Matrix3d::Identity()).norm(), 1e-12);
  }
}

TEST(Quaternion, AngleBetweenIsSignFree) {
  const Quaterniond a = so3_exp(Vector3d(0.1, 0.2, 0.3));
  const Quaterniond b = so3_exp(Vector3d(0.1, 0.2, 0.3) + Vector3d(0, 0, 0.01));
  const Quaterniond b_neg(-b.w(), -b.x(), -b.y(), -b.z());
  EXPECT_NEAR(angle_between(a, b), angle_between(a, b_neg), 1e-15);
  EXPECT_NEAR(angle_between(Quaterniond::Identity(), so3_exp(Vector3d(M_PI, 0, 0))), M_PI, 1e-15);
}

}  // namespace
}  // namespace imualign
