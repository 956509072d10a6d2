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
