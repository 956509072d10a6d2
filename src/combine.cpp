// Several trials jointly: information-weighted means on SO(3), leave-one-out tests for changed
// mountings, Birge's ratio (docs/math.md, "Several trials", Eqs. 60-62).
#include "imualign/combine.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Cholesky>

#include "covariance.h"
#include "imualign/errors.h"

namespace imualign {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180.0 / kPi;
constexpr double kUnknown = 1e4;  // rad²: the variance that stands for "not determined" (a free heading)

struct Item {
  std::string trial;
  Quaterniond q;
  Matrix3d covariance;
};

Matrix3d inverse(const Matrix3d& c) { return c.ldlt().solve(Matrix3d::Identity()); }

// Eq. (60): q̄ = argmin Σ δ_kᵀ W_k δ_k with δ_k = Log(q_k ⊗ q̄*), by Gauss-Newton from the most
// informative item; the result's covariance is (Σ W_k)⁻¹.
void weighted_mean(const std::vector<const Item*>& items, Quaterniond* mean, Matrix3d* covariance) {
  const Item* start = items.front();
  for (const Item* i : items) {
    if (inverse(i->covariance).trace() > inverse(start->covariance).trace()) start = i;
  }
  Quaterniond q = start->q;
  Matrix3d info = Matrix3d::Zero();
  for (int round = 0; round < 20; ++round) {
    info.setZero();
    Vector3d rhs = Vector3d::Zero();
    for (const Item* i : items) {
      const Matrix3d w = inverse(i->covariance);
      info += w;
      rhs += w * so3_log(canonical(i->q * q.conjugate()));
    }
    const Vector3d step = info.ldlt().solve(rhs);
    q = canonical((so3_exp(step) * q).normalized());
    if (step.norm() < 1e-12) break;
  }
  *mean = q;
  *covariance = inverse(info);
}

double disagreement(const Item& item, const Quaterniond& mean, const Matrix3d& mean_covariance) {
  const Vector3d d = so3_log(canonical(item.q * mean.conjugate()));
  return d.dot((item.covariance + mean_covariance).ldlt().solve(d));
}

// The mean of `items` with changed ones left out one at a time (Eq. 61), and the scatter of the
// rest widening the covariance (Eq. 62).
std::vector<const Item*> all_but(const std::vector<const Item*>& items, std::size_t skip) {
  std::vector<const Item*> out;
  out.reserve(items.size());
  for (std::size_t k = 0; k < items.size(); ++k) {
    if (k != skip) out.push_back(items[k]);
  }
  return out;
}

CombinedRotation combine(const std::string& name, std::vector<Item> items, const CombineOptions& o, const char* what) {
  const char* change = std::string(what) == "q_marker_imu" ? "a changed mounting" : "a changed lab set-up";
  CombinedRotation c;
  c.name = name;
  std::vector<const Item*> active;
  for (const Item& i : items) active.push_back(&i);
  if (active.empty()) {
    c.message = std::string("no trial gave ") + what;
    return c;
  }
  while (true) {
    weighted_mean(active, &c.q, &c.covariance);
    if (active.size() == 2) {  // two that disagree cannot say which one changed: no rotation
      const double z2 = disagreement(*active[0], active[1]->q, active[1]->covariance);
      const double p = chi2_survival(z2, 3);
      if (p < o.min_p_value) {
        char buf[400];
        std::snprintf(buf, sizeof buf,
                      "the two trials' %s differ by %.3f deg, beyond their sigmas (chi2 %.1f, p %.1e): one of them "
                      "changed (%s), and two cannot tell which; add a trial, or give them different %s",
                      what, so3_log(canonical(active[0]->q * active[1]->q.conjugate())).norm() * kDeg, z2, p, change,
                      std::string(what) == "q_marker_imu" ? "segments" : "labs");
        c.message = buf;
        for (const Item* i : active) c.left_out.emplace_back(i->trial, "disagrees with the only other trial");
        return c;
      }
    }
    if (active.size() < 3) break;
    double worst = 0.0;
    std::size_t at = 0;
    for (std::size_t k = 0; k < active.size(); ++k) {
      const std::vector<const Item*> others = all_but(active, k);
      Quaterniond q_others;
      Matrix3d c_others;
      weighted_mean(others, &q_others, &c_others);
      const double z2 = disagreement(*active[k], q_others, c_others);
      if (z2 > worst) {
        worst = z2;
        at = k;
      }
    }
    const double p = chi2_survival(worst, 3);
    if (p >= o.min_p_value) break;
    const std::vector<const Item*> others = all_but(active, at);
    Quaterniond q_others;
    Matrix3d c_others;
    weighted_mean(others, &q_others, &c_others);
    const double angle = so3_log(canonical(active[at]->q * q_others.conjugate())).norm() * kDeg;
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "its %s differs from the other trials' by %.3f deg, beyond their sigmas (chi2 %.1f, p %.1e): %s? "
                  "it keeps its own",
                  what, angle, worst, p, change);
    c.left_out.emplace_back(active[at]->trial, buf);
    active = others;
  }
  for (const Item* i : active) c.used.push_back(i->trial);
  // Eq. (62): the scatter of the kept trials about their mean.
  c.chi2 = 0.0;
  int ranks = 0;
  for (const Item* i : active) {
    const Vector3d d = so3_log(canonical(i->q * c.q.conjugate()));
    c.chi2 += d.dot(i->covariance.ldlt().solve(d));
    for (int a = 0; a < 3; ++a) ranks += i->covariance(a, a) < kUnknown / 10.0 ? 1 : 0;
  }
  int combined_rank = 0;
  for (int a = 0; a < 3; ++a) combined_rank += c.covariance(a, a) < kUnknown / 10.0 ? 1 : 0;
  c.dof = ranks - combined_rank;
  if (o.inflate && c.dof > 0 && c.chi2 > c.dof) {
    c.inflation = c.chi2 / c.dof;
    c.covariance *= c.inflation;
  }
  c.std_deg = c.covariance.diagonal().cwiseMax(0.0).cwiseSqrt() * kDeg;
  for (int a = 0; a < 3; ++a) {
    if (!(c.covariance(a, a) < kUnknown / 10.0)) c.std_deg[a] = std::numeric_limits<double>::infinity();
  }
  c.ok = true;
  const double limit_deg = 3.0;  // as a single calibration's poorly_determined
  if (std::string(what) == "q_marker_imu" && !(c.std_deg.maxCoeff() <= limit_deg)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "the trials together give %s only to %.2f deg (1-sigma), beyond %.0f deg", what,
                  c.std_deg.maxCoeff(), limit_deg);
    c.message = buf;
    c.ok = false;
  }
  return c;
}

// Eq. (62a): the trial's own fit is a Gaussian over x = [δθ, y] (y: bias, offset, drift). The other
// trials inform δθ alone, so p(y | all) = ∫ p(y | δθ, own) p(δθ | all) dδθ:
//   y' = y + C_yθ C_θθ⁻¹ d,  C_yy' = C_yy − C_yθ C_θθ⁻¹ C_θy + C_yθ C_θθ⁻¹ C̄ C_θθ⁻¹ C_θy,
// with d = Log(q̄ ⊗ q_k*) and C̄ the shared rotation's covariance.
TrialRefit refit_trial(const TrialCalibration& t, const CombinedRotation& shared) {
  const CalibrationResult& r = t.result;
  TrialRefit f;
  f.name = t.name;
  f.segment = t.segment;
  f.gyro_bias_rad_s = r.gyro_bias_rad_s;
  f.gyro_bias_std_rad_s = r.gyro_bias_std_rad_s;
  f.time_offset_s = r.time_offset_s;
  f.time_offset_std_s = r.time_offset_std_s;
  f.clock_drift_ppm = r.clock_drift_ppm;
  f.clock_drift_std_ppm = r.clock_drift_std_ppm;
  f.covariance = r.covariance;
  if (!shared.ok) {
    f.message = "the segment has no shared rotation: the trial keeps its own fit";
    return f;
  }
  bool in_mean = false;
  for (const std::string& u : shared.used) in_mean = in_mean || u == t.name;
  if (!in_mean && !(r.status == Status::degenerate_motion && r.diagnostics.axis_degenerate_only)) {
    f.message = r.usable ? "left out of the segment's rotation: the trial keeps its own fit"
                         : std::string("not usable (") + status_name(r.status) +
                               ") for a reason the shared rotation cannot mend: the trial keeps its own fit";
    return f;
  }
  const Matrix8d& c = r.covariance;
  const Matrix3d c_tt = c.topLeftCorner<3, 3>();
  if (!c.allFinite() || !(c_tt.trace() > 0.0)) {
    f.message = "the trial's own fit has no finite covariance: it keeps its own bias and clock";
    return f;
  }
  const Eigen::LDLT<Matrix3d> tt(c_tt);
  const Eigen::Matrix<double, 5, 3> c_yt = c.bottomLeftCorner<5, 3>();
  const Eigen::Matrix<double, 5, 3> gain = tt.solve(c_yt.transpose()).transpose();  // C_yθ C_θθ⁻¹
  Vector3d d = so3_log(canonical(shared.q * r.q_marker_imu.conjugate()));
  Matrix3d c_bar = shared.covariance;
  if (!in_mean) {
    // A trial not in the mean (degenerate about one axis): the others' rotation must agree with
    // its own (Eq. 61), and the two are fused first, so that p(δθ | all) holds its own too.
    const double z2 = d.dot((c_tt + c_bar).ldlt().solve(d));
    if (chi2_survival(z2, 3) < 1e-3) {
      f.message = "its rotation disagrees with the segment's beyond their sigmas (a changed mounting?): it keeps its own fit";
      return f;
    }
    const Matrix3d fused = (c_bar.inverse() + c_tt.inverse()).inverse();
    d = fused * c_bar.ldlt().solve(d);
    c_bar = 0.5 * (fused + fused.transpose());
  }
  // Birge's ratio (Eq. 62) widened the shared rotation because the trials scatter more than their
  // sigmas: under that model every trial's covariance is wider by the same factor, its
  // conditional part too.
  const double lambda = shared.inflation;
  const Eigen::Matrix<double, 5, 1> step = gain * d;
  Matrix8d out = Matrix8d::Zero();
  out.topLeftCorner<3, 3>() = c_bar;
  out.bottomLeftCorner<5, 3>() = gain * c_bar;
  out.topRightCorner<3, 5>() = out.bottomLeftCorner<5, 3>().transpose();
  out.bottomRightCorner<5, 5>() = lambda * (c.bottomRightCorner<5, 5>() - gain * c_yt.transpose()) + gain * c_bar * gain.transpose();
  out = 0.5 * (out + out.transpose());
  if (!step.allFinite() || !out.allFinite()) {
    f.message = "the trial's covariance could not be conditioned on the shared rotation: it keeps its own fit";
    return f;
  }
  f.refit = true;
  f.covariance = out;
  f.gyro_bias_rad_s += step.head<3>();
  f.gyro_bias_std_rad_s = out.diagonal().segment<3>(3).cwiseMax(0.0).cwiseSqrt();
  // A fixed offset and a drift left at 0 stay as given; an offset's ambiguity floor (candidate
  // offsets that fit as well, Eq. 36a) is kept where the trial's own 1-sigma carried one.
  if (r.time_offset_std_s > 0.0) {
    f.time_offset_s += step[3];
    f.time_offset_std_s = std::max(std::sqrt(std::max(out(6, 6), 0.0)), r.diagnostics.time_offset_ambiguity_s);
  }
  if (r.clock_drift_fitted) f.clock_drift_ppm += step[4] * 1e6;
  if (r.clock_drift_std_ppm > 0.0) f.clock_drift_std_ppm = std::sqrt(std::max(out(7, 7), 0.0)) * 1e6;
  return f;
}

}  // namespace

CombinedCalibration combine_calibrations(const std::vector<TrialCalibration>& trials, const CombineOptions& o) {
  if (!(o.min_p_value > 0.0 && o.min_p_value < 1.0)) throw OptionsError("CombineOptions::min_p_value must be in (0, 1)");
  CombinedCalibration set;
  std::vector<std::string> segments, labs;
  for (const TrialCalibration& t : trials) {
    if (t.name.empty() || t.segment.empty()) throw OptionsError("every trial needs a name and a segment");
    if (std::find(segments.begin(), segments.end(), t.segment) == segments.end()) segments.push_back(t.segment);
    if (!t.lab.empty() && std::find(labs.begin(), labs.end(), t.lab) == labs.end()) labs.push_back(t.lab);
  }
  for (const std::string& segment : segments) {
    std::vector<Item> items;
    std::vector<std::pair<std::string, std::string>> not_usable;
    for (const TrialCalibration& t : trials) {
      if (t.segment != segment) continue;
      const Matrix3d c = t.result.covariance.topLeftCorner<3, 3>();
      if (!t.result.usable || !c.allFinite()) {
        not_usable.emplace_back(t.name, "not usable on its own (" + std::string(status_name(t.result.status)) +
                                            "): it takes the segment's rotation");
        continue;
      }
      items.push_back({t.name, t.result.q_marker_imu, c});
    }
    CombinedRotation r = combine(segment, std::move(items), o, "q_marker_imu");
    r.left_out.insert(r.left_out.end(), not_usable.begin(), not_usable.end());
    for (const auto& [trial, why] : r.left_out) set.warnings.push_back("segment " + segment + ", trial " + trial + ": " + why);
    if (!r.ok) set.warnings.push_back("segment " + segment + ": " + r.message);
    set.segments.push_back(std::move(r));
  }
  for (const TrialCalibration& t : trials) {
    for (const CombinedRotation& s : set.segments) {
      if (s.name == t.segment) set.trials.push_back(refit_trial(t, s));
    }
  }
  for (const std::string& lab : labs) {
    std::vector<Item> items;
    bool heading = false;
    // A trial with fewer than three rest poses has a tilt that rests on the assumed accelerometer
    // bias (Eq. 57), and the same IMU's bias is the same in every trial: such errors do not
    // average out. Trials that measured the bias are used alone where there are any; else the
    // mean of the rest keeps the best single trial's covariance.
    bool measured = false;
    for (const TrialCalibration& t : trials) {
      measured = measured || (t.lab == lab && t.result.world.status == "estimated" && t.result.world.static_poses >= 3);
    }
    std::vector<std::pair<std::string, std::string>> bound;
    for (const TrialCalibration& t : trials) {
      if (t.lab != lab) continue;
      if (t.result.world.status != "estimated") {
        bound.emplace_back(t.name, "no q_earth_world of its own (" + t.result.world.status + ": " + t.result.world.message + ")");
        continue;
      }
      if (measured && t.result.world.static_poses < 3) {
        bound.emplace_back(t.name, "its tilt rests on the assumed accelerometer bias (fewer than three rest poses), "
                                   "while other trials measured it");
        continue;
      }
      Matrix3d c = t.result.world.covariance;
      if (t.result.world.heading_source == "free") {
        c.row(2).setZero();
        c.col(2).setZero();
        c(2, 2) = kUnknown;
      } else {
        heading = true;
      }
      items.push_back({t.name, t.result.world.q_earth_world, c});
    }
    if (items.empty()) {
      CombinedRotation none;
      none.name = lab;
      none.message = "no trial of this lab estimated q_earth_world (none held an accelerometer with rest stretches)";
      none.left_out = bound;
      set.labs.push_back(std::move(none));
      continue;
    }
    Matrix3d best = items.front().covariance;
    for (const Item& i : items) {
      if (i.covariance.trace() < best.trace()) best = i.covariance;
    }
    CombinedRotation r = combine(lab, std::move(items), o, "q_earth_world");
    if (!measured && r.ok) {
      r.covariance = best * r.inflation;
      r.std_deg = r.covariance.diagonal().cwiseMax(0.0).cwiseSqrt() * kDeg;
      if (!(r.covariance(2, 2) < kUnknown / 10.0)) r.std_deg.z() = std::numeric_limits<double>::infinity();
      r.message = "every trial's tilt rests on the assumed accelerometer bias: the mean keeps the best trial's 1-sigma";
    }
    r.left_out.insert(r.left_out.end(), bound.begin(), bound.end());
    r.heading_source = heading && std::isfinite(r.std_deg.z()) ? "magnetometer" : "free";
    for (const auto& [trial, why] : r.left_out) set.warnings.push_back("lab " + lab + ", trial " + trial + ": " + why);
    if (!r.ok) set.warnings.push_back("lab " + lab + ": " + r.message);
    set.labs.push_back(std::move(r));
  }
  return set;
}

}  // namespace imualign
