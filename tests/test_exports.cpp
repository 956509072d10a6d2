// Vendor text exports against the values of ../shared/data/optical_exports/SOURCES.md.
#include <filesystem>

#include "imualign/errors.h"
#include "imualign/io/motive_csv.h"
#include "test_util.h"

namespace imualign {
namespace {

const std::string kMotive =
    std::string(IMUALIGN_SHARED_DATA) + "/optical_exports/optitrack_motive_csv/sample_optitrack_take.csv";

TEST(MotiveCsv, RigidBodyQuaternionIsReadScalarFirst) {
  if (!std::filesystem::exists(kMotive)) GTEST_SKIP() << "no " << kMotive;
  ASSERT_TRUE(looks_like_motive_csv(kMotive));
  std::string note;
  const OpticalRecording r = read_motive_csv(kMotive, {}, &note);
  ASSERT_EQ(r.kind, OpticalRecording::Kind::orientation);
  ASSERT_EQ(r.orientation.size(), 250u);
  // Frame 0: X,Y,Z,W = (0.000035, 0.000016, -0.000030, -1.000000).
  const Quaterniond& q = r.orientation.q_world_marker[0];
  EXPECT_NEAR(q.w(), -1.0, 1e-6);
  EXPECT_NEAR(q.x(), 0.000035, 1e-7);
  EXPECT_NEAR(q.y(), 0.000016, 1e-7);
  EXPECT_NEAR(q.z(), -0.000030, 1e-7);
  EXPECT_NEAR(r.orientation.time_s[1], 1.0 / 120.0, 1e-6);
  EXPECT_NE(note.find("format 1.21"), std::string::npos);
  EXPECT_NE(note.find("Rigid Body 1"), std::string::npos);
}

TEST(MotiveCsv, MarkersOnRequestAndNamesListedWhenWrong) {
  if (!std::filesystem::exists(kMotive)) GTEST_SKIP() << "no " << kMotive;
  CsvReadOptions o;
  o.marker_labels = {"Rigid Body 1:Marker1", "Rigid Body 1:Marker2", "Rigid Body 1:Marker3"};
  std::string note;
  const OpticalRecording m = read_motive_csv(kMotive, o, &note);
  ASSERT_EQ(m.kind, OpticalRecording::Kind::markers);
  EXPECT_EQ(m.markers.frames(), 250u);
  EXPECT_EQ(m.markers.markers(), 3u);
  o.marker_labels = {"nope", "a", "b"};
  try {
    read_motive_csv(kMotive, o, &note);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Rigid Body 1:Marker1"), std::string::npos) << e.what();
  }
  CsvReadOptions b;
  b.rigid_body = "Rigid Body 9";
  try {
    read_motive_csv(kMotive, b, &note);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rigid bodies in the file: Rigid Body 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imualign

#include "imualign/io/qtm_tsv.h"
#include "imualign/errors.h"

namespace imualign {
namespace {

const std::string kQtm = std::string(IMUALIGN_SHARED_DATA) + "/optical_exports/qualisys_tsv/";

TEST(QtmTsv, RecordingMatchesItsDescription) {
  if (!std::filesystem::exists(kQtm + "recording.tsv")) GTEST_SKIP() << "no " << kQtm;
  ASSERT_TRUE(looks_like_qtm_tsv(kQtm + "recording.tsv"));
  std::string note;
  const MarkerSeries m = read_qtm_tsv(kQtm + "recording.tsv", &note);
  EXPECT_EQ(m.frames(), 6000u);
  EXPECT_EQ(m.markers(), 21u);
  EXPECT_EQ(m.labels[0], "hand_top");
  EXPECT_NEAR(m.at(0, 0).x(), 0.110406, 1e-9);
  EXPECT_NEAR(m.time_s.back(), 59.99, 1e-9);
  std::size_t missing = 0;
  for (const auto& p : m.positions_world_m) missing += p.allFinite() ? 0 : 1;
  EXPECT_EQ(missing, 613u);  // 1839 empty fields
}

TEST(QtmTsv, ExportOptionVariantsAgree) {
  if (!std::filesystem::exists(kQtm + "sample_dance_with_header.tsv")) GTEST_SKIP() << "no " << kQtm;
  std::string note;
  const MarkerSeries with = read_qtm_tsv(kQtm + "sample_dance_with_header.tsv", &note);
  const MarkerSeries without = read_qtm_tsv(kQtm + "sample_dance_no_header.tsv", &note);
  const MarkerSeries events = read_qtm_tsv(kQtm + "sample_dance_with_header_and_events.tsv", &note);
  EXPECT_EQ(with.frames(), 30u);
  EXPECT_EQ(with.markers(), 31u);
  ASSERT_EQ(without.positions_world_m.size(), with.positions_world_m.size());
  ASSERT_EQ(events.positions_world_m.size(), with.positions_world_m.size());
  for (std::size_t i = 0; i < with.positions_world_m.size(); ++i) {
    EXPECT_EQ(with.positions_world_m[i].allFinite(), without.positions_world_m[i].allFinite());
    if (with.positions_world_m[i].allFinite()) {
      EXPECT_LT((with.positions_world_m[i] - without.positions_world_m[i]).norm(), 1e-12);
      EXPECT_LT((with.positions_world_m[i] - events.positions_world_m[i]).norm(), 1e-12);
    }
  }
  EXPECT_NEAR(with.time_s[1], 1.0 / 300.0, 1e-5);
  read_qtm_tsv(kQtm + "sample_dance_no_header.tsv", &note);
  EXPECT_NE(note.find("no header row, timestamps from the Time column"), std::string::npos) << note;
  // Exported without any TSV options: no rate, no names. Refused, saying what is missing.
  try {
    read_qtm_tsv(kQtm + "sample_dance_no_tsv_options.tsv", &note);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("FREQUENCY"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imualign

#include "imualign/io/xsens_txt.h"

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
  CsvReadOptions o;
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

TEST(XsensTxt, NoGyroIsSaid) {
  if (!std::filesystem::exists(kXsens)) GTEST_SKIP() << "no " << kXsens;
  CsvReadOptions o;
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

#include "imualign/io/apdm_csv.h"
#include "imualign/io/info.h"

namespace imualign {
namespace {

const std::string kApdm = std::string(IMUALIGN_SHARED_DATA) + "/imu_exports/apdm_csv/";

TEST(ApdmCsv, NamedLayoutMatchesOpenSim) {
  if (!std::filesystem::exists(kApdm)) GTEST_SKIP() << "no " << kApdm;
  const std::string f = kApdm + "imuData01.csv";
  ASSERT_TRUE(looks_like_apdm_csv(f));
  EXPECT_EQ(detect_format(f), FileFormat::apdm_csv);
  EXPECT_EQ(apdm_sensors(f), (std::vector<std::string>{"Static", "Upper", "Middle", "Lower"}));
  CsvReadOptions o;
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
  CsvReadOptions o;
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
