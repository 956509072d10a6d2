// Coarse time offset by masked, normalised cross-correlation of |omega|. docs/math.md Eqs. (34)-(36).
#include "time_offset.h"

#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>

#include "angular_velocity.h"
#include "imualign/errors.h"

namespace imualign {
namespace {

using Complex = std::complex<double>;

struct Gridded {
  std::vector<double> value;  // zero where missing
  std::vector<double> mask;   // 1 where present
};

// Bin averages of |g| on the grid origin + i dt (IMU clock).
Gridded grid_gyro(const ImuSeries& imu, double origin, double dt, std::size_t n) {
  Gridded out{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)};
  for (std::size_t k = 0; k < imu.size(); ++k) {
    if (!imu.gyro_imu_rad_s[k].allFinite()) continue;
    const double pos = std::round((imu.time_s[k] - origin) / dt);
    if (pos < 0.0 || pos >= static_cast<double>(n)) continue;
    const auto i = static_cast<std::size_t>(pos);
    out.value[i] += imu.gyro_imu_rad_s[k].norm();
    out.mask[i] += 1.0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (out.mask[i] > 0.0) {
      out.value[i] /= out.mask[i];
      out.mask[i] = 1.0;
    }
  }
  return out;
}

// |omega_marker| linearly interpolated between rate samples that are neighbours in the series
// (consecutive windows), on the grid origin + i dt (optical clock).
Gridded grid_rates(const RateSeries& rates, double origin, double dt, std::size_t n) {
  Gridded out{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)};
  for (std::size_t k = 0; k + 1 < rates.size(); ++k) {
    if (rates.index_start[k + 1] != rates.index_start[k] + rates.step) continue;  // a gap between them
    const double t0 = rates.time_s[k], t1 = rates.time_s[k + 1];
    const double v0 = rates.omega_marker_rad_s[k].norm(), v1 = rates.omega_marker_rad_s[k + 1].norm();
    auto i = static_cast<long>(std::ceil((t0 - origin) / dt));
    for (; origin + static_cast<double>(i) * dt <= t1; ++i) {
      if (i < 0 || i >= static_cast<long>(n)) continue;
      const double u = (origin + static_cast<double>(i) * dt - t0) / (t1 - t0);
      out.value[static_cast<std::size_t>(i)] = (1.0 - u) * v0 + u * v1;
      out.mask[static_cast<std::size_t>(i)] = 1.0;
    }
  }
  return out;
}

// Spikes (marker swaps, gyro glitches) would dominate a correlation: clip at the 99.5th percentile.
void clip_spikes(Gridded* g) {
  std::vector<double> present;
  for (std::size_t i = 0; i < g->value.size(); i += std::max<std::size_t>(1, g->value.size() / 20000)) {
    if (g->mask[i] > 0.0) present.push_back(g->value[i]);
  }
  if (present.size() < 10) return;
  auto at = present.begin() + static_cast<std::ptrdiff_t>(0.995 * static_cast<double>(present.size() - 1));
  std::nth_element(present.begin(), at, present.end());
  for (double& v : g->value) v = std::min(v, *at);
}

void remove_mean(Gridded* g) {
  double sum = 0.0, count = 0.0;
  for (std::size_t i = 0; i < g->value.size(); ++i) {
    sum += g->value[i] * g->mask[i];
    count += g->mask[i];
  }
  const double mean = count > 0.0 ? sum / count : 0.0;
  for (std::size_t i = 0; i < g->value.size(); ++i) g->value[i] = (g->value[i] - mean) * g->mask[i];
}

}  // namespace

TimeOffsetSearch search_time_offset(const ImuSeries& imu, const RateSeries& rates,
                                    const TimeOffsetSearchOptions& options) {
  if (!(options.max_offset_s > 0.0) || !(options.grid_s > 0.0)) {
    throw OptionsError("time offset search range and grid must be > 0 s");
  }
  TimeOffsetSearch out;
  if (imu.size() < 4 || rates.size() < 4) return out;
  std::vector<double> rate_times = rates.time_s;
  // One origin for both grids, so that lag L (in samples) is an offset of L dt.
  const double origin = std::min(imu.time_s.front(), rates.time_s.front());
  const double end = std::max(imu.time_s.back(), rates.time_s.back());
  // Every buffer is sized by the data, never by the option or by a long pause: the grid has at
  // most about 4 cells per sample of the longer stream (coarser where the streams span far more
  // time than their samples fill), and offsets beyond the two spans together cannot overlap.
  const double cells_cap = 4.0 * static_cast<double>(std::max(imu.size(), rates.size())) + 1024.0;
  const double dt = std::max({options.grid_s, median_interval_s(rate_times), (end - origin) / cells_cap});
  // The streams overlap only for offsets between (optical start - IMU end) and (optical end - IMU
  // start): no lag beyond the larger of the two is searched, whatever the option allows.
  const double reach = std::min(options.max_offset_s, std::max(std::abs(rates.time_s.front() - imu.time_s.back()),
                                                               std::abs(rates.time_s.back() - imu.time_s.front())) +
                                                          dt);
  if (!(end - origin < 1e12) || !(dt > 0.0)) return out;  // a time axis the series checks refuse
  const auto n = static_cast<std::size_t>(std::ceil((end - origin) / dt)) + 1;
  const auto max_lag = static_cast<long>(std::ceil(reach / dt));
  std::size_t nfft = 1;
  while (nfft < n + static_cast<std::size_t>(max_lag) + 1) nfft <<= 1;

  Gridded x = grid_gyro(imu, origin, dt, n);
  Gridded y = grid_rates(rates, origin, dt, n);
  clip_spikes(&x);
  clip_spikes(&y);
  remove_mean(&x);
  remove_mean(&y);

  // c_ab(L) = sum_i a_i b_{i+L}, by FFT: IFFT(conj(A) B).
  Eigen::FFT<double> fft;
  fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);  // real signals: half the work
  auto spectrum = [&](const std::vector<double>& v) {
    std::vector<double> padded(nfft, 0.0);
    std::copy(v.begin(), v.end(), padded.begin());
    std::vector<Complex> s;
    fft.fwd(s, padded);
    return s;
  };
  auto squared = [](const Gridded& g) {
    std::vector<double> s(g.value.size());
    for (std::size_t i = 0; i < s.size(); ++i) s[i] = g.value[i] * g.value[i];
    return s;
  };
  const std::vector<Complex> fx = spectrum(x.value), fy = spectrum(y.value);
  const std::vector<Complex> fx2 = spectrum(squared(x)), fy2 = spectrum(squared(y));
  const std::vector<Complex> fmx = spectrum(x.mask), fmy = spectrum(y.mask);
  auto correlate = [&](const std::vector<Complex>& a, const std::vector<Complex>& b) {
    std::vector<Complex> prod(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) prod[i] = std::conj(a[i]) * b[i];
    std::vector<double> c;
    fft.inv(c, prod, nfft);
    return c;  // c[L mod nfft]
  };
  const std::vector<double> num = correlate(fx, fy);
  const std::vector<double> ex = correlate(fx2, fmy);   // sum x_i^2 over the overlap
  const std::vector<double> ey = correlate(fmx, fy2);   // sum y_{i+L}^2 over the overlap
  const std::vector<double> overlap = correlate(fmx, fmy);

  double count_x = 0.0, count_y = 0.0;
  for (double m : x.mask) count_x += m;
  for (double m : y.mask) count_y += m;
  const double min_overlap = options.min_overlap_fraction * std::min(count_x, count_y);
  const long lags = 2 * max_lag + 1;
  std::vector<double> rho(static_cast<std::size_t>(lags), -2.0);
  auto at = [&](const std::vector<double>& c, long lag) {
    return c[static_cast<std::size_t>((lag + static_cast<long>(nfft)) % static_cast<long>(nfft))];
  };
  long best = 0;
  double best_rho = -2.0;
  for (long lag = -max_lag; lag <= max_lag; ++lag) {
    const double d = std::sqrt(std::max(at(ex, lag), 0.0) * std::max(at(ey, lag), 0.0));
    if (!(at(overlap, lag) >= min_overlap) || !(d > 0.0)) continue;
    const double r = at(num, lag) / d;
    rho[static_cast<std::size_t>(lag + max_lag)] = r;
    if (r > best_rho) {
      best_rho = r;
      best = lag;
    }
  }
  if (best_rho <= -2.0) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "the streams overlap too little in time for a time offset search within ±%.6g s",
                  options.max_offset_s);
    out.warnings.push_back(buf);
    return out;
  }
  auto rho_at = [&](long lag) {
    return lag < -max_lag || lag > max_lag ? -2.0 : rho[static_cast<std::size_t>(lag + max_lag)];
  };
  // Sub-sample: the parabola through the peak and its neighbours (Eq. 35).
  double frac = 0.0;
  const double rm = rho_at(best - 1), rp = rho_at(best + 1);
  if (rm > -2.0 && rp > -2.0) {
    const double curvature = rm - 2.0 * best_rho + rp;
    if (curvature < 0.0) frac = std::clamp(0.5 * (rm - rp) / curvature, -0.5, 0.5);
  }
  out.found = true;
  out.offset_s = (static_cast<double>(best) + frac) * dt;
  out.correlation = best_rho;
  out.at_edge = std::abs(best) >= max_lag - 1;
  // The main peak extends while the correlation stays above half of it; the best lag outside it
  // is the second peak (Eq. 36).
  long lo = best, hi = best;
  while (rho_at(lo - 1) > 0.5 * best_rho) --lo;
  while (rho_at(hi + 1) > 0.5 * best_rho) ++hi;
  out.second_peak = -1.0;
  for (long lag = -max_lag; lag <= max_lag; ++lag) {
    if (lag >= lo && lag <= hi) continue;
    const double r = rho_at(lag);
    const bool local_max = r >= rho_at(lag - 1) && r >= rho_at(lag + 1);
    if (local_max && r > out.second_peak) {
      out.second_peak = r;
      out.second_offset_s = static_cast<double>(lag) * dt;
    }
  }
  // The best local maxima, each outside the others' main peaks (their half width).
  out.candidates_s.push_back(out.offset_s);
  std::vector<std::pair<double, long>> maxima;
  for (long lag = -max_lag; lag <= max_lag; ++lag) {
    const double r = rho_at(lag);
    if (r > -2.0 && r >= rho_at(lag - 1) && r >= rho_at(lag + 1) && (lag < lo || lag > hi)) maxima.emplace_back(r, lag);
  }
  std::sort(maxima.begin(), maxima.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  const long width = std::max<long>(1, hi - lo);
  std::vector<long> taken = {best};
  for (const auto& [r, lag] : maxima) {
    if (taken.size() >= 4 || r < 0.5 * best_rho) break;
    bool apart = true;
    for (long t : taken) apart = apart && std::abs(lag - t) > width;
    if (!apart) continue;
    taken.push_back(lag);
    out.candidates_s.push_back(static_cast<double>(lag) * dt);
  }
  char buf[300];
  if (best_rho < options.weak_correlation) {
    out.weak = true;
    std::snprintf(buf, sizeof buf,
                  "the time offset is poorly determined: |omega| of the two streams correlates at only %.2f at its best "
                  "offset (%.1f ms); check that both files hold the same motion",
                  best_rho, out.offset_s * 1e3);
    out.warnings.push_back(buf);
  }
  if (out.second_peak > options.ambiguous_ratio * best_rho) {
    out.ambiguous = true;
    std::snprintf(buf, sizeof buf,
                  "the time offset is ambiguous: |omega| correlates almost as well at %.1f ms (%.2f) as at %.1f ms "
                  "(%.2f), as periodic motion such as gait does; include some non-periodic motion, or give "
                  "--time-offset-s",
                  out.second_offset_s * 1e3, out.second_peak, out.offset_s * 1e3, best_rho);
    out.warnings.push_back(buf);
  }
  if (out.at_edge) {
    std::snprintf(buf, sizeof buf,
                  "the best time offset (%.1f ms) lies at the edge of the searched range of ±%.1f s; widen it with "
                  "--max-time-offset-s",
                  out.offset_s * 1e3, options.max_offset_s);
    out.warnings.push_back(buf);
  }
  return out;
}

}  // namespace imualign
