// Madgwick's gradient-descent orientation filter (S. O. H. Madgwick, "An efficient orientation
// filter for inertial and inertial/magnetic sensor arrays", 2010, Eqs. 25-34 and 42-45), written
// here from the published equations to cross-check `imualign evaluate` against BROAD's published
// results. Not part of the library: imualign judges fusion, it does not fuse.
//
// Two details follow x-io's widely used implementation, which BROAD ran:
// - the earth field's reference b = (b_x, 0, b_z) is taken as half of (|h_xy|, h_z) (x-io's
//   variables "_2bx" and "_2bz" hold |h_xy| and h_z and stand where the equations have 2 b_x and
//   2 b_z), so the modelled field is half as long as the measured one;
// - the initial state comes from the first accelerometer and magnetometer sample
//   (initial_state()), and the output is turned into ENU by 90° about z (to_enu()).
// The state q is q_earth_imu (earth NWU: x north, z up), scalar first.
#pragma once

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace imualign_tools {

class Madgwick {
 public:
  Madgwick(double beta, double rate_hz) : beta_(beta), dt_(1.0 / rate_hz) {}

  void set_state(const Eigen::Quaterniond& q_earth_imu) { q_ = q_earth_imu; }
  const Eigen::Quaterniond& state() const { return q_; }

  /// One sample: gyro (rad/s), accelerometer (any unit), magnetometer (any unit), IMU frame. A
  /// zero magnetometer reading updates from gyro and accelerometer alone; a zero accelerometer
  /// reading from the gyro alone.
  void update(const Eigen::Vector3d& gyro, const Eigen::Vector3d& acc, const Eigen::Vector3d& mag) {
    const double q1 = q_.w(), q2 = q_.x(), q3 = q_.y(), q4 = q_.z();
    // Eq. (42): the rate of change of the quaternion from the gyro, 0.5 q ⊗ (0, omega).
    Eigen::Vector4d q_dot(0.5 * (-q2 * gyro.x() - q3 * gyro.y() - q4 * gyro.z()),
                          0.5 * (q1 * gyro.x() + q3 * gyro.z() - q4 * gyro.y()),
                          0.5 * (q1 * gyro.y() - q2 * gyro.z() + q4 * gyro.x()),
                          0.5 * (q1 * gyro.z() + q2 * gyro.y() - q3 * gyro.x()));
    if (acc.squaredNorm() > 0.0) {
      const Eigen::Vector3d a = acc.normalized();
      // Eqs. (25)-(26): gravity's objective function and its Jacobian.
      Eigen::Matrix<double, 6, 1> f = Eigen::Matrix<double, 6, 1>::Zero();
      Eigen::Matrix<double, 6, 4> j = Eigen::Matrix<double, 6, 4>::Zero();
      f.head<3>() << 2.0 * (q2 * q4 - q1 * q3) - a.x(), 2.0 * (q1 * q2 + q3 * q4) - a.y(),
          2.0 * (0.5 - q2 * q2 - q3 * q3) - a.z();
      j.topRows<3>() << -2.0 * q3, 2.0 * q4, -2.0 * q1, 2.0 * q2,  //
          2.0 * q2, 2.0 * q1, 2.0 * q4, 2.0 * q3,                  //
          0.0, -4.0 * q2, -4.0 * q3, 0.0;
      int rows = 3;
      if (mag.squaredNorm() > 0.0) {
        const Eigen::Vector3d m = mag.normalized();
        // Eqs. (45)-(46): the field in the earth frame, h = q ⊗ m ⊗ q*, and its reference,
        // here tb = 2 b with b as x-io takes it (half of |h_xy|, h_z; see the header).
        const Eigen::Vector3d h = q_ * m;
        const double tbx = std::hypot(h.x(), h.y()), tbz = h.z();
        // Eqs. (29)-(30) with d = b: the field's objective function and its Jacobian.
        f.tail<3>() << tbx * (0.5 - q3 * q3 - q4 * q4) + tbz * (q2 * q4 - q1 * q3) - m.x(),
            tbx * (q2 * q3 - q1 * q4) + tbz * (q1 * q2 + q3 * q4) - m.y(),
            tbx * (q1 * q3 + q2 * q4) + tbz * (0.5 - q2 * q2 - q3 * q3) - m.z();
        j.bottomRows<3>() << -tbz * q3, tbz * q4, -2.0 * tbx * q3 - tbz * q1, -2.0 * tbx * q4 + tbz * q2,  //
            -tbx * q4 + tbz * q2, tbx * q3 + tbz * q1, tbx * q2 + tbz * q4, -tbx * q1 + tbz * q3,        //
            tbx * q3, tbx * q4 - 2.0 * tbz * q2, tbx * q1 - 2.0 * tbz * q3, tbx * q2;
        rows = 6;
      }
      // Eq. (34): the gradient, normalised; Eq. (43): the step against it.
      const Eigen::Vector4d gradient = j.topRows(rows).transpose() * f.head(rows);
      const double norm = gradient.norm();
      if (norm > 0.0) q_dot -= beta_ * gradient / norm;
    }
    // Eq. (44): integration, then normalisation.
    Eigen::Vector4d q(q1, q2, q3, q4);
    q += q_dot * dt_;
    q.normalize();
    q_ = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
  }

  /// BROAD's initial state (its quatFromAccMag): the axes z = a, x = (a × -m) × a, y = z × x as
  /// the columns of a rotation matrix, turned into a quaternion component by component.
  static Eigen::Quaterniond initial_state(const Eigen::Vector3d& acc, const Eigen::Vector3d& mag) {
    const Eigen::Vector3d z = acc;
    const Eigen::Vector3d x = z.cross(-mag).cross(z);
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d r;
    r.col(0) = x.normalized();
    r.col(1) = y.normalized();
    r.col(2) = z.normalized();
    const double w = std::sqrt((1.0 + r(0, 0) + r(1, 1) + r(2, 2)) / 4.0);
    const double qx = std::copysign(std::sqrt((1.0 + r(0, 0) - r(1, 1) - r(2, 2)) / 4.0), r(2, 1) - r(1, 2));
    const double qy = std::copysign(std::sqrt((1.0 - r(0, 0) + r(1, 1) - r(2, 2)) / 4.0), r(0, 2) - r(2, 0));
    const double qz = std::copysign(std::sqrt((1.0 - r(0, 0) - r(1, 1) + r(2, 2)) / 4.0), r(1, 0) - r(0, 1));
    return Eigen::Quaterniond(w, qx, qy, qz);
  }

  /// From the filter's NWU earth frame to ENU: (cos 45°, 0, 0, sin 45°) ⊗ q, as BROAD does.
  static Eigen::Quaterniond to_enu(const Eigen::Quaterniond& q_nwu_imu) {
    const double c = 1.0 / std::sqrt(2.0);
    return Eigen::Quaterniond(c, 0.0, 0.0, c) * q_nwu_imu;
  }

 private:
  double beta_;
  double dt_;
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
};

}  // namespace imualign_tools
