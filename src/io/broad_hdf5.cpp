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
#include <zlib.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <exception>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "imualign/errors.h"
#include "pipeline.h"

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
  // For reading a dataset's one compressed chunk as it is stored (null where the library lacks them).
  decltype(&H5Dget_create_plist) dget_create_plist = nullptr;
  decltype(&H5Dget_type) dget_type = nullptr;
  decltype(&H5Tequal) tequal = nullptr;
  decltype(&H5Tclose) tclose = nullptr;
  decltype(&H5Pget_layout) pget_layout = nullptr;
  decltype(&H5Pget_chunk) pget_chunk = nullptr;
  decltype(&H5Pget_nfilters) pget_nfilters = nullptr;
  decltype(&H5Pget_filter2) pget_filter2 = nullptr;
  decltype(&H5Pclose) pclose = nullptr;
  decltype(&H5Dget_chunk_storage_size) dget_chunk_storage_size = nullptr;
  decltype(&H5Dread_chunk) dread_chunk = nullptr;
  decltype(&H5Tget_size) tget_size = nullptr;  // for the movement flags, stored as 1-byte booleans
  bool raw_chunks = false;   // all of those were found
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
    const bool required = all;
    get(&h.dget_create_plist, "H5Dget_create_plist");
    get(&h.dget_type, "H5Dget_type");
    get(&h.tequal, "H5Tequal");
    get(&h.tclose, "H5Tclose");
    get(&h.pget_layout, "H5Pget_layout");
    get(&h.pget_chunk, "H5Pget_chunk");
    get(&h.pget_nfilters, "H5Pget_nfilters");
    get(&h.pget_filter2, "H5Pget_filter2");
    get(&h.pclose, "H5Pclose");
    get(&h.dget_chunk_storage_size, "H5Dget_chunk_storage_size");
    get(&h.dread_chunk, "H5Dread_chunk");
    h.raw_chunks = all;
    get(&h.tget_size, "H5Tget_size");
    all = required;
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
    if (h.native_double < 0) {
      // A program that links HDF5 itself holds the library's variables in a copy of its own (a
      // copy relocation), which the library then sets and uses, leaving its original unset.
      const auto* copy = static_cast<const hid_t*>(dlsym(RTLD_DEFAULT, "H5T_NATIVE_DOUBLE_g"));
      if (copy != nullptr) h.native_double = *copy;
    }
    return h;
  }();
  return lib;
}

// Closes an HDF5 handle when it goes out of scope.
struct Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  Handle(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  Handle(Handle&& other) noexcept : id(other.id), close(other.close) { other.id = -1; }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle& operator=(Handle&&) = delete;
  ~Handle() {
    if (id >= 0) close(id);
  }
};

// A dataset of N x columns numbers, opened, its rows known.
struct Dataset {
  Handle ds;
  hsize_t rows = 0;
};
Dataset open_matrix(const Hdf5& h, hid_t file, const std::string& path, const char* name, hsize_t columns) {
  if (h.lexists(file, name, H5P_DEFAULT) <= 0) throw InputError(path, 0, 0, std::string("no dataset '") + name + "'");
  Dataset d{{h.dopen2(file, name, H5P_DEFAULT), h.dclose}, 0};
  Handle space{d.ds.id >= 0 ? h.dget_space(d.ds.id) : -1, h.sclose};
  if (d.ds.id < 0 || space.id < 0) throw InputError(path, 0, 0, std::string("cannot open dataset '") + name + "'");
  hsize_t dims[2] = {0, 0};
  if (h.sget_simple_extent_ndims(space.id) != 2 || h.sget_simple_extent_dims(space.id, dims, nullptr) != 2 ||
      dims[1] != columns) {
    throw InputError(path, 0, 0,
                     std::string("dataset '") + name + "' must be N x " + std::to_string(columns) + " numbers");
  }
  d.rows = dims[0];
  return d;
}

// The optional 1-D dataset `movement` (N flags; h5py writes booleans as a 1-byte enum, which HDF5
// converts to no number type, so such bytes are read as stored): empty when the file has none.
std::vector<std::uint8_t> read_flags(const Hdf5& h, hid_t file, const std::string& path, const char* name, hsize_t rows) {
  std::vector<std::uint8_t> flags;
  if (h.lexists(file, name, H5P_DEFAULT) <= 0) return flags;
  Handle ds{h.dopen2(file, name, H5P_DEFAULT), h.dclose};
  Handle space{ds.id >= 0 ? h.dget_space(ds.id) : -1, h.sclose};
  if (ds.id < 0 || space.id < 0) throw InputError(path, 0, 0, std::string("cannot open dataset '") + name + "'");
  hsize_t dims[2] = {0, 0};
  const int rank = h.sget_simple_extent_ndims(space.id);
  if (rank < 1 || rank > 2 || h.sget_simple_extent_dims(space.id, dims, nullptr) != rank || dims[0] != rows ||
      (rank == 2 && dims[1] != 1)) {
    throw InputError(path, 0, 0, std::string("dataset '") + name + "' must hold one flag per row (" +
                                     std::to_string(rows) + ")");
  }
  flags.resize(static_cast<std::size_t>(rows));
  Handle type{h.dget_type != nullptr ? h.dget_type(ds.id) : -1, h.tclose != nullptr ? h.tclose : h.sclose};
  if (type.id >= 0 && h.tget_size != nullptr && h.tget_size(type.id) == 1) {
    if (rows > 0 && h.dread(ds.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, flags.data()) < 0) {
      throw InputError(path, 0, 0, std::string("cannot read dataset '") + name + "'");
    }
  } else {
    std::vector<double> values(static_cast<std::size_t>(rows));
    if (rows > 0 && h.dread(ds.id, h.native_double, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
      throw InputError(path, 0, 0, std::string("cannot read dataset '") + name + "' as flags (booleans or numbers)");
    }
    for (std::size_t i = 0; i < values.size(); ++i) flags[i] = values[i] != 0.0 ? 1 : 0;
  }
  for (std::uint8_t& f : flags) f = f != 0 ? 1 : 0;
  return flags;
}

// A dataset's bytes as stored, when it is doubles in one chunk compressed by deflate alone (as
// BROAD's files are, h5py's default): those are inflated by zlib straight into the series, on
// two threads. HDF5's own filter grows its buffer by doubling and copies the result once more,
// which took two thirds of reading a trial. Anything else is read by H5Dread.
struct Stored {
  std::unique_ptr<unsigned char[]> bytes;  // not zeroed first: H5Dread_chunk fills it
  std::size_t size = 0;
  bool deflated = false;  // else the chunk's bytes are the values (its filter was skipped)
};
bool read_stored(const Hdf5& h, const Dataset& d, hsize_t columns, Stored* out) {
  if (!h.raw_chunks) return false;
  Handle plist{h.dget_create_plist(d.ds.id), h.pclose};
  Handle type{h.dget_type(d.ds.id), h.tclose};
  if (plist.id < 0 || type.id < 0 || h.tequal(type.id, h.native_double) <= 0) return false;
  hsize_t chunk[2] = {0, 0};
  if (h.pget_layout(plist.id) != H5D_CHUNKED || h.pget_chunk(plist.id, 2, chunk) != 2 || chunk[0] != d.rows ||
      chunk[1] != columns || h.pget_nfilters(plist.id) != 1) {
    return false;
  }
  unsigned flags = 0, values[8] = {};
  std::size_t n_values = 8;
  char name[32] = {};
  if (h.pget_filter2(plist.id, 0, &flags, &n_values, values, sizeof name, name, nullptr) != H5Z_FILTER_DEFLATE) return false;
  const hsize_t origin[2] = {0, 0};
  hsize_t size = 0;
  if (h.dget_chunk_storage_size(d.ds.id, origin, &size) < 0 || size == 0) return false;
  out->bytes.reset(new unsigned char[size]);
  out->size = static_cast<std::size_t>(size);
  std::uint32_t skipped = 0;
  if (h.dread_chunk(d.ds.id, H5P_DEFAULT, origin, &skipped, out->bytes.get()) < 0) return false;
  out->deflated = (skipped & 1u) == 0;
  return true;
}

// One dataset to read into `to` (rows x columns doubles).
struct Job {
  const char* name;
  Dataset data;
  hsize_t columns;
  double* to;
  Stored stored;
  bool stored_read = false;
  std::exception_ptr error;
};

void inflate_into(const std::string& path, Job* job) {
  const std::size_t want = static_cast<std::size_t>(job->data.rows * job->columns) * sizeof(double);
  if (!job->stored.deflated) {
    if (job->stored.size != want) throw InputError(path, 0, 0, std::string("dataset '") + job->name + "' is truncated");
    std::memcpy(job->to, job->stored.bytes.get(), want);
    return;
  }
  uLongf got = static_cast<uLongf>(want);
  const int rc = uncompress(reinterpret_cast<Bytef*>(job->to), &got, job->stored.bytes.get(),
                            static_cast<uLong>(job->stored.size));
  if (rc != Z_OK || got != want) {
    throw InputError(path, 0, 0, std::string("dataset '") + job->name + "' is corrupt (its compressed data do not inflate to " +
                                     std::to_string(job->data.rows) + " x " + std::to_string(job->columns) + " numbers)");
  }
}

// Reads every job: the stored chunks one after the other (the HDF5 library is not thread-safe),
// the rest by H5Dread; then inflates the chunks on two threads.
void read_all(const Hdf5& h, const std::string& path, std::vector<Job>& jobs) {
  for (Job& j : jobs) {
    j.stored_read = read_stored(h, j.data, j.columns, &j.stored);
    if (!j.stored_read && j.data.rows > 0 &&
        h.dread(j.data.ds.id, h.native_double, H5S_ALL, H5S_ALL, H5P_DEFAULT, j.to) < 0) {
      throw InputError(path, 0, 0, std::string("cannot read dataset '") + j.name + "' as numbers");
    }
  }
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t i = next++; i < jobs.size(); i = next++) {
      if (!jobs[i].stored_read) continue;
      try {
        inflate_into(path, &jobs[i]);
      } catch (...) {
        jobs[i].error = std::current_exception();
      }
    }
  };
  run_on_threads(2, [&](std::size_t) { work(); });
  for (const Job& j : jobs) {
    if (j.error) std::rethrow_exception(j.error);
  }
}

}  // namespace

BroadRecording read_broad_hdf5(const std::string& path, bool gyro_only, BroadStreams streams, bool positions) {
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
  const bool imu = streams != BroadStreams::optical, optical = streams != BroadStreams::imu;
  // Both streams' row counts are checked, whichever is read.
  Dataset gyr = open_matrix(h, file.id, path, "imu_gyr", 3);
  Dataset quat = open_matrix(h, file.id, path, "opt_quat", 4);
  const hsize_t n = gyr.rows;
  if (quat.rows != n) throw InputError(path, 0, 0, "imu_gyr and opt_quat must have the same number of rows");
  const auto rows = static_cast<std::size_t>(n);
  std::vector<double> wxyz;
  std::vector<Job> jobs;
  if (imu) {
    rec.imu.gyro_imu_rad_s.resize(rows);
    jobs.push_back({"imu_gyr", std::move(gyr), 3, rec.imu.gyro_imu_rad_s.data()->data(), {}, false, nullptr});
    // The accelerometer (m/s²) and magnetometer (µT), where the file holds them.
    for (auto [name, out] : {std::pair{"imu_acc", &rec.imu.acc_imu_m_s2}, std::pair{"imu_mag", &rec.imu.mag_imu}}) {
      if (gyro_only || h.lexists(file.id, name, H5P_DEFAULT) <= 0) continue;
      Dataset d = open_matrix(h, file.id, path, name, 3);
      if (d.rows != n) throw InputError(path, 0, 0, std::string(name) + " and imu_gyr must have the same number of rows");
      out->resize(rows);
      jobs.push_back({name, std::move(d), 3, out->data()->data(), {}, false, nullptr});
    }
  }
  if (optical) {
    wxyz.resize(4 * rows);
    jobs.push_back({"opt_quat", std::move(quat), 4, wxyz.data(), {}, false, nullptr});
    if (positions && h.lexists(file.id, "opt_pos", H5P_DEFAULT) > 0) {
      Dataset d = open_matrix(h, file.id, path, "opt_pos", 3);
      if (d.rows != n) throw InputError(path, 0, 0, "opt_pos and opt_quat must have the same number of rows");
      rec.orientation.origin_world_m.resize(rows);
      jobs.push_back({"opt_pos", std::move(d), 3, rec.orientation.origin_world_m.data()->data(), {}, false, nullptr});
    }
  }
  read_all(h, path, jobs);
  if (optical) rec.movement = read_flags(h, file.id, path, "movement", n);
  if (imu) {
    rec.imu.time_s.resize(rows);
    for (std::size_t i = 0; i < rows; ++i) rec.imu.time_s[i] = static_cast<double>(i) / rec.sampling_rate_hz;
  }
  if (optical) {
    rec.orientation.time_s.resize(rows);
    rec.orientation.q_world_marker.resize(rows);
    for (std::size_t i = 0; i < rows; ++i) {
      rec.orientation.time_s[i] = static_cast<double>(i) / rec.sampling_rate_hz;
      Quaterniond q = quat_from_wxyz(wxyz[4 * i], wxyz[4 * i + 1], wxyz[4 * i + 2], wxyz[4 * i + 3]);
      if (!q.coeffs().allFinite()) {
        q = missing_quat();
      } else if (std::abs(q.norm() - 1.0) > 0.01) {
        throw InputError(path, static_cast<long>(i + 1), 0, "opt_quat row is not a unit quaternion");
      } else {
        q.normalize();
      }
      rec.orientation.q_world_marker[i] = q;
    }
    for (std::size_t i = 0; i < rec.orientation.origin_world_m.size(); ++i) {
      Vector3d& p = rec.orientation.origin_world_m[i];
      if (!p.allFinite()) {
        p.setConstant(std::numeric_limits<double>::quiet_NaN());
      } else if ((p.array().abs() > kMaxMarkerValue).any()) {
        throw InputError(path, static_cast<long>(i + 1), 0, "opt_pos row is beyond any position (m)");
      }
    }
  }
  return rec;
}

}  // namespace imualign
