// Convention mistakes caught from the data (docs/math.md Eq. 40): a gyro in deg/s read as rad/s
// (or the reverse), quaternions read in the wrong order or direction, markers in millimetres
// read as metres (or the reverse). Of the quaternion readings, scalar-last and inverse fit
// identically (and a scalar-last inverse fits like the truth): see docs/conventions.md.
// Each hypothesis is fitted quickly (offset search, gyro integrated over the rate windows, Horn's
// closed form) on up to the first 120 s, and the share of the optical rates' variance it explains
// compared: a mistake fits far worse than its correction.
#pragma once

#include <string>
#include <vector>

#include "imualign/series.h"
#include "time_offset.h"

namespace imualign {

struct ConventionHypothesis {
  std::string name;       ///< "as given", "gyro in deg/s", ...
  std::string fix;        ///< The flag that fixes it ("--gyro-unit deg/s"), empty for "as given".
  double gyro_scale = 1.0;   ///< Multiplies the gyro.
  bool swap_order = false;   ///< Read [w x y z] as [x y z w].
  bool invert = false;       ///< Conjugate the quaternions.
  double explained = 0.0;    ///< 1 - median|r|^2 / median|omega_marker - mean|^2 of the quick fit
                             ///< (NaN: not tried, because the data as given fit).
  /// The data cannot single this fix out: it fits exactly as well as another one that gives a
  /// result 90 deg apart (docs/conventions.md), so it is never applied automatically.
  bool ambiguous = false;
};

struct ConventionCheck {
  std::vector<ConventionHypothesis> hypotheses;  ///< [0] is "as given".
  int best = 0;                 ///< Index of the best-fitting hypothesis.
  bool mistake = false;         ///< best != 0, and it explains far more than "as given".
  std::string message;          ///< What looks wrong and which flag fixes it.
  /// Quaternion input: the other quaternion class fits as well as the data as given (within
  /// what the noise allows), so the data cannot say which is right (Eq. 40a); class_message
  /// names both flags. Not a mistake by itself: on degenerate motion the fit says more.
  bool class_ambiguous = false;
  /// Quaternion input: the other class fits clearly better, though not by the margin of a
  /// mistake; class_message names both flags. Always refused.
  bool class_better = false;
  std::string class_message;
  double unexplained_given = 0.0;  ///< 1 - explained, as given (quaternion input).
  double unexplained_other = 0.0;  ///< The same for the other quaternion class.
};

struct ConventionCheckOptions {
  /// (in s) The clock offsets to fit each reading at (the calibration's own candidates, or the
  /// offset the user gave); the best of them counts. Empty: a search with `search`.
  std::vector<double> offsets_s;
  TimeOffsetSearchOptions search;
};

/// Tests the hypotheses on an orientation series (all of them) or on the orientation fitted to
/// markers (gyro unit only: quaternion order and direction do not apply).
ConventionCheck check_conventions(const ImuSeries& imu, const OrientationSeries& optical, bool from_markers,
                                  const ConventionCheckOptions& options = {});

/// Applies a hypothesis to copies of the data.
void apply_convention(const ConventionHypothesis& h, ImuSeries* imu, OrientationSeries* optical);

/// Marker positions whose cluster is implausibly large (> 3 "m": millimetres read as metres) or
/// small (< 3 "mm": metres read as millimetres). Returns the factor that makes them metres
/// (1e-3, 1e3), or 1 when plausible; *message says why.
double check_marker_scale(const MarkerSeries& markers, std::string* message);

}  // namespace imualign
