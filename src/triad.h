// Step 1 of the paper: orientation of the marker cluster, q_world_marker, from marker positions.
//
// The marker frame is defined by the cluster itself (docs/conventions.md, "The marker frame"):
// with the cluster's first three markers A, B, C (in the order given),
//   x = unit(B - A),  z = unit((B - A) × (C - A)),  y = z × x,  origin = centroid of all markers.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "imualign/calibrate.h"

namespace imualign {



/// The cluster's rigid geometry: marker positions in the marker frame (m).
struct ClusterGeometry {
  std::vector<Vector3d> p_marker_m;  ///< One per cluster marker, in ClusterOptions order.
  std::size_t frames_used = 0;       ///< Frames (with all markers present) that defined it.
  /// (rad^2, marker axes) The estimated geometry defines the marker frame only up to its own
  /// estimation error, which every orientation fitted with it then shares as one constant rotation
  /// (docs/math.md Eq. 6a): its covariance, from the frames' scatter about the medians.
  Matrix3d frame_covariance_rad2 = Matrix3d::Zero();
};

struct ClusterResult {
  OrientationSeries orientation;   ///< q_world_marker; missing where too few markers were seen.
  ClusterGeometry geometry;
  std::size_t frames_missing = 0;  ///< Frames without an orientation (includes frames_rejected).
  std::size_t frames_rejected = 0; ///< Frames that could not be made rigid (outliers), now missing.
  std::size_t markers_dropped = 0; ///< Marker samples left out as spikes or swaps.
  double outlier_threshold_m = 0.0;  ///< The rigid-geometry threshold used (m).
  double fit_rms_m = 0.0;          ///< RMS distance between fitted and measured markers, outliers left out (m).
  std::string status = "ok";       ///< "ok" or "no_geometry" (no frame had A, B, C present).
  std::string message;
};

/// The cluster geometry, from the frames in which all cluster markers are present: each frame's
/// positions expressed in that frame's A-B-C triad, and the median of each coordinate taken
/// (robust to spikes and swaps); in long recordings from about 100000 frames spread over it.
ClusterGeometry estimate_cluster_geometry(const MarkerSeries& markers, const ClusterOptions& options);

/// q_world_marker for every frame of markers. See docs/math.md Eqs. (5)-(7).
ClusterResult cluster_orientation(const MarkerSeries& markers, const ClusterOptions& options = {});

/// The markers without those never seen in any frame (each named in `warnings`): `markers`
/// itself when every marker is seen, else *subset filled with the seen ones (a copy only then).
/// Throws InputError naming `name` when one of the first three, which define the axes, is never seen.
const MarkerSeries& seen_markers(const MarkerSeries& markers, const std::string& name, std::vector<std::string>* warnings,
                                 MarkerSeries* subset);

/// Whether the markers can define one rigid frame; throws InputError naming `name` and the
/// markers when they cannot: fewer than three, two that coincide (one marker exported twice), all on one line, or
/// pairs whose distance changes by more than `max_spread_m` (robust, 1.4826 MAD) and 5 % along the
/// recording (markers of several bodies: the message lists the groups that stay rigid together,
/// to choose with --markers). Uses at most 400 frames in which every marker is seen.
void check_cluster_geometry(const MarkerSeries& markers, const std::string& name = "marker series",
                            double max_spread_m = 0.01);

/// The cluster's q_world_marker exactly as calibrate_markers defines it: the seen markers, checked
/// as one rigid frame, fitted by least squares (the paper's triad for Method::paper). For
/// evaluate's reference and the report. Markers never seen are named in `warnings`; throws
/// InputError naming `name` where the markers cannot define a frame.
OrientationSeries calibrated_cluster_orientation(const MarkerSeries& markers, Method method, unsigned threads,
                                                 const std::string& name, std::vector<std::string>* warnings);

}  // namespace imualign
