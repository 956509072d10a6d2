// Vicon Nexus CSV reader: the same trial as ezc3d's Vicon.c3d (../shared/data SOURCES.md), read
// from both files, agrees to the CSV's rounding.
#include <filesystem>
#include <string>

#include "imualign/errors.h"
#include "io/c3d.h"
#include "io/nexus_csv.h"
#include "test_util.h"

namespace imualign {
namespace {

namespace fs = std::filesystem;
const std::string kC3d = std::string(IMUALIGN_SHARED_DATA) + "/c3d/";

TEST(NexusCsv, TheSameTrialAsViconC3dAgrees) {
  const std::string csv = std::string(IMUALIGN_SHARED_DATA) + "/optical_exports/vicon_nexus_csv/markers.csv";
  if (!fs::exists(csv)) GTEST_SKIP() << "no " << csv;
  EXPECT_TRUE(looks_like_nexus_csv(csv));
  std::string note;
  const MarkerSeries n = read_nexus_trajectories(csv, {}, &note);
  const C3dFile c = read_c3d(kC3d + "ezc3d/Vicon.c3d");
  ASSERT_EQ(n.labels, c.markers.labels);
  ASSERT_EQ(n.frames(), c.markers.frames());
  EXPECT_EQ(n.frames(), 580u);
  std::size_t missing = 0;
  for (std::size_t i = 0; i < n.positions_world_m.size(); ++i) {
    const Vector3d& a = n.positions_world_m[i];
    const Vector3d& b = c.markers.positions_world_m[i];
    ASSERT_EQ(a.allFinite(), b.allFinite()) << i;
    if (!a.allFinite()) {
      ++missing;
      continue;
    }
    ASSERT_LT((a - b).cwiseAbs().maxCoeff(), 1e-5) << i;  // 0.01 mm: the CSV is rounded
  }
  EXPECT_EQ(missing, 305u);
  EXPECT_NEAR(n.time_s[1], 0.01, 1e-12);
  EXPECT_NE(note.find("51 markers at 100 Hz"), std::string::npos) << note;
}

}  // namespace
}  // namespace imualign
