// BROAD HDF5 reader, on the HDF5 C API.
//
// The library is loaded when an HDF5 file is first read, not when the program starts: Debian's
// HDF5 pulls in some thirty shared libraries of its own (curl, Kerberos, TLS for its remote-file
// driver), and loading them cost every command about 15 ms, whatever file it read. hdf5.h gives
// the types and constants; the functions come from the library file found at configure time
// (IMUALIGN_HDF5_LIBRARY), by dlopen.
#include "io/broad_hdf5.h"

#include <dlfcn.h>
#include <hdf5.h>

#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "imualign/errors.h"

namespace imualign {
namespace {

// H5F_ACC_RDONLY without the calls to H5check_version and H5open that its macro makes (the
// library is opened here by hand, and its headers and file come from the same installation).
constexpr unsigned kReadOnly = 0x0000u;

// The functions this reader calls, from the loaded library.
struct Hdf5 {
  decltype(&H5open) open = nullptr;
  decltype(&H5Eset_auto2) eset_auto2 = nullptr;
  decltype(&H5Fis_hdf5) fis_hdf5 = nullptr;
  decltype(&H5Fopen) fopen = nullptr;
  decltype(&H5Fclose) fclose = nullptr;
  decltype(&H5Aexists) aexists = nullptr;
  decltype(&H5Aopen) aopen = nullptr;
  decltype(&H5Aread) aread = nullptr;
  decltype(&H5Aclose) aclose = nullptr;
  decltype(&H5Lexists) lexists = nullptr;
  decltype(&H5Dopen2) dopen2 = nullptr;
  decltype(&H5Dget_space) dget_space = nullptr;
  decltype(&H5Dread) dread = nullptr;
  decltype(&H5Dclose) dclose = nullptr;
  decltype(&H5Sget_simple_extent_ndims) sget_simple_extent_ndims = nullptr;
  decltype(&H5Sget_simple_extent_dims) sget_simple_extent_dims = nullptr;
  decltype(&H5Sclose) sclose = nullptr;
  hid_t native_double = -1;  // H5T_NATIVE_DOUBLE, valid after open()
  std::string error;         // why the library could not be loaded; empty when it was
};

const Hdf5& hdf5() {
  static const Hdf5 lib = [] {
    Hdf5 h;
    void* so = dlopen(IMUALIGN_HDF5_LIBRARY, RTLD_NOW | RTLD_LOCAL);
    if (so == nullptr) {
      const char* e = dlerror();
      h.error = e != nullptr ? e : "dlopen failed";
      return h;
    }
    bool all = true;
    auto get = [&](auto* f, const char* name) {
      *f = reinterpret_cast<std::remove_reference_t<decltype(*f)>>(dlsym(so, name));
      all = all && *f != nullptr;
    };
    get(&h.open, "H5open");
    get(&h.eset_auto2, "H5Eset_auto2");
    get(&h.fis_hdf5, "H5Fis_hdf5");
    get(&h.fopen, "H5Fopen");
    get(&h.fclose, "H5Fclose");
    get(&h.aexists, "H5Aexists");
    get(&h.aopen, "H5Aopen");
    get(&h.aread, "H5Aread");
    get(&h.aclose, "H5Aclose");
    get(&h.lexists, "H5Lexists");
    get(&h.dopen2, "H5Dopen2");
    get(&h.dget_space, "H5Dget_space");
    get(&h.dread, "H5Dread");
    get(&h.dclose, "H5Dclose");
    get(&h.sget_simple_extent_ndims, "H5Sget_simple_extent_ndims");
    get(&h.sget_simple_extent_dims, "H5Sget_simple_extent_dims");
    get(&h.sclose, "H5Sclose");
    const auto* native_double = static_cast<const hid_t*>(dlsym(so, "H5T_NATIVE_DOUBLE_g"));
    if (!all || native_double == nullptr) {
      h.error = "a function of the HDF5 C API is missing from it";
      return h;
    }
    if (h.open() < 0) {
      h.error = "H5open failed";
      return h;
    }
    h.native_double = *native_double;  // set by H5open
    return h;
  }();
  return lib;
}

// Closes an HDF5 handle when it goes out of scope.
struct Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  ~Handle() {
    if (id >= 0) close(id);
  }
};

std::vector<double> read_matrix(const Hdf5& h, hid_t file, const std::string& path, const char* name, hsize_t columns,
                                hsize_t* rows) {
  if (h.lexists(file, name, H5P_DEFAULT) <= 0) throw InputError(path, 0, 0, std::string("no dataset '") + name + "'");
  Handle ds{h.dopen2(file, name, H5P_DEFAULT), h.dclose};
  Handle space{h.dget_space(ds.id), h.sclose};
  if (ds.id < 0 || space.id < 0) throw InputError(path, 0, 0, std::string("cannot open dataset '") + name + "'");
  hsize_t dims[2] = {0, 0};
  if (h.sget_simple_extent_ndims(space.id) != 2 || h.sget_simple_extent_dims(space.id, dims, nullptr) != 2 ||
      dims[1] != columns) {
    throw InputError(path, 0, 0,
                     std::string("dataset '") + name + "' must be N x " + std::to_string(columns) + " numbers");
  }
  std::vector<double> data(dims[0] * dims[1]);
  if (!data.empty() && h.dread(ds.id, h.native_double, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    throw InputError(path, 0, 0, std::string("cannot read dataset '") + name + "' as numbers");
  }
  *rows = dims[0];
  return data;
}

}  // namespace

BroadRecording read_broad_hdf5(const std::string& path, bool gyro_only) {
  const Hdf5& h = hdf5();
  if (!h.error.empty()) {
    throw InputError(path, 0, 0, "cannot read HDF5 files: the HDF5 library " IMUALIGN_HDF5_LIBRARY " could not be loaded (" +
                                     h.error + ")");
  }
  h.eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become exceptions here, not stderr noise
  if (h.fis_hdf5(path.c_str()) <= 0) throw InputError(path, 0, 0, "not an HDF5 file (or cannot be opened)");
  Handle file{h.fopen(path.c_str(), kReadOnly, H5P_DEFAULT), h.fclose};
  if (file.id < 0) throw InputError(path, 0, 0, "cannot open the HDF5 file");
  BroadRecording rec;
  if (h.aexists(file.id, "sampling_rate") <= 0) throw InputError(path, 0, 0, "no attribute 'sampling_rate'");
  {
    Handle attr{h.aopen(file.id, "sampling_rate", H5P_DEFAULT), h.aclose};
    if (attr.id < 0 || h.aread(attr.id, h.native_double, &rec.sampling_rate_hz) < 0 ||
        !(rec.sampling_rate_hz > 0.0) || !std::isfinite(rec.sampling_rate_hz)) {
      throw InputError(path, 0, 0, "attribute 'sampling_rate' must be a positive number (Hz)");
    }
  }
  hsize_t n_gyr = 0, n_quat = 0;
  const std::vector<double> gyr = read_matrix(h, file.id, path, "imu_gyr", 3, &n_gyr);
  const std::vector<double> quat = read_matrix(h, file.id, path, "opt_quat", 4, &n_quat);
  if (n_gyr != n_quat) throw InputError(path, 0, 0, "imu_gyr and opt_quat must have the same number of rows");
  // The accelerometer (m/s²) and magnetometer (µT), where the file holds them.
  auto optional = [&](const char* name, std::vector<Vector3d>* out) {
    if (gyro_only || h.lexists(file.id, name, H5P_DEFAULT) <= 0) return;
    hsize_t n = 0;
    const std::vector<double> v = read_matrix(h, file.id, path, name, 3, &n);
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
