// The kernel covariance's bandwidth (docs/math.md Eq. 26b) on long series, where the rule used to
// fail: a white influence must get a short bandwidth and its H^-1 M H^-1 must equal H^-1, and a
// slowly correlated one must keep at least min_kernel_dof degrees of freedom.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "covariance.h"

namespace imualign {
namespace {

struct Series {
  ScoreSeries scores;
  Matrix14d h = Matrix14d::Zero();
};

// n windows whose influence follows psi_k = phi psi_{k-1} + sqrt(1 - phi^2) e_k (unit variance),
// with Jacobians [A_k | I] in the rotation and bias columns, A_k a random matrix.
Series make_series(std::size_t n, double phi, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Series s;
  Vector3d psi = Vector3d::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    const Vector3d e(normal(rng), normal(rng), normal(rng));
    psi = k == 0 ? e : Vector3d(phi * psi + std::sqrt(1.0 - phi * phi) * e);
    Matrix314d j = Matrix314d::Zero();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) j(r, c) = normal(rng);
      j(r, 3 + r) = 1.0;
    }
    s.scores.add(psi, j, false);
    s.h += j.transpose() * j;
  }
  return s;
}

const std::vector<int> kRotationAndBias = {0, 1, 2, 3, 4, 5};

TEST(Covariance, WhiteInfluenceOnALongSeriesGetsAShortBandwidthAndTheTextbookCovariance) {
  // 200 000 windows: the autocorrelation must be summed over all of them. A subsample's scatter
  // (about 1/sqrt(N)) exceeds Politis' threshold here, and the bandwidth then ran to n/8 with
  // 3 degrees of freedom: a 1-hour recording was refused as too short.
  const Series s = make_series(200000, 0.0, 11);
  CovarianceSettings settings;
  const CovarianceEstimate c = estimate_covariance(s.scores, s.h, kRotationAndBias, settings);
  EXPECT_LE(c.bandwidth_windows, 5u);
  EXPECT_GT(c.dof, 10000.0);
  // For a white unit-variance influence M = H, so the covariance is H^-1.
  const Eigen::MatrixXd expected = active_block(s.h, kRotationAndBias).inverse();
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(c.covariance(i, i) / expected(i, i), 1.0, 0.05) << "parameter " << i;
  }
}

TEST(Covariance, SlowCorrelationOnALongSeriesKeepsTheKernelsDegreesOfFreedom) {
  // Correlated over thousands of windows: no quiet lag before the cap. Over max_model_windows the
  // cap leaves min_kernel_dof (64) degrees of freedom: ν = n / (1 + 8L/3).
  const Series s = make_series(100000, 0.999, 12);
  CovarianceSettings settings;
  const CovarianceEstimate c = estimate_covariance(s.scores, s.h, kRotationAndBias, settings);
  EXPECT_GE(c.dof, settings.min_kernel_dof - 0.5);
  EXPECT_LT(c.dof, 70.0);
  // The long-run variance of an AR(1) is (1 + phi) / (1 - phi) = 1999 times the white one; a
  // bandwidth of ~585 windows (about half the correlation time) catches a good part of it.
  const Eigen::MatrixXd white = active_block(s.h, kRotationAndBias).inverse();
  EXPECT_GT(c.covariance(3, 3) / white(3, 3), 300.0);
}

TEST(Covariance, SlowCorrelationOnAShortSeriesIsNotCappedByDegreesOfFreedom) {
  // Under max_model_windows the model floor (Eq. 26c) covers a short middle; the bandwidth may
  // then reach n/8.
  const Series s = make_series(20000, 0.999, 13);
  const CovarianceEstimate c = estimate_covariance(s.scores, s.h, kRotationAndBias, CovarianceSettings{});
  EXPECT_EQ(c.bandwidth_windows, 2500u);
}

// Eq. 26e: a trailing block (the gyro scale) whose error is sqrt(f) times what C says, and the
// rest depending on it as C says. Built independently as A C A^T with o' = o + (sqrt(f) - 1) G s,
// s' = sqrt(f) s, G = C_os C_ss^-1; and the rest's part independent of s is what it was.
TEST(Covariance, AnInflatedScaleBlockCarriesIntoWhatDependsOnIt) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd a(5, 5);
  for (int i = 0; i < 5; ++i) {
    for (int k = 0; k < 5; ++k) a(i, k) = normal(rng);
  }
  const Eigen::MatrixXd c = a * a.transpose() + 0.1 * Eigen::MatrixXd::Identity(5, 5);
  const double f = 3.7;
  const Eigen::MatrixXd out = inflate_trailing_block(c, 2, f);

  const Eigen::MatrixXd g = c.topRightCorner(3, 2) * c.bottomRightCorner(2, 2).inverse();
  Eigen::MatrixXd t = Eigen::MatrixXd::Identity(5, 5);
  t.topRightCorner(3, 2) = (std::sqrt(f) - 1.0) * g;
  t.bottomRightCorner(2, 2) *= std::sqrt(f);
  const Eigen::MatrixXd expected = t * c * t.transpose();
  EXPECT_LT((out - expected).norm(), 1e-10 * expected.norm()) << out << "\n\n" << expected;

  auto conditional = [](const Eigen::MatrixXd& m) {
    return Eigen::MatrixXd(m.topLeftCorner(3, 3) -
                           m.topRightCorner(3, 2) * m.bottomRightCorner(2, 2).inverse() * m.bottomLeftCorner(2, 3));
  };
  EXPECT_LT((conditional(out) - conditional(c)).norm(), 1e-10 * c.norm());
  EXPECT_NEAR(out(4, 4), f * c(4, 4), 1e-12 * c(4, 4));
  // What the scale does not touch stays: a rest independent of the scale is not inflated.
  Eigen::MatrixXd independent = c;
  independent.topRightCorner(3, 2).setZero();
  independent.bottomLeftCorner(2, 3).setZero();
  const Eigen::MatrixXd kept = inflate_trailing_block(independent, 2, f);
  EXPECT_LT((kept.topLeftCorner(3, 3) - independent.topLeftCorner(3, 3)).norm(), 1e-12 * c.norm());
}

}  // namespace
}  // namespace imualign
