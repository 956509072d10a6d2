// Known changes applied to real recordings. docs/math.md Eq. (42).
#include "perturb.h"

namespace imualign {

ImuSeries perturb_imu(const ImuSeries& imu, const Perturbation& p) {
  ImuSeries out = imu;
  const Matrix3d rt = p.q_delta.normalized().toRotationMatrix().transpose();
  for (auto& g : out.gyro_imu_rad_s) g = rt * g + p.gyro_bias_rad_s;
  for (auto& t : out.time_s) t -= p.time_offset_s;
  for (auto& a : out.acc_imu_m_s2) a = rt * a;
  for (auto& m : out.mag_imu) m = rt * m;
  return out;
}

OpticalRecording perturb_optical(const OpticalRecording& optical, const Perturbation& p) {
  OpticalRecording out = optical;
  const Quaterniond q = p.q_world_delta.normalized();
  const Matrix3d r = q.toRotationMatrix();
  for (auto& o : out.orientation.q_world_marker) {
    if (!is_missing(o)) o = (q * o).normalized();
  }
  for (auto& x : out.markers.positions_world_m) x = r * x;  // NaN stays NaN
  return out;
}

SimulationTruth perturbed_truth(const SimulationTruth& base, const Perturbation& p) {
  SimulationTruth t = base;
  t.q_marker_imu = canonical((base.q_marker_imu * p.q_delta).normalized());
  t.gyro_bias_rad_s = p.q_delta.normalized().toRotationMatrix().transpose() * base.gyro_bias_rad_s + p.gyro_bias_rad_s;
  t.time_offset_s = base.time_offset_s + p.time_offset_s;
  t.q_earth_world = canonical((base.q_earth_world * p.q_world_delta.normalized().conjugate()).normalized());
  t.q_earth_world_known = base.q_earth_world_known || !p.q_world_delta.isApprox(Quaterniond::Identity());
  return t;
}

}  // namespace imualign
