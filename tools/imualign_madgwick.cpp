// imualign-madgwick: Madgwick's filter (tools/madgwick.h) over an IMU file with accelerometer and
// magnetometer, written as the estimate CSV that `imualign evaluate` takes (time,qw,qx,qy,qz =
// q_earth_imu, earth ENU, IMU clock). A helper for the README's worked example and for
// cross-checks against BROAD's published results; not a fusion filter to rely on.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <iostream>
#include <vector>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "madgwick.h"

int main(int argc, char** argv) {
  CLI::App app{"imualign-madgwick: Madgwick's filter (x-io's variant, as BROAD ran it) over an IMU file"};
  app.name("imualign-madgwick");
  std::string imu_path, out;
  double beta = 0.12, rate_hz = 0.0;
  app.add_option("--imu", imu_path, "IMU file with gyro, accelerometer and magnetometer (BROAD HDF5, generic CSV, ...)")
      ->required();
  app.add_option("--out", out, "the estimate CSV to write (time,qw,qx,qy,qz)")->required();
  app.option_defaults()->always_capture_default();
  app.add_option("--beta", beta, "the filter gain (rad/s)")->check(CLI::PositiveNumber);
  app.add_option("--rate-hz", rate_hz, "sample rate (default: from the median time step)")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  try {
    const imualign::LoadedImu loaded = imualign::load_imu(imu_path);
    const imualign::ImuSeries& imu = loaded.imu;
    if (imu.size() < 2 || imu.acc_imu_m_s2.empty() || imu.mag_imu.empty()) {
      throw imualign::InputError(imu_path, 0, 0, "needs gyro, accelerometer and magnetometer samples (acc_*, mag_*)");
    }
    if (rate_hz == 0.0) {
      std::vector<double> d;
      for (std::size_t i = 1; i < imu.size(); ++i) d.push_back(imu.time_s[i] - imu.time_s[i - 1]);
      std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
      rate_hz = 1.0 / d[d.size() / 2];
    }
    imualign_tools::Madgwick filter(beta, rate_hz);
    filter.set_state(imualign_tools::Madgwick::initial_state(imu.acc_imu_m_s2[0], imu.mag_imu[0]));
    imualign::OrientationSeries estimate;
    estimate.time_s = imu.time_s;
    estimate.q_world_marker.reserve(imu.size());
    for (std::size_t i = 0; i < imu.size(); ++i) {
      const bool finite = imu.gyro_imu_rad_s[i].allFinite() && imu.acc_imu_m_s2[i].allFinite() && imu.mag_imu[i].allFinite();
      if (finite) filter.update(imu.gyro_imu_rad_s[i], imu.acc_imu_m_s2[i], imu.mag_imu[i]);
      estimate.q_world_marker.push_back(imualign_tools::Madgwick::to_enu(filter.state()));
    }
    std::string text = "# imualign-madgwick: q_earth_imu [w x y z], earth ENU, IMU clock [s]; beta " + std::to_string(beta) +
                       "\ntime,qw,qx,qy,qz\n";
    char row[160];
    for (std::size_t i = 0; i < estimate.size(); ++i) {
      const Eigen::Quaterniond& q = estimate.q_world_marker[i];
      std::snprintf(row, sizeof row, "%.17g,%.17g,%.17g,%.17g,%.17g\n", estimate.time_s[i], q.w(), q.x(), q.y(), q.z());
      text += row;
    }
    imualign::write_file_atomically(out, text);
    std::cout << "wrote " << out << " (" << imu.size() << " samples, beta " << beta << ", " << rate_hz << " Hz)\n";
  } catch (const imualign::InputError& e) {
    std::cerr << "imualign-madgwick: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
