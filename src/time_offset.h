// Coarse clock offset between the streams, t_optical = t_imu + offset, by cross-correlating a
// rotation-invariant signal, |omega|, of both (FFT, O(N log N)), then a parabola through the
// peak for sub-sample precision. The joint refinement with rotation and bias is in refine.h.
// See docs/math.md Eqs. (34)-(36).
#pragma once

#include <string>
#include <vector>

#include "imualign/calibrate.h"

namespace imualign {



/// Cross-correlates |gyro| (IMU clock) with |omega_marker| (optical clock).
TimeOffsetSearch search_time_offset(const ImuSeries& imu, const RateSeries& optical_rates,
                                    const TimeOffsetSearchOptions& options = {});

}  // namespace imualign
