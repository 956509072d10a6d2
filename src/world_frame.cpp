// q_earth_world from the accelerometer and magnetometer (docs/math.md, "The world frame",
// Eqs. 56-59).
#include "world_frame.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/Cholesky>

#include "orientation_lookup.h"

namespace imualign {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;
constexpr double kMagRateHz = 20.0;  // the magnetometer's samples used, at most this often

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// A stretch of samples reduced to its means: n, the mean sensor vector (IMU axes), the mean of
// R_world_marker^T (so that, with R_imu_world = R_marker_imu^T R_world_marker^T, the mean model is
// R_marker_imu^T M v_world), the mean |gyro - bias| and the spread of the sensor about its mean.
struct Stretch {
  std::size_t n = 0;
  Vector3d sum = Vector3d::Zero();
  double sum_squares = 0.0;
  Matrix3d sum_r = Matrix3d::Zero();
  double sum_gyro = 0.0;
  bool broken = false;  // a sample without a reference or a sensor value
  double t_mid = 0.0;
  Vector3d mean() const { return sum / static_cast<double>(n); }
  Matrix3d m() const { return sum_r / static_cast<double>(n); }
  double spread() const { return std::sqrt(std::max(0.0, sum_squares / static_cast<double>(n) - mean().squaredNorm())); }
  double gyro() const { return sum_gyro / static_cast<double>(n); }
};

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Eq. (57): y_k = R_marker_imu^T M_k v + c for stretches k with weights w_k (v in world axes, c in
// IMU axes), a prior N(0, prior_std²) on c, unit noise sigma; returns the normal matrix's inverse
// and the solution in *x. False when singular.
bool solve_stretches(const std::vector<const Stretch*>& s, const std::vector<double>& w, const Matrix3d& r_mi,
                     double noise_std, double prior_std, Vector6d* x, Matrix6d* covariance) {
  Matrix6d n = Matrix6d::Zero();
  Vector6d b = Vector6d::Zero();
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (w[k] <= 0.0) continue;
    Eigen::Matrix<double, 3, 6> a;
    a.leftCols<3>() = r_mi.transpose() * s[k]->m();
    a.rightCols<3>() = Matrix3d::Identity();
    const double weight = w[k] / (noise_std * noise_std);
    n += weight * a.transpose() * a;
    b += weight * a.transpose() * s[k]->mean();
  }
  n.bottomRightCorner<3, 3>() += Matrix3d::Identity() / (prior_std * prior_std);
  Eigen::LDLT<Matrix6d> ldlt(n);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-14)) return false;
  *x = ldlt.solve(b);
  *covariance = ldlt.solve(Matrix6d::Identity());
  return x->allFinite();
}

Vector3d residual(const Stretch& s, const Matrix3d& r_mi, const Vector6d& x) {
  return s.mean() - r_mi.transpose() * s.m() * x.head<3>() - x.tail<3>();
}

// Noise sigma from weighted residuals, floored.
double noise_from(const std::vector<const Stretch*>& s, const std::vector<double>& w, const Matrix3d& r_mi,
                  const Vector6d& x, double floor) {
  double sum = 0.0, used = 0.0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (w[k] <= 0.0) continue;
    sum += w[k] * residual(*s[k], r_mi, x).squaredNorm();
    used += 1.0;
  }
  const double dof = 3.0 * used - 6.0;
  return dof >= 3.0 ? std::max(floor, std::sqrt(sum / dof)) : floor;
}

// The rotation vector (earth axes) taking R0 to R: Exp(δ) R0 = R.
Vector3d left_difference(const Matrix3d& r, const Matrix3d& r0) {
  return so3_log(Quaterniond(r * r0.transpose()).normalized());
}

// The heading of a horizontal vector in a fixed horizontal basis of `up`.
double heading_of(const Vector3d& v, const Vector3d& up) {
  Vector3d e1 = up.unitOrthogonal();
  const Vector3d e2 = up.cross(e1);
  const Vector3d h = v - v.dot(up) * up;
  return std::atan2(h.dot(e2), h.dot(e1));
}

struct MagFit {
  bool ok = false;
  Vector6d x = Vector6d::Zero();  // field (world), offset (IMU)
  Matrix6d covariance = Matrix6d::Zero();
  std::vector<double> weights;
  double noise = 0.0;
  double disturbed_fraction = 0.0;
  double dip_deg = std::numeric_limits<double>::quiet_NaN();
  double disturbance_deg = std::numeric_limits<double>::quiet_NaN();
};

// The long-run noise sigma of the residuals of successive samples (batch means, Eq. 58): the
// variance of batch means times the batch length, so that slow disturbances, which make
// neighbouring samples alike, are not taken as independent information.
double batch_noise(const std::vector<const Stretch*>& s, const std::vector<double>& w, const Matrix3d& r_mi,
                   const Vector6d& x, std::size_t batch, double floor) {
  std::vector<Vector3d> r(s.size());
  for (std::size_t k = 0; k < s.size(); ++k) r[k] = residual(*s[k], r_mi, x);
  double noise = noise_from(s, w, r_mi, x, floor);
  // Batches of 1, 2, 4, 8 ... s while there are ten or more: the largest estimate stands, so
  // that disturbances correlated over longer than a second are not undercounted either.
  for (std::size_t length = batch; length > 0 && s.size() / length >= 10; length *= 2) {
    double sum = 0.0;
    std::size_t batches = 0;
    for (std::size_t a = 0; a + length <= s.size(); a += length) {
      Vector3d mean = Vector3d::Zero();
      std::size_t n = 0;
      for (std::size_t k = a; k < a + length; ++k) {
        if (w[k] <= 0.0) continue;
        mean += r[k];
        ++n;
      }
      if (n < length / 2 + 1) continue;
      mean /= static_cast<double>(n);
      sum += static_cast<double>(n) * mean.squaredNorm() / 3.0;
      ++batches;
    }
    if (batches >= 10) noise = std::max(noise, std::sqrt(sum / static_cast<double>(batches)));
  }
  return noise;
}

// Eq. (58): the field and the hard-iron offset, blocks gated by field magnitude and dip against
// their medians, then Huber-weighted; `fixed_weights` (a perturbed re-solve) skips the gating.
MagFit fit_field(const std::vector<const Stretch*>& blocks, const Matrix3d& r_mi, const Vector3d& up,
                 const WorldFrameOptions& o, const MagFit* frozen, std::size_t batch) {
  MagFit f;
  std::vector<double> sizes;
  for (const Stretch* b : blocks) sizes.push_back(b->mean().norm());
  const double scale = median(sizes);
  if (!(scale > 0.0)) return f;
  const double prior = 2.0 * scale;  // a weak prior on the offset: keeps a motion without turns solvable
  // A re-solve for Eq. (59)'s Jacobian keeps the nominal fit's gates, weights and noise: the
  // derivative of the same estimator.
  f.weights = frozen != nullptr ? frozen->weights : std::vector<double>(blocks.size(), 1.0);
  f.noise = frozen != nullptr ? frozen->noise : 0.05 * scale;
  const int rounds = frozen != nullptr ? 1 : 5;
  for (int round = 0; round < rounds; ++round) {
    if (!solve_stretches(blocks, f.weights, r_mi, f.noise, prior, &f.x, &f.covariance)) return f;
    if (frozen != nullptr) break;
    // The gate: each block's field in world axes, its magnitude and dip against the medians.
    std::vector<double> magnitude(blocks.size()), dip(blocks.size());
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      const Vector3d field_imu = blocks[k]->mean() - f.x.tail<3>();
      const Vector3d world = blocks[k]->m().transpose() * r_mi * field_imu;
      magnitude[k] = field_imu.norm();
      dip[k] = std::asin(std::clamp(-world.normalized().dot(up), -1.0, 1.0)) * kDeg;
    }
    const double m_median = median(magnitude), d_median = median(dip);
    std::vector<double> norms;
    std::vector<bool> gated(blocks.size());
    std::size_t disturbed = 0;
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      gated[k] = std::abs(magnitude[k] / m_median - 1.0) > o.mag_max_field_deviation ||
                 std::abs(dip[k] - d_median) > o.mag_max_dip_deviation_deg;
      disturbed += gated[k] ? 1 : 0;
      if (!gated[k]) norms.push_back(residual(*blocks[k], r_mi, f.x).norm());
    }
    f.disturbed_fraction = static_cast<double>(disturbed) / static_cast<double>(blocks.size());
    f.dip_deg = d_median;
    const double s = std::max(1.4826 * median(norms), 1e-9 * scale);
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      const double r = residual(*blocks[k], r_mi, f.x).norm();
      f.weights[k] = gated[k] ? 0.0 : (r <= 3.0 * s ? 1.0 : 3.0 * s / r);
    }
    f.noise = batch_noise(blocks, f.weights, r_mi, f.x, batch, 1e-6 * scale);
  }
  if (!solve_stretches(blocks, f.weights, r_mi, f.noise, prior, &f.x, &f.covariance)) return f;
  // How much the field's direction wanders (every block, gated or not).
  double sum = 0.0;
  const Vector3d field = f.x.head<3>().normalized();
  for (const Stretch* b : blocks) {
    const Vector3d world = b->m().transpose() * r_mi * (b->mean() - f.x.tail<3>());
    const double a = std::acos(std::clamp(world.normalized().dot(field), -1.0, 1.0));
    sum += a * a;
  }
  f.disturbance_deg = std::sqrt(sum / static_cast<double>(blocks.size())) * kDeg;
  f.ok = true;
  return f;
}

struct AccFit {
  bool ok = false;
  Vector6d x = Vector6d::Zero();  // gravity's reaction (world, "up" times g), bias (IMU)
  Matrix6d covariance = Matrix6d::Zero();
};

// Eq. (57) for the accelerometer in quasi-static windows: f = R_imu_world (g up) + bias.
AccFit fit_gravity(const std::vector<const Stretch*>& windows, const Matrix3d& r_mi, double g_scale,
                   const WorldFrameOptions& o) {
  AccFit a;
  const std::vector<double> w(windows.size(), 1.0);
  // The poses' scatter measures the noise (3P - 6 degrees of freedom, three poses or more),
  // floored at 1 mg: an accelerometer's scale and misalignment errors act per pose, and a
  // scatter on few degrees of freedom can come out far too small.
  const double floor = 1e-3 * g_scale, prior = o.acc_bias_prior * g_scale;
  if (!solve_stretches(windows, w, r_mi, floor, prior, &a.x, &a.covariance)) return a;
  // A scatter on ν = 3P - 6 degrees of freedom is itself uncertain: the 1-sigma is widened by
  // Student's t at 84 % (about 1 + 0.6/ν), so that it covers as a 1-sigma should.
  const double dof = 3.0 * static_cast<double>(windows.size()) - 6.0;
  const double t = dof >= 2.0 ? 1.0 + 0.6 / dof : dof >= 1.0 ? 1.84 : 1.0;
  const double noise = noise_from(windows, w, r_mi, a.x, floor) * t;
  if (!solve_stretches(windows, w, r_mi, noise, prior, &a.x, &a.covariance)) return a;
  a.ok = a.x.head<3>().norm() > 0.0;
  return a;
}

}  // namespace

Matrix3d earth_from_world(const Vector3d& up_world, const Vector3d* field_world, EarthFrame earth) {
  const Vector3d up = up_world.normalized();
  Matrix3d r;
  if (field_world != nullptr) {
    const Vector3d north = (*field_world - field_world->dot(up) * up).normalized();
    if (earth == EarthFrame::enu) {
      r.row(0) = north.cross(up).transpose();
      r.row(1) = north.transpose();
    } else {
      r.row(0) = north.transpose();
      r.row(1) = up.cross(north).transpose();
    }
  } else {
    // Heading free: the earth's x axis is the world's x axis made horizontal (Eq. 59).
    Vector3d x = Vector3d::UnitX() - up.x() * up;
    if (x.norm() < 1e-6) x = Vector3d::UnitY() - up.y() * up;
    x.normalize();
    r.row(0) = x.transpose();
    r.row(1) = up.cross(x).transpose();
  }
  r.row(2) = up.transpose();
  return r;
}

WorldAlignment estimate_world_frame(const ImuSeries& imu, const OrientationSeries& optical, const ReferenceAlignment& alignment,
                                    const Eigen::Matrix<double, 3, 5>& rotation_rows, const Vector3d& gyro_bias,
                                    const WorldFrameOptions& o) {
  const Matrix3d rotation_covariance = rotation_rows.leftCols<3>();
  WorldAlignment w;
  w.earth_frame = o.earth_frame;
  w.world_up = o.world_up;
  if (o.mode == WorldFrameMode::off) {
    w.status = "off";
    w.message = "not estimated (--world-frame off)";
    return w;
  }
  if (imu.acc_imu_m_s2.empty() || imu.size() < 2) {
    w.status = "no_accelerometer";
    w.message = "the IMU series holds no accelerometer: q_earth_world is not estimated";
    return w;
  }
  const bool has_mag = !imu.mag_imu.empty();
  // One pass: quasi-static windows (accelerometer) and magnetometer blocks, with the optical
  // orientation at each IMU instant through the clock.
  const double dt = median_interval_s(imu.time_s);
  const double max_gap_s = 1.5 * median_interval_s(optical.time_s) * (1.0 + 1e-9);
  OrientationLookup lookup(optical, max_gap_s);
  std::vector<Stretch> windows, blocks;
  const double t0 = imu.time_s.front();
  std::size_t acc_missing = 0;
  const auto mag_step = static_cast<std::size_t>(std::max(1.0, std::round(1.0 / (kMagRateHz * dt))));
  for (std::size_t i = 0; i < imu.size(); ++i) {
    const double t = imu.time_s[i];
    const auto wi = static_cast<std::size_t>((t - t0) / o.static_window_s);
    if (wi >= windows.size()) windows.resize(wi + 1);
    Quaterniond q;
    std::size_t nearest = 0;
    const bool found = lookup.at(optical_time_s(alignment, t), &q, &nearest) == OrientationLookup::Found::ok;
    const Matrix3d rt = found ? Matrix3d(q.normalized().toRotationMatrix().transpose()) : Matrix3d::Zero();
    Stretch& s = windows[wi];
    const Vector3d& f = imu.acc_imu_m_s2[i];
    acc_missing += f.allFinite() ? 0 : 1;
    if (!found || !f.allFinite() || !imu.gyro_imu_rad_s[i].allFinite()) {
      s.broken = true;
    } else {
      s.n += 1;
      s.sum += f;
      s.sum_squares += f.squaredNorm();
      s.sum_r += rt;
      s.sum_gyro += (imu.gyro_imu_rad_s[i] - gyro_bias).norm();
      s.t_mid += t;
    }
    // The magnetometer at up to kMagRateHz, each sample its own "stretch" (its gates need the
    // field of one instant, not a mean over turning axes).
    if (has_mag && i % mag_step == 0 && found && imu.mag_imu[i].allFinite()) {
      Stretch b;
      b.n = 1;
      b.sum = imu.mag_imu[i];
      b.sum_r = rt;
      b.t_mid = t;
      blocks.push_back(b);
    }
  }
  const double expected_window = o.static_window_s / dt;
  std::vector<const Stretch*> still;
  std::vector<double> sizes;
  for (Stretch& s : windows) {
    if (s.n < 3 || s.broken || static_cast<double>(s.n) < 0.8 * expected_window) continue;
    s.t_mid /= static_cast<double>(s.n);
    if (s.gyro() < o.static_max_gyro_rad_s && s.spread() < o.static_max_acc_spread * s.mean().norm()) {
      still.push_back(&s);
      sizes.push_back(s.mean().norm());
    }
  }
  w.static_windows = still.size();
  if (acc_missing == imu.size()) {
    w.status = "no_accelerometer";
    w.message = "every accelerometer sample is missing (empty or NaN): q_earth_world is not estimated";
    return w;
  }
  // Quasi-static windows less than 5 deg apart are one pose, wherever they lie in the recording
  // (a rest, a turn, the same rest again): their errors are alike (the sensor's scale and
  // misalignment act per pose), so that distinct poses, not windows, are the independent
  // observations of Eq. (57).
  std::vector<Stretch> poses;
  for (const Stretch* s : still) {
    std::size_t which = poses.size();
    for (std::size_t k = 0; k < poses.size() && which == poses.size(); ++k) {
      const Matrix3d a = poses[k].m(), b = s->m();
      if (std::acos(std::clamp(((a.transpose() * b).trace() - 1.0) / 2.0, -1.0, 1.0)) < 5.0 / kDeg) which = k;
    }
    if (which == poses.size()) poses.emplace_back();
    Stretch& p = poses[which];
    p.n += s->n;
    p.sum += s->sum;
    p.sum_r += s->sum_r;
    p.t_mid += s->t_mid * static_cast<double>(s->n);
  }
  std::vector<const Stretch*> pose_list;
  for (const Stretch& p : poses) pose_list.push_back(&p);
  w.static_poses = poses.size();
  if (still.empty()) {
    w.status = "no_quasi_static_samples";
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "no quasi-static stretch (%.2f s with |gyro - bias| under %.2f rad/s and the accelerometer steady "
                  "within %.0f %% of gravity): hold the body still for a few seconds, in a few poses",
                  o.static_window_s, o.static_max_gyro_rad_s, 100.0 * o.static_max_acc_spread);
    w.message = buf;
    if (acc_missing * 10 > imu.size()) {
      std::snprintf(buf, sizeof buf, "; %.0f %% of the accelerometer samples are missing, and a window with one is not used",
                    100.0 * static_cast<double>(acc_missing) / static_cast<double>(imu.size()));
      w.message += buf;
    }
    return w;
  }
  const double g_scale = median(sizes);
  std::vector<const Stretch*> mag_blocks;
  for (Stretch& b : blocks) mag_blocks.push_back(&b);
  const auto batch = static_cast<std::size_t>(std::max(1.0, std::round(o.mag_block_s / (static_cast<double>(mag_step) * dt))));

  // The estimate for a given q_marker_imu (the perturbed re-solves of Eq. 59 freeze the gates).
  struct Solution {
    bool ok = false;
    AccFit acc;
    MagFit mag;
    bool heading = false;
    Matrix3d r_earth_world = Matrix3d::Identity();
  };
  auto solve = [&](const Quaterniond& q_marker_imu, const Solution* nominal) {
    Solution s;
    const Matrix3d r_mi = q_marker_imu.toRotationMatrix();
    s.acc = fit_gravity(pose_list, r_mi, g_scale, o);
    if (!s.acc.ok) return s;
    const Vector3d up = s.acc.x.head<3>().normalized();
    if (mag_blocks.size() >= 10 && (nominal == nullptr || nominal->heading)) {
      s.mag = fit_field(mag_blocks, r_mi, up, o, nominal != nullptr ? &nominal->mag : nullptr, batch);
    }
    s.heading = s.mag.ok && (nominal != nullptr ? nominal->heading : true);
    Vector3d field = s.mag.x.head<3>();
    s.r_earth_world = earth_from_world(up, s.heading ? &field : nullptr, o.earth_frame);
    s.ok = true;
    return s;
  };
  Solution nominal = solve(alignment.q_marker_imu, nullptr);
  if (!nominal.ok) {
    w.status = "no_quasi_static_samples";
    w.message = "the quasi-static stretches do not determine gravity's direction";
    return w;
  }
  const Vector3d up = nominal.acc.x.head<3>().normalized();
  std::string unit_note;
  w.gravity = nominal.acc.x.head<3>().norm();
  w.acc_bias = nominal.acc.x.tail<3>();
  w.acc_bias_std = nominal.acc.covariance.diagonal().tail<3>().cwiseSqrt();
  const Vector3d declared = o.world_up == WorldUp::z ? Vector3d::UnitZ() : Vector3d::UnitY();
  w.world_tilt_deg = std::acos(std::clamp(up.dot(declared), -1.0, 1.0)) * kDeg;
  // Gravity far from the declared vertical: a world with another axis up, or an accelerometer
  // whose sign is flipped (it must read +g upward at rest). The data cannot tell which, so that
  // nothing is reported (Eq. 57).
  if (w.world_tilt_deg > 30.0) {
    std::string along;
    const char* names[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
    for (int k = 0; k < 6; ++k) {
      const Vector3d axis = (k % 2 == 0 ? 1.0 : -1.0) * Vector3d::Unit(k / 2);
      if (std::acos(std::clamp(up.dot(axis), -1.0, 1.0)) * kDeg < 10.0) along = names[k];
    }
    char buf[500];
    std::snprintf(buf, sizeof buf,
                  "gravity's reaction (the accelerometer at rest) points %.0f deg from the optical world's declared "
                  "vertical (%s up)%s%s: either the world has another axis up%s, or the accelerometer's sign is flipped "
                  "(at rest it must read +%.3g along up); q_earth_world is not reported",
                  w.world_tilt_deg, o.world_up == WorldUp::z ? "+z" : "+y", along.empty() ? "" : " and lies along world ",
                  along.c_str(),
                  along == "+y" || along == "+z" ? (along == "+y" ? " (give --world-up y)" : " (give --world-up z)") : "",
                  w.gravity);
    w.status = "vertical_mismatch";
    w.message = buf;
    return w;
  }
  if (w.gravity < 0.5 * 9.81 || w.gravity > 2.0 * 9.81) {
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "gravity reads %.4g in the accelerometer's unit (9.81 expected in m/s^2: is it in %s?); its direction "
                  "is unaffected, its bias below is in the file's unit; ",
                  w.gravity, w.gravity < 2.0 ? "g" : "another unit");
    unit_note = buf;
  }

  // Heading: why it may be free (Eq. 58).
  std::string free_because;
  const Vector3d field = nominal.mag.x.head<3>();
  if (!has_mag) {
    free_because = "the IMU series holds no magnetometer";
  } else if (mag_blocks.size() < 10) {
    free_because = "fewer than 10 magnetometer samples with an optical reference";
  } else if (!nominal.mag.ok) {
    free_because = "the magnetometer's field and offset cannot be separated";
  } else if (nominal.mag.disturbed_fraction > 0.5) {
    free_because = "more than half the magnetometer blocks are disturbed";
  } else if ((field - field.dot(up) * up).norm() < 0.1 * field.norm()) {
    free_because = "the field is nearly vertical: it points no heading";
  }
  if (has_mag && nominal.mag.ok) {
    w.magnetometer_disturbance_deg = nominal.mag.disturbance_deg;
    w.magnetometer_disturbed_fraction = nominal.mag.disturbed_fraction;
    w.magnetic_dip_deg = nominal.mag.dip_deg;
    w.magnetometer_offset = nominal.mag.x.tail<3>();
    w.magnetometer_blocks = mag_blocks.size();
  }
  if (!free_because.empty() && nominal.heading) {
    nominal.heading = false;
    nominal.r_earth_world = earth_from_world(up, nullptr, o.earth_frame);
  }

  // Eq. (59): the covariance, from gravity's and the field's by numerical Jacobians, plus the
  // calibration's rotation through re-solves with q_marker_imu perturbed.
  auto frame_of = [&](const Vector3d& g, const Vector3d& m) {
    return earth_from_world(g, nominal.heading ? &m : nullptr, o.earth_frame);
  };
  Matrix3d j_g, j_m;
  for (int k = 0; k < 3; ++k) {
    const double hg = 1e-6 * w.gravity, hm = 1e-6 * std::max(field.norm(), 1e-300);
    Vector3d g1 = nominal.acc.x.head<3>(), g2 = g1, m1 = field, m2 = field;
    g1[k] += hg;
    g2[k] -= hg;
    m1[k] += hm;
    m2[k] -= hm;
    j_g.col(k) = left_difference(frame_of(g1, field), frame_of(g2, field)) / (2.0 * hg);
    j_m.col(k) = nominal.heading ? Vector3d(left_difference(frame_of(nominal.acc.x.head<3>(), m1),
                                                            frame_of(nominal.acc.x.head<3>(), m2)) /
                                            (2.0 * hm))
                                 : Vector3d::Zero();
  }
  Matrix3d cov_field = j_m * nominal.mag.covariance.topLeftCorner<3, 3>() * j_m.transpose();
  // The recording's quarters: their headings against their own sigma (the field's disturbances
  // are slow, so that blocks are not independent).
  if (nominal.heading) {
    const Matrix3d r_mi = alignment.q_marker_imu.toRotationMatrix();
    std::vector<const Stretch*> used;
    for (std::size_t k = 0; k < mag_blocks.size(); ++k) {
      if (nominal.mag.weights[k] > 0.0) used.push_back(mag_blocks[k]);
    }
    const std::size_t parts = 4;
    std::vector<double> psi, var;
    for (std::size_t p = 0; p < parts && used.size() >= 5 * parts; ++p) {
      const std::size_t a = p * used.size() / parts, b = (p + 1) * used.size() / parts;
      Matrix3d n = Matrix3d::Zero();
      Vector3d rhs = Vector3d::Zero();
      for (std::size_t k = a; k < b; ++k) {
        const Matrix3d am = r_mi.transpose() * used[k]->m();
        n += am.transpose() * am;
        rhs += am.transpose() * (used[k]->mean() - nominal.mag.x.tail<3>());
      }
      const Vector3d mq = n.ldlt().solve(rhs);
      double sum = 0.0;
      for (std::size_t k = a; k < b; ++k) {
        sum += (used[k]->mean() - nominal.mag.x.tail<3>() - r_mi.transpose() * used[k]->m() * mq).squaredNorm();
      }
      const double s2 = sum / std::max(1.0, 3.0 * static_cast<double>(b - a) - 3.0);
      const Matrix3d cq = s2 * n.inverse();
      const Vector3d h = mq - mq.dot(up) * up;
      const Vector3d perp = up.cross(h).normalized() / h.norm();
      psi.push_back(heading_of(mq, up));
      var.push_back(std::max(perp.dot(cq * perp), 1e-18));
    }
    if (psi.size() == parts) {
      double sw = 0.0, swx = 0.0, sx = 0.0, sy = 0.0;
      for (std::size_t p = 0; p < parts; ++p) {
        sx += std::cos(psi[p]);
        sy += std::sin(psi[p]);
      }
      const double centre = std::atan2(sy, sx);
      for (std::size_t p = 0; p < parts; ++p) {
        const double d = std::remainder(psi[p] - centre, 2.0 * kPi);
        sw += 1.0 / var[p];
        swx += d / var[p];
      }
      const double mean = swx / sw;
      double chi2 = 0.0;
      for (std::size_t p = 0; p < parts; ++p) chi2 += std::pow(std::remainder(psi[p] - centre, 2.0 * kPi) - mean, 2) / var[p];
      w.heading_dispersion = std::sqrt(std::max(1.0, chi2 / static_cast<double>(parts - 1)));
      cov_field *= w.heading_dispersion * w.heading_dispersion;
    }
  }
  Matrix3d covariance = j_g * nominal.acc.covariance.topLeftCorner<3, 3>() * j_g.transpose() + cov_field;
  Matrix3d j_c;
  for (int k = 0; k < 3; ++k) {
    const double h = 1e-5;
    Vector3d d = Vector3d::Zero();
    d[k] = h;
    const Solution plus = solve((so3_exp(d) * alignment.q_marker_imu).normalized(), &nominal);
    const Solution minus = solve((so3_exp(-d) * alignment.q_marker_imu).normalized(), &nominal);
    j_c.col(k) = plus.ok && minus.ok ? Vector3d(left_difference(plus.r_earth_world, minus.r_earth_world) / (2.0 * h))
                                     : Vector3d::Zero();
  }
  covariance += j_c * rotation_covariance * j_c.transpose();
  Eigen::Matrix<double, 3, 5> cross = j_c * rotation_rows;  // against [rotation, offset, drift]
  if (nominal.heading) {
    const double heading_std_deg = std::sqrt(std::max(covariance(2, 2), 0.0)) * kDeg;
    if (!(heading_std_deg <= o.max_heading_std_deg)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "the magnetometer gives the heading only to %.1f deg (1-sigma), beyond %.1f deg",
                    heading_std_deg, o.max_heading_std_deg);
      free_because = buf;
      nominal.heading = false;
      // The covariance so far is in the magnetic earth axes; the free frame differs from them by
      // a turn d about the vertical, so that its tilt axes are d's image.
      const Matrix3d free_frame = earth_from_world(up, nullptr, o.earth_frame);
      const Matrix3d d = free_frame * nominal.r_earth_world.transpose();
      covariance = d * covariance * d.transpose();
      cross = d * cross;
      nominal.r_earth_world = free_frame;
    }
  }
  if (!nominal.heading) {  // the heading's row and column say nothing
    covariance.row(2).setZero();
    covariance.col(2).setZero();
    cross.row(2).setZero();
  }
  w.covariance = covariance;
  w.cross_covariance_marker_imu = cross.leftCols<3>();
  w.cross_covariance_clock = cross.rightCols<2>();
  w.std_deg = covariance.diagonal().cwiseMax(0.0).cwiseSqrt() * kDeg;
  if (!nominal.heading) w.std_deg.z() = std::numeric_limits<double>::infinity();
  w.heading_source = nominal.heading ? "magnetometer" : "free";
  w.q_earth_world = canonical(Quaterniond(nominal.r_earth_world).normalized());
  w.status = "estimated";
  char buf[400];
  std::snprintf(buf, sizeof buf, "inclination from %zu quasi-static windows in %zu poses (gravity %.4g, world vertical %.2f deg from it); ",
                w.static_windows, w.static_poses, w.gravity, w.world_tilt_deg);
  w.message = unit_note + buf;
  if (w.static_poses < 3) {
    std::snprintf(buf, sizeof buf,
                  "with %zu pose(s) the accelerometer bias and the tilt cannot be told apart: the inclination's 1-sigma "
                  "rests on an assumed bias under %.0f mg (--acc-bias-prior-mg); rest in three or more orientations to "
                  "measure it; ",
                  w.static_poses, 1e3 * o.acc_bias_prior);
    w.message += buf;
  }
  if (nominal.heading) {
    std::snprintf(buf, sizeof buf, "heading from the magnetometer (%zu samples, %.0f %% disturbed, field wanders %.2f deg RMS)",
                  w.magnetometer_blocks, 100.0 * w.magnetometer_disturbed_fraction, w.magnetometer_disturbance_deg);
    w.message += buf;
  } else {
    w.message += "heading free: " + free_because + " (the earth x axis is the world x axis made horizontal)";
  }
  return w;
}

}  // namespace imualign
