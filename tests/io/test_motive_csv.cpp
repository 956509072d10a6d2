// OptiTrack Motive CSV reader, against the values of ../shared/data/optical_exports/SOURCES.md.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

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

// The rigid body's origin (Position X, Y, Z), read where asked (ReadOptions::optical_positions):
// the accelerations of orientation input for the accelerometer (docs/math.md Eq. 63).
TEST(MotiveCsv, RigidBodyPositionIsTheOrigin) {
  if (!std::filesystem::exists(kMotive)) GTEST_SKIP() << "no " << kMotive;
  std::string note;
  EXPECT_TRUE(read_motive_csv(kMotive, {}, &note).orientation.origin_world_m.empty());
  ReadOptions o;
  o.optical_positions = true;
  const OpticalRecording r = read_motive_csv(kMotive, o, &note);
  ASSERT_EQ(r.orientation.origin_world_m.size(), r.orientation.size());
  EXPECT_NEAR(r.orientation.origin_world_m[0].x(), 0.060002, 1e-12);
  EXPECT_NEAR(r.orientation.origin_world_m[0].y(), 0.019150, 1e-12);
  EXPECT_NEAR(r.orientation.origin_world_m[0].z(), 0.076611, 1e-12);
  EXPECT_NO_THROW(check_series(r.orientation));
}

}  // namespace imualign
