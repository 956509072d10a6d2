// Cluster orientation from markers: frame definition, least squares, missing markers.
#include "triad.h"

#include <cstdio>

#include "nearest_rotation.h"

#include "imualign/errors.h"
#include "simulate.h"
#include "test_util.h"

namespace imualign {
namespace {

MarkerSeries make_markers(const std::vector<Vector3d>& local, const std::vector<Quaterniond>& q_world_marker,
                          double noise_m, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  MarkerSeries m;
  for (std::size_t j = 0; j < local.size(); ++j) m.labels.push_back("M" + std::to_string(j + 1));
  for (std::size_t f = 0; f < q_world_marker.size(); ++f) {
    m.time_s.push_back(0.01 * static_cast<double>(f));
    for (const auto& p : local) {
      m.positions_world_m.push_back(Vector3d(0.3, -1.0, 2.0) + q_world_marker[f] * p + test::random_vec(rng, noise_m));
    }
  }
  return m;
}

const std::vector<Vector3d> kCluster = {{0, 0, 0}, {0.1, 0, 0}, {0.03, 0.08, 0}, {0.06, 0.04, 0.03}};

TEST(Triad, FrameIsDefinedByFirstThreeMarkers) {
  // The cluster's own axes: x along M1->M2, z normal to M1 M2 M3. A cluster built in those axes
  // and rotated by q must give exactly q.
  std::mt19937_64 rng(1);
  std::vector<Quaterniond> truth;
  for (int i = 0; i < 20; ++i) truth.push_back(test::random_quat(rng));
  const MarkerSeries m = make_markers(kCluster, truth, 0.0, 2);
  for (ClusterFit fit : {ClusterFit::least_squares, ClusterFit::triad}) {
    ClusterOptions o;
    o.fit = fit;
    const ClusterResult r = cluster_orientation(m, o);
    ASSERT_EQ(r.status, "ok");
    EXPECT_EQ(r.frames_missing, 0u);
    for (std::size_t f = 0; f < truth.size(); ++f) {
      EXPECT_TRUE(test::same_rotation(r.orientation.q_world_marker[f], truth[f], 1e-12));
      EXPECT_GE(r.orientation.q_world_marker[f].w(), 0.0);
    }
  }
}

TEST(Triad, GeometryIsCentredInTheMarkerFrame) {
  std::mt19937_64 rng(1);
  std::vector<Quaterniond> truth;
  for (int i = 0; i < 10; ++i) truth.push_back(test::random_quat(rng));
  const ClusterGeometry g = estimate_cluster_geometry(make_markers(kCluster, truth, 0.0, 3), {});
  ASSERT_EQ(g.frames_used, 10u);
  Vector3d c = Vector3d::Zero();
  for (const auto& p : kCluster) c += p;
  c /= 4.0;
  for (std::size_t j = 0; j < 4; ++j) EXPECT_LT((g.p_marker_m[j] - (kCluster[j] - c)).norm(), 1e-14);
}

TEST(Triad, LeastSquaresBeatsTheTriadUnderNoise) {
  std::mt19937_64 rng(9);
  std::vector<Quaterniond> truth;
  for (int i = 0; i < 2000; ++i) truth.push_back(test::random_quat(rng));
  const MarkerSeries m = make_markers(kCluster, truth, 0.5e-3, 10);
  double err_ls = 0, err_triad = 0;
  ClusterOptions ls, triad;
  triad.fit = ClusterFit::triad;
  const ClusterResult a = cluster_orientation(m, ls);
  const ClusterResult b = cluster_orientation(m, triad);
  for (std::size_t f = 0; f < truth.size(); ++f) {
    err_ls += std::pow(angle_between(a.orientation.q_world_marker[f], truth[f]), 2);
    err_triad += std::pow(angle_between(b.orientation.q_world_marker[f], truth[f]), 2);
  }
  EXPECT_LT(err_ls, 0.8 * err_triad);
  // RMS 3-D distance after a 6-parameter fit of 4 markers: sigma sqrt((3n - 6) / n).
  EXPECT_NEAR(a.fit_rms_m, 0.5e-3 * std::sqrt(6.0 / 4.0), 0.05e-3);
}

TEST(Triad, TooFewMarkersGiveMissingFramesNeverGuesses) {
  std::vector<Quaterniond> truth(5, Quaterniond::Identity());
  MarkerSeries m = make_markers(kCluster, truth, 0.0, 4);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  m.positions_world_m[1 * 4 + 0].setConstant(nan);  // frame 1: one marker lost, three left
  m.positions_world_m[2 * 4 + 0].setConstant(nan);  // frame 2: two lost
  m.positions_world_m[2 * 4 + 1].setConstant(nan);
  const ClusterResult r = cluster_orientation(m, {});
  EXPECT_FALSE(is_missing(r.orientation.q_world_marker[1]));
  EXPECT_TRUE(test::same_rotation(r.orientation.q_world_marker[1], truth[1], 1e-12));
  EXPECT_TRUE(is_missing(r.orientation.q_world_marker[2]));
  EXPECT_EQ(r.frames_missing, 1u);
  ClusterOptions triad;
  triad.fit = ClusterFit::triad;
  EXPECT_TRUE(is_missing(cluster_orientation(m, triad).orientation.q_world_marker[1]));  // A is gone
}

TEST(Triad, CollinearRemainderIsMissing) {
  // M1, M2 and a marker on their line: three markers present but no plane.
  const std::vector<Vector3d> local = {{0, 0, 0}, {0.1, 0, 0}, {0.03, 0.08, 0}, {0.05, 0, 0}};
  std::vector<Quaterniond> truth(3, Quaterniond::Identity());
  MarkerSeries m = make_markers(local, truth, 0.0, 5);
  m.positions_world_m[1 * 4 + 2].setConstant(std::numeric_limits<double>::quiet_NaN());
  const ClusterResult r = cluster_orientation(m, {});
  EXPECT_FALSE(is_missing(r.orientation.q_world_marker[0]));
  EXPECT_TRUE(is_missing(r.orientation.q_world_marker[1]));
}

TEST(Triad, RejectsFewerThanThreeMarkers) {
  MarkerSeries m;
  m.labels = {"A", "B"};
  EXPECT_THROW(cluster_orientation(m, {}), OptionsError);
  ClusterOptions o;
  o.marker_indices = {0, 1, 7};
  m.labels = {"A", "B", "C"};
  EXPECT_THROW(cluster_orientation(m, o), OptionsError);
}

TEST(Triad, SimulatedClusterMatchesItsTruth) {
  SimulationOptions s;
  s.duration_s = 2.0;
  s.marker_noise_m = 0.0;
  s.markers = 5;
  const SimulatedRecording rec = simulate(s);
  const ClusterResult r = cluster_orientation(rec.markers, {});
  for (std::size_t f = 0; f < rec.orientation.size(); ++f) {
    ASSERT_TRUE(test::same_rotation(r.orientation.q_world_marker[f], rec.orientation.q_world_marker[f], 1e-11));
  }
}

// The frames are fitted in fixed blocks shared out over the threads: the same bits for any
// number of threads, with spikes for the rejection pass and a dropout across a block's seam
// (8192 frames).
TEST(Triad, ClusterFitIsTheSameForAnyNumberOfThreads) {
  SimulationOptions s;
  s.duration_s = 120.0;  // 24000 frames at 200 Hz: three blocks
  s.markers = 4;
  s.seed = 11;
  SimulatedRecording rec = simulate(s);
  auto& p = rec.markers.positions_world_m;
  for (std::size_t f = 8180; f < 8200; ++f) p[f * 4 + 0] = Vector3d::Constant(std::nan(""));
  for (std::size_t f = 1000; f < 24000; f += 997) p[f * 4 + 2] += Vector3d(0.05, 0.0, 0.0);
  ClusterOptions o;
  o.threads = 1;
  const ClusterResult one = cluster_orientation(rec.markers, o);
  EXPECT_GT(one.markers_dropped, 10u);
  for (unsigned threads : {2u, 3u, 7u}) {
    o.threads = threads;
    const ClusterResult r = cluster_orientation(rec.markers, o);
    ASSERT_EQ(r.orientation.size(), one.orientation.size());
    for (std::size_t f = 0; f < r.orientation.size(); ++f) {
      ASSERT_EQ(r.orientation.q_world_marker[f].coeffs(), one.orientation.q_world_marker[f].coeffs()) << "frame " << f;
    }
    EXPECT_EQ(r.markers_dropped, one.markers_dropped);
    EXPECT_EQ(r.frames_rejected, one.frames_rejected);
    EXPECT_EQ(r.fit_rms_m, one.fit_rms_m);
  }
}

// Eq. (6a): the predicted covariance of the frame's definition error matches the spread of the
// true error over seeds. The error is the rotation that takes the true geometry (centred) onto
// the estimated one. 200 seeds: the RMS of each axis is known to about 5 %, so the band is 3 of
// those. Reached: ratios 1.12 / 1.02 / 0.99 (x / y / z); with the medians' cross-covariance taken
// as (pi/2) rho instead of arcsin(rho) 1.10 / 1.01 / 0.90.
TEST(Triad, FrameDefinitionErrorMatchesItsPrediction) {
  Vector3d sum_e2 = Vector3d::Zero(), sum_pred = Vector3d::Zero();
  const int seeds = 200;
  for (int seed = 0; seed < seeds; ++seed) {
    SimulationOptions s;
    s.seed = 5000 + static_cast<std::uint64_t>(seed);
    s.duration_s = 10.0;
    s.marker_noise_m = 3e-4;
    const SimulatedRecording rec = simulate(s);
    const ClusterGeometry g = estimate_cluster_geometry(rec.markers, {});
    ASSERT_EQ(g.p_marker_m.size(), rec.cluster_p_marker_m.size());
    Vector3d centroid = Vector3d::Zero();
    for (const auto& p : rec.cluster_p_marker_m) centroid += p;
    centroid /= static_cast<double>(rec.cluster_p_marker_m.size());
    Matrix3d outer = Matrix3d::Zero();
    for (std::size_t j = 0; j < g.p_marker_m.size(); ++j) {
      outer += g.p_marker_m[j] * (rec.cluster_p_marker_m[j] - centroid).transpose();
    }
    const Vector3d e = so3_log(nearest_rotation(outer).q);
    sum_e2 += e.cwiseProduct(e);
    sum_pred += g.frame_covariance_rad2.diagonal();
  }
  for (int i = 0; i < 3; ++i) {
    const double ratio = std::sqrt(sum_e2[i] / sum_pred[i]);
    std::printf("axis %d: RMS error %.3g rad, predicted %.3g rad (ratio %.3f)\n", i, std::sqrt(sum_e2[i] / seeds),
                std::sqrt(sum_pred[i] / seeds), ratio);
    EXPECT_GT(ratio, 0.85) << "axis " << i;
    EXPECT_LT(ratio, 1.15) << "axis " << i;
  }
}

}  // namespace
}  // namespace imualign
