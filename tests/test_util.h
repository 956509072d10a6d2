// Shared test helpers: sign-aware quaternion comparison and finite-difference Jacobians.
#pragma once

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "imualign/errors.h"

#include "imualign/quaternion.h"

namespace imualign::test {

/// Angle (deg) between two rotations, insensitive to the quaternions' signs.
inline double rotation_error_deg(const Quaterniond& a, const Quaterniond& b) {
  return angle_between(a, b) * 180.0 / M_PI;
}

/// Passes when the two quaternions are the same rotation (up to sign) within tol_rad.
inline ::testing::AssertionResult same_rotation(const Quaterniond& a, const Quaterniond& b, double tol_rad) {
  const double angle = angle_between(a, b);
  if (angle <= tol_rad) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "rotations differ by " << angle << " rad (tolerance " << tol_rad
                                       << "): [" << a.w() << " " << a.x() << " " << a.y() << " " << a.z() << "] vs ["
                                       << b.w() << " " << b.x() << " " << b.y() << " " << b.z() << "]";
}

inline Quaterniond random_quat(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return quat_from_wxyz(n(rng), n(rng), n(rng), n(rng)).normalized();
}

inline Vector3d random_vec(std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  return Vector3d(n(rng), n(rng), n(rng));
}

/// Central finite-difference Jacobian of f: R^n -> R^m at x, step h.
inline Eigen::MatrixXd numeric_jacobian(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                        const Eigen::VectorXd& x, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd j(f0.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    j.col(i) = (f(xp) - f(xm)) / (2.0 * h);
  }
  return j;
}

/// Expects f to throw an InputError whose message holds every fragment.
template <class F>
inline void expect_input_error(F&& f, const std::vector<std::string>& fragments) {
  try {
    f();
    ADD_FAILURE() << "no error thrown";
  } catch (const InputError& e) {
    for (const auto& frag : fragments) {
      EXPECT_NE(std::string(e.what()).find(frag), std::string::npos) << "'" << frag << "' not in: " << e.what();
    }
  }
}

/// A fixture with its own empty folder per test (named by process and test, so that parallel
/// test runs never share files), removed afterwards.
class TempDirTest : public ::testing::Test {
 protected:
  std::filesystem::path dir_;
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("imualign_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name() + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  /// Writes text to a file in the folder; returns its path.
  std::string write(const std::string& name, const std::string& text) const {
    const auto p = (dir_ / name).string();
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
};

}  // namespace imualign::test
