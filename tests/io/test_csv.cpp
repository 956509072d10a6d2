// The generic CSV: round trips and every kind of bad input, with file, row and column named.
#include "io/csv.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "imualign/errors.h"
#include "simulate.h"
#include "test_util.h"

namespace imualign {
namespace {

class Csv : public test::TempDirTest {
 protected:
  template <class F>
  void expect_error(F&& f, const std::vector<std::string>& fragments) {
    test::expect_input_error(std::forward<F>(f), fragments);
  }
};

TEST_F(Csv, ImuRoundTripIsExact) {
  SimulationOptions s;
  s.duration_s = 0.5;
  const SimulatedRecording rec = simulate(s);
  const std::string p = (dir_ / "imu.csv").string();
  write_imu_csv(p, rec.imu);
  const ImuSeries back = read_imu_csv(p);
  ASSERT_EQ(back.size(), rec.imu.size());
  for (std::size_t k = 0; k < back.size(); ++k) {
    EXPECT_EQ(back.time_s[k], rec.imu.time_s[k]);
    EXPECT_EQ(back.gyro_imu_rad_s[k], rec.imu.gyro_imu_rad_s[k]);
  }
}

// What calibrate reads (ReadOptions::gyro_only): time and gyro. An accelerometer column it does not
// use is neither parsed nor checked; read in full, the same file names the bad cell.
TEST_F(Csv, GyroOnlyLeavesTheOtherStreamsUnread) {
  const std::string p = (dir_ / "imu.csv").string();
  {
    std::ofstream f(p);
    f << "time,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n0,0.1,0.2,0.3,0,0,9.81\n0.01,0.1,0.2,0.3,x,0,9.81\n";
  }
  ReadOptions gyro;
  gyro.gyro_only = true;
  const ImuSeries imu = read_imu_csv(p, gyro);
  ASSERT_EQ(imu.size(), 2u);
  EXPECT_TRUE(imu.acc_imu_m_s2.empty());
  EXPECT_EQ(imu.gyro_imu_rad_s[1], Vector3d(0.1, 0.2, 0.3));
  expect_error([&] { read_imu_csv(p); }, {"imu.csv", ":3", "acc_x"});
}

TEST_F(Csv, MarkerAndOrientationRoundTripsKeepNaN) {
  SimulationOptions s;
  s.duration_s = 0.2;
  SimulatedRecording rec = simulate(s);
  rec.markers.positions_world_m[5].setConstant(std::numeric_limits<double>::quiet_NaN());
  rec.orientation.q_world_marker[3] = missing_quat();
  const std::string pm = (dir_ / "m.csv").string(), po = (dir_ / "o.csv").string();
  write_markers_csv(pm, rec.markers);
  write_orientation_csv(po, rec.orientation);
  const OpticalRecording m = read_optical_csv(pm);
  ASSERT_EQ(m.kind, OpticalRecording::Kind::markers);
  EXPECT_EQ(m.markers.labels, rec.markers.labels);
  EXPECT_FALSE(m.markers.positions_world_m[5].allFinite());
  EXPECT_EQ(m.markers.positions_world_m[6], rec.markers.positions_world_m[6]);
  const OpticalRecording o = read_optical_csv(po);
  ASSERT_EQ(o.kind, OpticalRecording::Kind::orientation);
  EXPECT_TRUE(is_missing(o.orientation.q_world_marker[3]));
  EXPECT_TRUE(test::same_rotation(o.orientation.q_world_marker[4], rec.orientation.q_world_marker[4], 1e-15));
}

TEST_F(Csv, CommentsFreeColumnOrderUnitsAndOrder) {
  const std::string imu = write("imu.csv", "# exported by X\n# more\ngyr_z,time,gyr_x,gyr_y\n180,0.0,90,0\n,0.01,nan,0\n");
  ReadOptions o;
  o.gyro_unit = GyroUnit::deg_s;
  const ImuSeries s = read_imu_csv(imu, o);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_NEAR(s.gyro_imu_rad_s[0].x(), M_PI / 2, 1e-15);
  EXPECT_NEAR(s.gyro_imu_rad_s[0].z(), M_PI, 1e-15);
  EXPECT_FALSE(s.gyro_imu_rad_s[1].allFinite());
  const std::string q = write("q.csv", "time,qw,qx,qy,qz\n0,0.1,0.2,0.3,0.9273618495495703\n");
  o.quat_order = QuatOrder::xyzw;  // the columns hold x, y, z, w
  const auto rec = read_optical_csv(q, o);
  EXPECT_NEAR(rec.orientation.q_world_marker[0].w(), 0.9273618495495703, 1e-15);
  EXPECT_NEAR(rec.orientation.q_world_marker[0].x(), 0.1, 1e-15);
  const std::string mm = write("mm.csv", "time,A_x,A_y,A_z,B_x,B_y,B_z,C_x,C_y,C_z\n0,1000,0,0,0,1000,0,0,0,1000\n");
  o.marker_unit = LengthUnit::mm;
  o.marker_labels = {"C", "A", "B"};
  const auto m = read_optical_csv(mm, o);
  EXPECT_EQ(m.markers.labels, (std::vector<std::string>{"C", "A", "B"}));
  EXPECT_NEAR(m.markers.at(0, 0).z(), 1.0, 1e-15);
}

TEST_F(Csv, TheHeaderSaysWhichStreamAFileHolds) {
  const std::string imu = write("i.csv", "# units: s, rad/s\n\n time , gyr_x,gyr_y,gyr_z\n0,1,2,3\n");
  EXPECT_EQ(csv_column_names(imu), (std::vector<std::string>{"time", "gyr_x", "gyr_y", "gyr_z"}));
  EXPECT_TRUE(csv_is_imu(imu));
  EXPECT_FALSE(csv_is_imu(write("o.csv", "time,qw,qx,qy,qz\n0,1,0,0,0\n")));
  EXPECT_FALSE(csv_is_imu(write("two.csv", "time,gyr_x,gyr_y\n0,1,2\n")));
  EXPECT_TRUE(csv_column_names(write("none.csv", "# only a comment\n")).empty());
  EXPECT_THROW(csv_column_names((dir_ / "missing.csv").string()), InputError);
}

TEST_F(Csv, FileNotFound) {
  expect_error([&] { read_imu_csv((dir_ / "nope.csv").string()); }, {"nope.csv", "cannot open"});
}

TEST_F(Csv, EmptyFile) {
  const std::string p = write("empty.csv", "");
  expect_error([&] { read_imu_csv(p); }, {"empty.csv", "empty"});
  const std::string h = write("header_only.csv", "time,gyr_x,gyr_y,gyr_z\n");
  expect_error([&] { read_imu_csv(h); }, {"header_only.csv", "no data rows"});
}

TEST_F(Csv, MissingColumnNamesItAndTheHeader) {
  const std::string p = write("imu.csv", "time,gyr_x,gyr_z\n0,1,2\n");
  expect_error([&] { read_imu_csv(p); }, {"imu.csv:1", "missing column 'gyr_y'", "time,gyr_x,gyr_z"});
}

TEST_F(Csv, NonNumericFieldNamesRowAndColumn) {
  const std::string p = write("imu.csv", "# c\ntime,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.01,1,abc,3\n");
  expect_error([&] { read_imu_csv(p); }, {"imu.csv:4", "column 3", "gyr_y", "'abc'"});
}

TEST_F(Csv, TimeNotIncreasing) {
  const std::string p = write("imu.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.02,1,2,3\n0.01,1,2,3\n");
  expect_error([&] { read_imu_csv(p); }, {"imu.csv:4", "column 1", "not strictly increasing"});
  const std::string q = write("opt.csv", "time,qw,qx,qy,qz\n0,1,0,0,0\n0,1,0,0,0\n");
  expect_error([&] { read_optical_csv(q); }, {"opt.csv:3", "not strictly increasing"});
}

TEST_F(Csv, NonUnitQuaternion) {
  const std::string p = write("opt.csv", "time,qx,qy,qz,qw\n0,0,0,0,1\n0.01,0.5,0.5,0.5,0.1\n");
  expect_error([&] { read_optical_csv(p); }, {"opt.csv:3", "column 5", "unit quaternion"});
}

TEST_F(Csv, RaggedRowAndUnknownLayout) {
  const std::string p = write("imu.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2\n");
  expect_error([&] { read_imu_csv(p); }, {"imu.csv:2", "expected 4 fields"});
  const std::string q = write("opt.csv", "time,a,b\n0,1,2\n");
  expect_error([&] { read_optical_csv(q); }, {"opt.csv:1", "qw,qx,qy,qz", "LABEL_x"});
  const std::string m = write("m.csv", "time,A_x,A_y,A_z,B_x,B_y,B_z,C_x,C_y,C_z\n0,0,0,0,1,0,0,0,1,0\n");
  ReadOptions o;
  o.marker_labels = {"A", "B", "Q"};
  expect_error([&] { read_optical_csv(m, o); }, {"no marker 'Q'", "A, B, C"});
}

// A CSV large enough to be parsed in several chunks (4 MB each at least): about 12 MB.
std::string large_imu_csv(std::size_t rows, const std::string& line_end = "\n") {
  std::string s = "# large\ntime,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z" + line_end;
  char buf[256];
  for (std::size_t k = 0; k < rows; ++k) {
    const double t = 0.001 * static_cast<double>(k);
    std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g,%.17g,%.6f,%.6f,%.6f", t, std::sin(t), std::cos(3 * t), 1e-3 * t,
                  9.81 + t, -t, 0.5);
    s += buf;
    s += line_end;
  }
  return s;
}

TEST_F(Csv, ChunkedParsingGivesTheSameSeriesForAnyThreadCount) {
  for (const std::string end : {"\n", "\r\n"}) {
    const std::string text = large_imu_csv(120000, end);
    ASSERT_GT(text.size(), std::size_t{9} << 20);
    ReadOptions one, two, four;
    one.threads = 1;
    two.threads = 2;
    four.threads = 4;
    const ImuSeries a = read_imu_csv_text("big.csv", text, one);
    const ImuSeries b = read_imu_csv_text("big.csv", text, two);
    const ImuSeries c = read_imu_csv_text("big.csv", text, four);
    ASSERT_EQ(a.size(), 120000u);
    ASSERT_EQ(b.size(), a.size());
    ASSERT_EQ(c.size(), a.size());
    EXPECT_TRUE(a.time_s == b.time_s && a.time_s == c.time_s);
    EXPECT_TRUE(a.gyro_imu_rad_s == b.gyro_imu_rad_s && a.gyro_imu_rad_s == c.gyro_imu_rad_s);
    EXPECT_TRUE(a.acc_imu_m_s2 == b.acc_imu_m_s2 && a.acc_imu_m_s2 == c.acc_imu_m_s2);
    // Each value is the one written (the digits round-trip), at the start, the chunk seams and the end.
    for (std::size_t k : {std::size_t{0}, std::size_t{59999}, std::size_t{60000}, std::size_t{119999}}) {
      const double t = 0.001 * static_cast<double>(k);
      EXPECT_EQ(b.time_s[k], t);
      EXPECT_EQ(b.gyro_imu_rad_s[k].x(), std::sin(t));
      EXPECT_EQ(b.gyro_imu_rad_s[k].y(), std::cos(3 * t));
    }
  }
  // Blank and comment lines in the first and the last chunk (each chunk writes into a stretch
  // sized by its lines, closed up afterwards), and a last row without its newline.
  std::string text = large_imu_csv(120000);
  text.pop_back();
  text.insert(text.find('\n', text.size() / 10) + 1, "\n# a note\n\n");
  text.insert(text.find('\n', text.size() * 9 / 10) + 1, "# another\n");
  for (unsigned threads : {1u, 2u, 4u}) {
    ReadOptions o;
    o.threads = threads;
    const ImuSeries s = read_imu_csv_text("big.csv", text, o);
    ASSERT_EQ(s.size(), 120000u) << threads << " threads";
    for (std::size_t k : {std::size_t{0}, std::size_t{13000}, std::size_t{60000}, std::size_t{110000}, std::size_t{119999}}) {
      EXPECT_EQ(s.time_s[k], 0.001 * static_cast<double>(k)) << threads << " threads, row " << k;
      EXPECT_EQ(s.gyro_imu_rad_s[k].x(), std::sin(0.001 * static_cast<double>(k))) << threads << " threads, row " << k;
    }
  }
}

// A file that ends in its header line (no newline, no data): the data would start past the end
// of the text. Found by the fuzzer when the chunks began to count their lines.
TEST_F(Csv, AHeaderAsTheLastLineIsNoDataNotAnOverrun) {
  for (const std::string text : {"# a comment\ntime,gyr_x,gyr_y,gyr_z", "time,gyr_x,gyr_y,gyr_z\n"}) {
    expect_error([&] { read_imu_csv_text("short.csv", text); }, {"short.csv", "no data rows after the header"});
  }
}

TEST_F(Csv, AnErrorInALaterChunkNamesItsLineForAnyThreadCount) {
  std::string text = large_imu_csv(120000);
  // Row 100000 (line 102: a comment and the header come first) gets a bad value; a blank
  // line and a comment among the data rows before it shift every later line by two.
  const std::size_t row = 100000;
  std::size_t at = 0;
  for (std::size_t line = 1; line < row + 2; ++line) at = text.find('\n', at) + 1;
  const std::size_t comma = text.find(',', text.find(',', at) + 1);
  text.replace(comma + 1, 1, "x");
  const std::size_t early = text.find('\n', text.size() / 10) + 1;
  text.insert(early, "\n# a note\n");
  for (unsigned threads : {1u, 2u, 3u}) {
    ReadOptions o;
    o.threads = threads;
    expect_error([&] { read_imu_csv_text("big.csv", text, o); }, {"big.csv:" + std::to_string(row + 2 + 2), "column 3", "gyr_y"});
  }
  // A time going backwards in the last chunk, and a value beyond any gyro: each names its line.
  std::string back = large_imu_csv(120000);
  const std::size_t last = back.rfind('\n', back.size() - 2) + 1;
  back.replace(last, back.find(',', last) - last, "1");
  for (unsigned threads : {1u, 2u}) {
    ReadOptions o;
    o.threads = threads;
    expect_error([&] { read_imu_csv_text("big.csv", back, o); }, {"big.csv:120002", "not strictly increasing"});
  }
}

// Files are read piece by piece (pread) on each chunk's thread. In tiny pieces and chunks, on one
// to three threads, a file gives the series its text gives at once: lines split by a piece's end,
// lines longer than a piece, blank and comment lines at the seams, CRLF, a last row without its
// newline, and the line an error names.
TEST_F(Csv, PiecesAndChunksOfAFileGiveTheSeriesOfItsText) {
  std::string text = large_imu_csv(3000, "\r\n");
  text.insert(text.find('\n', 9000) + 1, "\r\n# a note\r\n\r\n");
  text.insert(text.find('\n', text.size() - 500) + 1, "# another\r\n");
  text.resize(text.size() - 2);  // the last row without its line end
  const std::string p = write("imu.csv", text);
  const ImuSeries whole = read_imu_csv_text("imu.csv", text);
  ASSERT_EQ(whole.size(), 3000u);
  for (std::size_t piece : {std::size_t{7}, std::size_t{100}, std::size_t{4096}, std::size_t{1} << 20}) {
    for (unsigned threads : {1u, 2u, 3u}) {
      io::CsvTuning tuning;
      tuning.piece_bytes = piece;
      tuning.min_chunk_bytes = 20000;
      ReadOptions o;
      o.threads = threads;
      const ImuSeries s = read_imu_csv(p, o, tuning);
      EXPECT_TRUE(s.time_s == whole.time_s && s.gyro_imu_rad_s == whole.gyro_imu_rad_s &&
                  s.acc_imu_m_s2 == whole.acc_imu_m_s2)
          << piece << "-byte pieces, " << threads << " threads";
      tuning.text_by_offset = true;
      const ImuSeries m = read_imu_csv_text("imu.csv", text, o, tuning);
      EXPECT_TRUE(m.time_s == whole.time_s && m.gyro_imu_rad_s == whole.gyro_imu_rad_s);
    }
  }
  // An error after the seams names its line: row 2500 is line 2506 (a comment, the header and
  // three lines inserted before it).
  std::string bad = text;
  std::size_t at = 0;
  for (int line = 1; line < 2506; ++line) at = bad.find('\n', at) + 1;
  bad.replace(bad.find(',', at) + 1, 1, "x");
  const std::string q = write("bad.csv", bad);
  for (unsigned threads : {1u, 3u}) {
    io::CsvTuning tuning;
    tuning.piece_bytes = 7;
    tuning.min_chunk_bytes = 20000;
    ReadOptions o;
    o.threads = threads;
    expect_error([&] { read_imu_csv(q, o, tuning); }, {"bad.csv:2506", "column 2", "gyr_x"});
  }
  // Markers, in pieces on two threads.
  SimulationOptions sim;
  sim.duration_s = 2.0;
  const SimulatedRecording rec = simulate(sim);
  const std::string m = (dir_ / "markers.csv").string();
  write_markers_csv(m, rec.markers);
  io::CsvTuning tuning;
  tuning.piece_bytes = 100;
  tuning.min_chunk_bytes = 1000;
  ReadOptions two;
  two.threads = 2;
  const OpticalRecording a = read_optical_csv(m), b = read_optical_csv(m, two, tuning);
  ASSERT_EQ(a.markers.time_s.size(), rec.markers.time_s.size());
  EXPECT_TRUE(a.markers.time_s == b.markers.time_s);
  EXPECT_EQ(a.markers.positions_world_m.size(), b.markers.positions_world_m.size());
  for (std::size_t i = 0; i < a.markers.positions_world_m.size(); ++i) {
    ASSERT_TRUE(a.markers.positions_world_m[i] == b.markers.positions_world_m[i] ||
                (a.markers.positions_world_m[i].hasNaN() && b.markers.positions_world_m[i].hasNaN())) << i;
  }
}

// The header is found in the file's head, read from 64 KiB on and four times more as needed: a
// header after 100 KiB of comments, and (with ';' between the cells) the first data row that
// says whether commas are decimal points after 300 KiB of them.
TEST_F(Csv, AHeaderOrFirstRowFarIntoTheFileIsFound) {
  const std::string comments = [] {
    std::string c;
    while (c.size() < (std::size_t{100} << 10)) c += "# a long preamble, as some exporters write\n";
    return c;
  }();
  const std::string p = write("far.csv", comments + "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.01,1,2,3.5\n");
  const ImuSeries s = read_imu_csv(p);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.gyro_imu_rad_s[1].z(), 3.5);
  expect_error([&] { read_imu_csv(write("none.csv", comments)); }, {"none.csv", "no header row"});
  const std::string q = write("semi.csv", "time;gyr_x;gyr_y;gyr_z\n" + comments + comments + comments + "0;1,5;2;3\n0,01;1;2;3\n");
  const ImuSeries d = read_imu_csv(q);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d.gyro_imu_rad_s[0].x(), 1.5);
  EXPECT_EQ(d.time_s[1], 0.01);
}

// The series are sized by what the chunks' bytes can hold, not by their lines alone: a 1 MB file
// of blank lines between two rows of 9001 columns asked for 72 GB (found by a hostile tester).
// And a file whose lines end in '\r' alone is named for it, not read as one long header.
TEST_F(Csv, BlankLinesDoNotSizeTheSeriesAndOldMacLineEndsAreNamed) {
  std::string header = "time", row = "0", last = "0.005";
  for (int j = 0; j < 3000; ++j) {
    for (const char* axis : {"_x", "_y", "_z"}) header += ",M" + std::to_string(j) + axis, row += ",0.1", last += ",0.2";
  }
  const std::string p = write("wide.csv", header + "\n" + row + "\n" + std::string(1000000, '\n') + last + "\n");
  for (unsigned threads : {1u, 2u}) {
    io::CsvTuning tuning;
    tuning.min_chunk_bytes = 100000;
    ReadOptions o;
    o.threads = threads;
    const OpticalRecording r = read_optical_csv(p, o, tuning);
    ASSERT_EQ(r.markers.time_s.size(), 2u);
    EXPECT_EQ(r.markers.positions_world_m.size(), 2u * 3000u);
    EXPECT_EQ(r.markers.positions_world_m.back().z(), 0.2);
  }
  expect_error([&] { read_imu_csv(write("mac.csv", "time,gyr_x,gyr_y,gyr_z\r0,1,2,3\r0.001,1,2,3\r")); },
               {"mac.csv:1", "carriage return alone"});
}

TEST_F(Csv, TheFirstProblemInFileOrderIsTheOneReported) {
  // Row 3's time goes back, row 4 holds a gyro value beyond any sensor: row 3 is named.
  const std::string p = write("imu.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.02,1,2,3\n0.01,1,2,3\n0.03,1e6,2,3\n");
  expect_error([&] { read_imu_csv(p); }, {"imu.csv:4", "not strictly increasing"});
  const std::string q = write("imu2.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.02,1,1e6,3\n0.01,1,2,3\n");
  expect_error([&] { read_imu_csv(q); }, {"imu2.csv:3", "column 3", "beyond any gyro"});
  // A time going back before a cell that is no number (found by a hostile tester: the cell was
  // named), also with the two in different chunks on two threads; and the cell alone.
  const std::string r = write("imu3.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.02,1,2,3\n0.01,1,2,3\n0.03,x,2,3\n");
  expect_error([&] { read_imu_csv(r); }, {"imu3.csv:4", "not strictly increasing"});
  std::string text = large_imu_csv(3000);
  std::size_t at = 0;
  for (int line = 1; line < 2802; ++line) at = text.find('\n', at) + 1;  // the start of line 2802
  text.replace(text.find(',', at) + 1, 1, "x");
  const std::string clean = write("late.csv", text);
  at = 0;
  for (int line = 1; line < 102; ++line) at = text.find('\n', at) + 1;  // the start of line 102
  text.replace(at, text.find(',', at) - at, "0.05");
  const std::string both = write("both.csv", text);
  for (unsigned threads : {1u, 2u}) {
    io::CsvTuning tuning;
    tuning.min_chunk_bytes = 20000;
    ReadOptions o;
    o.threads = threads;
    expect_error([&] { read_imu_csv(both, o, tuning); }, {"both.csv:102", "not strictly increasing"});
    expect_error([&] { read_imu_csv(clean, o, tuning); }, {"late.csv:2802", "column 2", "gyr_x"});
  }
}

}  // namespace
}  // namespace imualign
