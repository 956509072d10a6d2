// Bringing the two streams onto common instants (docs/math.md, "Matching the streams").
//
// The optical rate over a window [t_a, t_b] is compared with what the gyroscope measured over the
// *same* window: the gyro is integrated (cubic Hermite interpolant, Simpson's rule and a coning
// term) into the rotation of the IMU from t_a to t_b. Nothing optical is interpolated, every gyro
// sample is used, and either stream may be the faster one. The paper's pipeline instead samples
// the gyro at the rate's instant by linear interpolation.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

#include "imualign/calibrate.h"

namespace imualign {


/// The integrated gyro at a sorted list of instants ("breakpoints", IMU clock): for breakpoint i,
/// the IMU orientation relative to the start of its valid stretch, P_i = q_start_imu(t_i), and
/// H_i, such that a bias change db moves P_i to Exp(H_i db) ⊗ P_i (first order).
struct GyroPrefix {
  std::vector<Quaterniond> p;        ///< P_i.
  std::vector<Matrix3d> h;           ///< H_i (s), in the frame of the stretch start.
  std::vector<int> stretch;          ///< Valid stretch of breakpoint i, or -1 outside every one.
  std::vector<Vector3d> rate;        ///< Interpolated gyro - bias at breakpoint i (rad/s, IMU frame).
  std::vector<Vector3d> rate_dot;    ///< Its time derivative (rad/s²).
  std::vector<std::pair<double, double>> stretch_span_s;  ///< [first, last] sample time of each stretch.
  Vector3d bias_rad_s = Vector3d::Zero();  ///< The bias removed before integrating.
  bool has_jacobians = true;               ///< h, rate and rate_dot are filled.
  /// What a fit integrated it from (refine.cpp, IncrementModel::prepare), so that a later fit on
  /// the same gyro samples may take it over and correct it to first order instead of integrating
  /// again: the samples' storage, the clock that put the breakpoints on the IMU clock, and whether
  /// every breakpoint was integrated (not spans alone). gyro == nullptr: unknown, the caller
  /// vouches for it.
  /// A prefix moved away leaves an unknown source behind, never a claim on samples it no longer
  /// holds.
  struct Source {
    const Vector3d* gyro = nullptr;
    double offset_s = 0.0, drift = 0.0, reference_time_s = 0.0;
    bool whole = false;
    Source() = default;
    Source(const Vector3d* g, double offset, double drift_, double reference, bool whole_)
        : gyro(g), offset_s(offset), drift(drift_), reference_time_s(reference), whole(whole_) {}
    Source(const Source&) = default;
    Source& operator=(const Source&) = default;
    Source(Source&& o) noexcept : Source(o) { o.forget(); }
    Source& operator=(Source&& o) noexcept {
      const Source taken = o;
      o.forget();
      return *this = taken;
    }
    ~Source() = default;
    void forget() { gyro = nullptr, offset_s = drift = reference_time_s = 0.0, whole = false; }
  } source;
};

/// Integrates gyro - bias over each valid stretch and records the state at every breakpoint.
/// O(N_imu + N_breakpoints). breakpoints_imu_s must be non-decreasing. Without
/// with_jacobians only p and stretch are filled (h, rate, rate_dot stay zero): cheaper, for
/// increments alone.
GyroPrefix integrate_gyro(const ImuSeries& imu, const std::vector<double>& breakpoints_imu_s,
                          const Vector3d& bias_rad_s, const GyroIntegrationOptions& options = {},
                          bool with_jacobians = true);
/// The same into an existing prefix, whose memory is reused: on long recordings the fresh pages
/// of a new prefix (about 160 bytes per breakpoint) cost as much as the integration.
void integrate_gyro_into(const ImuSeries& imu, const std::vector<double>& breakpoints_imu_s,
                         const Vector3d& bias_rad_s, const GyroIntegrationOptions& options, bool with_jacobians,
                         GyroPrefix* prefix);
/// The same over the spans [first, last] of breakpoints alone (in order, disjoint): each span is
/// integrated on its own, from the start of the gyro interval that holds its first breakpoint, so
/// that an increment within a span, P_a* P_b and its bias Jacobian, is the whole integration's
/// (to rounding) at the cost of the spans' samples. stretch is the whole integration's for every
/// breakpoint; p, h, rate and rate_dot are filled within the spans only. For fits on every k-th
/// window.
void integrate_gyro_spans_into(const ImuSeries& imu, const std::vector<double>& breakpoints_imu_s,
                               const std::vector<std::pair<std::size_t, std::size_t>>& spans,
                               const Vector3d& bias_rad_s, const GyroIntegrationOptions& options, bool with_jacobians,
                               GyroPrefix* prefix);

/// The IMU's rotation over [t_a, t_b] = breakpoints a, b: q_imu(a)_imu(b) = P_a* ⊗ P_b, and its
/// bias Jacobian J (right perturbation: increment(bias + db) ≈ increment ⊗ Exp(J db)).
/// False when a and b are not in the same valid stretch.
bool gyro_increment(const GyroPrefix& prefix, std::size_t a, std::size_t b, Quaterniond* q_increment,
                    Matrix3d* J_increment_bias);

/// Gyro linearly interpolated at each instant (IMU clock); NaN outside the samples, or across a
/// gap or a NaN sample. The paper's way of matching the streams.
std::vector<Vector3d> interpolate_gyro(const ImuSeries& imu, const std::vector<double>& times_imu_s,
                                       const GyroIntegrationOptions& options = {});

}  // namespace imualign
