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
