// BROAD HDF5 reader, on the HDF5 C API.
#include "io/broad_hdf5.h"

#include <hdf5.h>

#include <cmath>
#include <vector>

#include "imualign/errors.h"

namespace imualign {
namespace {

// Closes an HDF5 handle when it goes out of scope.
struct Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  ~Handle() {
    if (id >= 0) close(id);
  }
};

std::vector<double> read_matrix(hid_t file, const std::string& path, const char* name, hsize_t columns,
                                hsize_t* rows) {
  if (H5Lexists(file, name, H5P_DEFAULT) <= 0) throw InputError(path, 0, 0, std::string("no dataset '") + name + "'");
  Handle ds{H5Dopen2(file, name, H5P_DEFAULT), H5Dclose};
  Handle space{H5Dget_space(ds.id), H5Sclose};
  if (ds.id < 0 || space.id < 0) throw InputError(path, 0, 0, std::string("cannot open dataset '") + name + "'");
  hsize_t dims[2] = {0, 0};
  if (H5Sget_simple_extent_ndims(space.id) != 2 || H5Sget_simple_extent_dims(space.id, dims, nullptr) != 2 ||
      dims[1] != columns) {
    throw InputError(path, 0, 0,
                     std::string("dataset '") + name + "' must be N x " + std::to_string(columns) + " numbers");
  }
  std::vector<double> data(dims[0] * dims[1]);
  if (!data.empty() && H5Dread(ds.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    throw InputError(path, 0, 0, std::string("cannot read dataset '") + name + "' as numbers");
  }
  *rows = dims[0];
  return data;
}

}  // namespace

BroadRecording read_broad_hdf5(const std::string& path, bool gyro_only) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become exceptions here, not stderr noise
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path, 0, 0, "not an HDF5 file (or cannot be opened)");
  Handle file{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) throw InputError(path, 0, 0, "cannot open the HDF5 file");
  BroadRecording rec;
  if (H5Aexists(file.id, "sampling_rate") <= 0) throw InputError(path, 0, 0, "no attribute 'sampling_rate'");
  {
    Handle attr{H5Aopen(file.id, "sampling_rate", H5P_DEFAULT), H5Aclose};
    if (attr.id < 0 || H5Aread(attr.id, H5T_NATIVE_DOUBLE, &rec.sampling_rate_hz) < 0 ||
        !(rec.sampling_rate_hz > 0.0) || !std::isfinite(rec.sampling_rate_hz)) {
      throw InputError(path, 0, 0, "attribute 'sampling_rate' must be a positive number (Hz)");
    }
  }
  hsize_t n_gyr = 0, n_quat = 0;
  const std::vector<double> gyr = read_matrix(file.id, path, "imu_gyr", 3, &n_gyr);
  const std::vector<double> quat = read_matrix(file.id, path, "opt_quat", 4, &n_quat);
  if (n_gyr != n_quat) throw InputError(path, 0, 0, "imu_gyr and opt_quat must have the same number of rows");
  // The accelerometer (m/s²) and magnetometer (µT), where the file holds them.
  auto optional = [&](const char* name, std::vector<Vector3d>* out) {
    if (gyro_only || H5Lexists(file.id, name, H5P_DEFAULT) <= 0) return;
    hsize_t n = 0;
    const std::vector<double> v = read_matrix(file.id, path, name, 3, &n);
    if (n != n_gyr) throw InputError(path, 0, 0, std::string(name) + " and imu_gyr must have the same number of rows");
    out->reserve(n);
    for (hsize_t i = 0; i < n; ++i) out->emplace_back(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
  };
  optional("imu_acc", &rec.imu.acc_imu_m_s2);
  optional("imu_mag", &rec.imu.mag_imu);
  rec.imu.time_s.reserve(n_gyr);
  rec.imu.gyro_imu_rad_s.reserve(n_gyr);
  rec.orientation.time_s.reserve(n_gyr);
  rec.orientation.q_world_marker.reserve(n_gyr);
  for (hsize_t i = 0; i < n_gyr; ++i) {
    const double t = static_cast<double>(i) / rec.sampling_rate_hz;
    rec.imu.time_s.push_back(t);
    rec.imu.gyro_imu_rad_s.emplace_back(gyr[3 * i], gyr[3 * i + 1], gyr[3 * i + 2]);
    rec.orientation.time_s.push_back(t);
    Quaterniond q = quat_from_wxyz(quat[4 * i], quat[4 * i + 1], quat[4 * i + 2], quat[4 * i + 3]);
    if (!q.coeffs().allFinite()) {
      q = missing_quat();
    } else if (std::abs(q.norm() - 1.0) > 0.01) {
      throw InputError(path, static_cast<long>(i + 1), 0, "opt_quat row is not a unit quaternion");
    } else {
      q.normalize();
    }
    rec.orientation.q_world_marker.push_back(q);
  }
  return rec;
}

}  // namespace imualign
