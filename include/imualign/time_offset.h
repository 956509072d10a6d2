// Coarse clock offset between the streams, t_optical = t_imu + offset, by cross-correlating a
// rotation-invariant signal, |omega|, of both (FFT, O(N log N)), then a parabola through the
// peak for sub-sample precision. The joint refinement with rotation and bias is in refine.h.
// See docs/math.md Eqs. (34)-(36).
#pragma once

#include <string>
#include <vector>

#include "imualign/series.h"

namespace imualign {

struct TimeOffsetSearchOptions {
  /// (in s) Offsets searched: [-max_offset_s, +max_offset_s]. Default value: 5 s.
  double max_offset_s = 5.0;
  /// (in s) Grid of the correlation: max(this, the optical sample interval); the parabola and
  /// the joint fit make up for a coarse grid. Default value: 0.01 s.
  double grid_s = 0.01;
  /// Overlap needed at a lag, as a fraction of the shorter stream. Default value: 0.5.
  double min_overlap_fraction = 0.5;
  /// Below this normalised correlation at the peak, the peak is weak (a warning; real recordings
  /// give 0.9-0.995, spurious peaks of rich motion up to ~0.8). Default value: 0.85.
  double weak_correlation = 0.85;
  /// A second peak (outside the main one) above this fraction of it is ambiguous. Default: 0.9.
  double ambiguous_ratio = 0.9;
};

struct TimeOffsetSearch {
  bool found = false;
  double offset_s = 0.0;          ///< t_optical = t_imu + offset_s.
  double correlation = 0.0;       ///< Normalised correlation at the peak (-1..1).
  double second_peak = 0.0;       ///< Highest correlation outside the main peak.
  double second_offset_s = 0.0;   ///< Where it is.
  bool weak = false;
  bool ambiguous = false;
  bool at_edge = false;           ///< The peak lies at the end of the searched range.
  /// The best local maxima (up to 4, best first, the first = offset_s), for a weak or ambiguous
  /// peak: the joint fit decides among them.
  std::vector<double> candidates_s;
  std::vector<std::string> warnings;
};

/// Cross-correlates |gyro| (IMU clock) with |omega_marker| (optical clock).
TimeOffsetSearch search_time_offset(const ImuSeries& imu, const RateSeries& optical_rates,
                                    const TimeOffsetSearchOptions& options = {});

}  // namespace imualign
