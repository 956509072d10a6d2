// Step 2 of the paper: angular velocity of the marker frame, omega_marker, from q_world_marker.
// Rates are in the marker (body) frame: q(t + dt) = q(t) ⊗ Exp(omega_marker dt).
#pragma once

#include "imualign/series.h"

namespace imualign {

enum class RateMethod {
  /// The paper's Eq. (10): omega_k = 2 vec(q_k* ⊗ q_{k+1}) / (t_{k+1} - t_k), assigned to t_k.
  /// First order, and lags by half a sample.
  forward_difference,
  /// Our default: omega = Log(q_a* ⊗ q_b) / (t_b - t_a) over a window [t_a, t_b] of samples
  /// a = k - h, b = k + h, assigned to the window's midpoint (t_a + t_b) / 2. Centred, second
  /// order, exact for rotation at constant rate about a fixed axis at any angle.
  central_log,
};

struct RateOptions {
  RateMethod method = RateMethod::central_log;  ///< Default value: central_log.
  /// (in s) central_log: target window length t_b - t_a; h = max(1, round(window / 2 / dt)) with
  /// dt the median sample interval. Longer windows average optical noise; shorter ones keep fast
  /// motion. Default value: 0.1 s.
  double window_s = 0.1;
  /// (in s) central_log: windows start every max(1, round(this / dt)) samples. Keep every window:
  /// although neighbours overlap, their optical noise largely cancels in the fit, and a step of
  /// two samples at 200 Hz made the rotation error 3x larger (Monte-Carlo, docs/math.md).
  /// Default value: 0 (every sample).
  double window_step_s = 0.0;
  /// An interval longer than this factor times the median interval is a gap, never bridged.
  /// Default value: 3.0.
  double max_gap_factor = 3.0;
};

/// A quaternion series with each sample's sign chosen so that consecutive samples have a
/// non-negative dot product (missing samples are skipped over, not bridged).
OrientationSeries make_sign_continuous(const OrientationSeries& orientation);

/// The half-window h (in samples) that central_log uses for this series and these options.
int central_half_window(const OrientationSeries& orientation, const RateOptions& options);

/// omega_marker over every window that lies wholly inside a tracked, gap-free stretch.
/// See docs/math.md Eqs. (8)-(10).
RateSeries angular_velocity(const OrientationSeries& orientation, const RateOptions& options = {});

/// Windows between successive samples [k, k+1], both tracked and at most max_gap_factor median
/// intervals apart: omega = Log(q_k* q_{k+1}) / (t_{k+1} - t_k) at the midpoint. Windows that
/// share an end sample carry that sample's optical noise with opposite signs, which the whitened
/// fit models (docs/math.md Eq. 45).
RateSeries successive_increments(const OrientationSeries& orientation, const RateOptions& options = {});

/// Median of the intervals of a strictly increasing time series (0 if fewer than 2); for long
/// series, of about 4097 intervals spread evenly over it.
double median_interval_s(const std::vector<double>& time_s);

}  // namespace imualign
