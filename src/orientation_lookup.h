// An orientation series read at arbitrary instants in increasing order: slerp between the two
// tracked frames around an instant, the frame itself at its own instant, and nothing across a
// gap (an untracked frame, or frames further apart than a limit). Shared by evaluate (Eq. 51)
// and the world frame (Eq. 56).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "imualign/series.h"

namespace imualign {

class OrientationLookup {
 public:
  enum class Found { ok, outside, gap };

  OrientationLookup(const OrientationSeries& series, double max_gap_s) : series_(series), max_gap_s_(max_gap_s) {}

  /// The orientation at t (same clock as the series); `nearest` is the frame closest to t.
  Found at(double t, Quaterniond* q, std::size_t* nearest) {
    const std::vector<double>& time = series_.time_s;
    const std::size_t n = time.size();
    if (n == 0 || !(t >= time.front()) || !(t <= time.back())) return Found::outside;
    while (j_ + 1 < n && time[j_ + 1] <= t) ++j_;
    const Quaterniond& a = series_.q_world_marker[j_];
    if (time[j_] == t) {
      *nearest = j_;
      if (is_missing(a)) return Found::gap;
      *q = a;
      return Found::ok;
    }
    const Quaterniond& b = series_.q_world_marker[j_ + 1];  // time[j] < t < time[j + 1]
    const double span = time[j_ + 1] - time[j_];
    const double f = (t - time[j_]) / span;
    *nearest = f <= 0.5 ? j_ : j_ + 1;
    if (is_missing(a) || is_missing(b) || span > max_gap_s_) return Found::gap;
    *q = a.slerp(f, b);
    return Found::ok;
  }

 private:
  const OrientationSeries& series_;
  double max_gap_s_;
  std::size_t j_ = 0;
};

/// The median interval between successive instants (0 for fewer than two).
inline double median_interval_s(const std::vector<double>& t) {
  if (t.size() < 2) return 0.0;
  std::vector<double> d(t.size() - 1);
  for (std::size_t i = 0; i + 1 < t.size(); ++i) d[i] = t[i + 1] - t[i];
  auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  return *mid;
}

}  // namespace imualign
