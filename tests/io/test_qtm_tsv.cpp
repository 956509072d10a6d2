// Qualisys QTM TSV readers (3D markers and 6DOF rigid bodies), against the values of
// ../shared/data/optical_exports/SOURCES.md and simulated exports.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "imualign/errors.h"
#include "imualign/io/load.h"
#include <cstdio>

#include "imualign/calibrate.h"
#include "simulate.h"
#include "io/qtm_tsv.h"
#include "test_util.h"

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
