// Is the reported 1-sigma honest on REAL recordings? A half-split test.
//
// On simulated data the truth is known and the 1-sigma can be checked against the error
// (test_calibrate.cpp). Real recordings have no truth, but a constant rotation, bias and clock
// offset can be estimated twice from one recording: from its first and from its second half
// (optical samples before / from the time midpoint; the whole IMU series is passed to both,
// calibrate() uses what overlaps). The two halves share no optical sample, so their errors are
// (nearly) independent, and when each half's covariance is honest the difference
//     d = so3_log(q_first ⊗ q_second*)     (rad, marker axes)
// divided by sqrt(var_first + var_second) is ~N(0, 1) per axis: z values far beyond ±3, or an RMS
// of z well above 1 over many recordings, say the reported sigma is too small on real data (the
// errors there are correlated, systematic or non-Gaussian beyond what the covariance models).
// The same for the gyro bias (covariance indices 3..5) and the clock offset (index 6), the
// offsets compared at one optical time: each half's time_offset_s holds at its own
// clock_reference_time_s, so with a fitted drift offset_at(t) = time_offset_s +
// drift (t - clock_reference_time_s), its variance from the offset/drift block. A drift that auto
// left out is 0 with the 1-sigma the data allow (docs/math.md Eq. 39b), and the same formula holds.
//
// Recordings: the 8 iPhone 5 recordings of ../shared/data/datasets/smartphones (generic CSV,
// separate clocks, offsets of seconds; CeCILL 2.1, SOURCES.md there) and every BROAD trial of
// ../shared/data/datasets/broad (CC BY 4.0). Skipped when neither is present.
//
// The test prints per recording: duration, each half's status, z of rotation, bias and offset,
// each half's and the whole recording's clock drift, and the whole recording's drift when forced
// on; then the RMS of z per axis and the fraction of |z| <= 3, for the smartphones, for BROAD and
// for all. It asserts that both halves of every recording are usable and that the RMS of the
// rotation's z is at most 1.2 per marker axis over all recordings (the target of an issue; on
// the code of the time of writing it fails: the reported rotation sigma is too small on real data).
// All of it is deterministic (no random numbers; the data are read from files).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "imualign/calibrate.h"
#include "io/broad_hdf5.h"
#include "io/csv.h"
#include "test_util.h"

namespace imualign {
namespace {

const std::string kShared = std::string(IMUALIGN_SHARED_DATA) + "/datasets/";

// The RMS of the rotation's z per marker axis. The target is 1.2; over 13-15 recordings an
// honest sigma exceeds 1.2 on some axis by chance about a third of the time. Reached: with the
// ordinary fit and block covariance 1.99 / 2.16 / 2.30 (x/y/z); kernel covariance 0.69 / 1.23 / 1.50;
// whitened fit (Eq. 45) with the segment test on every excess 0.73 / 1.26 / 1.28, no recording beyond
// 3 sigma; with the gyro scale checked at the fitted clock (the phones drift ~10 ppm, which the
// candidate offset's windows read as a scale error) 0.74 / 1.17 / 1.20; with the drift kept by
// Akaike's criterion and carried when left out (Eq. 39a-b) 0.77 / 1.20 / 1.20; with every element of
// the gyro scale in its budget, less its noise, instead of those beyond 3 sigma (Eq. 41b),
// 0.67 / 0.99 / 1.02. The bound is the target; the note on the issue gives the figures.
constexpr double kMaxRotationRmsZ = 1.2;
// And not inflated: below this an honest sigma over 14 recordings falls less than once in 100.
constexpr double kMinRotationRmsZ = 0.5;
// The offset's z, both halves' offsets read at the split time. Before a drift left out carried its
// 1-sigma (docs/math.md Eq. 39b) it was 2.43, 57 % within 3 sigma: a half could not see the ~10 ppm
// of the phones and claimed its offset for every t; with it 1.14, all within 3 sigma.
constexpr double kMaxOffsetRmsZ = 1.2;
// Recordings whose gyro and optical rates differ by a scale beyond any real gyro's error (the
// phone in a front pocket: 12-13 %; running with it came close) are refused as poor_fit (Eq. 41):
// that refusal is the honest answer there, and no more than two may be refused.
constexpr int kMaxRefused = 2;

struct Recording {
  std::string name;
  std::string group;  // "smartphones" or "BROAD"
  ImuSeries imu;
  OrientationSeries optical;
};

// calibrate() that reports an exception (a convention check, say) as an unusable result, so that
// one recording cannot stop the others.
CalibrationResult calibrate_or_report(const ImuSeries& imu, const OrientationSeries& optical,
                                      const CalibrationOptions& options = {}) {
  try {
    return calibrate(imu, optical, options);
  } catch (const std::exception& e) {
    CalibrationResult r;
    r.usable = false;
    r.status = Status::not_run;
    r.message = std::string("exception: ") + e.what();
    return r;
  }
}

// The optical samples with from <= t < to.
OrientationSeries slice(const OrientationSeries& s, double from, double to) {
  OrientationSeries out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s.time_s[i] >= from && s.time_s[i] < to) {
      out.time_s.push_back(s.time_s[i]);
      out.q_world_marker.push_back(s.q_world_marker[i]);
    }
  }
  return out;
}

// A half's clock offset at optical time t (s) and its variance (s^2).
void offset_at(const CalibrationResult& r, double t, double* offset, double* variance) {
  const Matrix8d& c = r.covariance;
  const double dt = t - r.clock_reference_time_s;  // drift is dimensionless (ppm * 1e-6), 0 when left out
  *offset = r.time_offset_s + r.clock_drift_ppm * 1e-6 * dt;
  *variance = c(6, 6) + 2.0 * dt * c(6, 7) + dt * dt * c(7, 7);
}

double z_of(double d, double var_a, double var_b) {
  const double s = std::sqrt(var_a + var_b);
  return (std::isfinite(s) && s > 0.0) ? d / s : std::numeric_limits<double>::quiet_NaN();
}

struct Outcome {
  std::string name;
  std::string group;
  double duration_s = 0.0;
  CalibrationResult whole, first, second, whole_drift_on;
  bool both_usable = false;
  Vector3d z_rotation = Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Vector3d z_bias = Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double z_offset = std::numeric_limits<double>::quiet_NaN();
  double offset_difference_s = std::numeric_limits<double>::quiet_NaN();  // first - second, at t_mid
  double offset_sigma_s = std::numeric_limits<double>::quiet_NaN();       // of that difference
  Vector3d rotation_difference_rad = Vector3d::Zero();
  double seconds = 0.0;  // time the four calibrations took
};

// `halves`: the options of the two halves (the whole recording is calibrated with the defaults).
Outcome half_split(const Recording& rec, const CalibrationOptions& halves = {}) {
  const auto start = std::chrono::steady_clock::now();
  Outcome o;
  o.name = rec.name;
  o.group = rec.group;
  const double t0 = rec.optical.time_s.front();
  const double t1 = rec.optical.time_s.back();
  o.duration_s = t1 - t0;
  const double t_mid = 0.5 * (t0 + t1);

  // The whole recording, default options: its offset (and whether the halves found the same
  // correlation peak), its drift when auto decides; then with the drift forced on.
  o.whole = calibrate_or_report(rec.imu, rec.optical);
  CalibrationOptions drift_on;
  drift_on.clock_drift = DriftMode::on;
  o.whole_drift_on = calibrate_or_report(rec.imu, rec.optical, drift_on);

  // The halves, default options (offset estimated, drift by duration), the whole IMU series each.
  o.first = calibrate_or_report(rec.imu, slice(rec.optical, t0, t_mid), halves);
  o.second = calibrate_or_report(rec.imu, slice(rec.optical, t_mid, std::numeric_limits<double>::infinity()), halves);
  o.both_usable = o.first.usable && o.second.usable;
  if (o.both_usable) {
    const Matrix8d& c1 = o.first.covariance;
    const Matrix8d& c2 = o.second.covariance;
    o.rotation_difference_rad = so3_log(o.first.q_marker_imu * o.second.q_marker_imu.conjugate());
    const Vector3d db = o.first.gyro_bias_rad_s - o.second.gyro_bias_rad_s;
    for (int i = 0; i < 3; ++i) {
      o.z_rotation[i] = z_of(o.rotation_difference_rad[i], c1(i, i), c2(i, i));
      o.z_bias[i] = z_of(db[i], c1(3 + i, 3 + i), c2(3 + i, 3 + i));
    }
    double off1, var1, off2, var2;
    offset_at(o.first, t_mid, &off1, &var1);
    offset_at(o.second, t_mid, &off2, &var2);
    o.offset_difference_s = off1 - off2;
    o.offset_sigma_s = std::sqrt(var1 + var2);
    o.z_offset = z_of(o.offset_difference_s, var1, var2);
  }
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return o;
}

// Every recording present, smartphones first (sorted by name), then the BROAD trials.
std::vector<Recording> load_recordings(std::vector<std::string>* notes) {
  namespace fs = std::filesystem;
  std::vector<Recording> out;
  const fs::path phones = kShared + "smartphones";
  if (fs::is_directory(phones)) {
    std::vector<fs::path> dirs;
    for (const auto& e : fs::directory_iterator(phones)) {
      if (e.is_directory() && e.path().filename().string().rfind("Jakob_iPhone5_", 0) == 0) dirs.push_back(e.path());
    }
    std::sort(dirs.begin(), dirs.end());
    for (const auto& d : dirs) {
      Recording r;
      r.name = d.filename().string();
      r.group = "smartphones";
      r.imu = read_imu_csv((d / "gyro.csv").string());
      const OpticalRecording opt = read_optical_csv((d / "optical.csv").string());
      if (opt.kind != OpticalRecording::Kind::orientation) {
        notes->push_back(r.name + ": optical.csv holds markers, not orientation; left out");
        continue;
      }
      r.optical = opt.orientation;
      out.push_back(std::move(r));
    }
  } else {
    notes->push_back("no " + phones.string());
  }
  const fs::path broad = kShared + "broad";
  if (fs::is_directory(broad)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(broad)) {
      if (e.is_regular_file() && e.path().extension() == ".hdf5") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      BroadRecording b = read_broad_hdf5(f.string());
      Recording r;
      r.name = f.stem().string();
      r.group = "BROAD";
      r.imu = std::move(b.imu);
      r.optical = std::move(b.orientation);
      out.push_back(std::move(r));
    }
  } else {
    notes->push_back("no " + broad.string());
  }
  return out;
}

// RMS of z per axis and the fraction of |z| <= 3 (per axis and pooled) over a set of outcomes.
struct Aggregate {
  int n = 0;
  Vector3d rms_rotation = Vector3d::Zero(), rms_bias = Vector3d::Zero();
  double rms_offset = 0.0;
  Vector3d within3_rotation = Vector3d::Zero(), within3_bias = Vector3d::Zero();
  double within3_offset = 0.0;
};

Aggregate aggregate(const std::vector<Outcome>& all, const std::string& group) {
  Aggregate a;
  for (const auto& o : all) {
    if (!o.both_usable || (!group.empty() && o.group != group)) continue;
    ++a.n;
    for (int i = 0; i < 3; ++i) {
      a.rms_rotation[i] += o.z_rotation[i] * o.z_rotation[i];
      a.rms_bias[i] += o.z_bias[i] * o.z_bias[i];
      a.within3_rotation[i] += std::abs(o.z_rotation[i]) <= 3.0 ? 1.0 : 0.0;
      a.within3_bias[i] += std::abs(o.z_bias[i]) <= 3.0 ? 1.0 : 0.0;
    }
    a.rms_offset += o.z_offset * o.z_offset;
    a.within3_offset += std::abs(o.z_offset) <= 3.0 ? 1.0 : 0.0;
  }
  if (a.n > 0) {
    const double n = a.n;
    a.rms_rotation = (a.rms_rotation / n).cwiseSqrt();
    a.rms_bias = (a.rms_bias / n).cwiseSqrt();
    a.rms_offset = std::sqrt(a.rms_offset / n);
    a.within3_rotation /= n;
    a.within3_bias /= n;
    a.within3_offset /= n;
  }
  return a;
}

void print_aggregate(const char* label, const Aggregate& a) {
  std::printf("%-12s n=%2d  RMS z rotation %5.3f %5.3f %5.3f | bias %5.3f %5.3f %5.3f | offset %5.3f\n", label, a.n,
              a.rms_rotation.x(), a.rms_rotation.y(), a.rms_rotation.z(), a.rms_bias.x(), a.rms_bias.y(),
              a.rms_bias.z(), a.rms_offset);
  std::printf("%-12s       |z|<=3 rotation %3.0f%% %3.0f%% %3.0f%% (all %3.0f%%) | bias %3.0f%% %3.0f%% %3.0f%% "
              "(all %3.0f%%) | offset %3.0f%%\n",
              "", 100 * a.within3_rotation.x(), 100 * a.within3_rotation.y(), 100 * a.within3_rotation.z(),
              100 * a.within3_rotation.mean(), 100 * a.within3_bias.x(), 100 * a.within3_bias.y(),
              100 * a.within3_bias.z(), 100 * a.within3_bias.mean(), 100 * a.within3_offset);
}

std::string drift_text(const CalibrationResult& r) {
  char buf[96];
  if (!r.usable) return std::string("(") + status_name(r.status) + ")";
  if (!r.clock_drift_fitted) return "not fitted";
  std::snprintf(buf, sizeof buf, "%+.2f +- %.2f ppm", r.clock_drift_ppm, r.clock_drift_std_ppm);
  return buf;
}

void print_outcome(const Outcome& o) {
  std::printf("%s [%s] %.2f s (%.1f s to run)\n", o.name.c_str(), o.group.c_str(), o.duration_s, o.seconds);
  std::printf("  whole: %s, offset %.3f +- %.3f ms, rotation sigma %.4f %.4f %.4f deg\n", status_name(o.whole.status),
              o.whole.time_offset_s * 1e3, o.whole.time_offset_std_s * 1e3, o.whole.rotation_std_deg.x(),
              o.whole.rotation_std_deg.y(), o.whole.rotation_std_deg.z());
  std::printf("    gyro scale %s\n", o.whole.diagnostics.gyro_scale_decision.c_str());
  for (const auto* half : {&o.first, &o.second}) {
    const char* which = half == &o.first ? "first " : "second";
    if (!half->usable) {
      std::printf("  %s half: %s: %s\n", which, status_name(half->status), half->message.c_str());
      continue;
    }
    std::printf("  %s half: %s, offset %.3f +- %.3f ms (%+.3f ms from the whole's) at t=%.1f s, rotation sigma "
                "%.4f %.4f %.4f deg; kernel %zu windows, dispersion %.2f, %s\n",
                which, status_name(half->status), half->time_offset_s * 1e3, std::sqrt(half->covariance(6, 6)) * 1e3,
                (half->time_offset_s - o.whole.time_offset_s) * 1e3, half->clock_reference_time_s,
                half->rotation_std_deg.x(), half->rotation_std_deg.y(), half->rotation_std_deg.z(),
                half->diagnostics.covariance_bandwidth_windows, half->diagnostics.covariance_dispersion,
                half->diagnostics.fit_weighting.substr(0, 40).c_str());
    std::printf("    gyro scale %s\n", half->diagnostics.gyro_scale_decision.c_str());
    if (half->gyro_scale_estimated) {
      const Matrix3d s_pct = 100.0 * (half->gyro_scale_matrix - Matrix3d::Identity());
      const Matrix3d std_pct = 100.0 * half->diagnostics.gyro_scale_std;
      for (int i = 0; i < 3; ++i) {
        std::printf("      K - I  %+7.3f %+7.3f %+7.3f %%   1-sigma %6.3f %6.3f %6.3f %%\n", s_pct(i, 0), s_pct(i, 1),
                    s_pct(i, 2), std_pct(i, 0), std_pct(i, 1), std_pct(i, 2));
      }
    }
  }
  if (o.both_usable) {
    const Vector3d d_deg = o.rotation_difference_rad * 180.0 / M_PI;
    std::printf("  rotation first-second %.4f %.4f %.4f deg  z %+6.2f %+6.2f %+6.2f\n", d_deg.x(), d_deg.y(), d_deg.z(),
                o.z_rotation.x(), o.z_rotation.y(), o.z_rotation.z());
    std::printf("  bias z %+6.2f %+6.2f %+6.2f   offset first-second %+.3f +- %.3f ms  z %+6.2f", o.z_bias.x(),
                o.z_bias.y(), o.z_bias.z(), o.offset_difference_s * 1e3, o.offset_sigma_s * 1e3, o.z_offset);
    // Informational: where neither half fits a drift, the difference a real drift makes (that
    // of the whole recording with the drift forced on) between the halves' reference times.
    if (!o.first.clock_drift_fitted && !o.second.clock_drift_fitted && o.whole_drift_on.usable) {
      std::printf(" (the whole's forced drift accounts for %+.3f ms)",
                  o.whole_drift_on.clock_drift_ppm * 1e-6 *
                      (o.first.clock_reference_time_s - o.second.clock_reference_time_s) * 1e3);
    }
    std::printf("\n");
  }
  std::printf("  drift: first %s, second %s, whole %s; whole forced on: ", drift_text(o.first).c_str(),
              drift_text(o.second).c_str(), drift_text(o.whole).c_str());
  if (o.whole_drift_on.usable) {
    std::printf("%+.2f +- %.2f ppm (z %+.2f)\n", o.whole_drift_on.clock_drift_ppm, o.whole_drift_on.clock_drift_std_ppm,
                o.whole_drift_on.clock_drift_ppm / o.whole_drift_on.clock_drift_std_ppm);
  } else {
    std::printf("%s: %s\n", status_name(o.whole_drift_on.status), o.whole_drift_on.message.c_str());
  }
}

// Every recording split and printed, then the aggregates printed; returns that of all.
Aggregate split_all(const std::vector<Recording>& recordings, const CalibrationOptions& halves,
                    std::vector<Outcome>* outcomes) {
  for (const auto& rec : recordings) {
    outcomes->push_back(half_split(rec, halves));
    print_outcome(outcomes->back());
    std::fflush(stdout);
  }
  std::printf("\nz = (first - second) / sqrt(var_first + var_second), marker axes x y z (bias: IMU axes)\n");
  print_aggregate("smartphones", aggregate(*outcomes, "smartphones"));
  print_aggregate("BROAD", aggregate(*outcomes, "BROAD"));
  const Aggregate all = aggregate(*outcomes, "");
  print_aggregate("all", all);
  return all;
}

TEST(RealHonesty, HalvesAgreeWithinTheirReportedSigma) {
  std::vector<std::string> notes;
  const std::vector<Recording> recordings = load_recordings(&notes);
  for (const auto& n : notes) std::printf("note: %s\n", n.c_str());
  if (recordings.empty()) GTEST_SKIP() << "no real recordings under " << kShared << " (../shared/data is not here)";

  std::vector<Outcome> outcomes;
  const Aggregate all = split_all(recordings, {}, &outcomes);

  int refused = 0;
  for (const auto& o : outcomes) {
    if (!o.first.usable || !o.second.usable || !o.whole.usable) {
      ++refused;
      // Only as a failed fit of the gyro scale: never a convention error or non-convergence.
      for (const CalibrationResult* r : {&o.first, &o.second, &o.whole}) {
        if (r->usable) continue;
        EXPECT_EQ(r->status, Status::poor_fit) << o.name << ": " << r->message;
        EXPECT_NE(r->message.find("scale"), std::string::npos) << o.name << ": " << r->message;
      }
    }
  }
  EXPECT_LE(refused, kMaxRefused);
  ASSERT_GT(all.n, 0) << "no recording with both halves usable";
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(all.rms_rotation[i], kMaxRotationRmsZ)
        << "RMS of the rotation's half-split z about marker axis " << "xyz"[i] << " over " << all.n
        << " real recordings: the reported rotation 1-sigma is too small on real data";
    EXPECT_GE(all.rms_rotation[i], kMinRotationRmsZ)
        << "RMS of the rotation's half-split z about marker axis " << "xyz"[i] << " over " << all.n
        << " real recordings: the reported rotation 1-sigma is inflated on real data";
  }
  // The phones' clocks gain 4-12 ppm on the motion capture's; auto must keep that drift on every
  // whole phone recording it calibrates (at 3 sigma it left out two, z 1.8 and 2.9: Eq. 39a).
  for (const Outcome& o : outcomes) {
    if (o.group == "smartphones" && o.whole.usable) {
      EXPECT_TRUE(o.whole.clock_drift_fitted) << o.name << ": " << o.whole.diagnostics.clock_drift_decision;
    }
  }
  EXPECT_LE(all.rms_offset, kMaxOffsetRmsZ)
      << "RMS of the clock offset's half-split z over " << all.n
      << " real recordings: the offset's 1-sigma away from its reference time is too small";
}

// A measurement, not a promise (run with --gtest_also_run_disabled_tests): the halves with the
// gyro scale estimated jointly (--gyro-scale on, the path that gait takes by default, Eq. 41d).
// A constant symmetric K does not describe these gyros' error: what it takes up differs between
// the halves by several of its 1-sigma, and so does the rotation. Measured (docs/math.md Eq. 26e):
// RMS z 1.64 / 2.20 / 1.17 before the segment test tested K, 1.42 / 2.04 / 1.16 with it.
TEST(RealHonesty, DISABLED_HalvesWithTheGyroScaleEstimated) {
  std::vector<std::string> notes;
  const std::vector<Recording> recordings = load_recordings(&notes);
  if (recordings.empty()) GTEST_SKIP() << "no real recordings under " << kShared << " (../shared/data is not here)";
  CalibrationOptions halves;
  halves.gyro_scale = GyroScaleMode::on;
  std::vector<Outcome> outcomes;
  const Aggregate all = split_all(recordings, halves, &outcomes);
  for (const Outcome& o : outcomes) {
    if (!o.both_usable) continue;
    EXPECT_TRUE(o.first.gyro_scale_estimated && o.second.gyro_scale_estimated) << o.name;
  }
  EXPECT_GT(all.n, 0);
}

}  // namespace
}  // namespace imualign
