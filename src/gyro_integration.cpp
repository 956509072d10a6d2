// Gyro integration over optical windows, and the paper's point interpolation.
// docs/math.md Eqs. (11)-(14).
#include "gyro_integration.h"

#include <algorithm>

#include "angular_velocity.h"

namespace imualign {
namespace {

struct Stretch {
  std::size_t first;
  std::size_t last;  // inclusive, last > first
};

std::vector<Stretch> valid_stretches(const ImuSeries& imu, double max_gap_factor) {
  std::vector<Stretch> out;
  const auto& t = imu.time_s;
  const auto& g = imu.gyro_imu_rad_s;
  const double max_gap = max_gap_factor * median_interval_s(t);
  std::size_t i = 0;
  while (i < t.size()) {
    if (!g[i].allFinite()) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < t.size() && g[j + 1].allFinite() && t[j + 1] - t[j] <= max_gap) ++j;
    if (j > i) out.push_back({i, j});
    i = j + 1;
  }
  return out;
}

// Cubic Hermite interpolant of the gyro on one interval, with Catmull-Rom style slopes.
struct HermiteInterval {
  double t0, dt;
  Vector3d g0, g1, m0, m1;  // values and slopes (rad/s, rad/s²)
  Vector3d at(double t) const {
    const double u = (t - t0) / dt;
    const double u2 = u * u;
    const double u3 = u2 * u;
    return (2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * dt * m0 + (-2 * u3 + 3 * u2) * g1 +
           (u3 - u2) * dt * m1;
  }
  Vector3d derivative(double t) const {
    const double u = (t - t0) / dt;
    const double u2 = u * u;
    return ((6 * u2 - 6 * u) * g0 + (3 * u2 - 4 * u + 1) * dt * m0 + (-6 * u2 + 6 * u) * g1 +
            (3 * u2 - 2 * u) * dt * m1) / dt;
  }
};

// The ten quadratic monomials of a quaternion, and the rotation matrix as their linear map.
using Moments = Eigen::Matrix<double, 10, 1>;
Moments moments(const Quaterniond& q) {
  const double w = q.w(), x = q.x(), y = q.y(), z = q.z();
  Moments m;
  m << w * w, x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z;
  return m;
}
Matrix3d rotation_from_moments(const Moments& m) {
  // m = [ww, xx, yy, zz, xy, xz, yz, wx, wy, wz]
  Matrix3d r;
  r << m[0] + m[1] - m[2] - m[3], 2 * (m[4] - m[9]), 2 * (m[5] + m[8]),
       2 * (m[4] + m[9]), m[0] - m[1] + m[2] - m[3], 2 * (m[6] - m[7]),
       2 * (m[5] - m[8]), 2 * (m[6] + m[7]), m[0] - m[1] - m[2] + m[3];
  return r;
}

Vector3d slope(const ImuSeries& imu, const Stretch& s, std::size_t j) {
  const auto& t = imu.time_s;
  const auto& g = imu.gyro_imu_rad_s;
  const std::size_t lo = j > s.first ? j - 1 : j;
  const std::size_t hi = j < s.last ? j + 1 : j;
  return (g[hi] - g[lo]) / (t[hi] - t[lo]);
}

}  // namespace

GyroPrefix integrate_gyro(const ImuSeries& imu, const std::vector<double>& breakpoints_imu_s,
                          const Vector3d& bias_rad_s, const GyroIntegrationOptions& options, bool with_jacobians) {
  GyroPrefix prefix;
  integrate_gyro_into(imu, breakpoints_imu_s, bias_rad_s, options, with_jacobians, &prefix);
  return prefix;
}

void integrate_gyro_into(const ImuSeries& imu, const std::vector<double>& breakpoints_imu_s,
                         const Vector3d& bias_rad_s, const GyroIntegrationOptions& options, bool with_jacobians,
                         GyroPrefix* out) {
  integrate_gyro_spans_into(imu, breakpoints_imu_s, {}, bias_rad_s, options, with_jacobians, out);
}

void integrate_gyro_spans_into(const ImuSeries& imu, const std::vector<double>& breakpoints_imu_s,
                               const std::vector<std::pair<std::size_t, std::size_t>>& spans,
                               const Vector3d& bias_rad_s, const GyroIntegrationOptions& options, bool with_jacobians,
                               GyroPrefix* out) {
  const std::size_t nb = breakpoints_imu_s.size();
  GyroPrefix& prefix = *out;
  prefix.bias_rad_s = bias_rad_s;
  prefix.has_jacobians = with_jacobians;
  prefix.p.assign(nb, Quaterniond::Identity());
  prefix.h.assign(nb, Matrix3d::Zero());
  prefix.stretch.assign(nb, -1);
  prefix.rate.assign(nb, Vector3d::Zero());
  prefix.rate_dot.assign(nb, Vector3d::Zero());
  prefix.stretch_span_s.clear();
  const auto& t = imu.time_s;
  const auto& g = imu.gyro_imu_rad_s;
  const auto stretches = valid_stretches(imu, options.max_gap_factor);
  for (const Stretch& st : stretches) prefix.stretch_span_s.emplace_back(t[st.first], t[st.last]);
  // Integrates stretch si from the start of its interval `from` on, recording the breakpoints
  // from *bi on, until the stretch's end or the breakpoint `last` (inclusive).
  auto run = [&](std::size_t si, std::size_t from, std::size_t* bi_io, std::size_t last) {
    const Stretch& s = stretches[si];
    std::size_t bi = *bi_io;
    Quaterniond p = Quaterniond::Identity();
    // H(t) = -integral of R(P(s)) ds (Eq. 13). R is quadratic in P's components, so the integral
    // is a linear map of the integrated moments w², x², ..., which the trapezoid accumulates
    // cheaply at every step.
    Moments integral = Moments::Zero();
    Moments last_moments = moments(p);
    auto advance = [&](double d, const Vector3d& phi) {
      p = p * so3_exp(phi);
      if (!with_jacobians) return;
      const Moments now = moments(p);
      integral.noalias() += (0.5 * d) * (last_moments + now);
      last_moments = now;
    };
    HermiteInterval hi;
    auto record = [&](std::size_t i, double tb) {
      p.normalize();
      prefix.p[i] = p;
      prefix.stretch[i] = static_cast<int>(si);
      if (!with_jacobians) return;
      prefix.rate[i] = hi.at(tb) - bias_rad_s;
      prefix.rate_dot[i] = hi.derivative(tb);
      prefix.h[i] = -rotation_from_moments(integral);
    };
    // Rotation vector over [u0, u0 + d] from bias-free rates at the ends and the middle: Simpson's
    // rule is exact for the cubic interpolant; the coning term is exact for a linear rate (Eq. 12).
    auto step = [&](double d, const Vector3d& a, const Vector3d& mid, const Vector3d& b) {
      if (!(d > 0.0)) return;
      advance(d, (d / 6.0) * (a + 4.0 * mid + b) + (d * d / 12.0) * a.cross(b));
    };
    Vector3d m_next = slope(imu, s, from);
    for (std::size_t j = from; j < s.last; ++j) {
      hi.t0 = t[j];
      hi.dt = t[j + 1] - t[j];
      hi.g0 = g[j];
      hi.g1 = g[j + 1];
      hi.m0 = m_next;
      hi.m1 = m_next = j + 2 <= s.last ? Vector3d((g[j + 2] - g[j]) / (t[j + 2] - t[j])) : slope(imu, s, j + 1);
      if (bi >= nb || bi > last || breakpoints_imu_s[bi] > t[j + 1]) {
        // The common case, a whole interval: Simpson on the Hermite cubic in closed form.
        const Vector3d a = hi.g0 - bias_rad_s;
        const Vector3d b = hi.g1 - bias_rad_s;
        const double d = hi.dt;
        advance(d, (0.5 * d) * (a + b) + (d * d / 12.0) * (hi.m0 - hi.m1 + a.cross(b)));
        continue;
      }
      double cur = t[j];
      Vector3d g_cur = hi.g0 - bias_rad_s;
      while (bi < nb && bi <= last && breakpoints_imu_s[bi] <= t[j + 1]) {
        const double tb = breakpoints_imu_s[bi];
        const Vector3d g_b = hi.at(tb) - bias_rad_s;
        step(tb - cur, g_cur, hi.at(0.5 * (cur + tb)) - bias_rad_s, g_b);
        record(bi++, tb);
        cur = tb;
        g_cur = g_b;
      }
      if (bi >= nb || bi > last) break;
      step(t[j + 1] - cur, g_cur, hi.at(0.5 * (cur + t[j + 1])) - bias_rad_s, hi.g1 - bias_rad_s);
    }
    *bi_io = bi;
  };
  if (spans.empty()) {
    std::size_t bi = 0;
    for (std::size_t si = 0; si < stretches.size(); ++si) {
      const Stretch& s = stretches[si];
      while (bi < nb && breakpoints_imu_s[bi] < t[s.first]) ++bi;
      if (bi >= nb) break;
      run(si, s.first, &bi, nb);
    }
    return;
  }
  // Each breakpoint's stretch as the whole integration gives it (another fit may take this
  // prefix's memory and choose its windows by it); p, h and the rates only within the spans.
  {
    std::size_t bi = 0;
    for (std::size_t k = 0; k < stretches.size(); ++k) {
      while (bi < nb && breakpoints_imu_s[bi] < t[stretches[k].first]) ++bi;
      for (; bi < nb && breakpoints_imu_s[bi] <= t[stretches[k].last]; ++bi) prefix.stretch[bi] = static_cast<int>(k);
    }
  }
  // Each span on its own, from the start of the gyro interval that holds its first breakpoint:
  // an increment P_a* P_b within it does not depend on where the product started.
  std::size_t si = 0;
  for (const auto& [first, last] : spans) {
    if (first > last || last >= nb) continue;
    const double ta = breakpoints_imu_s[first], tb = breakpoints_imu_s[last];
    while (si < stretches.size() && t[stretches[si].last] < ta) ++si;
    if (si >= stretches.size()) break;
    const Stretch& s = stretches[si];
    if (!(ta >= t[s.first]) || !(tb <= t[s.last])) continue;  // not within one stretch: stays -1
    const std::size_t from = static_cast<std::size_t>(std::upper_bound(t.begin() + static_cast<long>(s.first),
                                                                       t.begin() + static_cast<long>(s.last) + 1, ta) -
                                                      t.begin()) - 1;
    std::size_t bi = first;
    run(si, from, &bi, last);
  }
}

bool gyro_increment(const GyroPrefix& prefix, std::size_t a, std::size_t b, Quaterniond* q_increment,
                    Matrix3d* J_increment_bias) {
  if (prefix.stretch[a] < 0 || prefix.stretch[a] != prefix.stretch[b]) return false;
  const Quaterniond& pb = prefix.p[b];
  *q_increment = prefix.p[a].conjugate() * pb;
  // (Exp(H_a db) P_a)* (Exp(H_b db) P_b) ≈ P_a* P_b Exp(R(P_b)^T (H_b - H_a) db)  (Eq. 14)
  // Written out in scalars, in Eigen's order of operations (toRotationMatrix, then the product's
  // sums k = 0, 1, 2): the same bits, without the stack spills whose mixed-width reloads stalled
  // the expression's code (a tenth of a 10-minute calibration was this function).
  const double tx = 2 * pb.x(), ty = 2 * pb.y(), tz = 2 * pb.z();
  const double twx = tx * pb.w(), twy = ty * pb.w(), twz = tz * pb.w();
  const double txx = tx * pb.x(), txy = ty * pb.x(), txz = tz * pb.x();
  const double tyy = ty * pb.y(), tyz = tz * pb.y(), tzz = tz * pb.z();
  // r = R(P_b); rows of R^T are its columns.
  const double r[3][3] = {{1 - (tyy + tzz), txy - twz, txz + twy},
                          {txy + twz, 1 - (txx + tzz), tyz - twx},
                          {txz - twy, tyz + twx, 1 - (txx + tyy)}};
  const Matrix3d& hb = prefix.h[b];
  const Matrix3d& ha = prefix.h[a];
  double d[3][3];
  for (int k = 0; k < 3; ++k) {
    for (int j = 0; j < 3; ++j) d[k][j] = hb(k, j) - ha(k, j);
  }
  Matrix3d& out = *J_increment_bias;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out(i, j) = r[0][i] * d[0][j] + r[1][i] * d[1][j] + r[2][i] * d[2][j];
  }
  return true;
}

std::vector<Vector3d> interpolate_gyro(const ImuSeries& imu, const std::vector<double>& times_imu_s,
                                       const GyroIntegrationOptions& options) {
  const auto& t = imu.time_s;
  const auto& g = imu.gyro_imu_rad_s;
  const double max_gap = options.max_gap_factor * median_interval_s(t);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Vector3d> out(times_imu_s.size(), Vector3d::Constant(nan));
  std::size_t j = 0;
  for (std::size_t i = 0; i < times_imu_s.size(); ++i) {
    const double ti = times_imu_s[i];
    if (t.size() < 2 || !(ti >= t.front()) || !(ti <= t.back())) continue;
    if (i > 0 && ti < times_imu_s[i - 1]) j = 0;  // unsorted input: restart the walk
    while (j + 2 < t.size() && t[j + 1] < ti) ++j;
    if (t[j + 1] - t[j] > max_gap || !g[j].allFinite() || !g[j + 1].allFinite()) continue;
    const double u = (ti - t[j]) / (t[j + 1] - t[j]);
    out[i] = (1.0 - u) * g[j] + u * g[j + 1];
  }
  return out;
}

}  // namespace imualign
