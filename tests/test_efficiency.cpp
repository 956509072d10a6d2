// Efficiency (issue 8, item 11): the default's error against the Cramér-Rao bound that treats the
// orientation trajectory as unknown and includes the optical noise (docs/math.md Eq. 45a).
//
// The data: white orientation noise u_k (body axes, covariance s^2 I) on every optical sample,
// white gyro noise of density d. With the trajectory a free nuisance, everything the data say
// about the parameters is in the differences between the optical increment of each pair of
// successive samples and the gyro's: e_k = (B_k u_k - A_k u_{k+1}) / T + v_k, A_k = I + [phi_k]x / 2,
// B_k = A_k^T (first order in the turn phi_k between the samples), v_k the gyro noise of the
// window's mean rate (d^2 / T per axis). The e_k have a block-tridiagonal covariance
// (D_k = (A S A^T + B S B^T) / T^2 + d^2 / T, Cov(e_k, e_{k-1}) = -B_k S A_{k-1}^T / T^2), and the
// bound is (J^T Sigma^-1 J)^-1 over [rotation, bias, offset], J from the true rates:
// d e / d theta = -[phi_k]x / T, d e / d b = -R, d e / d offset = -(omega(t_{k+1}) - omega(t_k)) / T.
// Sigma^-1 J comes from a block LDL^T factorisation, written here independently of the library.
#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "imualign/calibrate.h"
#include "simulate.h"

namespace imualign {
namespace {

using Matrix37 = Eigen::Matrix<double, 3, 7>;
using Matrix7 = Eigen::Matrix<double, 7, 7>;

// The bound's rotation block (rad^2) for one recording.
Matrix3d rotation_bound(const SimulationOptions& sim, const SimulatedRecording& rec, double s_rad) {
  const SimulatedMotion motion(sim);
  const Matrix3d r = rec.truth.q_marker_imu.toRotationMatrix();
  const Matrix3d s = s_rad * s_rad * Matrix3d::Identity();
  const double gyro_var_times_t = sim.gyro_noise_density * sim.gyro_noise_density;  // d^2: v variance = d^2 / T
  const auto& t = rec.orientation.time_s;
  const auto& q = rec.orientation.q_world_marker;
  Matrix7 information = Matrix7::Zero();
  Matrix3d s_previous = Matrix3d::Zero();  // the previous pivot of the block LDL^T
  Matrix37 y_previous = Matrix37::Zero();
  Matrix3d a_previous = Matrix3d::Zero();
  for (std::size_t k = 0; k + 1 < t.size(); ++k) {
    const double dt = t[k + 1] - t[k];
    const Vector3d phi = so3_log(q[k].conjugate() * q[k + 1]);
    const Matrix3d a = (Matrix3d::Identity() + 0.5 * skew(phi)) / dt;
    const Matrix3d b = a.transpose();
    Matrix37 j;
    j.leftCols<3>() = -skew(phi) / dt;
    j.middleCols<3>(3) = -r;
    j.col(6) = -(motion.omega_marker(t[k + 1]) - motion.omega_marker(t[k])) / dt;
    const Matrix3d d = a * s * a.transpose() + b * s * b.transpose() + gyro_var_times_t / dt * Matrix3d::Identity();
    Matrix3d pivot = d;
    Matrix37 y = j;
    if (k > 0) {
      const Matrix3d c = -b * s * a_previous.transpose();  // Cov(e_k, e_{k-1})
      const Matrix3d l = c * s_previous.inverse();
      pivot = d - l * c.transpose();
      y = j - l * y_previous;
    }
    information += y.transpose() * pivot.inverse() * y;
    s_previous = pivot;
    y_previous = y;
    a_previous = a;
  }
  return information.inverse().topLeftCorner<3, 3>();
}

struct Case {
  const char* name;
  MotionKind motion;
  double optical_hz;
};

// The default (whitened) fit reaches the bound to within 1.3x on rich and on walking motion, at
// 200 and 400 Hz; the ordinary fit over 0.1 s rate windows is printed for comparison.
TEST(Efficiency, DefaultIsWithinOnePointThreeOfTheTrajectoryNuisanceBound) {
  const double s_rad = 2e-3;  // a 0.3 mm, 12 cm cluster
  const int seeds = 16;
  for (const Case& c : {Case{"rich 200 Hz", MotionKind::rich, 200.0}, Case{"rich 400 Hz", MotionKind::rich, 400.0},
                        Case{"walking 200 Hz", MotionKind::walking, 200.0}}) {
    double bound_sum = 0.0, err_default = 0.0, err_ordinary = 0.0, reported = 0.0, z2_default = 0.0, z2_ordinary = 0.0;
    int used = 0;
    for (int i = 0; i < seeds; ++i) {
      SimulationOptions sim;
      sim.seed = 700 + static_cast<std::uint64_t>(i);
      sim.duration_s = 20.0;
      sim.motion = c.motion;
      sim.optical_rate_hz = c.optical_hz;
      sim.time_offset_s = 0.01;
      const SimulatedRecording rec = simulate(sim);
      OrientationSeries optical = rec.orientation;
      std::mt19937_64 rng(900 + static_cast<std::uint64_t>(i));
      std::normal_distribution<double> n(0.0, s_rad);
      for (auto& qk : optical.q_world_marker) qk = canonical(qk * so3_exp(Vector3d(n(rng), n(rng), n(rng))));
      CalibrationOptions options;
      options.quaternion_class_known = true;
      // The bound knows K = I; on walking the default would estimate K (Eq. 41d), a larger model.
      options.gyro_scale = GyroScaleMode::off;
      const CalibrationResult whitened = calibrate(rec.imu, optical, options);
      options.whiten = false;
      const CalibrationResult ordinary = calibrate(rec.imu, optical, options);
      ASSERT_TRUE(whitened.usable) << c.name << ": " << whitened.message;
      ASSERT_EQ(whitened.diagnostics.fit_weighting, "whitened") << c.name;
      ++used;
      const Matrix3d b = rotation_bound(sim, rec, s_rad);
      bound_sum += b.trace();
      reported += whitened.covariance.topLeftCorner<3, 3>().trace();
      const Vector3d e_default = so3_log(whitened.q_marker_imu * rec.truth.q_marker_imu.conjugate());
      const Vector3d e_ordinary = so3_log(ordinary.q_marker_imu * rec.truth.q_marker_imu.conjugate());
      err_default += e_default.squaredNorm();
      err_ordinary += e_ordinary.squaredNorm();
      z2_default += e_default.dot(b.ldlt().solve(e_default));
      z2_ordinary += e_ordinary.dot(b.ldlt().solve(e_ordinary));
    }
    const double bound = std::sqrt(bound_sum / used);
    // Per direction: the error's Mahalanobis distance in the bound, RMS per degree of freedom
    // (16 seeds x 3 axes: it scatters by about 1/sqrt(96) = 10 %); the RMS norm is dominated by
    // the weakest axis and scatters more.
    const double ratio_default = std::sqrt(z2_default / (3.0 * used));
    const double ratio_ordinary = std::sqrt(z2_ordinary / (3.0 * used));
    std::printf("%-15s bound %.5f deg (RMS norm); error / bound per direction: whitened %.2fx, ordinary %.2fx; RMS "
                "norm: whitened %.2fx (its own sigma %.2fx), ordinary %.2fx\n",
                c.name, bound * 180.0 / M_PI, ratio_default, ratio_ordinary, std::sqrt(err_default / used) / bound,
                std::sqrt(reported / used) / bound, std::sqrt(err_ordinary / used) / bound);
    EXPECT_LT(ratio_default, 1.3) << c.name;
    EXPECT_GT(ratio_default, 0.75) << c.name << ": below the bound, the bound is wrong";
  }
}

}  // namespace
}  // namespace imualign
