// Xsens MT Manager text reader, against ../shared/data/imu_exports (SOURCES.md) and small
// synthetic files for the time columns the real files lack.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "io/xsens_txt.h"
#include "test_util.h"

namespace imualign {
namespace {

const std::string kXsens = std::string(IMUALIGN_SHARED_DATA) + "/imu_exports/xsens_mtmanager/";

TEST(XsensTxt, OldHeaderWithRateMatchesOpenSim) {
  if (!std::filesystem::exists(kXsens)) GTEST_SKIP() << "no " << kXsens;
  const std::string f = kXsens + "MT_012005D6_031-000_00B421AF.txt";
  ASSERT_TRUE(looks_like_xsens_txt(f));
  std::string note;
  const ImuSeries imu = read_xsens_txt(f, {}, &note);
  ASSERT_EQ(imu.size(), 3369u);
  EXPECT_NEAR(imu.gyro_imu_rad_s[0].x(), 0.005991, 1e-9);
  EXPECT_NEAR(imu.gyro_imu_rad_s[0].y(), -0.032133, 1e-9);
  EXPECT_NEAR(imu.gyro_imu_rad_s[0].z(), 0.022713, 1e-9);
  EXPECT_NEAR(imu.acc_imu_m_s2[0].x(), 3.030769, 1e-9);
  EXPECT_NEAR(imu.time_s[1], 0.01, 1e-12);  // PacketCounter / 100 Hz
  EXPECT_NE(note.find("100"), std::string::npos);
}

TEST(XsensTxt, NewHeaderVariantsAgreeGivenTheRate) {
  if (!std::filesystem::exists(kXsens)) GTEST_SKIP() << "no " << kXsens;
  ReadOptions o;
  std::string note;
  try {
    read_xsens_txt(kXsens + "MT2022_ACC_GYRO_ROT_MAT_COMMA_00B42D4B.txt", o, &note);
    ADD_FAILURE() << "read without a rate";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--imu-rate-hz"), std::string::npos) << e.what();
  }
  o.imu_rate_hz = 60.0;
  for (const char* name : {"MT2022_ACC_GYRO_ROT_MAT_COMMA_00B42D4B.txt", "MT2022_ACC_GYRO_ROT_MAT_SEMICOLON_00B42D4B.txt",
                           "MT2022_ACC_GYRO_ROT_MAT_SPACE_00B42D4B.txt", "MT2022_ACC_GYRO_ROT_ALL_TAB_NAN_00B42D4B.txt"}) {
    SCOPED_TRACE(name);
    const ImuSeries imu = read_xsens_txt(kXsens + name, o, &note);
    ASSERT_EQ(imu.size(), 5u);
    EXPECT_NEAR(imu.gyro_imu_rad_s[0].x(), 0.003078, 1e-9);
    EXPECT_NEAR(imu.gyro_imu_rad_s[0].y(), 0.004280, 1e-9);
    EXPECT_NEAR(imu.gyro_imu_rad_s[0].z(), 0.002706, 1e-9);
    EXPECT_NEAR(imu.time_s.back(), 4.0 / 60.0, 1e-12);
  }
  const ImuSeries nan_row = read_xsens_txt(kXsens + "MT2022_ACC_GYRO_ROT_ALL_TAB_NAN_00B42D4B.txt", o, &note);
  EXPECT_TRUE(std::isnan(nan_row.acc_imu_m_s2[0].x()));  // Acc row 0 = (NaN, -0.040975, 9.922524)
  EXPECT_NEAR(nan_row.acc_imu_m_s2[0].y(), -0.040975, 1e-9);
}

// Small synthetic exports (MT Manager's old header) for the time columns the real files lack:
// SampleTimeFine counts 10 kHz ticks (1e-4 s) and wraps at 2^32; PacketCounter wraps at 2^16.
class XsensSynthetic : public ::testing::Test {
 protected:
  std::string path_ = (std::filesystem::temp_directory_path() /
                       ("imualign_xsens_" + std::to_string(::getpid()) + ".txt")).string();
  void TearDown() override { std::filesystem::remove(path_); }
  // Rows of "counter<TAB>fine<TAB>gyr_x<TAB>gyr_y<TAB>gyr_z"; an empty cell is left out.
  ImuSeries read(const std::vector<std::string>& rows, bool with_fine, double rate_hz = 100.0) {
    std::ofstream f(path_);
    f << "// Start Time: Unknown\n// Update Rate: " << rate_hz << "Hz\n// Filter Profile: human (46.1)\n";
    f << "PacketCounter\t" << (with_fine ? "SampleTimeFine\t" : "") << "Gyr_X\tGyr_Y\tGyr_Z\n";
    for (const auto& r : rows) f << r << "\n";
    f.close();
    std::string note;
    return read_xsens_txt(path_, {}, &note);
  }
};

TEST_F(XsensSynthetic, SampleTimeFineIsTenKilohertzTicksAndUnwrapsAt32Bits) {
  // 100 Hz = 100 ticks apart; the third sample wraps past 2^32 - 1.
  const ImuSeries imu = read({"00001\t4294967096\t0.1\t0.2\t0.3", "00002\t4294967196\t0.1\t0.2\t0.3",
                              "00003\t0000000000\t0.1\t0.2\t0.3", "00004\t0000000100\t0.1\t-0.2\t0.3"},
                             true);
  ASSERT_EQ(imu.size(), 4u);
  EXPECT_NEAR(imu.time_s[1] - imu.time_s[0], 0.01, 1e-12);  // scaled by 1e-3 this would be 0.1
  EXPECT_NEAR(imu.time_s[2] - imu.time_s[1], 0.01, 1e-12);  // 2^32 - 4294967196 = 100 ticks
  EXPECT_NEAR(imu.time_s[3], 0.03, 1e-12);
  EXPECT_NEAR(imu.gyro_imu_rad_s[3].y(), -0.2, 1e-12);
}

TEST_F(XsensSynthetic, PacketCounterOverTheRateUnwrapsAt16Bits) {
  const ImuSeries imu = read({"65534\t0.1\t0.2\t0.3", "65535\t0.1\t0.2\t0.3", "00000\t0.1\t0.2\t0.3",
                              "00001\t0.1\t0.2\t0.3"},
                             false, 50.0);
  ASSERT_EQ(imu.size(), 4u);
  EXPECT_NEAR(imu.time_s[1] - imu.time_s[0], 0.02, 1e-12);
  EXPECT_NEAR(imu.time_s[2] - imu.time_s[1], 0.02, 1e-12);  // 65536 - 65535 = 1 packet
  EXPECT_NEAR(imu.time_s[3], 0.06, 1e-12);
}

TEST(XsensTxt, NoGyroIsSaid) {
  if (!std::filesystem::exists(kXsens)) GTEST_SKIP() << "no " << kXsens;
  ReadOptions o;
  o.imu_rate_hz = 60.0;
  std::string note;
  try {
    read_xsens_txt(kXsens + "MT2022_ACC_00B42D4B.txt", o, &note);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no gyro"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imualign
