// Angular velocity from orientation. docs/math.md Eqs. (8)-(10).
#include "angular_velocity.h"

#include <algorithm>
#include <cmath>

#include "imualign/errors.h"

namespace imualign {

double median_interval_s(const std::vector<double>& time_s) {
  if (time_s.size() < 2) return 0.0;
  // Long series: the median of 4097 evenly spread intervals is as good for telling gaps.
  const std::size_t n = time_s.size() - 1;
  const std::size_t stride = std::max<std::size_t>(1, n / 4097);
  std::vector<double> dt;
  dt.reserve(n / stride + 1);
  for (std::size_t i = 1; i < time_s.size(); i += stride) dt.push_back(time_s[i] - time_s[i - 1]);
  auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
  std::nth_element(dt.begin(), mid, dt.end());
  return *mid;
}

namespace {

// One window [a, b] of samples, its rate assigned to `time`.
void push_window(RateSeries* rates, const std::vector<double>& t, std::size_t a, std::size_t b, double time,
                 const Vector3d& omega) {
  rates->time_s.push_back(time);
  rates->t_start_s.push_back(t[a]);
  rates->t_end_s.push_back(t[b]);
  rates->index_start.push_back(a);
  rates->index_end.push_back(b);
  rates->omega_marker_rad_s.push_back(omega);
}

}  // namespace

OrientationSeries make_sign_continuous(const OrientationSeries& orientation) {
  OrientationSeries out = orientation;
  const Quaterniond* previous = nullptr;
  for (auto& q : out.q_world_marker) {
    if (is_missing(q)) continue;
    if (previous != nullptr && previous->dot(q) < 0.0) q.coeffs() = -q.coeffs();
    previous = &q;
  }
  return out;
}

int central_half_window(const OrientationSeries& orientation, const RateOptions& options) {
  const double dt = median_interval_s(orientation.time_s);
  if (!(dt > 0.0)) return 1;
  return std::max(1, static_cast<int>(std::lround(0.5 * options.window_s / dt)));
}

RateSeries angular_velocity(const OrientationSeries& orientation, const RateOptions& options) {
  if (!(options.window_s > 0.0) || !(options.max_gap_factor > 1.0) || !(options.window_step_s >= 0.0)) {
    throw OptionsError("rate window must be > 0 s, its step >= 0 s and the gap factor > 1");
  }
  RateSeries rates;
  const std::size_t n = orientation.size();
  if (n < 2) return rates;
  const auto& t = orientation.time_s;
  const auto& q = orientation.q_world_marker;
  const double max_gap = options.max_gap_factor * median_interval_s(t);
  // run_start[i]: first sample of the tracked, gap-free stretch that holds sample i.
  std::vector<std::size_t> run_start(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const bool continues = i > 0 && !is_missing(q[i - 1]) && t[i] - t[i - 1] <= max_gap;
    run_start[i] = continues ? run_start[i - 1] : i;
  }
  auto push = [&](std::size_t a, std::size_t b, double time, const Vector3d& omega) {
    push_window(&rates, t, a, b, time, omega);
  };
  if (options.method == RateMethod::forward_difference) {
    rates.reserve(n - 1);
    for (std::size_t k = 0; k + 1 < n; ++k) {
      if (is_missing(q[k]) || is_missing(q[k + 1]) || run_start[k + 1] > k) continue;
      // q_dot ≈ (q_{k+1} - q_k) / dt and omega = 2 vec(q_k* ⊗ q_dot); sign-continuous q_{k+1}.
      Quaterniond next = q[k + 1];
      if (q[k].dot(next) < 0.0) next.coeffs() = -next.coeffs();
      const Quaterniond rel = q[k].conjugate() * next;
      push(k, k + 1, t[k], 2.0 * rel.vec() / (t[k + 1] - t[k]));
    }
    return rates;
  }
  const auto h = static_cast<std::size_t>(central_half_window(orientation, options));
  const double dt = median_interval_s(t);
  rates.step = dt > 0.0 ? std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(options.window_step_s / dt))) : 1;
  if (n > 2 * h) rates.reserve((n - 2 * h - 1) / rates.step + 1);
  for (std::size_t k = h; k + h < n; k += rates.step) {
    const std::size_t a = k - h;
    const std::size_t b = k + h;
    if (is_missing(q[b]) || run_start[b] > a) continue;
    const Vector3d phi = so3_log(q[a].conjugate() * q[b]);
    push(a, b, 0.5 * (t[a] + t[b]), phi / (t[b] - t[a]));
  }
  return rates;
}

RateSeries successive_increments(const OrientationSeries& orientation, const RateOptions& options) {
  if (!(options.max_gap_factor > 1.0)) throw OptionsError("the gap factor must be > 1");
  RateSeries rates;
  const std::size_t n = orientation.size();
  if (n < 2) return rates;
  const auto& t = orientation.time_s;
  const auto& q = orientation.q_world_marker;
  const double max_gap = options.max_gap_factor * median_interval_s(t);
  rates.reserve(n - 1);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    if (is_missing(q[k]) || is_missing(q[k + 1]) || !(t[k + 1] - t[k] <= max_gap) || !(t[k + 1] > t[k])) continue;
    push_window(&rates, t, k, k + 1, 0.5 * (t[k] + t[k + 1]), so3_log(q[k].conjugate() * q[k + 1]) / (t[k + 1] - t[k]));
  }
  return rates;
}

}  // namespace imualign
