// Known changes applied to real recordings. docs/math.md Eq. (42).
#include "perturb.h"

namespace imualign {

ImuSeries perturb_imu(const ImuSeries& imu, const Perturbation& p) {
  ImuSeries out = imu;
  const Matrix3d rt = p.q_delta.normalized().toRotationMatrix().transpose();
  for (auto& g : out.gyro_imu_rad_s) g = rt * g + p.gyro_bias_rad_s;
  for (auto& t : out.time_s) t -= p.time_offset_s;
  out.acc_imu_m_s2.clear();
  out.mag_imu.clear();
  return out;
}

SimulationTruth perturbed_truth(const SimulationTruth& base, const Perturbation& p) {
  SimulationTruth t = base;
  t.q_marker_imu = canonical((base.q_marker_imu * p.q_delta).normalized());
  t.gyro_bias_rad_s = p.q_delta.normalized().toRotationMatrix().transpose() * base.gyro_bias_rad_s + p.gyro_bias_rad_s;
  t.time_offset_s = base.time_offset_s + p.time_offset_s;
  return t;
}

}  // namespace imualign
