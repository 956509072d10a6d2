// Step 2 of the paper: angular velocity of the marker frame, omega_marker, from q_world_marker.
// Rates are in the marker (body) frame: q(t + dt) = q(t) ⊗ Exp(omega_marker dt).
#pragma once

#include "imualign/calibrate.h"

namespace imualign {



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
