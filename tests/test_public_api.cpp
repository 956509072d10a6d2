// The public API on its own: this file is compiled against imualign::imualign alone, without the
// internal include path, so that a public header reaching for an internal one fails the build.
// It calibrates the bundled simulated example through the six public headers only.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "imualign/calibrate.h"
#include "imualign/combine.h"
#include "imualign/errors.h"
#include "imualign/evaluate.h"
#include "imualign/io/load.h"
#include "imualign/quaternion.h"
#include "imualign/series.h"
#include "imualign/streaming.h"

namespace fs = std::filesystem;

TEST(PublicApi, IsExactlyTheEightHeaders) {
  std::set<std::string> found;
  const fs::path root = fs::path(IMUALIGN_SOURCE_DIR) / "include";
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (entry.is_regular_file()) found.insert(fs::relative(entry.path(), root).generic_string());
  }
  const std::set<std::string> expected = {"imualign/calibrate.h", "imualign/series.h", "imualign/errors.h",
                                          "imualign/quaternion.h", "imualign/io/load.h", "imualign/streaming.h",
                                          "imualign/evaluate.h", "imualign/combine.h"};
  EXPECT_EQ(found, expected);
}

TEST(PublicApi, CalibratesTheBundledExample) {
  const fs::path dir = fs::path(IMUALIGN_SOURCE_DIR) / "examples" / "simulated";
  const imualign::LoadedImu imu = imualign::load_imu((dir / "imu.csv").string());
  const imualign::LoadedOptical optical = imualign::load_optical((dir / "optical.csv").string());
  ASSERT_EQ(optical.optical.kind, imualign::OpticalRecording::Kind::markers);

  imualign::CalibrationOptions options;  // every stage's options reachable from calibrate.h
  options.rates.window_s = 0.1;
  options.time_offset_search.max_offset_s = 2.0;
  options.refine.huber_threshold = 3.0;
  options.observability.max_rotation_std_deg = 3.0;
  imualign::ClusterOptions cluster;
  cluster.outlier_factor = 8.0;
  const imualign::CalibrationResult result = imualign::calibrate_markers(imu.imu, optical.optical.markers, options, cluster);
  ASSERT_TRUE(result.usable) << result.message;

  std::ifstream in(dir / "truth.json");
  const nlohmann::json truth = nlohmann::json::parse(in);
  const auto& q = truth.at("q_marker_imu");
  const imualign::Quaterniond q_true(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
  const double error_deg = 2.0 * std::acos(std::min(1.0, std::abs(q_true.dot(result.q_marker_imu)))) * 180.0 / M_PI;
  EXPECT_LT(error_deg, 3.0 * result.rotation_std_deg.maxCoeff() + 1e-3);
  EXPECT_NEAR(result.time_offset_s, truth.at("time_offset_s").get<double>(), 3.0 * result.time_offset_std_s + 1e-4);
}

// The live estimate through the public header: the bundled example's quaternion-free markers are
// not needed; a turn about two axes fed as it would arrive gives an estimate and a sigma.
TEST(PublicApi, StreamingGivesAnEstimate) {
  imualign::StreamingCalibrator live;
  const imualign::Quaterniond q_marker_imu = imualign::quat_from_wxyz(0.9, 0.1, -0.3, 0.2).normalized();
  const imualign::Matrix3d r = q_marker_imu.toRotationMatrix();
  auto omega_marker = [](double t) {
    return imualign::Vector3d(std::sin(3.0 * t), std::cos(2.0 * t), 0.5 * std::sin(5.0 * t + 1.0));
  };
  imualign::Quaterniond q_world_marker = imualign::Quaterniond::Identity();
  for (int i = 0; i <= 20000; ++i) {  // 20 s, gyro at 1 kHz, optical at 200 Hz
    const double t = i * 1e-3;
    live.add_gyro(t, r.transpose() * omega_marker(t));
    if (i % 5 == 0) live.add_orientation(t, q_world_marker);
    q_world_marker = (q_world_marker * imualign::so3_exp(omega_marker(t + 0.5e-3) * 1e-3)).normalized();
  }
  const imualign::StreamingEstimate e = live.estimate();
  ASSERT_TRUE(e.ok) << e.message;
  EXPECT_LT(imualign::angle_between(e.q_marker_imu, q_marker_imu) * 180.0 / M_PI, 0.01);
  EXPECT_TRUE(e.rotation_std_deg.allFinite());
}

TEST(PublicApi, BadOptionsThrowTheDocumentedError) {
  imualign::CalibrationOptions options;
  options.rates.window_s = -1.0;
  EXPECT_THROW(options.validate(), imualign::OptionsError);
}

// evaluate.h through the public headers: a calibration's alignment, and an estimate that is the
// reference turned by 2 degrees about the earth's vertical, judged as 2 degrees of heading.
TEST(PublicApi, EvaluatesAnEstimateThroughACalibration) {
  imualign::CalibrationResult calibration;
  calibration.q_marker_imu = imualign::Quaterniond(Eigen::AngleAxisd(0.4, imualign::Vector3d(1, 2, 3).normalized()));
  calibration.time_offset_s = 0.02;
  calibration.covariance(6, 6) = 1e-6;
  const imualign::ReferenceAlignment a = imualign::reference_alignment(calibration);
  EXPECT_DOUBLE_EQ(a.covariance(3, 3), 1e-6);
  imualign::OrientationSeries optical, estimate;
  for (int i = 0; i < 500; ++i) {
    const double t = 0.01 * i;
    optical.time_s.push_back(t);
    optical.q_world_marker.push_back(imualign::Quaterniond(Eigen::AngleAxisd(0.5 * t, imualign::Vector3d(0, 1, 1).normalized())));
  }
  const imualign::Quaterniond turn(Eigen::AngleAxisd(2.0 * M_PI / 180.0, imualign::Vector3d::UnitZ()));
  for (int i = 0; i < 400; ++i) {  // on the IMU clock: t_optical = t_imu + 0.02
    const double t_imu = 0.01 * i;
    estimate.time_s.push_back(t_imu);
    const imualign::Quaterniond q_world_marker(Eigen::AngleAxisd(0.5 * (t_imu + 0.02), imualign::Vector3d(0, 1, 1).normalized()));
    estimate.q_world_marker.push_back(turn * q_world_marker * calibration.q_marker_imu);
  }
  const imualign::EvaluationResult r = imualign::evaluate_orientation(estimate, optical, a);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_NEAR(r.movement_phase.heading_rmse_deg, 2.0, 1e-3);
  EXPECT_NEAR(r.movement_phase.inclination_rmse_deg, 0.0, 1e-3);
}
