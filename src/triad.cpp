// Cluster orientation from marker positions. docs/math.md Eqs. (5)-(7).
#include "imualign/triad.h"

#include <Eigen/Eigenvalues>

#include "imualign/errors.h"
#include "imualign/nearest_rotation.h"

namespace imualign {
namespace {

std::vector<std::size_t> cluster_indices(const MarkerSeries& markers, const ClusterOptions& options) {
  std::vector<std::size_t> idx = options.marker_indices;
  if (idx.empty()) {
    for (std::size_t i = 0; i < markers.markers(); ++i) idx.push_back(i);
  }
  if (idx.size() < 3) {
    throw OptionsError("a marker cluster needs at least 3 markers, got " + std::to_string(idx.size()));
  }
  for (std::size_t i : idx) {
    if (i >= markers.markers()) {
      throw OptionsError("marker index " + std::to_string(i) + " is out of range (" +
                         std::to_string(markers.markers()) + " markers)");
    }
  }
  return idx;
}

// R_world_marker of the triad A, B, C (columns are the marker axes in world coordinates), or
// false when the three are (nearly) collinear.
bool triad_axes(const Vector3d& a, const Vector3d& b, const Vector3d& c, double min_spread_m, Matrix3d* r) {
  const Vector3d ab = b - a;
  const Vector3d n = ab.cross(c - a);
  const double len = ab.norm();
  if (!(len > min_spread_m) || !(n.norm() > min_spread_m * len)) return false;
  const Vector3d x = ab / len;
  const Vector3d z = n.normalized();
  r->col(0) = x;
  r->col(1) = z.cross(x);
  r->col(2) = z;
  return true;
}

}  // namespace

ClusterGeometry estimate_cluster_geometry(const MarkerSeries& markers, const ClusterOptions& options) {
  const std::vector<std::size_t> idx = cluster_indices(markers, options);
  const std::size_t n = idx.size();
  ClusterGeometry geometry;
  geometry.p_marker_m.assign(n, Vector3d::Zero());
  std::vector<Vector3d> world(n);
  // Up to ~10000 frames spread over the recording: the mean is then good to noise / 100.
  const std::size_t stride = std::max<std::size_t>(1, markers.frames() / 10000);
  for (std::size_t f = 0; f < markers.frames(); f += stride) {
    bool all = true;
    for (std::size_t j = 0; j < n && all; ++j) {
      world[j] = markers.at(f, idx[j]);
      all = world[j].allFinite();
    }
    Matrix3d r;
    if (!all || !triad_axes(world[0], world[1], world[2], options.min_spread_m, &r)) continue;
    Vector3d centroid = Vector3d::Zero();
    for (const auto& p : world) centroid += p;
    centroid /= static_cast<double>(n);
    for (std::size_t j = 0; j < n; ++j) geometry.p_marker_m[j] += r.transpose() * (world[j] - centroid);
    ++geometry.frames_used;
  }
  if (geometry.frames_used == 0) return geometry;
  for (auto& p : geometry.p_marker_m) p /= static_cast<double>(geometry.frames_used);
  // Express the mean geometry in its own triad, so that the frame definition holds exactly.
  Matrix3d r;
  if (triad_axes(geometry.p_marker_m[0], geometry.p_marker_m[1], geometry.p_marker_m[2], 0.0, &r)) {
    for (auto& p : geometry.p_marker_m) p = r.transpose() * p;
  }
  return geometry;
}

ClusterResult cluster_orientation(const MarkerSeries& markers, const ClusterOptions& options) {
  const std::vector<std::size_t> idx = cluster_indices(markers, options);
  const std::size_t n = idx.size();
  ClusterResult result;
  result.orientation.time_s = markers.time_s;
  result.orientation.q_world_marker.assign(markers.frames(), missing_quat());
  if (options.fit == ClusterFit::least_squares) {
    result.geometry = estimate_cluster_geometry(markers, options);
    if (result.geometry.frames_used == 0) {
      result.status = "no_geometry";
      result.message = "no frame shows all cluster markers, so the cluster geometry is unknown";
      result.frames_missing = markers.frames();
      return result;
    }
  }
  const auto& local = result.geometry.p_marker_m;
  std::vector<Vector3d> world(n);
  std::vector<std::size_t> present;
  double sum_sq = 0.0;
  std::size_t n_residuals = 0;
  for (std::size_t f = 0; f < markers.frames(); ++f) {
    present.clear();
    for (std::size_t j = 0; j < n; ++j) {
      world[j] = markers.at(f, idx[j]);
      if (world[j].allFinite()) present.push_back(j);
    }
    Quaterniond& q = result.orientation.q_world_marker[f];
    if (options.fit == ClusterFit::triad) {
      Matrix3d r;
      if (world[0].allFinite() && world[1].allFinite() && world[2].allFinite() &&
          triad_axes(world[0], world[1], world[2], options.min_spread_m, &r)) {
        q = canonical(Quaterniond(r));
      }
      continue;
    }
    if (present.size() < 3) continue;
    Vector3d c_world = Vector3d::Zero();
    Vector3d c_local = Vector3d::Zero();
    for (std::size_t j : present) {
      c_world += world[j];
      c_local += local[j];
    }
    c_world /= static_cast<double>(present.size());
    c_local /= static_cast<double>(present.size());
    Matrix3d m = Matrix3d::Zero();
    Matrix3d scatter = Matrix3d::Zero();
    for (std::size_t j : present) {
      const Vector3d l = local[j] - c_local;
      m += (world[j] - c_world) * l.transpose();
      scatter += l * l.transpose();
    }
    if (present.size() < n) {
      // The markers that are present must span a plane, or the rotation about their line is free.
      Eigen::SelfAdjointEigenSolver<Matrix3d> eig;
      eig.computeDirect(scatter, Eigen::EigenvaluesOnly);
      if (!(std::sqrt(std::max(eig.eigenvalues()[1], 0.0)) > options.min_spread_m)) continue;
    }
    // Warm start: the previous frame advanced at its last rate; Newton from there, else eigen.
    bool solved = false;
    if (f >= 1 && !is_missing(result.orientation.q_world_marker[f - 1])) {
      const Quaterniond& q1 = result.orientation.q_world_marker[f - 1];
      Quaterniond guess = q1;
      if (f >= 2 && !is_missing(result.orientation.q_world_marker[f - 2])) {
        guess = q1 * (result.orientation.q_world_marker[f - 2].conjugate() * q1);
      }
      solved = nearest_rotation_newton(m, &guess);
      if (solved) q = guess;
    }
    if (!solved) q = nearest_rotation(m).q;
    const Matrix3d r = q.toRotationMatrix();
    for (std::size_t j : present) {
      sum_sq += (c_world + r * (local[j] - c_local) - world[j]).squaredNorm();
      ++n_residuals;
    }
  }
  for (const auto& q : result.orientation.q_world_marker) result.frames_missing += is_missing(q) ? 1 : 0;
  if (n_residuals > 0) result.fit_rms_m = std::sqrt(sum_sq / static_cast<double>(n_residuals));
  return result;
}

}  // namespace imualign
