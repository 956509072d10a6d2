// The BROAD reader on every way HDF5 can store the same numbers: one chunk compressed by deflate
// (BROAD's and h5py's way, inflated by the reader itself on two threads), and the ways HDF5's own
// H5Dread serves (contiguous, several chunks, shuffle before deflate, single precision). Each file
// is written here with the HDF5 library (this test alone links it; the reader loads it at run time).
#include <hdf5.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "imualign/errors.h"
#include "io/broad_hdf5.h"
#include "test_util.h"

namespace imualign {
namespace {

enum class Layout { one_deflated_chunk, contiguous, several_chunks, shuffled, single_precision };

constexpr std::size_t kRows = 5000;

double value(std::size_t i, std::size_t c, double scale) { return scale * std::sin(0.001 * static_cast<double>(i * 7 + c)); }

void write_matrix(hid_t file, const char* name, std::size_t columns, Layout layout, const std::vector<double>& v) {
  const hsize_t dims[2] = {kRows, columns};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t plist = H5Pcreate(H5P_DATASET_CREATE);
  if (layout != Layout::contiguous) {
    const hsize_t chunk[2] = {layout == Layout::several_chunks ? kRows / 3 : kRows, columns};
    H5Pset_chunk(plist, 2, chunk);
    if (layout == Layout::shuffled) H5Pset_shuffle(plist);
    H5Pset_deflate(plist, 9);
  }
  const hid_t type = layout == Layout::single_precision ? H5T_IEEE_F32LE : H5T_IEEE_F64LE;
  const hid_t ds = H5Dcreate2(file, name, type, space, H5P_DEFAULT, plist, H5P_DEFAULT);
  ASSERT_GE(ds, 0);
  ASSERT_GE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  H5Dclose(ds);
  H5Pclose(plist);
  H5Sclose(space);
}

std::vector<double> matrix(std::size_t columns, double scale) {
  std::vector<double> v(kRows * columns);
  for (std::size_t i = 0; i < kRows; ++i) {
    for (std::size_t c = 0; c < columns; ++c) v[i * columns + c] = value(i, c, scale);
  }
  return v;
}

std::vector<double> unit_quaternions() {
  std::vector<double> q(kRows * 4);
  for (std::size_t i = 0; i < kRows; ++i) {
    const double a = 0.001 * static_cast<double>(i);
    q[4 * i] = std::cos(a), q[4 * i + 1] = std::sin(a) * 0.6, q[4 * i + 2] = std::sin(a) * 0.8, q[4 * i + 3] = 0.0;
  }
  q[4 * 17] = std::nan("");  // a row not tracked
  return q;
}

std::string write_trial(const std::filesystem::path& dir, Layout layout) {
  const std::string path = (dir / ("trial_" + std::to_string(static_cast<int>(layout)) + ".hdf5")).string();
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hid_t scalar = H5Screate(H5S_SCALAR);
  const hid_t attr = H5Acreate2(file, "sampling_rate", H5T_IEEE_F64LE, scalar, H5P_DEFAULT, H5P_DEFAULT);
  const double rate = 286.0;
  H5Awrite(attr, H5T_NATIVE_DOUBLE, &rate);
  H5Aclose(attr);
  H5Sclose(scalar);
  write_matrix(file, "imu_gyr", 3, layout, matrix(3, 5.0));
  write_matrix(file, "imu_acc", 3, layout, matrix(3, 9.8));
  write_matrix(file, "imu_mag", 3, layout, matrix(3, 45.0));
  write_matrix(file, "opt_quat", 4, layout, unit_quaternions());
  H5Fclose(file);
  return path;
}

class BroadLayouts : public test::TempDirTest {};

TEST_F(BroadLayouts, EveryStorageGivesTheNumbersWritten) {
  for (Layout layout : {Layout::one_deflated_chunk, Layout::contiguous, Layout::several_chunks, Layout::shuffled,
                        Layout::single_precision}) {
    const std::string path = write_trial(dir_, layout);
    const BroadRecording b = read_broad_hdf5(path);
    ASSERT_EQ(b.imu.size(), kRows);
    ASSERT_EQ(b.orientation.size(), kRows);
    const float f = layout == Layout::single_precision ? 1.0f : 0.0f;  // float storage rounds
    for (std::size_t i : {std::size_t{0}, std::size_t{1}, std::size_t{2500}, kRows - 1}) {
      for (Eigen::Index c = 0; c < 3; ++c) {
        const auto col = static_cast<std::size_t>(c);
        EXPECT_NEAR(b.imu.gyro_imu_rad_s[i][c], value(i, col, 5.0), f * 1e-6) << static_cast<int>(layout) << " row " << i;
        EXPECT_NEAR(b.imu.acc_imu_m_s2[i][c], value(i, col, 9.8), f * 1e-5) << static_cast<int>(layout);
        EXPECT_NEAR(b.imu.mag_imu[i][c], value(i, col, 45.0), f * 1e-4) << static_cast<int>(layout);
      }
      EXPECT_NEAR(b.imu.time_s[i], static_cast<double>(i) / 286.0, 1e-12);
    }
    const Quaterniond q = b.orientation.q_world_marker[2500];
    EXPECT_NEAR(q.w(), std::cos(2.5), 1e-6);
    EXPECT_NEAR(q.y(), std::sin(2.5) * 0.8, 1e-6);
    EXPECT_FALSE(b.orientation.q_world_marker[17].coeffs().allFinite() && b.orientation.q_world_marker[17].w() == std::cos(0.017));
    // One stream alone: the other stays empty.
    const BroadRecording imu = read_broad_hdf5(path, false, BroadStreams::imu);
    EXPECT_TRUE(imu.orientation.q_world_marker.empty());
    EXPECT_TRUE(imu.imu.gyro_imu_rad_s == b.imu.gyro_imu_rad_s && imu.imu.mag_imu == b.imu.mag_imu);
    const BroadRecording optical = read_broad_hdf5(path, true, BroadStreams::optical);
    EXPECT_TRUE(optical.imu.gyro_imu_rad_s.empty());
    ASSERT_EQ(optical.orientation.size(), kRows);
    EXPECT_TRUE(optical.orientation.q_world_marker[2500].coeffs() == q.coeffs());
  }
}

// A chunk whose bytes do not inflate is named, not read as numbers.
TEST_F(BroadLayouts, ACorruptChunkIsNamed) {
  const std::string path = write_trial(dir_, Layout::one_deflated_chunk);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  const hid_t ds = H5Dopen2(file, "imu_gyr", H5P_DEFAULT);
  const hsize_t origin[2] = {0, 0};
  hsize_t size = 0;
  H5Dget_chunk_storage_size(ds, origin, &size);
  std::vector<unsigned char> junk(size, 0x5a);
  ASSERT_GE(H5Dwrite_chunk(ds, H5P_DEFAULT, 0, origin, size, junk.data()), 0);
  H5Dclose(ds);
  H5Fclose(file);
  test::expect_input_error([&] { read_broad_hdf5(path); }, {path, "imu_gyr", "corrupt"});
}

}  // namespace
}  // namespace imualign
