// Vendor text exports against the values of ../shared/data/optical_exports/SOURCES.md.
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <sstream>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include "io/motive_csv.h"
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

class MotiveTwoBodies : public test::TempDirTest {};

// The real take with its rigid body's 8 columns repeated as a second body.
TEST_F(MotiveTwoBodies, InfoReportsEachBodyAndCalibrateAsksWhich) {
  if (!std::filesystem::exists(kMotive)) GTEST_SKIP() << "no " << kMotive;
  std::ifstream in(kMotive, std::ios::binary);
  std::string text, line;
  int row = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    if (row >= 2 && cells.size() >= 10) {
      for (std::size_t c = 2; c < 10; ++c) line += "," + (row == 3 ? std::string("Rigid Body 2") : cells[c]);
    }
    text += line + "\r\n";
    ++row;
  }
  const std::string p = write("two.csv", text);
  EXPECT_EQ(motive_rigid_bodies(p), (std::vector<std::string>{"Rigid Body 1", "Rigid Body 2"}));
  std::string note;
  test::expect_input_error([&] { read_motive_csv(p, {}, &note); }, {"2 rigid bodies (Rigid Body 1, Rigid Body 2)", "--rigid-body"});
  ReadOptions o;
  o.rigid_body = "Rigid Body 2";
  const OpticalRecording two = read_motive_csv(p, o, &note);
  EXPECT_NEAR(two.orientation.q_world_marker[0].x(), 0.000035, 1e-7);
  const std::string info = describe_file(p);
  EXPECT_NE(info.find("rigid body 'Rigid Body 1'"), std::string::npos) << info;
  EXPECT_NE(info.find("rigid body 'Rigid Body 2'"), std::string::npos) << info;
}

TEST(MotiveCsv, MarkersOnRequestAndNamesListedWhenWrong) {
  if (!std::filesystem::exists(kMotive)) GTEST_SKIP() << "no " << kMotive;
  ReadOptions o;
  o.marker_labels = {"Rigid Body 1:Marker1", "Rigid Body 1:Marker2", "Rigid Body 1:Marker3"};
  std::string note;
  const OpticalRecording m = read_motive_csv(kMotive, o, &note);
  ASSERT_EQ(m.kind, OpticalRecording::Kind::markers);
  EXPECT_EQ(m.markers.frames(), 250u);
  EXPECT_EQ(m.markers.markers(), 3u);
  // Every coordinate in its place (a swap of y and z fails): Marker1 and Marker2 in frames 0 and 1,
  // in metres as the file's "Length Units,Meters" says.
  EXPECT_NEAR(m.markers.at(0, 0).x(), 0.009933, 1e-9);
  EXPECT_NEAR(m.markers.at(0, 0).y(), 0.019160, 1e-9);
  EXPECT_NEAR(m.markers.at(0, 0).z(), 0.009812, 1e-9);
  EXPECT_NEAR(m.markers.at(0, 1).z(), 0.210209, 1e-9);
  EXPECT_NEAR(m.markers.at(1, 1).x(), 0.009903, 1e-9);
  EXPECT_NEAR(m.markers.at(1, 1).y(), 0.019222, 1e-9);
  o.marker_labels = {"nope", "a", "b"};
  try {
    read_motive_csv(kMotive, o, &note);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Rigid Body 1:Marker1"), std::string::npos) << e.what();
  }
  ReadOptions b;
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

#include "io/qtm_tsv.h"
#include "imualign/errors.h"

namespace imualign {
namespace {

const std::string kQtm = std::string(IMUALIGN_SHARED_DATA) + "/optical_exports/qualisys_tsv/";

TEST(QtmTsv, RecordingMatchesItsDescription) {
  if (!std::filesystem::exists(kQtm + "recording.tsv")) GTEST_SKIP() << "no " << kQtm;
  ASSERT_TRUE(looks_like_qtm_tsv(kQtm + "recording.tsv"));
  std::string note;
  const MarkerSeries m = read_qtm_tsv(kQtm + "recording.tsv", {}, &note);
  EXPECT_EQ(m.frames(), 6000u);
  EXPECT_EQ(m.markers(), 21u);
  EXPECT_EQ(m.labels[0], "hand_top");
  // Every coordinate in its place (a swap of y and z fails), mm converted to m.
  EXPECT_NEAR(m.at(0, 0).x(), 0.110406, 1e-9);
  EXPECT_NEAR(m.at(0, 0).y(), 0.135075, 1e-9);
  EXPECT_NEAR(m.at(0, 0).z(), 0.460584, 1e-9);
  EXPECT_NEAR(m.at(0, 1).x(), 0.062382, 1e-9);
  EXPECT_NEAR(m.at(0, 1).y(), 0.161390, 1e-9);
  EXPECT_NEAR(m.at(0, 1).z(), 0.450921, 1e-9);
  EXPECT_NEAR(m.time_s.back(), 59.99, 1e-9);
  std::size_t missing = 0;
  for (const auto& p : m.positions_world_m) missing += p.allFinite() ? 0 : 1;
  EXPECT_EQ(missing, 613u);  // 1839 empty fields
}

TEST(QtmTsv, ExportOptionVariantsAgree) {
  if (!std::filesystem::exists(kQtm + "sample_dance_with_header.tsv")) GTEST_SKIP() << "no " << kQtm;
  std::string note;
  const MarkerSeries with = read_qtm_tsv(kQtm + "sample_dance_with_header.tsv", {}, &note);
  const MarkerSeries without = read_qtm_tsv(kQtm + "sample_dance_no_header.tsv", {}, &note);
  const MarkerSeries events = read_qtm_tsv(kQtm + "sample_dance_with_header_and_events.tsv", {}, &note);
  // mopipe: 3 events in the events file (playback_start 2 11.0, tick 10 12.0, tick 21 12.0).
  const std::vector<QtmEvent> ev = qtm_events(kQtm + "sample_dance_with_header_and_events.tsv");
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].label, "playback_start");
  EXPECT_EQ(ev[0].frame, 2);
  EXPECT_DOUBLE_EQ(ev[0].time_s, 11.0);
  EXPECT_EQ(ev[2].label, "tick");
  EXPECT_EQ(ev[2].frame, 21);
  EXPECT_TRUE(qtm_events(kQtm + "sample_dance_with_header.tsv").empty());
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
  read_qtm_tsv(kQtm + "sample_dance_no_header.tsv", {}, &note);
  EXPECT_NE(note.find("no header row, timestamps from the Time column"), std::string::npos) << note;
  // Exported without any TSV options: no rate, no names. Refused, saying what is missing.
  try {
    read_qtm_tsv(kQtm + "sample_dance_no_tsv_options.tsv", {}, &note);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("FREQUENCY"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace imualign

#include "io/xsens_txt.h"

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

#include "io/apdm_csv.h"
#include "imualign/io/load.h"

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

#include <cstdio>

#include "imualign/calibrate.h"
#include "imualign/simulate.h"

namespace imualign {
namespace {

class Qtm6d : public test::TempDirTest {
 protected:
  static constexpr const char* kHead =
      "NO_OF_FRAMES\t2\nNO_OF_CAMERAS\t4\nNO_OF_BODIES\t1\nFREQUENCY\t100\nNO_OF_ANALOG\t0\nANALOG_FREQUENCY\t0\n"
      "DESCRIPTION\t--\nTIME_STAMP\t2020-01-22, 17:47:17\t22107.99179716\nDATA_INCLUDED\t6D\nBODY_NAMES\tPSVH\n"
      "Frame\tTime\tPSVH X\tY\tZ\tRoll\tPitch\tYaw\tResidual\tRot[0]\tRot[1]\tRot[2]\tRot[3]\tRot[4]\tRot[5]\tRot[6]\tRot[7]"
      "\tRot[8]\t\r\n";
};

// The one verified real row (SOURCES.md): small Roll, Pitch, Yaw about x, y, z, so the rotation
// vector of the matrix read column by column is (roll, pitch, yaw) to first order. Read row by
// row, every component would have the wrong sign: this pins the matrix convention.
TEST_F(Qtm6d, TheVerifiedRowAgreesWithItsEulerAngles) {
  const std::string row =
      "1\t0.00000\t-194.91974\t2.24150\t0.99661\t-0.65630\t0.09391\t0.05772\t4.98536\t1.00000\t0.00099\t-0.00165\t-0.00101"
      "\t0.99993\t-0.01145\t0.00164\t0.01145\t0.99993\t\r\n";
  const std::string p = write("M510A_6D.tsv", std::string(kHead) + row + "2\t0.01000\t" + row.substr(row.find('\t', 2) + 1));
  EXPECT_TRUE(looks_like_qtm_tsv(p));
  EXPECT_TRUE(qtm_tsv_is_6d(p));
  EXPECT_EQ(qtm_6d_bodies(p), std::vector<std::string>{"PSVH"});
  std::string note;
  const OrientationSeries o = read_qtm_6d_tsv(p, {}, &note);
  ASSERT_EQ(o.size(), 2u);
  EXPECT_NEAR(o.time_s[1], 0.01, 1e-12);
  const Vector3d v = so3_log(o.q_world_marker[0]) * 180.0 / M_PI;
  EXPECT_NEAR(v.x(), -0.65630, 0.01);
  EXPECT_NEAR(v.y(), 0.09391, 0.01);
  EXPECT_NEAR(v.z(), 0.05772, 0.01);
  EXPECT_NE(note.find("rigid body PSVH of 1"), std::string::npos) << note;
  // Through the dispatcher: the 6D export is an orientation stream.
  const OpticalRecording rec = load_optical(p, {}).optical;
  EXPECT_EQ(rec.kind, OpticalRecording::Kind::orientation);
  // --invert-quaternions is applied by the dispatcher, for this format as for the others.
  ReadOptions inverted;
  inverted.invert_quaternions = true;
  const LoadedOptical inv = load_optical(p, inverted);
  EXPECT_TRUE(test::same_rotation(inv.optical.orientation.q_world_marker[0], o.q_world_marker[0].conjugate(), 1e-12));
  EXPECT_NE(inv.description.find("conjugated (--invert-quaternions)"), std::string::npos) << inv.description;
  test::expect_input_error([&] { read_qtm_tsv(p, {}, &note); }, {"6D (rigid body) export"});
}

TEST_F(Qtm6d, BodiesAreChosenUntrackedFramesMissingAndBadMatricesNamed) {
  const std::string head =
      "NO_OF_FRAMES\t3\nNO_OF_BODIES\t2\nFREQUENCY\t50\nDATA_INCLUDED\t6D\nBODY_NAMES\tA\tB\t\n"
      "Frame\tTime\tA X\tY\tZ\tRoll\tPitch\tYaw\tResidual\tRot[0]\tRot[1]\tRot[2]\tRot[3]\tRot[4]\tRot[5]\tRot[6]\tRot[7]\tRot[8]"
      "\tB X\tY\tZ\tRoll\tPitch\tYaw\tResidual\tRot[0]\tRot[1]\tRot[2]\tRot[3]\tRot[4]\tRot[5]\tRot[6]\tRot[7]\tRot[8]\t\n";
  const std::string id = "\t1\t0\t0\t0\t1\t0\t0\t0\t1";
  const std::string z90 = "\t0\t1\t0\t-1\t0\t0\t0\t0\t1";  // columns: x -> y, y -> -x
  const std::string pose = "\t1\t2\t3\t0\t0\t0\t0.5";
  const std::string none = "\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN\tNaN";
  const std::string p = write("two_6D.tsv", head + "1\t0.00" + pose + id + pose + z90 + "\n" + "2\t0.02" + pose + id + none +
                                                 "\n" + "3\t0.04" + pose + id + pose + "\t0\t0\t0\t0\t0\t0\t0\t0\t0\n");
  std::string note;
  test::expect_input_error([&] { read_qtm_6d_tsv(p, {}, &note); }, {"2 rigid bodies (A, B)", "--rigid-body"});
  ReadOptions o;
  o.rigid_body = "C";
  test::expect_input_error([&] { read_qtm_6d_tsv(p, o, &note); }, {"no rigid body 'C'", "A, B"});
  o.rigid_body = "B";
  const OrientationSeries b = read_qtm_6d_tsv(p, o, &note);
  ASSERT_EQ(b.size(), 3u);
  // z90's columns are the images of x and y: a +90 deg turn about z, q = [cos 45, 0, 0, sin 45].
  EXPECT_TRUE(test::same_rotation(b.q_world_marker[0], quat_from_wxyz(M_SQRT1_2, 0, 0, M_SQRT1_2), 1e-9));
  EXPECT_TRUE(is_missing(b.q_world_marker[1]));  // NaN
  EXPECT_TRUE(is_missing(b.q_world_marker[2]));  // all-zero matrix
  EXPECT_NE(note.find("2 frames not tracked"), std::string::npos) << note;
  // Two bodies of one name are A and A_2, each read from its own columns.
  std::string dup = head;
  dup.replace(dup.find("BODY_NAMES\tA\tB"), 14, "BODY_NAMES\tA\tA");
  dup.replace(dup.find("\tB X"), 4, "\tA X");
  const std::string pd = write("dup_6D.tsv", dup + "1\t0.00" + pose + id + pose + z90 + "\n");
  EXPECT_EQ(qtm_6d_bodies(pd), (std::vector<std::string>{"A", "A_2"}));
  o.rigid_body = "A_2";
  EXPECT_TRUE(test::same_rotation(read_qtm_6d_tsv(pd, o, &note).q_world_marker[0], b.q_world_marker[0], 1e-12));
  o.rigid_body = "A";
  EXPECT_TRUE(test::same_rotation(read_qtm_6d_tsv(pd, o, &note).q_world_marker[0], Quaterniond::Identity(), 1e-12));
  EXPECT_TRUE(test::same_rotation(read_qtm_6d_tsv(p, o, &note).q_world_marker[2], Quaterniond::Identity(), 1e-12));
  // info reports every body.
  const std::string info = describe_file(p);
  EXPECT_NE(info.find("rigid body A of 2"), std::string::npos) << info;
  EXPECT_NE(info.find("rigid body B of 2"), std::string::npos) << info;
  EXPECT_NE(info.find("2 samples not tracked"), std::string::npos) << info;
  // A matrix that is no rotation (a reflection; a scaled one), a bad cell, a short row.
  o.rigid_body.clear();
  const std::string one = "NO_OF_FRAMES\t1\nFREQUENCY\t50\nDATA_INCLUDED\t6D\nBODY_NAMES\tA\n";
  test::expect_input_error([&] { read_qtm_6d_tsv(write("r.tsv", one + "1\t0" + pose + "\t-1\t0\t0\t0\t1\t0\t0\t0\t1\n"), o, &note); },
                           {"r.tsv:5:", "column 10", "not a rotation matrix"});
  test::expect_input_error([&] { read_qtm_6d_tsv(write("s.tsv", one + "1\t0" + pose + "\t1.1\t0\t0\t0\t1\t0\t0\t0\t1\n"), o, &note); },
                           {"s.tsv:5:", "not a rotation matrix"});
  test::expect_input_error([&] { read_qtm_6d_tsv(write("c.tsv", one + "1\t0" + pose + "\t1\t0\t0\t0\t1\tx\t0\t0\t1\n"), o, &note); },
                           {"c.tsv:5:", "column 15", "expected a number"});
  test::expect_input_error([&] { read_qtm_6d_tsv(write("h.tsv", one + "1\t0" + pose + "\t1\t0\n"), o, &note); },
                           {"h.tsv:5:", "16 per rigid body"});
}

// A simulated recording written as QTM would (rounded to 5 decimals) is calibrated from it.
TEST_F(Qtm6d, SimulatedExportCalibratesToTheTruth) {
  SimulationOptions s;
  s.seed = 606;
  s.duration_s = 40.0;
  s.optical_rate_hz = 100.0;
  s.time_offset_s = 0.25;
  const SimulatedRecording rec = simulate(s);
  std::string text = "FILE_VERSION\t2.0.0\nNO_OF_FRAMES\t" + std::to_string(rec.orientation.size()) +
                     "\nNO_OF_BODIES\t1\nFREQUENCY\t100\nDATA_INCLUDED\t6D\nBODY_NAMES\tcluster\n"
                     "Frame\tTime\tcluster X\tY\tZ\tRoll\tPitch\tYaw\tResidual\tRot[0]\tRot[1]\tRot[2]\tRot[3]\tRot[4]\tRot[5]"
                     "\tRot[6]\tRot[7]\tRot[8]\t\n";
  char buf[64];
  for (std::size_t i = 0; i < rec.orientation.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%zu\t%.5f\t0\t0\t0\t0\t0\t0\t0.3", i + 1, rec.orientation.time_s[i]);
    text += buf;
    const Matrix3d r = rec.orientation.q_world_marker[i].toRotationMatrix();
    for (int k = 0; k < 9; ++k) {
      std::snprintf(buf, sizeof buf, "\t%.5f", r(k % 3, k / 3));
      text += buf;
    }
    text += "\t\n";
  }
  std::string note;
  const OpticalRecording o = load_optical(write("sim_6D.tsv", text), {}).optical;
  ASSERT_EQ(o.kind, OpticalRecording::Kind::orientation);
  ASSERT_EQ(o.orientation.size(), rec.orientation.size());
  for (std::size_t i = 0; i < o.orientation.size(); i += 97) {
    EXPECT_TRUE(test::same_rotation(o.orientation.q_world_marker[i], rec.orientation.q_world_marker[i], 2e-5)) << i;
  }
  const CalibrationResult r = calibrate(rec.imu, o.orientation, {});
  ASSERT_TRUE(r.usable) << r.status << ": " << r.message;
  EXPECT_TRUE(test::same_rotation(r.q_marker_imu, rec.truth.q_marker_imu, 0.02 * M_PI / 180.0));
  // The Time column starts at 0 in the file; the offset is the simulator's, shifted by its first frame.
  EXPECT_NEAR(r.time_offset_s, rec.truth.time_offset_s - rec.orientation.time_s.front(), 1e-3);
}

}  // namespace
}  // namespace imualign
