// Synthetic recordings. docs/math.md Eq. (33).
#include "simulate.h"

#include <cmath>
#include <limits>
#include <random>

#include "imualign/errors.h"

namespace imualign {

namespace {
constexpr double kRamp = 0.5;  // s, the ramps into and out of a rest phase
}  // namespace

const char* motion_name(MotionKind kind) {
  switch (kind) {
    case MotionKind::rich: return "rich";
    case MotionKind::walking: return "walking";
    case MotionKind::single_axis: return "single_axis";
    case MotionKind::coning: return "coning";
    case MotionKind::periodic: return "periodic";
    case MotionKind::small_planar: return "small_planar";
    case MotionKind::planar: return "planar";
  }
  return "rich";
}

MotionKind parse_motion(const std::string& name) {
  if (name == "rich") return MotionKind::rich;
  if (name == "walking") return MotionKind::walking;
  if (name == "single_axis" || name == "single-axis") return MotionKind::single_axis;
  if (name == "coning") return MotionKind::coning;
  if (name == "periodic") return MotionKind::periodic;
  if (name == "small_planar" || name == "small-planar") return MotionKind::small_planar;
  if (name == "planar") return MotionKind::planar;
  throw OptionsError("unknown motion '" + name +
                     "' (expected rich, walking, single_axis, coning, periodic, small_planar or planar)");
}

void SimulationOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw OptionsError(what);
  };
  need(duration_s > 0.0 && duration_s <= 1e6, "duration must be in (0, 1e6] s");
  need(imu_rate_hz >= 1.0 && imu_rate_hz <= 1e5, "IMU rate must be in [1, 1e5] Hz");
  need(optical_rate_hz >= 1.0 && optical_rate_hz <= 1e5, "optical rate must be in [1, 1e5] Hz");
  need(gyro_noise_density >= 0.0, "gyro noise density must be >= 0");
  need(marker_noise_m >= 0.0, "marker noise must be >= 0 m");
  need(cluster_size_m > 0.0, "cluster size must be > 0 m");
  need(markers >= 3 && markers <= 64, "a cluster needs 3 to 64 markers");
  need(optical_time_jitter_s >= 0.0 && optical_time_jitter_s < 0.2 / optical_rate_hz,
       "optical time jitter must be >= 0 and below a fifth of the sample interval");
  need(std::isfinite(time_offset_s) && std::abs(time_offset_s) <= 1e5, "time offset must be within ±1e5 s");
  need(std::abs(clock_drift_ppm) <= 1e4, "clock drift must be within ±1e4 ppm");
  need(gait_variability >= 0.0 && gait_variability < 0.5, "gait variability must be in [0, 0.5)");
  need(marker_spike_fraction >= 0.0 && marker_spike_fraction < 0.5, "marker spike fraction must be in [0, 0.5)");
  need(gyro_spike_fraction >= 0.0 && gyro_spike_fraction < 0.5, "gyro spike fraction must be in [0, 0.5)");
  need(marker_swaps >= 0 && optical_dropouts >= 0 && imu_dropouts >= 0, "fault counts must be >= 0");
  need(rest_phases >= 0 && rest_phases * 3.0 < duration_s, "rest phases (2 s each, with ramps) must fit the duration");
}

namespace {
Quaterniond random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector4d v(n(rng), n(rng), n(rng), n(rng));
  v.normalize();
  return canonical(quat_from_wxyz(v[0], v[1], v[2], v[3]));
}
}  // namespace

SimulatedMotion::SimulatedMotion(const SimulationOptions& options) {
  std::mt19937_64 rng(options.seed * 0x9E3779B97F4A7C15ULL + 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  q0_ = random_rotation(rng);
  const double two_pi = 2.0 * M_PI;
  auto add = [&](const Vector3d& amplitude, double freq_hz, double phase) {
    terms_.push_back({amplitude, two_pi * freq_hz, phase});
  };
  switch (options.motion) {
    case MotionKind::rich:
      for (int axis = 0; axis < 3; ++axis) {
        for (int i = 0; i < 3; ++i) {
          add(Vector3d::Unit(axis) * (0.2 + 0.4 * u(rng)), 0.1 + 1.5 * u(rng), two_pi * u(rng));
        }
      }
      break;
    case MotionKind::walking: {
      const double stride = 0.8 + 0.2 * u(rng);
      const double p = two_pi * u(rng);
      add(Vector3d(0, 0.5, 0), stride, p);
      add(Vector3d(0, 0.15, 0), 2 * stride, p + two_pi * u(rng));
      add(Vector3d(0, 0.05, 0), 3 * stride, p + two_pi * u(rng));
      add(Vector3d(0.06, 0, 0), stride, two_pi * u(rng));
      add(Vector3d(0.03, 0, 0), 2 * stride, two_pi * u(rng));
      add(Vector3d(0, 0, 0.08), stride, two_pi * u(rng));
      add(Vector3d(0, 0, 0.02), 2 * stride, two_pi * u(rng));
      // Stride-to-stride variability: the stride frequency wanders by ±gait_variability over
      // 10-30 s; every harmonic follows its stride's phase.
      const double w1 = two_pi * (0.03 + 0.05 * u(rng)), w2 = two_pi * (0.011 + 0.02 * u(rng));
      const double p1 = two_pi * u(rng), p2 = two_pi * u(rng);
      for (auto& term : terms_) {
        const double harmonic = term.omega / (two_pi * stride);
        const double m = options.gait_variability * term.omega / harmonic;  // peak frequency change, rad/s
        term.mod[0] = harmonic * 0.7 * m / w1;
        term.mod[1] = harmonic * 0.3 * m / w2;
        term.mod_omega[0] = w1;
        term.mod_omega[1] = w2;
        term.mod_phase[0] = p1;
        term.mod_phase[1] = p2;
      }
      break;
    }
    case MotionKind::single_axis: {
      std::normal_distribution<double> n(0.0, 1.0);
      const Vector3d axis = Vector3d(n(rng), n(rng), n(rng)).normalized();
      for (int i = 0; i < 3; ++i) add(axis * (0.3 + 0.5 * u(rng)), 0.1 + 1.5 * u(rng), two_pi * u(rng));
      break;
    }
    case MotionKind::coning: {
      // phi = a [sin wt, -cos wt, 0]: omega ≈ a w [cos wt, sin wt, 0], |omega| constant to
      // first order in a.
      const double a = 0.15 + 0.1 * u(rng), f = 0.8 + 0.4 * u(rng), p = two_pi * u(rng);
      add(Vector3d(a, 0, 0), f, p);
      add(Vector3d(0, a, 0), f, p - 0.5 * M_PI);
      break;
    }
    case MotionKind::periodic:
      for (int axis = 0; axis < 3; ++axis) {
        for (int i = 0; i < 2; ++i) {
          const double harmonic = 1.0 + std::floor(12.0 * u(rng));  // 0.1-1.2 Hz, period 10 s
          add(Vector3d::Unit(axis) * (0.2 + 0.3 * u(rng)), 0.1 * harmonic, two_pi * u(rng));
        }
      }
      break;
    case MotionKind::small_planar:
      for (int axis = 0; axis < 2; ++axis) {
        for (int i = 0; i < 2; ++i) add(Vector3d::Unit(axis) * (0.02 + 0.01 * u(rng)), 0.3 + 1.2 * u(rng), two_pi * u(rng));
      }
      break;
    case MotionKind::planar:
      for (int i = 0; i < 2; ++i) add(Vector3d::UnitZ() * (0.4 + 0.2 * u(rng)), 0.3 + 0.5 * u(rng), two_pi * u(rng));
      for (int axis = 0; axis < 2; ++axis) add(Vector3d::Unit(axis) * (0.5 * M_PI / 180.0), 0.5 + 1.0 * u(rng), two_pi * u(rng));
      break;
  }
  for (int i = 0; i < options.rest_phases; ++i) {
    const double start = options.duration_s * static_cast<double>(i) / static_cast<double>(options.rest_phases) + kRamp;
    rests_.push_back({start, start + 2.0});
  }
}

double SimulatedMotion::Term::angle(double t) const {
  return omega * t + phase + mod[0] * std::sin(mod_omega[0] * t + mod_phase[0]) +
         mod[1] * std::sin(mod_omega[1] * t + mod_phase[1]);
}

double SimulatedMotion::Term::angle_rate(double t) const {
  return omega + mod[0] * mod_omega[0] * std::cos(mod_omega[0] * t + mod_phase[0]) +
         mod[1] * mod_omega[1] * std::cos(mod_omega[1] * t + mod_phase[1]);
}

Vector3d SimulatedMotion::phi(double t) const {  // on the warped clock
  Vector3d v = Vector3d::Zero();
  for (const auto& term : terms_) v += term.amplitude * std::sin(term.angle(t));
  return v;
}

Vector3d SimulatedMotion::phi_dot(double t) const {
  Vector3d v = Vector3d::Zero();
  for (const auto& term : terms_) v += term.amplitude * term.angle_rate(t) * std::cos(term.angle(t));
  return v;
}

double SimulatedMotion::speed(double t) const {
  double s = 1.0;
  for (const Rest& r : rests_) {
    if (t > r.start - kRamp && t < r.start) s -= 0.5 * (1.0 - std::cos(M_PI * (t - (r.start - kRamp)) / kRamp));
    if (t >= r.start && t <= r.end) s -= 1.0;
    if (t > r.end && t < r.end + kRamp) s -= 0.5 * (1.0 + std::cos(M_PI * (t - r.end) / kRamp));
  }
  return s;
}

double SimulatedMotion::warped(double t) const {
  // g(t) = t - sum of the integrals of each rest's bump, in closed form.
  double g = t;
  for (const Rest& r : rests_) {
    const double a = r.start - kRamp;
    if (t <= a) continue;
    auto up = [](double x) { return 0.5 * (x - kRamp / M_PI * std::sin(M_PI * x / kRamp)); };
    auto down = [](double x) { return 0.5 * (x + kRamp / M_PI * std::sin(M_PI * x / kRamp)); };
    g -= up(std::min(t, r.start) - a);
    if (t > r.start) g -= std::min(t, r.end) - r.start;
    if (t > r.end) g -= down(std::min(t, r.end + kRamp) - r.end);
  }
  return g;
}

Quaterniond SimulatedMotion::q_world_marker(double t) const {
  return (q0_ * so3_exp(phi(warped(t)))).normalized();
}

Vector3d SimulatedMotion::omega_marker(double t) const {
  const double g = warped(t);
  return right_jacobian(phi(g)) * phi_dot(g) * speed(t);
}

namespace {

// Spikes, swaps and dropouts, drawn after the clean recording so that the clean part of a
// faulty recording equals the clean recording of the same seed.
void add_faults(const SimulationOptions& o, std::mt19937_64& rng, SimulatedRecording* rec) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  MarkerSeries& m = rec->markers;
  const std::size_t frames = m.frames(), count = m.markers();
  auto frame_at = [&](double fraction) { return std::min(frames - 1, static_cast<std::size_t>(fraction * static_cast<double>(frames))); };
  if (o.marker_spike_fraction > 0.0) {
    for (auto& p : m.positions_world_m) {
      if (u(rng) < o.marker_spike_fraction) p += o.marker_spike_m * Vector3d(n(rng), n(rng), n(rng)).normalized();
    }
  }
  for (int e = 0; e < o.marker_swaps; ++e) {
    const std::size_t start = frame_at(u(rng));
    const auto length = static_cast<std::size_t>(5 + 25 * u(rng));
    const std::size_t a = static_cast<std::size_t>(u(rng) * static_cast<double>(count)) % count;
    const std::size_t b = (a + 1 + static_cast<std::size_t>(u(rng) * static_cast<double>(count - 1))) % count;
    for (std::size_t f = start; f < std::min(frames, start + length); ++f) {
      std::swap(m.positions_world_m[f * count + a], m.positions_world_m[f * count + b]);
    }
  }
  const double optical_rate = frames > 1 ? 1.0 / (m.time_s[1] - m.time_s[0]) : 1.0;
  for (int e = 0; e < o.optical_dropouts; ++e) {
    const std::size_t start = frame_at(u(rng));
    const auto length = static_cast<std::size_t>((0.05 + 0.95 * u(rng)) * optical_rate);
    const bool all = u(rng) < 0.5;
    const std::size_t which = static_cast<std::size_t>(u(rng) * static_cast<double>(count)) % count;
    for (std::size_t f = start; f < std::min(frames, start + length); ++f) {
      for (std::size_t j = 0; j < count; ++j) {
        if (all || j == which) m.positions_world_m[f * count + j].setConstant(nan);
      }
      if (all) rec->orientation.q_world_marker[f] = missing_quat();
    }
  }
  ImuSeries& imu = rec->imu;
  if (o.gyro_spike_fraction > 0.0) {
    for (auto& g : imu.gyro_imu_rad_s) {
      if (u(rng) < o.gyro_spike_fraction) g[static_cast<int>(u(rng) * 3.0) % 3] += (u(rng) < 0.5 ? -5.0 : 5.0);
    }
  }
  if (o.imu_dropouts > 0 && imu.size() > 2) {
    std::vector<char> keep(imu.size(), 1);
    for (int e = 0; e < o.imu_dropouts; ++e) {
      const double t0 = imu.time_s.front() + u(rng) * (imu.time_s.back() - imu.time_s.front());
      const double t1 = t0 + 0.02 + 0.48 * u(rng);
      for (std::size_t k = 0; k < imu.size(); ++k) keep[k] = keep[k] && !(imu.time_s[k] >= t0 && imu.time_s[k] < t1);
    }
    ImuSeries kept;
    for (std::size_t k = 0; k < imu.size(); ++k) {
      if (!keep[k]) continue;
      kept.time_s.push_back(imu.time_s[k]);
      kept.gyro_imu_rad_s.push_back(imu.gyro_imu_rad_s[k]);
    }
    imu = std::move(kept);
  }
}

}  // namespace

namespace {

// The cluster's centroid in the world (m), a slow wander, and a brisk translation of `amplitude`.
Vector3d cluster_centre(double t, double amplitude = 0.0) {
  Vector3d c(1.0 * std::sin(0.1 * t), 0.5 * std::sin(0.13 * t), 1.0 + 0.1 * std::sin(0.3 * t));
  if (amplitude > 0.0) {
    const double w = 2.0 * M_PI;
    c += amplitude * Vector3d(std::sin(0.7 * w * t), std::sin(0.55 * w * t + 1.0), 0.6 * std::sin(1.2 * w * t + 2.0));
  }
  return c;
}

// Eq. (33a): acc = K_a R_imu_world (p''(t) - g) + b_a + noise with p = c + R_world_marker r, and
// mag = R_imu_world h + b_m + noise, at the IMU instants; their own random stream.
template <typename Physical>
void add_accelerometer(const SimulationOptions& o, const SimulatedMotion& motion, const std::vector<Vector3d>&,
                       Physical physical, SimulatedRecording* rec) {
  std::mt19937_64 rng(o.seed ^ 0x5eedacce1e7a7105ULL);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto gauss3 = [&] { return Vector3d(n(rng), n(rng), n(rng)); };
  const double two_pi = 2.0 * M_PI;
  // The earth frame against the world: a random heading and a tilt of 0.5-1.5 deg.
  const Vector3d tilt_axis(std::cos(two_pi * u(rng)), std::sin(two_pi * u(rng)), 0.0);
  const Quaterniond q_earth_world = (Quaterniond(Eigen::AngleAxisd(two_pi * u(rng), Vector3d::UnitZ())) *
                                     Quaterniond(Eigen::AngleAxisd((0.5 + u(rng)) * M_PI / 180.0, tilt_axis.normalized())))
                                        .normalized();
  rec->truth.q_earth_world = canonical(q_earth_world);
  rec->truth.q_earth_world_known = true;
  const Matrix3d r_world_earth = q_earth_world.toRotationMatrix().transpose();
  const Vector3d g_world = r_world_earth * Vector3d(0, 0, -9.81);
  const double dip = 65.0 * M_PI / 180.0;
  const Vector3d h_world = r_world_earth * (50.0 * Vector3d(0.0, std::cos(dip), -std::sin(dip)));
  Vector3d lever = gauss3();
  lever = lever.normalized() * (0.02 + 0.03 * u(rng));
  rec->truth.lever_arm_marker_m = lever;
  const Vector3d acc_bias = 0.005 * 9.81 * gauss3();
  Matrix3d acc_scale = Matrix3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) acc_scale(i, k) += 0.002 * n(rng);
  }
  const Vector3d mag_offset = 5.0 * gauss3();
  const Matrix3d r_marker_imu = rec->truth.q_marker_imu.toRotationMatrix();
  auto position = [&](double t) {
    return Vector3d(cluster_centre(t, o.translation_m) + motion.q_world_marker(t).toRotationMatrix() * lever);
  };
  const std::size_t count = rec->imu.size();
  rec->imu.acc_imu_m_s2.resize(count);
  rec->imu.mag_imu.resize(count);
  const double h = 1e-3;  // s, central second difference: error below 1e-5 m/s² for this motion
  for (std::size_t k = 0; k < count; ++k) {
    const double t = physical(rec->imu.time_s[k]);
    const Vector3d a_world = (position(t + h) - 2.0 * position(t) + position(t - h)) / (h * h);
    const Matrix3d r_imu_world = (motion.q_world_marker(t).toRotationMatrix() * r_marker_imu).transpose();
    rec->imu.acc_imu_m_s2[k] = acc_scale * (r_imu_world * (a_world - g_world)) + acc_bias + 0.02 * gauss3();
    rec->imu.mag_imu[k] = r_imu_world * h_world + mag_offset + 0.3 * gauss3();
  }
}

}  // namespace

SimulatedRecording simulate(const SimulationOptions& options) {
  options.validate();
  const SimulatedMotion motion(options);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  SimulatedRecording rec;
  rec.truth.q_marker_imu = options.q_marker_imu.norm() > 0.0 ? canonical(options.q_marker_imu.normalized())
                                                             : random_rotation(rng);
  for (int i = 0; i < 3; ++i) {
    rec.truth.gyro_bias_rad_s[i] = options.gyro_bias_rad_s >= 0.0 ? options.gyro_bias_rad_s : 0.04 * u(rng) - 0.02;
  }
  const Matrix3d r_marker_imu = rec.truth.q_marker_imu.toRotationMatrix();

  // The optical clock is the physical time base; the IMU clock reads
  // t_imu = t - offset - drift (t - t_ref)  (ClockModel).
  const double drift = options.clock_drift_ppm * 1e-6;
  const double t_ref = 0.5 * options.duration_s;
  rec.truth.time_offset_s = options.time_offset_s;
  rec.truth.clock_drift_ppm = options.clock_drift_ppm;
  rec.truth.clock_reference_time_s = t_ref;
  auto imu_clock = [&](double t) { return t - options.time_offset_s - drift * (t - t_ref); };
  auto physical = [&](double t_imu) { return (t_imu + options.time_offset_s - drift * t_ref) / (1.0 - drift); };
  const double imu_first = imu_clock(-1.0);
  const auto n_imu = static_cast<std::size_t>(std::floor((imu_clock(options.duration_s + 1.0) - imu_first) *
                                                         options.imu_rate_hz)) + 1;
  const double gyro_sigma = options.gyro_noise_density * std::sqrt(options.imu_rate_hz);
  rec.imu.time_s.resize(n_imu);
  rec.imu.gyro_imu_rad_s.resize(n_imu);
  for (std::size_t k = 0; k < n_imu; ++k) {
    const double t_imu = imu_first + static_cast<double>(k) / options.imu_rate_hz;
    const double t = physical(t_imu);
    rec.imu.time_s[k] = t_imu;
    const Vector3d noise(n(rng), n(rng), n(rng));
    rec.imu.gyro_imu_rad_s[k] =
        options.gyro_scale_matrix * (r_marker_imu.transpose() * motion.omega_marker(t)) + rec.truth.gyro_bias_rad_s +
        gyro_sigma * noise;
  }

  // Cluster: M1, M2, M3 span the marker frame's x-y plane exactly; the rest lie off it.
  const double l = options.cluster_size_m;
  std::vector<Vector3d> p(static_cast<std::size_t>(options.markers));
  p[0] = Vector3d(0, 0, 0);
  p[1] = Vector3d(l, 0, 0);
  p[2] = Vector3d((0.2 + 0.6 * u(rng)) * l, (0.6 + 0.4 * u(rng)) * l, 0);
  for (std::size_t j = 3; j < p.size(); ++j) {
    p[j] = Vector3d(u(rng) * l, u(rng) * l, (0.6 * u(rng) - 0.3) * l);
  }
  Vector3d centroid = Vector3d::Zero();
  for (const auto& v : p) centroid += v;
  centroid /= static_cast<double>(p.size());
  for (auto& v : p) v -= centroid;
  rec.cluster_p_marker_m = p;

  const auto n_opt = static_cast<std::size_t>(std::floor(options.duration_s * options.optical_rate_hz)) + 1;
  rec.markers.labels.clear();
  for (std::size_t j = 0; j < p.size(); ++j) rec.markers.labels.push_back(std::string("M").append(std::to_string(j + 1)));
  rec.markers.time_s.resize(n_opt);
  rec.markers.positions_world_m.resize(n_opt * p.size());
  rec.orientation.time_s.resize(n_opt);
  rec.orientation.q_world_marker.resize(n_opt);
  for (std::size_t k = 0; k < n_opt; ++k) {
    double t = static_cast<double>(k) / options.optical_rate_hz;
    if (options.optical_time_jitter_s > 0.0 && k > 0) {
      t += std::clamp(options.optical_time_jitter_s * n(rng), -0.4 / options.optical_rate_hz,
                      0.4 / options.optical_rate_hz);
    }
    rec.markers.time_s[k] = t;
    rec.orientation.time_s[k] = t;
    const Quaterniond q = motion.q_world_marker(t);
    rec.orientation.q_world_marker[k] = canonical(q);
    const Matrix3d r = q.toRotationMatrix();
    const Vector3d c = cluster_centre(t, options.translation_m);
    for (std::size_t j = 0; j < p.size(); ++j) {
      const Vector3d noise(n(rng), n(rng), n(rng));
      rec.markers.positions_world_m[k * p.size() + j] = c + r * p[j] + options.marker_noise_m * noise;
    }
  }
  if (options.accelerometer) add_accelerometer(options, motion, p, physical, &rec);
  add_faults(options, rng, &rec);
  return rec;
}

}  // namespace imualign
