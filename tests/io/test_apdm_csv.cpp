// APDM CSV reader, against ../shared/data/imu_exports (SOURCES.md).
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "io/apdm_csv.h"
#include "test_util.h"

namespace imualign {
namespace {

const std::string kApdm = std::string(IMUALIGN_SHARED_DATA) + "/imu_exports/apdm_csv/";

TEST(ApdmCsv, NamedLayoutMatchesOpenSim) {
  if (!std::filesystem::exists(kApdm)) GTEST_SKIP() << "no " << kApdm;
  const std::string f = kApdm + "imuData01.csv";
  ASSERT_TRUE(looks_like_apdm_csv(f));
  EXPECT_EQ(detect_format(f), FileFormat::apdm_csv);
  EXPECT_EQ(apdm_sensors(f), (std::vector<std::string>{"Static", "Upper", "Middle", "Lower"}));
  ReadOptions o;
  o.imu_sensor = "Static";
  std::string note;
  const ImuSeries imu = read_apdm_csv(f, o, &note);
  ASSERT_EQ(imu.size(), 1024u);
  ASSERT_EQ(imu.acc_imu_m_s2.size(), 1024u);
  ASSERT_EQ(imu.mag_imu.size(), 1024u);
  // OSIM-A row 0 and last row (SOURCES.md).
  EXPECT_EQ(imu.gyro_imu_rad_s[0], Vector3d(0.002136296, 0.008331553, -0.008972442));
  EXPECT_EQ(imu.gyro_imu_rad_s.back(), Vector3d(0.008545183, 0.007797479, -0.012817774));
  EXPECT_EQ(imu.acc_imu_m_s2[0], Vector3d(0.102542184, 0.048829611, 9.804986382));
  EXPECT_EQ(imu.acc_imu_m_s2.back(), Vector3d(0.158696249, 0.298471016, 9.723807335));
  EXPECT_EQ(imu.mag_imu[0], Vector3d(31.27780876, 13.46964874, -62.79244003));
  EXPECT_EQ(imu.mag_imu.back(), Vector3d(31.1386445, 13.62834516, -62.70943031));
  // Time 0.007457625 ... 7.999645125 s, from the first sample.
  EXPECT_NEAR(imu.time_s.back(), 7.999645125 - 0.007457625, 1e-12);
  EXPECT_NE(note.find("128 Hz declared"), std::string::npos) << note;
  // Several sensors and none chosen: refused, listing them; a wrong name lists them too.
  o.imu_sensor.clear();
  test::expect_input_error([&] { read_apdm_csv(f, o, &note); },
                                        {"4 sensors", "Static, Upper, Middle, Lower", "--imu-sensor"});
  o.imu_sensor = "Shank";
  test::expect_input_error([&] { read_apdm_csv(f, o, &note); }, {"no sensor 'Shank'", "Middle"});
}

TEST(ApdmCsv, Format7MatchesOpenSim) {
  if (!std::filesystem::exists(kApdm)) GTEST_SKIP() << "no " << kApdm;
  const std::string f = kApdm + "apdm_format7.csv";
  ASSERT_TRUE(looks_like_apdm_csv(f));
  EXPECT_EQ(apdm_sensors(f),
            (std::vector<std::string>{"Lumbar", "Right Ankle", "Left Ankle", "Left Foot", "Chest", "Right Foot"}));
  ReadOptions o;
  o.imu_sensor = "Lumbar";
  std::string note;
  const ImuSeries lumbar = read_apdm_csv(f, o, &note);
  ASSERT_EQ(lumbar.size(), 3u);
  EXPECT_EQ(lumbar.acc_imu_m_s2[0], Vector3d(-9.982604, -2.450636, 0.515763));
  EXPECT_EQ(lumbar.gyro_imu_rad_s[0], Vector3d(-0.928487, -0.085719, -0.059549));
  // Microseconds since the epoch: 1550879504438281, ...446093, ...453906.
  EXPECT_NEAR(lumbar.time_s[1], 7.812e-3, 1e-12);
  EXPECT_NEAR(lumbar.time_s[2], 15.625e-3, 1e-12);
  o.imu_sensor = "5778";  // by id: Right Ankle; the garbage Barometer column is not looked at
  const ImuSeries ankle = read_apdm_csv(f, o, &note);
  EXPECT_EQ(ankle.mag_imu[2], Vector3d(-55.436261, -1.704153, 16.382336));
  EXPECT_NE(note.find("Right Ankle (5778)"), std::string::npos) << note;
  EXPECT_NE(note.find("rad/s assumed"), std::string::npos) << note;
}

class ApdmMalformed : public test::TempDirTest {};

TEST_F(ApdmMalformed, BadCellsAndUnitsAreNamed) {
  const std::string head =
      "Test Name:,t\nSample Rate:,100,Hz\nTime,S/Angular Velocity/X,S/Angular Velocity/Y,S/Angular Velocity/Z\n";
  std::string note;
  // deg/s in the units row is converted.
  const ImuSeries deg = read_apdm_csv(write("deg.csv", head + "s,deg/s,deg/s,deg/s\n0,180,0,0\n0.01,0,90,0\n"), {}, &note);
  EXPECT_NEAR(deg.gyro_imu_rad_s[0].x(), M_PI, 1e-12);
  EXPECT_NEAR(deg.gyro_imu_rad_s[1].y(), M_PI / 2, 1e-12);
  test::expect_input_error([&] { read_apdm_csv(write("unit.csv", head + "s,rpm,rpm,rpm\n0,1,2,3\n"), {}, &note); },
                     {"unit.csv:4:", "column 2", "rad/s or deg/s", "rpm"});
  test::expect_input_error([&] { read_apdm_csv(write("cell.csv", head + "s,rad/s,rad/s,rad/s\n0,1,2,3\n0.01,1,x2,3\n"), {}, &note); },
                     {"cell.csv:6:", "column 3", "expected a number", "x2"});
  test::expect_input_error([&] { read_apdm_csv(write("time.csv", head + "s,rad/s,rad/s,rad/s\n0,1,2,3\n0,1,2,3\n"), {}, &note); },
                     {"time.csv:6:", "strictly increasing"});
  test::expect_input_error([&] { read_apdm_csv(write("empty.csv", head + "s,rad/s,rad/s,rad/s\n"), {}, &note); }, {"no data rows"});
  test::expect_input_error(
      [&] { read_apdm_csv(write("nogyro.csv", "Time,S/Acceleration/X,S/Acceleration/Y,S/Acceleration/Z\n0,1,2,3\n"), {}, &note); },
      {"sensor S has no angular velocity"});
  test::expect_input_error([&] { read_apdm_csv(write("f7.csv", "Format=7,1,,,A\nTime,Gyroscope,,\n,X,Z,Y\n1,2,3,4\n"), {}, &note); },
                     {"f7.csv:3:", "column 3", "expected axis Y under Gyroscope"});
}

}  // namespace
}  // namespace imualign
