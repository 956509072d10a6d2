// Cluster orientation from marker positions. docs/math.md Eqs. (5)-(7).
#include "triad.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <limits>

#include "imualign/errors.h"
#include "nearest_rotation.h"
#include "pipeline.h"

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
  // Each coordinate's median over up to ~100000 frames spread over the recording (Eq. 6): robust to
  // spikes and swaps in up to half of the frames, and as good as the mean to noise / 100.
  std::vector<std::vector<double>> coords(3 * n);
  const std::size_t stride = std::max<std::size_t>(1, markers.frames() / 100000);
  for (auto& c : coords) c.reserve((markers.frames() + stride - 1) / stride);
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
    for (std::size_t j = 0; j < n; ++j) {
      const Vector3d local = r.transpose() * (world[j] - centroid);
      for (int c = 0; c < 3; ++c) coords[3 * j + static_cast<std::size_t>(c)].push_back(local[c]);
    }
    ++geometry.frames_used;
  }
  if (geometry.frames_used == 0) return geometry;
  const std::size_t m = 3 * n;
  Eigen::VectorXd median(static_cast<Eigen::Index>(m)), mad(static_cast<Eigen::Index>(m));
  // Each coordinate on its own: split over the threads, the same numbers for any number.
  const std::size_t threads = std::min<std::size_t>(resolve_threads(options.threads), m);
  run_on_threads(threads, [&](std::size_t part) {
    std::vector<double> v;
    for (std::size_t i = part; i < m; i += threads) {
      v = coords[i];
      auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
      std::nth_element(v.begin(), mid, v.end());
      const double centre = *mid;
      median[static_cast<Eigen::Index>(i)] = centre;
      for (double& x : v) x = std::abs(x - centre);
      std::nth_element(v.begin(), mid, v.end());
      mad[static_cast<Eigen::Index>(i)] = 1.4826 * *mid;
    }
  });
  // Centre, and express in its own triad, so that the frame definition holds exactly.
  auto shape = [n](const Eigen::VectorXd& c) {
    std::vector<Vector3d> p(n);
    Vector3d centroid = Vector3d::Zero();
    for (std::size_t j = 0; j < n; ++j) {
      p[j] = c.segment<3>(static_cast<Eigen::Index>(3 * j));
      centroid += p[j];
    }
    centroid /= static_cast<double>(n);
    for (auto& v : p) v -= centroid;
    Matrix3d r;
    if (triad_axes(p[0], p[1], p[2], 0.0, &r)) {
      for (auto& v : p) v = r.transpose() * v;
    }
    return p;
  };
  geometry.p_marker_m = shape(median);
  // The frame's definition error (Eq. 6a): the medians err by about arcsin(R) o (s s^T) / N, with
  // s and R the standard deviations and correlations of the frames' local coordinates about them
  // (frames with a coordinate beyond 6 MADs left out); a median error dm turns every fitted
  // orientation by G dm, G from the fit of the perturbed geometry to the estimated one.
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(m));
  std::size_t count = 0;
  Eigen::VectorXd x(static_cast<Eigen::Index>(m));
  for (std::size_t f = 0; f < geometry.frames_used; ++f) {
    bool inlier = true;
    for (std::size_t i = 0; i < m && inlier; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      x[ii] = coords[i][f] - median[ii];
      inlier = std::abs(x[ii]) <= 6.0 * mad[ii] || mad[ii] == 0.0;
    }
    if (!inlier) continue;
    c.selfadjointView<Eigen::Lower>().rankUpdate(x);
    ++count;
  }
  if (count > 10) {
    c = c.selfadjointView<Eigen::Lower>();
    c /= static_cast<double>(count);
    // Two sample medians of jointly normal coordinates with correlation rho covary as
    // sigma_i sigma_j arcsin(rho) / N (the (pi/2) sigma^2 / N of one median where rho = 1).
    const Eigen::VectorXd sd = c.diagonal().cwiseMax(0.0).cwiseSqrt();
    for (Eigen::Index i = 0; i < c.rows(); ++i) {
      for (Eigen::Index k = 0; k < c.cols(); ++k) {
        const double s_ik = sd[i] * sd[k];
        c(i, k) = s_ik > 0.0 ? s_ik * std::asin(std::clamp(c(i, k) / s_ik, -1.0, 1.0)) : 0.0;
      }
    }
    c /= static_cast<double>(count);
    Eigen::MatrixXd g(3, static_cast<Eigen::Index>(m));
    const double eps = 1e-7;
    for (std::size_t i = 0; i < m; ++i) {
      Eigen::VectorXd perturbed = median;
      perturbed[static_cast<Eigen::Index>(i)] += eps;
      const std::vector<Vector3d> p = shape(perturbed);
      Matrix3d outer = Matrix3d::Zero();
      for (std::size_t j = 0; j < n; ++j) outer += geometry.p_marker_m[j] * p[j].transpose();
      g.col(static_cast<Eigen::Index>(i)) = so3_log(nearest_rotation(outer).q) / eps;
    }
    geometry.frame_covariance_rad2 = g * c * g.transpose();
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
  // One thread's working state: the frame's markers, which are present, and their residuals.
  struct Frame {
    std::vector<Vector3d> world;
    std::vector<std::size_t> present;
    std::vector<double> residual;  // per marker, of the last fit
  };
  auto load = [&](std::size_t f, Frame* fr) {
    fr->present.clear();
    for (std::size_t j = 0; j < n; ++j) {
      fr->world[j] = markers.at(f, idx[j]);
      if (fr->world[j].allFinite()) fr->present.push_back(j);
    }
  };
  // Least squares of the geometry to the markers in `present` (Eq. 7), from a guess when one is
  // given; fills residual[] for them. False when they do not span a plane.
  auto fit = [&](Frame& fr, const Quaterniond* guess, Quaterniond* q) {
    const auto& world = fr.world;
    const auto& present = fr.present;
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
      if (!(std::sqrt(std::max(eig.eigenvalues()[1], 0.0)) > options.min_spread_m)) return false;
    }
    Quaterniond candidate = guess != nullptr ? *guess : Quaterniond::Identity();
    if (guess == nullptr || !nearest_rotation_newton(m, &candidate)) candidate = nearest_rotation(m).q;
    *q = candidate;
    const Matrix3d r = candidate.toRotationMatrix();
    for (std::size_t j : present) fr.residual[j] = (c_world + r * (local[j] - c_local) - world[j]).norm();
    return true;
  };
  auto worst_present = [](const Frame& fr) {
    std::size_t worst = fr.present.front();
    for (std::size_t j : fr.present) worst = fr.residual[j] > fr.residual[worst] ? j : worst;
    return worst;
  };
  std::vector<double> frame_worst(markers.frames(), 0.0);
  const std::size_t scale_stride = std::max<std::size_t>(1, markers.frames() / 20000);
  // The frames in blocks of a fixed size, each warm-started within itself only, so that the
  // threads share them out with the same numbers for any number of threads.
  constexpr std::size_t kBlockFrames = 8192;
  const std::size_t blocks = (markers.frames() + kBlockFrames - 1) / kBlockFrames;
  std::vector<std::vector<double>> block_residuals(blocks);  // for the robust scale, from ~20000 frames
  auto fit_block = [&](std::size_t block, Frame& fr) {
    const std::size_t first = block * kBlockFrames;
    const std::size_t last = std::min(markers.frames(), first + kBlockFrames);
    for (std::size_t f = first; f < last; ++f) {
      load(f, &fr);
      Quaterniond& q = result.orientation.q_world_marker[f];
      if (options.fit == ClusterFit::triad) {
        const auto& world = fr.world;
        Matrix3d r;
        if (world[0].allFinite() && world[1].allFinite() && world[2].allFinite() &&
            triad_axes(world[0], world[1], world[2], options.min_spread_m, &r)) {
          q = canonical(Quaterniond(r));
        }
        continue;
      }
      if (fr.present.size() < 3) continue;
      // Warm start: the previous frame advanced at its last rate (Newton, Eq. 19a), else eigen.
      Quaterniond guess = Quaterniond::Identity();
      const Quaterniond* guess_ptr = nullptr;
      if (f >= first + 1 && !is_missing(result.orientation.q_world_marker[f - 1])) {
        const Quaterniond& q1 = result.orientation.q_world_marker[f - 1];
        guess = q1;
        if (f >= first + 2 && !is_missing(result.orientation.q_world_marker[f - 2])) {
          guess = q1 * (result.orientation.q_world_marker[f - 2].conjugate() * q1);
        }
        guess_ptr = &guess;
      }
      if (!fit(fr, guess_ptr, &q)) continue;
      frame_worst[f] = fr.residual[worst_present(fr)];
      if (f % scale_stride == 0) {
        for (std::size_t j : fr.present) block_residuals[block].push_back(fr.residual[j]);
      }
    }
  };
  const std::size_t threads = std::max<std::size_t>(1, std::min<std::size_t>(resolve_threads(options.threads), blocks));
  run_on_threads(threads, [&](std::size_t part) {
    Frame fr{std::vector<Vector3d>(n), {}, std::vector<double>(n, 0.0)};
    for (std::size_t block = part; block < blocks; block += threads) fit_block(block, fr);
  });
  std::vector<double> sample_residuals;
  for (const auto& r : block_residuals) sample_residuals.insert(sample_residuals.end(), r.begin(), r.end());
  Frame frame{std::vector<Vector3d>(n), {}, std::vector<double>(n, 0.0)};
  auto& present = frame.present;
  if (options.fit == ClusterFit::least_squares && options.reject_outliers && !sample_residuals.empty()) {
    // Rigid-geometry check (Eq. 7a): a marker much farther from the fitted cluster than the data's
    // own scatter is a spike or a swap. Drop the worst and refit while it is; a frame that cannot
    // be made rigid with three or more markers is missing.
    auto mid = sample_residuals.begin() + static_cast<std::ptrdiff_t>(sample_residuals.size() / 2);
    std::nth_element(sample_residuals.begin(), mid, sample_residuals.end());
    result.outlier_threshold_m = std::max(options.outlier_factor * *mid, options.min_outlier_m);
    for (std::size_t f = 0; f < markers.frames(); ++f) {
      if (!(frame_worst[f] > result.outlier_threshold_m)) continue;
      load(f, &frame);
      Quaterniond& q = result.orientation.q_world_marker[f];
      bool rigid = false;
      std::size_t dropped = 0;
      while (present.size() > 3) {
        // Leave out each marker in turn and keep the fit that is most rigid.
        std::vector<std::size_t> all = present, best_set;
        double best_worst = std::numeric_limits<double>::infinity();
        Quaterniond best_q = Quaterniond::Identity();
        for (std::size_t leave = 0; leave < all.size(); ++leave) {
          present.clear();
          for (std::size_t k = 0; k < all.size(); ++k) {
            if (k != leave) present.push_back(all[k]);
          }
          Quaterniond trial;
          if (!fit(frame, nullptr, &trial)) continue;
          const double w = frame.residual[worst_present(frame)];
          if (w < best_worst) {
            best_worst = w;
            best_set = present;
            best_q = trial;
          }
        }
        if (best_set.empty()) break;
        present = best_set;
        q = best_q;
        ++dropped;
        if (best_worst <= result.outlier_threshold_m) {
          rigid = true;
          break;
        }
      }
      if (rigid) {
        result.markers_dropped += dropped;
      } else {
        q = missing_quat();
        ++result.frames_rejected;
      }
    }
  }
  double sum_sq = 0.0;
  std::size_t n_residuals = 0;
  for (double r : sample_residuals) {
    if (result.outlier_threshold_m > 0.0 && r > result.outlier_threshold_m) continue;  // outliers left out
    sum_sq += r * r;
    ++n_residuals;
  }
  for (const auto& q : result.orientation.q_world_marker) result.frames_missing += is_missing(q) ? 1 : 0;
  if (n_residuals > 0) result.fit_rms_m = std::sqrt(sum_sq / static_cast<double>(n_residuals));
  return result;
}

const MarkerSeries& seen_markers(const MarkerSeries& markers, const std::string& name, std::vector<std::string>* warnings,
                                 MarkerSeries* subset) {
  const std::size_t m = markers.markers();
  std::vector<bool> seen(m, false);
  for (std::size_t k = 0; k < markers.positions_world_m.size(); ++k) {
    if (markers.positions_world_m[k].allFinite()) seen[k % m] = true;
  }
  std::vector<std::size_t> keep;
  for (std::size_t j = 0; j < m; ++j) {
    if (seen[j]) {
      keep.push_back(j);
      continue;
    }
    if (j < 3) {
      throw InputError(name, 0, 0, "marker " + markers.labels[j] +
                                       " is never seen, and the first three markers define the cluster's axes: choose "
                                       "three that are seen with --markers");
    }
    warnings->push_back("marker " + markers.labels[j] + " is never seen: left out of the cluster");
  }
  if (keep.size() == m) return markers;
  MarkerSeries& out = *subset;
  out = MarkerSeries{};
  out.time_s = markers.time_s;
  for (std::size_t j : keep) out.labels.push_back(markers.labels[j]);
  out.positions_world_m.reserve(markers.frames() * keep.size());
  for (std::size_t f = 0; f < markers.frames(); ++f) {
    for (std::size_t j : keep) out.positions_world_m.push_back(markers.at(f, j));
  }
  return out;
}

void check_cluster_geometry(const MarkerSeries& markers, const std::string& name, double max_spread_m) {
  const std::size_t m = markers.markers();
  if (m < 3) {
    throw InputError(name, 0, 0, "a cluster needs at least 3 markers, " + std::to_string(m) + " given" +
                                     (m == 0 ? "" : " (" + markers.labels[0] + (m > 1 ? ", " + markers.labels[1] : "") + ")") +
                                     "; choose them with --markers A,B,C");
  }
  if (markers.frames() == 0) return;
  std::vector<std::size_t> frames;
  for (std::size_t f = 0; f < markers.frames(); ++f) {
    bool all = true;
    for (std::size_t j = 0; j < m && all; ++j) all = markers.at(f, j).allFinite();
    if (all) frames.push_back(f);
  }
  if (frames.empty()) return;  // the cluster fit copes with partial frames; nothing to judge here
  const std::size_t stride = std::max<std::size_t>(1, frames.size() / 400);
  auto median = [](std::vector<double> v) {
    auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
  };
  // Per pair: the median distance and its robust spread along the recording.
  std::vector<double> dist(m * m, 0.0), spread(m * m, 0.0);
  double largest = 0.0;
  for (std::size_t i = 0; i < m; ++i) {
    for (std::size_t j = i + 1; j < m; ++j) {
      std::vector<double> d;
      for (std::size_t k = 0; k < frames.size(); k += stride) d.push_back((markers.at(frames[k], i) - markers.at(frames[k], j)).norm());
      const double med = median(d);
      for (double& v : d) v = std::abs(v - med);
      dist[i * m + j] = dist[j * m + i] = med;
      spread[i * m + j] = spread[j * m + i] = 1.4826 * median(d);
      largest = std::max(largest, med);
    }
  }
  char buf[400];
  for (std::size_t i = 0; i < m; ++i) {
    for (std::size_t j = i + 1; j < m; ++j) {
      if (dist[i * m + j] <= 1e-3 * largest) {
        std::snprintf(buf, sizeof buf,
                      "markers %s and %s coincide (%.3g apart, against %.3g between the farthest pair): one marker "
                      "given or exported twice; a cluster needs distinct markers (choose them with --markers)",
                      markers.labels[i].c_str(), markers.labels[j].c_str(), dist[i * m + j], largest);
        throw InputError(name, 0, 0, buf);
      }
    }
  }
  // All on one line: the second principal extent of a frame's markers vanishes.
  std::vector<double> flatness;
  for (std::size_t k = 0; k < frames.size(); k += stride) {
    Vector3d mean = Vector3d::Zero();
    for (std::size_t j = 0; j < m; ++j) mean += markers.at(frames[k], j);
    mean /= static_cast<double>(m);
    Matrix3d c = Matrix3d::Zero();
    for (std::size_t j = 0; j < m; ++j) c += (markers.at(frames[k], j) - mean) * (markers.at(frames[k], j) - mean).transpose();
    const Vector3d ev = Eigen::SelfAdjointEigenSolver<Matrix3d>(c, Eigen::EigenvaluesOnly).eigenvalues();
    flatness.push_back(ev[2] > 0.0 ? std::sqrt(std::max(ev[1], 0.0) / ev[2]) : 0.0);
  }
  if (median(flatness) < 1e-3) {
    std::string all;
    for (const auto& l : markers.labels) all += (all.empty() ? "" : ", ") + l;
    throw InputError(name, 0, 0, "markers " + all +
                                     " lie on one line: no rotation about that line can be seen; a cluster needs three "
                                     "markers that are not in a line (choose them with --markers)");
  }
  // Several bodies: pairs whose distance changes along the recording.
  auto rigid = [&](std::size_t i, std::size_t j) {
    return spread[i * m + j] <= max_spread_m || spread[i * m + j] <= 0.05 * dist[i * m + j];
  };
  std::size_t worst_i = 0, worst_j = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < m; ++i) {
    for (std::size_t j = i + 1; j < m; ++j) {
      if (!rigid(i, j) && spread[i * m + j] > worst) worst = spread[i * m + j], worst_i = i, worst_j = j;
    }
  }
  if (worst == 0.0) return;
  // Groups rigid together, greedily: each unassigned marker with every later one whose distance
  // to all members stays within half the limit (a clique, so that no chain of neighbours joins two
  // bodies); groups of three or more, largest first, at most 8 labels shown each.
  std::vector<bool> taken(m, false);
  std::vector<std::vector<std::size_t>> groups;
  for (std::size_t i = 0; i < m; ++i) {
    if (taken[i]) continue;
    std::vector<std::size_t> g = {i};
    for (std::size_t j = i + 1; j < m; ++j) {
      if (taken[j]) continue;
      bool all = true;
      for (std::size_t k : g) all = all && spread[k * m + j] <= 0.5 * max_spread_m;
      if (all) g.push_back(j);
    }
    for (std::size_t k : g) taken[k] = true;
    if (g.size() >= 3) groups.push_back(g);
  }
  std::sort(groups.begin(), groups.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  std::string listed;
  for (const auto& g : groups) {
    std::string joined;
    for (std::size_t k = 0; k < g.size() && k < 8; ++k) joined += (joined.empty() ? "" : ",") + markers.labels[g[k]];
    if (g.size() > 8) joined += ",... (" + std::to_string(g.size()) + " markers)";
    listed += (listed.empty() ? "" : "; ") + joined;
  }
  std::snprintf(buf, sizeof buf,
                "markers %s and %s are not on one rigid body: their distance (%.1f mm) changes by %.1f mm along the "
                "recording; choose the cluster's markers with --markers",
                markers.labels[worst_i].c_str(), markers.labels[worst_j].c_str(), 1e3 * dist[worst_i * m + worst_j],
                1e3 * worst);
  throw InputError(name, 0, 0, std::string(buf) + (listed.empty() ? " (no three markers stay rigid together)"
                                                                   : " (markers that stay rigid together: " + listed + ")"));
}

OrientationSeries calibrated_cluster_orientation(const MarkerSeries& markers, Method method, unsigned threads,
                                                 const std::string& name, std::vector<std::string>* warnings) {
  MarkerSeries subset;
  const MarkerSeries& seen = seen_markers(markers, name, warnings, &subset);
  check_cluster_geometry(seen, name);
  ClusterOptions cluster;
  if (method == Method::paper) cluster.fit = ClusterFit::triad;
  cluster.threads = threads;
  return cluster_orientation(seen, cluster).orientation;
}

}  // namespace imualign
