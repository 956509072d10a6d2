// BROAD HDF5 reader (CC BY 4.0, ../shared/data/datasets/broad/SOURCES.md): the layout's datasets,
// and what is not the layout refused by name. The calibrations on the trials are test_broad.cpp.
#include <filesystem>
#include <string>

#include "imualign/errors.h"
#include "io/broad_hdf5.h"
#include "test_util.h"

namespace imualign {
namespace {

const std::string kBroad = std::string(IMUALIGN_SHARED_DATA) + "/datasets/broad/";

TEST(BroadReader, RejectsWhatIsNotTheLayout) {
  EXPECT_THROW(read_broad_hdf5(kBroad + "SOURCES.md"), InputError);
  EXPECT_THROW(read_broad_hdf5(kBroad + "no_such_file.hdf5"), InputError);
}

// Every stream of the layout, one row per sample on one time base: gyro, accelerometer (m/s²),
// magnetometer (µT), optical orientation.
TEST(BroadReader, ReadsEveryStreamOnOneTimeBase) {
  const std::string path = kBroad + "02_undisturbed_slow_rotation_B.hdf5";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path << " (../shared/data is not here)";
  const BroadRecording b = read_broad_hdf5(path);
  ASSERT_EQ(b.imu.size(), 53240u);
  EXPECT_EQ(b.imu.acc_imu_m_s2.size(), b.imu.size());
  EXPECT_EQ(b.imu.mag_imu.size(), b.imu.size());
  EXPECT_EQ(b.orientation.size(), b.imu.size());
  EXPECT_NEAR(b.sampling_rate_hz, 285.714, 1e-3);
  EXPECT_NEAR(b.imu.time_s[1], 1.0 / b.sampling_rate_hz, 1e-12);
  EXPECT_NEAR(b.imu.acc_imu_m_s2[0].norm(), 9.8513, 1e-4);
  EXPECT_NEAR(b.imu.mag_imu[0].norm(), 45.66, 0.01);
  // What calibrate reads: the gyro alone, the same samples.
  const BroadRecording g = read_broad_hdf5(path, true);
  EXPECT_TRUE(g.imu.acc_imu_m_s2.empty());
  EXPECT_TRUE(g.imu.mag_imu.empty());
  ASSERT_EQ(g.imu.size(), b.imu.size());
  EXPECT_EQ(g.imu.gyro_imu_rad_s[1000], b.imu.gyro_imu_rad_s[1000]);
  // The movement phase, one flag per row, read with the optical stream only (1-byte booleans).
  ASSERT_EQ(b.movement.size(), b.imu.size());
  std::size_t moving = 0;
  for (std::uint8_t f : b.movement) {
    EXPECT_LE(f, 1);
    moving += f;
  }
  EXPECT_GT(moving, b.imu.size() / 4);
  EXPECT_LT(moving, b.imu.size());
  EXPECT_EQ(b.movement.front(), 0);  // each trial starts at rest
  EXPECT_TRUE(read_broad_hdf5(path, false, BroadStreams::imu).movement.empty());
}

}  // namespace
}  // namespace imualign
