// The C3D reader against real files from many vendors (../shared/data/c3d, SOURCES.md there),
// malformed and truncated files, and a synthesized recording longer than 65535 frames.
#include "io/c3d.h"

#include <algorithm>
#include <cstring>
#include <set>
#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "imualign/errors.h"
#include "c3d_writer.h"
#include "test_util.h"

namespace imualign {
namespace {

namespace fs = std::filesystem;
const std::string kC3d = std::string(IMUALIGN_SHARED_DATA) + "/c3d/";

std::string strip_nul(std::string s) {
  s.erase(std::remove(s.begin(), s.end(), '\0'), s.end());
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

#define REQUIRE_DATA()                                                                  \
  if (!fs::exists(kC3d + "SOURCES.md")) GTEST_SKIP() << "no " << kC3d << " (../shared/data is not here)"

TEST(C3d, ConformanceWithTheExpectedValuesOfEveryFile) {
  REQUIRE_DATA();
  std::ifstream in(kC3d + "expected_computed_scratch.json");
  nlohmann::json expected;
  in >> expected;
  ASSERT_GE(expected.size(), 50u);
  for (const auto& [name, e] : expected.items()) {
    SCOPED_TRACE(name);
    C3dReadOptions with_analog;
    with_analog.analog = true;
    const C3dFile f = read_c3d(kC3d + name, with_analog);
    EXPECT_EQ(f.points, e["points_used"].get<int>());
    if (e.contains("analog_used") && e["analog_used"].get<int>() > 0) {
      EXPECT_EQ(f.analog_channels, e["analog_used"].get<int>());
      ASSERT_EQ(f.analog.size(), static_cast<std::size_t>(f.analog_channels));
      if (e.contains("analog_total_samples_per_channel")) {
        EXPECT_EQ(f.analog[0].size(), e["analog_total_samples_per_channel"].get<std::size_t>());
      }
      if (e.contains("analog_rate")) {
        EXPECT_NEAR(f.analog_rate_hz, e["analog_rate"].get<double>(), 1e-3);
      }
      if (e.contains("first_analog_label")) {
        EXPECT_EQ(f.analog_labels.front(), strip_nul(e["first_analog_label"].get<std::string>()));
      }
      if (e.contains("analog0_sample0_scaled") && !f.analog[0].empty()) {
        double want = e["analog0_sample0_scaled"].get<double>();
        // The expected values take ANALOG:OFFSET as signed. With ANALOG:FORMAT UNSIGNED the
        // offsets are unsigned 16-bit numbers (-32768 stored = 32768) as BTK reads them: the
        // two differ by 65536 x SCALE. (Unsigned is the physical one: btk/parameterOverflow's
        // unloaded force plate reads 1.4 N, not -742 N.)
        const auto fmt = f.parameters.find("ANALOG:FORMAT");
        const auto off = f.parameters.find("ANALOG:OFFSET");
        if (fmt != f.parameters.end() && !fmt->second.strings.empty() && fmt->second.strings[0] == "UNSIGNED" &&
            off != f.parameters.end() && off->second.numbers[0] < 0) {
          want -= 65536.0 * f.parameters.at("ANALOG:SCALE").numbers[0] * f.parameters.at("ANALOG:GEN_SCALE").numbers[0];
        }
        EXPECT_NEAR(f.analog[0][0], want, 1e-5 * std::abs(want) + 1e-5);
      }
    }
    EXPECT_EQ(f.frames, e["frames_in_data_section"].get<std::size_t>());
    EXPECT_NEAR(f.point_rate_hz, e["point_rate"].get<double>(), 1e-3);
    EXPECT_EQ(f.processor, e["processor"].get<std::string>());
    EXPECT_EQ(f.float_storage, e["storage"].get<std::string>() == "float");
    // The header's data start block is where the frames begin (a reader that took another block
    // would read garbage that the frame counts above need not catch).
    ASSERT_TRUE(e.contains("header_data_start_block"));
    EXPECT_EQ(f.data_start_block, e["header_data_start_block"].get<int>());
    if (e.contains("TRIAL:ACTUAL_START_FIELD")) {
      EXPECT_EQ(f.first_frame, e["TRIAL:ACTUAL_START_FIELD"].get<long>());
      EXPECT_EQ(f.last_frame, e["TRIAL:ACTUAL_END_FIELD"].get<long>());
    } else {
      EXPECT_EQ(f.first_frame, e["header_first_frame"].get<long>());
      EXPECT_EQ(f.last_frame, e["header_last_frame"].get<long>());
    }
    if (e.contains("invalid_point_samples(residual<0)")) {
      EXPECT_EQ(f.invalid_samples, e["invalid_point_samples(residual<0)"].get<std::size_t>());
    }
    if (e.contains("first_point_label") && !f.raw_labels.empty()) {
      EXPECT_EQ(f.raw_labels.front(), strip_nul(e["first_point_label"].get<std::string>()));
      EXPECT_EQ(f.raw_labels.back(), strip_nul(e["last_point_label"].get<std::string>()));
    }
    if (e.contains("sum_xyz_valid_points")) {
      double sum = 0.0;
      for (const auto& p : f.markers.positions_world_m) sum += p.allFinite() ? p.sum() / f.unit_to_m : 0.0;
      const double want = e["sum_xyz_valid_points"].get<double>();
      EXPECT_NEAR(sum, want, 1e-6 * std::abs(want) + 0.01);
    }
    if (e.contains("point0_xyz_at_that_frame")) {
      const auto k = e["point0_first_valid_frame_index0"].get<std::size_t>();
      const Vector3d p = f.markers.at(k, 0) / f.unit_to_m;
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(p[i], e["point0_xyz_at_that_frame"][static_cast<std::size_t>(i)].get<double>(), 1e-3);
    }
  }
}

TEST(C3d, IntelDecAndMipsGiveTheSamePoints) {
  REQUIRE_DATA();
  // c3d.org sample01: the same trial written by each processor type, as integers and floats.
  const C3dFile ref_int = read_c3d(kC3d + "c3d.org/sample01/Eb015pi.c3d");
  const C3dFile ref_real = read_c3d(kC3d + "c3d.org/sample01/Eb015pr.c3d");
  EXPECT_EQ(ref_int.processor, "Intel");
  for (const char* name : {"Eb015si.c3d", "Eb015vi.c3d", "Eb015sr.c3d", "Eb015vr.c3d"}) {
    SCOPED_TRACE(name);
    const C3dFile f = read_c3d(kC3d + "c3d.org/sample01/" + name);
    const C3dFile& ref = f.float_storage ? ref_real : ref_int;
    ASSERT_EQ(f.markers.positions_world_m.size(), ref.markers.positions_world_m.size());
    for (std::size_t i = 0; i < f.markers.positions_world_m.size(); ++i) {
      const Vector3d& a = f.markers.positions_world_m[i];
      const Vector3d& b = ref.markers.positions_world_m[i];
      ASSERT_EQ(a.allFinite(), b.allFinite()) << i;
      if (a.allFinite()) {
        ASSERT_LT((a - b).norm(), 1e-9) << i;
      }
    }
  }
  EXPECT_EQ(read_c3d(kC3d + "c3d.org/sample01/Eb015si.c3d").processor, "MIPS");
  EXPECT_EQ(read_c3d(kC3d + "c3d.org/sample01/Eb015vi.c3d").processor, "DEC");
}

TEST(C3d, BtkReferenceValuesOfSample01) {
  REQUIRE_DATA();
  const C3dFile f = read_c3d(kC3d + "c3d.org/sample01/Eb015pi.c3d");
  EXPECT_EQ(f.points, 26);
  EXPECT_EQ(f.frames, 450u);
  EXPECT_DOUBLE_EQ(f.point_rate_hz, 50.0);
  EXPECT_EQ(f.markers.labels[0], "RFT1");
  EXPECT_NEAR(f.markers.at(8, 0).x() * 1e3, 250.4166, 1e-4);
  const Vector3d p = f.markers.at(16, 17) * 1e3;
  EXPECT_NEAR(p.x(), 285.0, 1e-4);
  EXPECT_NEAR(p.y(), 222.4166, 1e-4);
  EXPECT_NEAR(p.z(), 564.4166, 1e-4);
  EXPECT_EQ(f.units, "mm");
  EXPECT_NEAR(f.markers.time_s[10], 0.2, 1e-12);
}

TEST(C3d, DuplicateLabelsAreMadeUnique) {
  REQUIRE_DATA();
  const C3dFile f = read_c3d(kC3d + "kineticstoolkit/duplicate_labels.c3d");
  std::set<std::string> unique(f.markers.labels.begin(), f.markers.labels.end());
  EXPECT_EQ(unique.size(), f.markers.labels.size());
  EXPECT_EQ(std::count(f.raw_labels.begin(), f.raw_labels.end(), "T8"), 3);
  EXPECT_TRUE(unique.count("T8_2") && unique.count("T8_3"));
}

TEST(C3d, TruncatedDataSectionIsReadAsFarAsItGoes) {
  REQUIRE_DATA();
  const C3dFile f = read_c3d(kC3d + "ezc3d/Optotrak.c3d");
  EXPECT_EQ(f.frames_declared, 1149u);
  EXPECT_EQ(f.frames, 29u);
  ASSERT_FALSE(f.warnings.empty());
  EXPECT_NE(f.warnings[0].find("29 complete frames"), std::string::npos);
}

TEST(C3d, MalformedFilesAreRejectedWithWhere) {
  REQUIRE_DATA();
  for (const char* name : {"btk/Empty.c3d", "c3d.org/sample18/bad_parameter_section.c3d"}) {
    try {
      read_c3d(kC3d + name);
      ADD_FAILURE() << name << " was read";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(read_c3d(kC3d + "SOURCES.md"), InputError);
}

TEST(C3d, EveryTruncationAtABlockBoundaryEndsCleanly) {
  REQUIRE_DATA();
  C3dReadOptions all;
  all.analog = true;  // every section decoded
  for (const char* name : {"c3d.org/sample01/Eb015pi.c3d", "c3d.org/sample01/Eb015vr.c3d", "ezc3d/Vicon.c3d",
                           "ezc3d/C3DRotationExample.c3d"}) {
    std::ifstream in(kC3d + name, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const C3dFile whole = read_c3d(kC3d + name, all);
    for (std::size_t cut = 0; cut < bytes.size(); cut += 512) {
      try {
        const C3dFile part = read_c3d_bytes(name, bytes.substr(0, cut), all);
        EXPECT_LE(part.frames, whole.frames);
        if (part.frames < whole.frames) {
          EXPECT_FALSE(part.warnings.empty()) << name << " cut at " << cut;
        }
        if (!whole.rigid_bodies.empty() && !part.rigid_bodies.empty() &&
            part.rigid_bodies[0].orientation.size() < whole.rigid_bodies[0].orientation.size()) {
          EXPECT_FALSE(part.warnings.empty()) << name << " cut at " << cut;
        }
      } catch (const InputError&) {
        // rejected with a message: clean
      }
    }
  }
}

TEST(C3d, RecordingsLongerThan65535FramesReadCompletely) {
  // One point at x = frame index (mm): the header's 16-bit last frame says 65535, the TRIAL
  // fields say 70000.
  test::C3dContent c;
  c.frames = 70000;
  c.point_labels = {"LONG"};
  for (std::size_t i = 0; i < c.frames; ++i) c.points_mm.emplace_back(static_cast<double>(i), 1.0, 2.0);
  const C3dFile f = read_c3d_bytes("long.c3d", test::c3d_bytes(c));
  EXPECT_EQ(f.first_frame, 1);
  EXPECT_EQ(f.last_frame, 70000);
  ASSERT_EQ(f.frames, 70000u);
  EXPECT_EQ(f.markers.labels[0], "LONG");
  EXPECT_NEAR(f.markers.at(69999, 0).x(), 69999e-3, 1e-9);  // mm by default
  EXPECT_NEAR(f.markers.time_s.back(), 699.99, 1e-9);
}

}  // namespace
}  // namespace imualign

namespace imualign {
namespace {

TEST(C3d, RotationGroupIsReadAsRigidBodyOrientation) {
  REQUIRE_DATA();
  const C3dFile f = read_c3d(kC3d + "ezc3d/C3DRotationExample.c3d");
  ASSERT_EQ(f.rigid_bodies.size(), 21u);  // EZC readC3DWithRotation: USED 21, RATIO 1, 340 frames
  EXPECT_EQ(f.rigid_bodies[0].label, "worldbody_4X4");
  EXPECT_EQ(f.rigid_bodies[1].label, "pelvis_4X4");
  EXPECT_EQ(f.rigid_bodies[2].label, "l_thigh_4X4");
  EXPECT_DOUBLE_EQ(f.rotation_rate_hz, 85.0);
  // Frame 5, rotation 2, element (row 2, col 3) = 931.63824: the translation z, in mm.
  ASSERT_EQ(f.rigid_bodies[2].orientation.size(), 340u);
  EXPECT_NEAR(f.rigid_bodies[2].position_world_m[5].z(), 0.93163824, 1e-7);
  EXPECT_NEAR(f.rigid_bodies[2].orientation.time_s[5], 5.0 / 85.0, 1e-12);
  // The sum of all 16 elements of every valid matrix = 9367047.137371358 (EZC), rebuilt from
  // the quaternion, the translation and the fixed last row.
  double sum = 0.0;
  std::size_t valid = 0;
  for (const auto& body : f.rigid_bodies) {
    EXPECT_EQ(body.not_rotations, 0u) << body.label;
    for (std::size_t i = 0; i < body.orientation.size(); ++i) {
      if (is_missing(body.orientation.q_world_marker[i])) continue;
      ++valid;
      sum += body.orientation.q_world_marker[i].toRotationMatrix().sum() + body.position_world_m[i].sum() * 1e3 + 1.0;
    }
  }
  EXPECT_EQ(valid, 7062u);
  EXPECT_NEAR(sum, 9367047.137371358, 0.5);
  // The world body is the identity in frame 0; the row/column order of the stored matrix is
  // shown by frame 5's l_thigh: its first stored column (0.98905, 0.1448, 0.02855) is the image of x.
  EXPECT_TRUE(test::same_rotation(f.rigid_bodies[0].orientation.q_world_marker[0], Quaterniond::Identity(), 1e-7));
  const Vector3d x_world = f.rigid_bodies[2].orientation.q_world_marker[5] * Vector3d::UnitX();
  EXPECT_NEAR(x_world.x(), 0.98905, 1e-4);
  EXPECT_NEAR(x_world.y(), 0.1448, 1e-4);
  EXPECT_NEAR(x_world.z(), 0.02855, 1e-4);
}

TEST(C3d, EventsFromTheHeaderAndTheEventGroups) {
  REQUIRE_DATA();
  const C3dFile a = read_c3d(kC3d + "c3d.org/sample01/Eb015pi.c3d");  // 3 header events
  ASSERT_GE(a.events.size(), 3u);
  EXPECT_EQ(a.events[0].label, "RIC");
  EXPECT_NEAR(a.events[0].time_s, 2.72, 1e-5);
  EXPECT_EQ(a.events[1].label, "RHS");
  EXPECT_NEAR(a.events[1].time_s, 5.40, 1e-5);
  EXPECT_EQ(a.events[2].label, "RTO");
  EXPECT_NEAR(a.events[2].time_s, 7.32, 1e-5);
  EXPECT_TRUE(a.events[0].from_header);
  // The same events whatever the processor (DEC floats, MIPS byte order).
  for (const char* name : {"Eb015vr.c3d", "Eb015si.c3d"}) {
    const C3dFile b = read_c3d(kC3d + "c3d.org/sample01/" + name);
    ASSERT_GE(b.events.size(), 3u) << name;
    EXPECT_NEAR(b.events[2].time_s, 7.32, 1e-5) << name;
  }
  const C3dFile k = read_c3d(kC3d + "c3d.org/sample22/BKINtechnologies.c3d");  // group EVENTS
  ASSERT_EQ(k.events.size(), 2u);
  EXPECT_EQ(k.events[0].label, "STAY_CENTRE");
  EXPECT_NEAR(k.events[0].time_s, 0.0, 1e-6);
  EXPECT_EQ(k.events[1].label, "TARGET_ON");
  EXPECT_NEAR(k.events[1].time_s, 1.6140, 1e-4);
  EXPECT_EQ(k.events[1].description, "Target light ON, start waiting for subject to leave centre target");
  EXPECT_TRUE(read_c3d(kC3d + "ezc3d/Vicon.c3d").events.empty());  // EZC: nbEvents 0
}

TEST(C3d, AnalogValuesOnRequestMatchBtkAndPyomeca) {
  REQUIRE_DATA();
  EXPECT_TRUE(read_c3d(kC3d + "c3d.org/sample01/Eb015pi.c3d").analog.empty());  // stepped over by default
  C3dReadOptions o;
  o.analog = true;
  const C3dFile a = read_c3d(kC3d + "c3d.org/sample01/Eb015pi.c3d", o);
  ASSERT_EQ(a.analog.size(), 16u);
  EXPECT_NEAR(a.analog[0][0], -26.6599, 1e-3);  // BTK
  EXPECT_NEAR(a.analog[0][1], -25.8, 1e-3);
  EXPECT_EQ(a.analog_labels[15], "CH16");
  for (const char* name : {"pc_int.c3d", "dec_real.c3d", "sgi_int.c3d"}) {
    const C3dFile b = read_c3d(kC3d + "c3d.org/sample02/" + name, o);
    ASSERT_EQ(b.analog.size(), 16u) << name;
    EXPECT_EQ(b.analog_labels[2], "FZ1") << name;
    EXPECT_EQ(b.analog[2].size(), 356u) << name;  // AnalogFrameNumber
    EXPECT_NEAR(b.analog[2][15], 8.9280, 1e-3) << name;
    EXPECT_NEAR(b.analog[2][39], 5.952, 1e-3) << name;
  }
  // Pyomeca: Vicon.c3d analogs (38, 11600), first -0.022051572799682617, sum -740.118 (rtol 0.05).
  const C3dFile v = read_c3d(kC3d + "ezc3d/Vicon.c3d", o);
  ASSERT_EQ(v.analog.size(), 38u);
  ASSERT_EQ(v.analog[0].size(), 11600u);
  EXPECT_NEAR(v.analog[0][0], -0.022051572799682617, 1e-9);
  double sum = 0.0;
  for (const auto& channel : v.analog) {
    for (double x : channel) sum += x;
  }
  EXPECT_NEAR(sum, -740.11800894, 0.05 * 740.118);
  EXPECT_DOUBLE_EQ(v.analog_rate_hz, 2000.0);
}

}  // namespace
}  // namespace imualign

#include "imualign/calibrate.h"
#include "imualign/io/load.h"
#include "simulate.h"

namespace imualign {
namespace {

// A simulated recording as a lab writes it to one C3D: markers at 100 Hz and the IMU's gyro as
// three analog channels (deg/s) at 10 samples per frame, on the optical system's clock.
class C3dRecording : public test::TempDirTest {
 protected:
  void SetUp() override {
    test::TempDirTest::SetUp();
    SimulationOptions s;
    s.seed = 77;
    s.duration_s = 30.0;
    s.optical_rate_hz = 100.0;
    s.imu_rate_hz = 1000.0;
    rec_ = simulate(s);
    content_.point_rate_hz = 100.0;
    content_.frames = rec_.markers.frames();
    content_.point_labels = rec_.markers.labels;
    for (const auto& p : rec_.markers.positions_world_m) content_.points_mm.push_back(p * 1e3);
    content_.analog_per_frame = 10;
    content_.analog_labels = {"Sensor 1.GYRO X", "Sensor 1.GYRO Y", "Sensor 1.GYRO Z", "EMG1"};
    content_.analog_units = {"deg/s", "deg/s", "deg/s", "V"};
    content_.analog.assign(4, {});
    // The gyro sample at each analog instant (the IMU grid contains them: same clock, 1 kHz).
    const double t0 = rec_.markers.time_s.front();
    std::size_t k = 0;
    for (std::size_t i = 0; i < content_.frames * 10; ++i) {
      const double t = t0 + static_cast<double>(i) / 1000.0;
      while (k + 1 < rec_.imu.size() && rec_.imu.time_s[k] < t - 1e-9) ++k;
      ASSERT_NEAR(rec_.imu.time_s[k], t, 1e-9);
      for (int a = 0; a < 3; ++a) content_.analog[static_cast<std::size_t>(a)].push_back(static_cast<float>(rec_.imu.gyro_imu_rad_s[k][a] * 180.0 / M_PI));
      content_.analog[3].push_back(0.001f);
    }
  }
  SimulatedRecording rec_;
  test::C3dContent content_;
};

TEST_F(C3dRecording, ImuRecordedAsAnalogChannelsCalibratesFromTheOneFile) {
  const std::string path = write("trial.c3d", test::c3d_bytes(content_));
  ReadOptions o;
  test::expect_input_error([&] { load_imu(path, o); }, {"--gyro-channels", "Sensor 1.GYRO X", "EMG1"});
  o.gyro_channels = {"Sensor 1.GYRO X", "Sensor 1.GYRO Y", "nope"};
  test::expect_input_error([&] { load_imu(path, o); }, {"no analog channel 'nope'"});
  o.gyro_channels = {"Sensor 1.GYRO X", "Sensor 1.GYRO Y", "Sensor 1.GYRO Z"};
  const LoadedImu loaded = load_imu(path, o);
  const ImuSeries& imu = loaded.imu;
  const std::string& note = loaded.description;
  ASSERT_EQ(imu.size(), content_.frames * 10);
  EXPECT_NEAR(imu.time_s[1], 1e-3, 1e-12);
  EXPECT_NE(note.find("unit deg/s"), std::string::npos) << note;
  const OpticalRecording optical = load_optical(path, o).optical;
  ASSERT_EQ(optical.kind, OpticalRecording::Kind::markers);
  const CalibrationResult r = calibrate_markers(imu, optical.markers, {});
  ASSERT_TRUE(r.usable) << r.status << ": " << r.message;
  EXPECT_TRUE(test::same_rotation(r.q_marker_imu, rec_.truth.q_marker_imu, 0.05 * M_PI / 180.0));
  EXPECT_NEAR(r.time_offset_s, 0.0, 0.5e-3);  // one clock
  EXPECT_LT((r.gyro_bias_rad_s - rec_.truth.gyro_bias_rad_s).norm(), 1e-3);
  // Channels of different units are refused; channels in no rate unit (V) are taken in
  // --gyro-unit, and the summary says so.
  o.gyro_channels = {"EMG1", "Sensor 1.GYRO Y", "Sensor 1.GYRO Z"};
  test::expect_input_error([&] { load_imu(path, o); }, {"different units"});
  content_.analog_units = {"V", "V", "V", "V"};
  o.gyro_channels = {"Sensor 1.GYRO X", "Sensor 1.GYRO Y", "Sensor 1.GYRO Z"};
  o.gyro_unit = GyroUnit::deg_s;
  const LoadedImu volts = load_imu(write("volts.c3d", test::c3d_bytes(content_)), o);
  EXPECT_NE(volts.description.find("unit 'V' is no rate: taken as deg/s (--gyro-unit)"), std::string::npos)
      << volts.description;
  EXPECT_NEAR(volts.imu.gyro_imu_rad_s[5].x(), imu.gyro_imu_rad_s[5].x(), 1e-12);
}

TEST_F(C3dRecording, RotationGroupOfTheClusterCalibrates) {
  content_.rotation_labels = {"world_4X4", "cluster_4X4"};
  for (std::size_t i = 0; i < content_.frames; ++i) {
    content_.rotations.push_back(Quaterniond::Identity());
    content_.rotations.push_back(i % 50 == 7 ? missing_quat() : rec_.orientation.q_world_marker[i]);
  }
  const std::string path = write("bodies.c3d", test::c3d_bytes(content_));
  ReadOptions o;
  o.rigid_body = "cluster_4X4";
  const LoadedOptical loaded = load_optical(path, o);
  const OpticalRecording& optical = loaded.optical;
  const std::string& note = loaded.description;
  ASSERT_EQ(optical.kind, OpticalRecording::Kind::orientation);
  EXPECT_NE(note.find("rigid body cluster_4X4 of 2"), std::string::npos) << note;
  ASSERT_EQ(optical.orientation.size(), content_.frames);
  EXPECT_TRUE(is_missing(optical.orientation.q_world_marker[7]));
  EXPECT_TRUE(test::same_rotation(optical.orientation.q_world_marker[8], rec_.orientation.q_world_marker[8], 1e-6));
  // The gyro from a separate IMU file with the simulator's own clock.
  const CalibrationResult r = calibrate(rec_.imu, optical.orientation, {});
  ASSERT_TRUE(r.usable) << r.status << ": " << r.message;
  EXPECT_TRUE(test::same_rotation(r.q_marker_imu, rec_.truth.q_marker_imu, 0.05 * M_PI / 180.0));
  EXPECT_NEAR(r.time_offset_s, rec_.truth.time_offset_s - rec_.orientation.time_s.front(), 0.5e-3);
}

}  // namespace
}  // namespace imualign
