// The command line as users and scripts see it: exit codes, the JSON keys, messages.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;

struct Output {
  int code;
  std::string out;
  std::string err;
};

class Cli : public ::testing::Test {
 protected:
  fs::path dir_;
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           (std::string("imualign_cli_") + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  static std::string slurp(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  Output run(const std::string& args) {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string cmd = std::string(IMUALIGN_BINARY) + " " + args + " >" + out.string() + " 2>" + err.string();
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) {
    std::ofstream(path(name)) << text;
    return path(name);
  }
};

TEST_F(Cli, SimulateThenCalibrateWritesTheInterfaceJson) {
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --seed 2 --duration-s 20").code, 0);
  const Output o = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + path("sim/optical.csv") +
                       " --out " + path("r.json") + " --truth " + path("sim/truth.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  const auto j = nlohmann::json::parse(slurp(path("r.json")));
  // The summary shows the JSON's numbers: the quaternion to 6 decimals, the bias in deg/s, the
  // offset in ms, and the error against the truth (small: this recording is rich).
  char line[200];
  std::snprintf(line, sizeof line, "q_marker_imu [w x y z]  %.6f %.6f %.6f %.6f", j["q_marker_imu"][0].get<double>(),
                j["q_marker_imu"][1].get<double>(), j["q_marker_imu"][2].get<double>(), j["q_marker_imu"][3].get<double>());
  EXPECT_NE(o.out.find(line), std::string::npos) << line << "\n" << o.out;
  std::snprintf(line, sizeof line, "gyro bias (deg/s)  %.4f %.4f %.4f", j["gyro_bias_rad_s"][0].get<double>() * 180 / M_PI,
                j["gyro_bias_rad_s"][1].get<double>() * 180 / M_PI, j["gyro_bias_rad_s"][2].get<double>() * 180 / M_PI);
  EXPECT_NE(o.out.find(line), std::string::npos) << line << "\n" << o.out;
  std::snprintf(line, sizeof line, "time offset (ms)   %.3f   1-sigma %.3f", j["time_offset_s"].get<double>() * 1e3,
                j["time_offset_std_s"].get<double>() * 1e3);
  EXPECT_NE(o.out.find(line), std::string::npos) << line << "\n" << o.out;
  const std::size_t error_at = o.out.find("error    rotation ");
  ASSERT_NE(error_at, std::string::npos) << o.out;
  EXPECT_LT(std::stod(o.out.substr(error_at + 18)), 0.05) << o.out;
  EXPECT_NE(o.out.find("wrote " + path("r.json")), std::string::npos) << o.out;
  // Provenance: the inputs with their sizes and checksums, the version, the time.
  const auto& p = j["provenance"];
  EXPECT_EQ(p["tool"], "imualign");
  EXPECT_FALSE(p["version"].get<std::string>().empty());
  EXPECT_EQ(p["created_utc"].get<std::string>().size(), 20u);
  ASSERT_EQ(p["inputs"].size(), 2u);
  EXPECT_EQ(p["inputs"][0]["path"], path("sim/imu.csv"));
  EXPECT_EQ(p["inputs"][0]["size_bytes"].get<std::uintmax_t>(), fs::file_size(path("sim/imu.csv")));
  EXPECT_EQ(p["inputs"][0]["crc32"].get<std::string>().size(), 8u);
  EXPECT_NE(p["inputs"][0]["crc32"], p["inputs"][1]["crc32"]);
  EXPECT_EQ(p["command_line"][1], "calibrate");
  for (const char* key : {"q_marker_imu", "q_imu_marker", "gyro_bias_rad_s", "time_offset_s", "rotation_std_deg",
                          "gyro_bias_std_rad_s", "time_offset_std_s", "residual_rms_rad_s", "samples_used", "method",
                          "usable", "status", "warnings"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["method"], "default");
  EXPECT_EQ(j["usable"], true);
  EXPECT_EQ(j["status"], "converged");
  EXPECT_GE(j["q_marker_imu"][0].get<double>(), 0.0);
  // q_imu_marker is the inverse: same w, negated vector.
  EXPECT_DOUBLE_EQ(j["q_imu_marker"][0].get<double>(), j["q_marker_imu"][0].get<double>());
  EXPECT_DOUBLE_EQ(j["q_imu_marker"][1].get<double>(), -j["q_marker_imu"][1].get<double>());
  const auto truth = nlohmann::json::parse(slurp(path("sim/truth.json")));
  double dot = 0;
  for (int i = 0; i < 4; ++i) dot += j["q_marker_imu"][i].get<double>() * truth["q_marker_imu"][i].get<double>();
  EXPECT_GT(std::abs(dot), std::cos(0.05 * M_PI / 180.0 / 2.0));
  EXPECT_FALSE(fs::exists(path("r.json") + ".tmp"));
}

TEST_F(Cli, PaperMethodAndQuaternionInput) {
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --seed 3 --duration-s 20 --optical-kind quaternion").code, 0);
  EXPECT_NE(slurp(path("sim/optical.csv")).find("time,qw,qx,qy,qz"), std::string::npos);
  const Output o = run("calibrate --method paper --imu " + path("sim/imu.csv") + " --optical " +
                       path("sim/optical.csv") + " --out " + path("r.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_EQ(nlohmann::json::parse(slurp(path("r.json")))["method"], "paper");
}

TEST_F(Cli, DegenerateMotionExitsThreeWithUnusableJson) {
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --motion single_axis --duration-s 20").code, 0);
  const Output o = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + path("sim/optical.csv") +
                       " --out " + path("r.json"));
  EXPECT_EQ(o.code, 3);
  const auto j = nlohmann::json::parse(slurp(path("r.json")));
  EXPECT_EQ(j["usable"], false);
  EXPECT_EQ(j["status"], "degenerate_motion");
  EXPECT_NE(j["message"].get<std::string>().find("rotation about marker"), std::string::npos);
  EXPECT_NE(o.err.find("degenerate_motion"), std::string::npos);
}

// Issue 8: small planar tilts exported as quaternions. The data cannot tell the two quaternion
// classes apart: exit 2 naming both flags, and no result file; --quaternions-verified accepts a
// known export, and the JSON says why the drift was kept or left out.
TEST_F(Cli, QuaternionClassThatTheMotionCannotTellIsRefusedUnlessVerified) {
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --motion small_planar --duration-s 30 --optical-kind quaternion").code,
            0);
  const Output refused = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + path("sim/optical.csv") +
                             " --out " + path("r.json"));
  EXPECT_EQ(refused.code, 2);
  EXPECT_NE(refused.err.find("--invert-quaternions"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("--quaternions-verified"), std::string::npos) << refused.err;
  const Output ok = run("calibrate --quaternions-verified --imu " + path("sim/imu.csv") + " --optical " +
                        path("sim/optical.csv") + " --out " + path("r.json"));
  ASSERT_EQ(ok.code, 0) << ok.err;
  const auto j = nlohmann::json::parse(slurp(path("r.json")));
  EXPECT_EQ(j["status"], "converged");
  EXPECT_NE(j["diagnostics"]["clock_drift_decision"].get<std::string>().find("left out"), std::string::npos);
  EXPECT_EQ(j["diagnostics"]["fit_weighting"], "whitened");
  EXPECT_GT(j["diagnostics"]["whitened_windows"].get<int>(), 1000);
}

TEST_F(Cli, BadInputExitsTwoNamingFileRowAndColumn) {
  const std::string good_opt = write("opt.csv", "time,qw,qx,qy,qz\n0,1,0,0,0\n0.01,1,0,0,0\n");
  struct Case {
    std::string imu_text;
    std::vector<std::string> fragments;
  };
  const std::vector<Case> cases = {
      {"time,gyr_x,gyr_z\n0,1,2\n", {"imu.csv:1", "missing column 'gyr_y'"}},
      {"time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.01,x,2,3\n", {"imu.csv:3", "column 2", "expected a number"}},
      {"time,gyr_x,gyr_y,gyr_z\n0.01,1,2,3\n0.0,1,2,3\n", {"imu.csv:3", "column 1", "not strictly increasing"}},
      {"", {"imu.csv", "empty"}},
  };
  for (const auto& c : cases) {
    const std::string imu = write("imu.csv", c.imu_text);
    const Output o = run("calibrate --imu " + imu + " --optical " + good_opt);
    EXPECT_EQ(o.code, 2) << c.imu_text;
    for (const auto& f : c.fragments) EXPECT_NE(o.err.find(f), std::string::npos) << f << " not in " << o.err;
  }
  const std::string imu = write("imu.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.01,1,2,3\n");
  const std::string bad_q = write("badq.csv", "time,qw,qx,qy,qz\n0,1,0,0,0\n0.01,2,0,0,0\n");
  Output o = run("calibrate --imu " + imu + " --optical " + bad_q);
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("badq.csv:3: column 2"), std::string::npos) << o.err;
  EXPECT_NE(o.err.find("unit quaternion"), std::string::npos);
  o = run("calibrate --imu " + path("missing.csv") + " --optical " + good_opt);
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("missing.csv"), std::string::npos);
  o = run("calibrate --imu " + imu + " --optical " + good_opt + " --method magic");
  EXPECT_EQ(o.code, 2);
  o = run("calibrate --optical " + good_opt);
  EXPECT_EQ(o.code, 2);
  o = run("simulate --out-dir " + path("x") + " --motion flying");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("unknown motion"), std::string::npos);
}

// A pipe (a shell's <(zcat x.csv.gz), /dev/stdin) gives its bytes once; detection took the header,
// and the reader then blamed the data for having none. Refused by name, never opened (an open
// pipe without a writer would wait).
TEST_F(Cli, PipesAndDevicesAreRefusedByName) {
  const std::string fifo = path("imu.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string opt = write("opt.csv", "time,qw,qx,qy,qz\n0,1,0,0,0\n0.01,1,0,0,0\n");
  const std::string imu = write("imu.csv", "time,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.01,1,2,3\n");
  // Under a time limit: were the pipe opened, the command would wait for a writer (exit 124).
  for (const std::string& args : {"info " + fifo, "calibrate --imu " + fifo + " --optical " + opt,
                                  "calibrate --imu " + imu + " --optical /dev/null"}) {
    const std::string err = path("err.txt");
    const int status = std::system(("timeout 20 " + std::string(IMUALIGN_BINARY) + " " + args + " >/dev/null 2>" + err).c_str());
    const std::string message = slurp(err);
    EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 2) << args;
    EXPECT_NE(message.find("not a regular file"), std::string::npos) << message;
    EXPECT_NE(message.find("save it to a file first"), std::string::npos) << message;
    if (args.rfind("info", 0) == 0) {
      EXPECT_NE(message.find("imu.fifo: is a pipe"), std::string::npos) << message;
    }
  }
}

TEST_F(Cli, C3dOpticalFilesAreReadByContent) {
  const std::string c3d = std::string(IMUALIGN_SHARED_DATA) + "/c3d/ezc3d/Vicon.c3d";
  if (!fs::exists(c3d)) GTEST_SKIP() << "no " << c3d;
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --duration-s 8").code, 0);
  // A whole-body recording's 51 markers as the default cluster: not one rigid body, refused before
  // any fit with the markers that move apart and the groups that stay rigid (issue 9).
  Output o = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + c3d + " --out " + path("r.json"));
  EXPECT_EQ(o.code, 2) << o.err;
  EXPECT_NE(o.err.find("not on one rigid body"), std::string::npos) << o.err;
  EXPECT_NE(o.err.find("boite:gauche_ext,boite:gauche_int"), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(path("r.json")));
  // Another recording's rigid markers: read (the summary says C3D), then refused, never confident.
  o = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + c3d + " --out " + path("r.json") +
          " --markers boite:gauche_ext,boite:gauche_int,boite:droite_int,boite:droite_ext");
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.out.find("C3D (Intel, float), 51 points at 100 Hz"), std::string::npos) << o.out;
  EXPECT_EQ(nlohmann::json::parse(slurp(path("r.json")))["usable"], false);
  // A label that is not there: exit 2, and the labels that are.
  o = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + c3d + " --markers A,B,C");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("no marker 'A'"), std::string::npos) << o.err;
  EXPECT_NE(o.err.find("Daphnee:ASISr"), std::string::npos);
}

TEST_F(Cli, InfoAndConvertOnRealFiles) {
  const std::string data = std::string(IMUALIGN_SHARED_DATA);
  const std::string c3d = data + "/c3d/c3d.org/sample01/Eb015pi.c3d";
  const std::string broad = data + "/datasets/broad/07_undisturbed_fast_rotation_B.hdf5";
  if (!fs::exists(c3d) || !fs::exists(broad)) GTEST_SKIP() << "no ../shared/data";
  Output o = run("info " + c3d);
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("format: C3D, processor Intel"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("26 at 50 Hz"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("RFT1:"), std::string::npos);
  // C3D -> generic CSV: markers in file order, metres, time from the first frame.
  ASSERT_EQ(run("convert " + c3d + " --out " + path("eb.csv")).code, 0);
  const std::string csv = slurp(path("eb.csv"));
  EXPECT_NE(csv.find("time,RFT1_x,RFT1_y,RFT1_z,RFT2_x"), std::string::npos);
  EXPECT_NE(csv.find("\n0,"), std::string::npos);  // the first row at t = 0
  o = run("info " + broad);
  EXPECT_NE(o.out.find("BROAD HDF5"), std::string::npos);
  EXPECT_EQ(run("convert " + broad + " --out " + path("b.csv")).code, 2);  // both streams: which?
  ASSERT_EQ(run("convert " + broad + " --stream imu --out " + path("b.csv")).code, 0);
  EXPECT_NE(slurp(path("b.csv")).find("time,gyr_x,gyr_y,gyr_z"), std::string::npos);
  // The BROAD file as both streams of a calibration.
  o = run("calibrate --imu " + broad + " --optical " + broad + " --out " + path("r.json"));
  EXPECT_EQ(o.code, 0) << o.err;
  const auto j = nlohmann::json::parse(slurp(path("r.json")));
  EXPECT_GT(j["q_marker_imu"][0].get<double>(), 0.99999);
  EXPECT_NEAR(j["time_offset_s"].get<double>(), -0.00417, 0.0003);
  // --invert-quaternions applies to BROAD's orientation too; given wrongly, the check says so.
  o = run("calibrate --imu " + broad + " --optical " + broad + " --invert-quaternions");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("--invert-quaternions was given; the file may already hold q_world_marker"), std::string::npos) << o.err;
  EXPECT_EQ(run("info " + path("nothing.csv")).code, 2);
  const std::string nexus = data + "/optical_exports/vicon_nexus_csv/markers.csv";
  o = run("info " + nexus);
  EXPECT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("Vicon Nexus CSV (Trajectories), 51 markers at 100 Hz"), std::string::npos) << o.out;
  ASSERT_EQ(run("convert " + nexus + " --out " + path("n.csv") + " --markers boite:gauche_ext,boite:gauche_int,boite:droite_int").code, 0);
  EXPECT_NE(slurp(path("n.csv")).find("time,boite:gauche_ext_x"), std::string::npos);
  // --format names the optical file only; and --markers applies with it as without it.
  ASSERT_EQ(run("simulate --out-dir " + path("s") + " --duration-s 5").code, 0);
  o = run("calibrate --format nexus --imu " + path("s/imu.csv") + " --optical " + nexus + " --markers boite:gauche_ext,nope,x");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("no marker 'nope'"), std::string::npos) << o.err;
}

TEST_F(Cli, XsensImuFilesAreReadByContent) {
  const std::string xsens = std::string(IMUALIGN_SHARED_DATA) + "/imu_exports/xsens_mtmanager/MT_012005D6_031-000_00B421AF.txt";
  if (!fs::exists(xsens)) GTEST_SKIP() << "no " << xsens;
  Output o = run("info " + xsens);
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("Xsens MT Manager text, 3369 samples"), std::string::npos) << o.out;
  ASSERT_EQ(run("convert " + xsens + " --out " + path("x.csv")).code, 0);  // IMU data: no --stream needed
  EXPECT_NE(slurp(path("x.csv")).find("time,gyr_x,gyr_y,gyr_z"), std::string::npos);
  // As the IMU of a calibration against another recording's optics: read, then refused.
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --duration-s 20").code, 0);
  o = run("calibrate --imu " + xsens + " --optical " + path("sim/optical.csv"));
  EXPECT_NE(o.out.find("imu: 3369 gyro samples, Xsens"), std::string::npos) << o.out << o.err;
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.err.find("poor_fit"), std::string::npos) << o.err;
}

TEST_F(Cli, C3dRigidBodiesEventsAndAnalogAreShown) {
  const std::string data = std::string(IMUALIGN_SHARED_DATA) + "/c3d/";
  if (!fs::exists(data + "ezc3d/C3DRotationExample.c3d")) GTEST_SKIP() << "no " << data;
  Output o = run("info " + data + "ezc3d/C3DRotationExample.c3d");
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("rigid bodies (ROTATION group, 21, 85 Hz"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("pelvis_4X4: 5 of 340"), std::string::npos) << o.out;
  // 21 bodies and no points: which one?
  o = run("convert " + data + "ezc3d/C3DRotationExample.c3d --out " + path("r.csv"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("choose one with --rigid-body"), std::string::npos) << o.err;
  EXPECT_NE(o.err.find("l_thigh_4X4"), std::string::npos) << o.err;
  o = run("convert " + data + "ezc3d/C3DRotationExample.c3d --rigid-body nope --out " + path("r.csv"));
  EXPECT_NE(o.err.find("no rigid body 'nope'"), std::string::npos) << o.err;
  ASSERT_EQ(run("convert " + data + "ezc3d/C3DRotationExample.c3d --rigid-body pelvis_4X4 --out " + path("r.csv")).code, 0);
  const std::string csv = slurp(path("r.csv"));
  EXPECT_NE(csv.find("time,qw,qx,qy,qz"), std::string::npos);
  // An IMU as analog channels of a C3D (wiring only: Vicon.c3d's channels are EMG, not a gyro).
  const std::string vicon = data + "ezc3d/Vicon.c3d";
  o = run("convert " + vicon + " --stream imu --out " + path("i.csv"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("--gyro-channels"), std::string::npos) << o.err;
  EXPECT_EQ(run("convert " + vicon + " --stream imu --gyro-channels Voltage.1,Voltage.2 --out " + path("i.csv")).code, 2);
  ASSERT_EQ(run("convert " + vicon + " --stream imu --gyro-channels Voltage.1,Voltage.2,Voltage.3 --out " + path("i.csv")).code, 0);
  EXPECT_NE(slurp(path("i.csv")).find("time,gyr_x,gyr_y,gyr_z"), std::string::npos);
  o = run("calibrate --imu " + vicon + " --gyro-channels Voltage.1,Voltage.2,Voltage.3 --optical " + vicon +
          " --markers boite:gauche_ext,boite:gauche_int,boite:droite_int");
  EXPECT_NE(o.out.find("imu: 11600 gyro samples, C3D analog channels Voltage.1, Voltage.2, Voltage.3 at 2000 Hz"),
            std::string::npos) << o.out << o.err;
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.err.find("degenerate_motion"), std::string::npos) << o.err;
  o = run("info " + data + "c3d.org/sample01/Eb015pi.c3d");
  EXPECT_NE(o.out.find("events (3)"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("7.3200 s  RTO"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("analog: 16 channels, 4 samples per frame, 200 Hz"), std::string::npos) << o.out;
}

TEST_F(Cli, InfoDescribesRealFilesThatCannotBeCalibrated) {
  const std::string data = std::string(IMUALIGN_SHARED_DATA);
  if (!fs::exists(data + "/optical_exports/vicon_nexus_csv/analogs.csv")) GTEST_SKIP() << "no ../shared/data";
  // A Nexus export of devices only: its section described, and the missing trajectories said.
  Output o = run("info " + data + "/optical_exports/vicon_nexus_csv/analogs.csv");
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("section Devices (line 1): 2000 Hz, 33 names, 40 columns, 11600 rows"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("no Trajectories section"), std::string::npos) << o.out;
  EXPECT_EQ(run("calibrate --imu " + data + "/datasets/broad/07_undisturbed_fast_rotation_B.hdf5 --optical " + data +
                "/optical_exports/vicon_nexus_csv/analogs.csv").code,
            2);
  // Xsens exports without gyro columns, or without a rate: described, with why they cannot serve.
  o = run("info " + data + "/imu_exports/xsens_mtmanager/MT2022_ACC_00B42D4B.txt");
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("new header, device 00B42D4B"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("not usable as the IMU of a calibration"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("no gyro data"), std::string::npos) << o.out;
  o = run("info " + data + "/imu_exports/xsens_mtmanager/MT2022_ACC_GYRO_ROT_MAT_COMMA_00B42D4B.txt --imu-rate-hz 60");
  EXPECT_NE(o.out.find("5 samples, 60 Hz"), std::string::npos) << o.out;
  // Data without any header: said so, not "missing column".
  o = run("info " + data + "/optical_exports/qualisys_tsv/sample_dance_no_tsv_options.tsv");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("the first row holds numbers, not column names"), std::string::npos) << o.err;
  // Time running backwards, and a frozen marker: reported by info, refused by calibrate.
  {
    std::ofstream(path("back.csv")) << "time,A_x,A_y,A_z,B_x,B_y,B_z,C_x,C_y,C_z\n0,0,0,0,1,0,0,0,1,0\n0.01,0,0,0,1,0.1,0,0,1,0\n"
                                       "0.005,0,0,0,1,0,0.1,0,1,0\n0.02,0,0,0,1,0,0,0,1,0.1\n";
  }
  o = run("info " + path("back.csv"));
  EXPECT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("time does not increase 1 times, first at sample 3"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("A: 0 missing, longest gap 0 frames  (suspicious: constant)"), std::string::npos) << o.out;
  EXPECT_EQ(o.out.find("B: 0 missing, longest gap 0 frames  (suspicious"), std::string::npos) << o.out;
  o = run("convert " + path("back.csv") + " --out " + path("x.csv"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("back.csv:4: column 1: time is not strictly increasing"), std::string::npos) << o.err;
  o = run("info " + data + "/c3d/btk/Empty.c3d");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("Empty.c3d: the file is empty"), std::string::npos) << o.err;
}

TEST_F(Cli, ApdmSensorsAreListedAndChosen) {
  const std::string apdm = std::string(IMUALIGN_SHARED_DATA) + "/imu_exports/apdm_csv/imuData01.csv";
  if (!fs::exists(apdm)) GTEST_SKIP() << "no " << apdm;
  Output o = run("info " + apdm);  // every sensor reported
  ASSERT_EQ(o.code, 0) << o.err;
  for (const char* s : {"sensor Static of 4", "sensor Upper of 4", "sensor Middle of 4", "sensor Lower of 4"}) {
    EXPECT_NE(o.out.find(s), std::string::npos) << s << "\n" << o.out;
  }
  o = run("convert " + apdm + " --out " + path("a.csv"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("choose one with --imu-sensor"), std::string::npos) << o.err;
  ASSERT_EQ(run("convert " + apdm + " --imu-sensor Lower --out " + path("a.csv")).code, 0);
  EXPECT_NE(slurp(path("a.csv")).find("time,gyr_x,gyr_y,gyr_z,acc_x"), std::string::npos);
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --duration-s 10").code, 0);
  o = run("calibrate --imu " + apdm + " --imu-sensor Middle --optical " + path("sim/optical.csv"));
  EXPECT_NE(o.out.find("imu: 1024 gyro samples, APDM CSV, sensor Middle"), std::string::npos) << o.out << o.err;
  EXPECT_EQ(o.code, 3) << o.err;  // an unrelated recording is never a confident result
  EXPECT_NE(o.err.find("poor_fit"), std::string::npos) << o.err;
}

TEST_F(Cli, PerturbingARealRecordingIsRecovered) {
  const std::string broad = std::string(IMUALIGN_SOURCE_DIR) + "/examples/broad/07_undisturbed_fast_rotation_B.hdf5";
  ASSERT_TRUE(fs::exists(broad)) << broad;
  ASSERT_EQ(run("calibrate --imu " + broad + " --optical " + broad + " --out " + path("raw.json")).code, 0);
  ASSERT_EQ(run("perturb --imu " + broad + " --optical " + broad + " --out-dir " + path("p") +
                " --q-delta 0.8,0.2,-0.4,0.4 --time-offset-s 0.8765 --gyro-bias-rad-s 0.01,-0.02,0.015 --q-world "
                "0.97,0.03,-0.05,0.24 --base " + path("raw.json")).code,
            0);
  const Output o = run("calibrate --imu " + path("p/imu.csv") + " --optical " + path("p/optical.csv") + " --out " +
                       path("r.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  const auto r = nlohmann::json::parse(slurp(path("r.json")));
  const auto t = nlohmann::json::parse(slurp(path("p/truth.json")));
  double dot = 0;
  for (int i = 0; i < 4; ++i) dot += r["q_marker_imu"][i].get<double>() * t["q_marker_imu"][i].get<double>();
  EXPECT_GT(std::abs(dot), std::cos(0.01 * M_PI / 180.0 / 2.0));  // within 0.01 deg
  EXPECT_NEAR(r["time_offset_s"].get<double>(), t["time_offset_s"].get<double>(), 0.3e-3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r["gyro_bias_rad_s"][i].get<double>(), t["gyro_bias_rad_s"][i].get<double>(), 2e-4);
  }
  // The optical world turned by 28 deg (mostly heading): q_earth_world follows, from the
  // accelerometer and magnetometer that perturb turned into the new IMU frame.
  ASSERT_TRUE(r["q_earth_world"].is_array()) << r["diagnostics"]["world_frame"].dump();
  EXPECT_EQ(r["heading_source"], "magnetometer");
  dot = 0;
  for (int i = 0; i < 4; ++i) dot += r["q_earth_world"][i].get<double>() * t["q_earth_world"][i].get<double>();
  EXPECT_GT(std::abs(dot), std::cos(0.05 * M_PI / 180.0 / 2.0));  // the same to 0.05 deg as the original's
}

double s2_heading_std(const std::string& summary) {
  return nlohmann::json::parse(summary)["movement"]["heading_rmse_std_deg"].get<double>();
}

// evaluate (issue 11): a Madgwick estimate of the bundled BROAD trial against its optical
// reference, with BROAD's identity alignment and with our own calibration; and every refusal.
TEST_F(Cli, EvaluateJudgesAFusionEstimateAndRefusesAWrongReference) {
  const std::string broad = std::string(IMUALIGN_SOURCE_DIR) + "/examples/broad/07_undisturbed_fast_rotation_B.hdf5";
  const std::string madgwick = std::string(IMUALIGN_MADGWICK) + " --imu " + broad + " --beta 0.12 --out " + path("fusion.csv");
  ASSERT_EQ(std::system((madgwick + " >/dev/null").c_str()), 0);
  const std::string common = "evaluate --estimate " + path("fusion.csv") + " --optical " + broad;
  Output o = run(common + " --calibration identity --out " + path("errors.csv") + " --summary " + path("s.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("movement phase"), std::string::npos) << o.out;
  auto s = nlohmann::json::parse(slurp(path("s.json")));
  // BROAD's published figures for this trial at beta = 0.12 (results_madgwick.mat).
  EXPECT_NEAR(s["movement"]["total_rmse_deg"].get<double>(), 4.99632, 0.02);
  EXPECT_NEAR(s["movement"]["heading_rmse_deg"].get<double>(), 4.32659, 0.02);
  EXPECT_NEAR(s["movement"]["inclination_rmse_deg"].get<double>(), 2.49932, 0.02);
  EXPECT_EQ(s["movement_mask"], "file");
  EXPECT_EQ(s["samples"]["estimate"].get<int>(), 52518);
  const std::string errors = slurp(path("errors.csv"));
  EXPECT_EQ(errors.rfind("time,total_deg,heading_deg,inclination_deg,movement\n", 0), 0u);
  EXPECT_EQ(std::count(errors.begin(), errors.end(), '\n'), 52519);

  // Our own calibration of the same trial: close to BROAD's alignment, with a 1-sigma.
  ASSERT_EQ(run("calibrate --imu " + broad + " --optical " + broad + " --quiet --out " + path("cal.json")).code, 0);
  o = run(common + " --calibration " + path("cal.json") + " --imu " + broad + " --q-earth-world 1,0,0,0 --summary " +
          path("s2.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  s = nlohmann::json::parse(slurp(path("s2.json")));
  EXPECT_NEAR(s["movement"]["total_rmse_deg"].get<double>(), 4.99632, 0.3);
  EXPECT_GT(s["movement"]["total_rmse_std_deg"].get<double>(), 0.0);
  EXPECT_EQ(s["calibration"]["q_earth_world_source"], "option");

  // The calibration's own q_earth_world (accelerometer and magnetometer): BROAD's optical frame is
  // its authors' ENU, so the figures stay close to theirs.
  o = run(common + " --calibration " + path("cal.json") + " --summary " + path("s4.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  s = nlohmann::json::parse(slurp(path("s4.json")));
  EXPECT_EQ(s["calibration"]["q_earth_world_source"], "calibration");
  EXPECT_NEAR(s["movement"]["total_rmse_deg"].get<double>(), 4.99632, 0.5);
  EXPECT_GT(s["movement"]["heading_rmse_std_deg"].get<double>(), s2_heading_std(slurp(path("s2.json"))));

  // A calibration in NWU turned to the estimate's ENU gives the same figures as one in ENU.
  ASSERT_EQ(run("calibrate --imu " + broad + " --optical " + broad + " --quiet --earth-frame nwu --out " + path("nwu.json")).code, 0);
  o = run(common + " --calibration " + path("nwu.json") + " --earth-frame enu --summary " + path("s5.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  const auto s5 = nlohmann::json::parse(slurp(path("s5.json")));
  EXPECT_NEAR(s5["movement"]["total_rmse_deg"].get<double>(), s["movement"]["total_rmse_deg"].get<double>(), 1e-6);
  EXPECT_NEAR(s5["movement"]["heading_rmse_std_deg"].get<double>(), s["movement"]["heading_rmse_std_deg"].get<double>(), 1e-6);

  // Refused, exit 2, naming why: no q_earth_world; not usable; made from other files; no overlap;
  // an output that is an input; a pipe; read otherwise than calibrated; a file changed by hand.
  auto cal = nlohmann::json::parse(slurp(path("cal.json")));
  cal.erase("q_earth_world");
  write("no_world.json", cal.dump());
  o = run(common + " --calibration " + path("no_world.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("--q-earth-world"), std::string::npos) << o.err;
  cal = nlohmann::json::parse(slurp(path("cal.json")));
  cal["heading_source"] = "free";
  write("free.json", cal.dump());
  o = run(common + " --calibration " + path("free.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("--remove-heading-offset"), std::string::npos) << o.err;
  EXPECT_EQ(run(common + " --calibration " + path("free.json") + " --remove-heading-offset").code, 0);
  o = run(common + " --calibration " + path("cal.json") + " --invert-quaternions");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("differs from the calibration's"), std::string::npos) << o.err;
  std::string text = slurp(path("cal.json"));
  write("twice.json", "{\"time_offset_s\": 5," + text.substr(text.find('{') + 1));
  o = run(common + " --calibration " + path("twice.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("appears twice"), std::string::npos) << o.err;
  cal = nlohmann::json::parse(slurp(path("cal.json")));
  cal["q_marker_imu"] = {0.0, 1.0, 0.0, 0.0};
  write("tampered.json", cal.dump());
  o = run(common + " --calibration " + path("tampered.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("not the inverse"), std::string::npos) << o.err;
  ASSERT_EQ(::mkfifo(path("fifo").c_str(), 0600), 0);
  o = run(common + " --calibration " + path("fifo"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("is a pipe"), std::string::npos) << o.err;
  o = run(common + " --calibration identity --out " + path("same.x") + " --summary " + (dir_ / "." / "same.x").string());
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("the same file"), std::string::npos) << o.err;
  cal = nlohmann::json::parse(slurp(path("cal.json")));
  cal["usable"] = false;
  cal["status"] = "degenerate_motion";
  write("unusable.json", cal.dump());
  o = run(common + " --calibration " + path("unusable.json") + " --q-earth-world 1,0,0,0");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("not usable (degenerate_motion"), std::string::npos) << o.err;
  cal = nlohmann::json::parse(slurp(path("cal.json")));
  cal["provenance"]["inputs"][1]["crc32"] = "0badf00d";
  write("other.json", cal.dump());
  o = run(common + " --calibration " + path("other.json") + " --q-earth-world 1,0,0,0");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("was made from another optical file"), std::string::npos) << o.err;
  std::string late = "time,qw,qx,qy,qz\n";
  for (int i = 0; i < 100; ++i) late += std::to_string(1000.0 + 0.01 * i) + ",1,0,0,0\n";
  write("late.csv", late);
  o = run("evaluate --estimate " + path("late.csv") + " --optical " + broad + " --calibration identity");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("does not overlap"), std::string::npos) << o.err;
  const std::string before = slurp(path("fusion.csv"));
  o = run(common + " --calibration identity --out " + path("fusion.csv"));
  EXPECT_EQ(o.code, 2);
  EXPECT_EQ(slurp(path("fusion.csv")), before);
  write("bad_segments.csv", "label,start_s,end_s\nwalk,1.0,x\n");
  o = run(common + " --calibration identity --segments " + path("bad_segments.csv"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("bad_segments.csv:2"), std::string::npos) << o.err;
  write("segments.csv", "label,start_s,end_s\nfirst,10,60\nsecond,60,120\n");
  o = run(common + " --calibration identity --segments " + path("segments.csv") + " --summary " + path("s3.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  s = nlohmann::json::parse(slurp(path("s3.json")));
  ASSERT_EQ(s["segments"].size(), 2u);
  EXPECT_EQ(s["segments"][1]["label"], "second");
  EXPECT_GT(s["segments"][0]["samples"].get<int>(), 10000);
}

// calibrate-set (issue 11): a manifest of two simulated trials of one segment; a bad manifest is
// refused naming the recording and key.
TEST_F(Cli, CalibrateSetCombinesTheTrialsOfASegment) {
  for (const char* seed : {"21", "22"}) {
    ASSERT_EQ(run("simulate --out-dir " + path(std::string("t") + seed) + " --seed " + seed +
                  " --duration-s 20 --imu-rate-hz 400 --optical-rate-hz 100 --q-marker-imu 0.8,0.2,-0.4,0.4")
                  .code,
              0);
  }
  write("set.json", R"({"recordings": [
    {"name": "a", "imu": "t21/imu.csv", "optical": "t21/optical.csv", "segment": "thigh", "lab": "lab"},
    {"name": "b", "imu": "t22/imu.csv", "optical": "t22/optical.csv", "segment": "thigh", "lab": "lab",
     "options": {"clock_drift": "off"}}]})");
  Output o = run("calibrate-set --manifest " + path("set.json") + " --out " + path("joint.json"));
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("segment thigh: q_marker_imu"), std::string::npos) << o.out;
  const auto j = nlohmann::json::parse(slurp(path("joint.json")));
  ASSERT_EQ(j["segments"].size(), 1u);
  EXPECT_EQ(j["segments"][0]["trials"].size(), 2u);
  EXPECT_EQ(j["trials"][1]["q_marker_imu_from"], "segment");
  const double norm = std::sqrt(0.8 * 0.8 + 0.2 * 0.2 + 0.4 * 0.4 + 0.4 * 0.4);
  double dot = 0;
  const double truth[4] = {0.8 / norm, 0.2 / norm, -0.4 / norm, 0.4 / norm};
  for (int i = 0; i < 4; ++i) dot += j["segments"][0]["q_marker_imu"][i].get<double>() * truth[i];
  const double std_max = std::max({j["segments"][0]["rotation_std_deg"][0].get<double>(),
                                   j["segments"][0]["rotation_std_deg"][1].get<double>(),
                                   j["segments"][0]["rotation_std_deg"][2].get<double>()});
  EXPECT_GT(std::abs(dot), std::cos(4.0 * std_max * M_PI / 180.0 / 2.0));
  write("twice.json", R"({"recordings": [
    {"name": "a", "imu": "t21/imu.csv", "optical": "t21/optical.csv", "segment": "thigh"},
    {"name": "b", "imu": "./t21/imu.csv", "optical": "t21/optical.csv", "segment": "thigh"}]})");
  o = run("calibrate-set --manifest " + path("twice.json") + " --out " + path("joint.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("holds the same files as recording 1"), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(path("joint.json"))) << "an earlier joint result must not pass for this run's";
  write("bad.json", R"({"recordings": [{"name": "a", "imu": "t21/imu.csv", "optical": "t21/optical.csv",
    "segment": "thigh", "options": {"clock_drfit": "off"}}]})");
  o = run("calibrate-set --manifest " + path("bad.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("recording 1: unknown option 'clock_drfit'"), std::string::npos) << o.err;
  write("missing.json", R"({"recordings": [{"name": "a", "imu": "nowhere.csv", "optical": "t21/optical.csv", "segment": "s"}]})");
  o = run("calibrate-set --manifest " + path("missing.json"));
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("nowhere.csv"), std::string::npos) << o.err;
}

// --threads: a 14 MB IMU CSV is parsed in chunks on as many threads as asked, and the result is the
// same to the last digit for any number (only the provenance's command line differs).
// batch (issue 12): each recording on its own, in parallel; one result per recording equal to
// calibrate's; a failing recording isolated; re-running keeps what is up to date and recomputes
// what changed; progress lines on stderr when it is not a terminal.
TEST_F(Cli, BatchRunsEachRecordingAndKeepsWhatIsUpToDate) {
  ASSERT_EQ(run("simulate --out-dir " + path("a") + " --seed 3 --duration-s 20").code, 0);
  ASSERT_EQ(run("simulate --out-dir " + path("b") + " --seed 4 --duration-s 20 --motion single_axis").code, 0);
  write("m.json", R"({"recordings": [
    {"name": "a", "imu": "a/imu.csv", "optical": "a/optical.csv", "segment": "s"},
    {"name": "b", "imu": "b/imu.csv", "optical": "b/optical.csv", "segment": "s"},
    {"name": "gone", "imu": "nowhere.csv", "optical": "a/optical.csv", "segment": "s"},
    {"name": "a_paper", "imu": "a/imu.csv", "optical": "a/optical.csv", "segment": "s", "options": {"method": "paper"}}]})");
  const Output o = run("batch " + path("m.json") + " -j 2 --out-dir " + path("out"));
  EXPECT_EQ(o.code, 3) << o.err << o.out;  // b is degenerate, gone failed
  EXPECT_NE(o.err.find("batch: [4/4]"), std::string::npos) << o.err;
  EXPECT_NE(o.out.find("4 recordings: 2 usable, 1 not usable, 1 failed"), std::string::npos) << o.out;
  const auto summary = nlohmann::json::parse(slurp(path("out/summary.json")));
  ASSERT_EQ(summary["recordings"].size(), 4u);
  EXPECT_EQ(summary["recordings"][0]["outcome"], "usable");
  EXPECT_EQ(summary["recordings"][1]["outcome"], "not_usable");
  EXPECT_EQ(summary["recordings"][1]["status"], "degenerate_motion");
  EXPECT_EQ(summary["recordings"][2]["outcome"], "failed");
  EXPECT_NE(summary["recordings"][2]["message"].get<std::string>().find("nowhere.csv"), std::string::npos);
  EXPECT_FALSE(summary["all_usable"].get<bool>());
  const std::string csv = slurp(path("out/summary.csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5) << csv;
  EXPECT_FALSE(fs::exists(path("out/gone.json")));
  // Each result is calibrate's, provenance aside.
  ASSERT_EQ(run("calibrate --imu " + path("a/imu.csv") + " --optical " + path("a/optical.csv") + " --out " + path("a.json")).code, 0);
  auto batch_a = nlohmann::json::parse(slurp(path("out/a.json")));
  auto alone = nlohmann::json::parse(slurp(path("a.json")));
  EXPECT_EQ(batch_a["provenance"]["inputs"], alone["provenance"]["inputs"]);
  batch_a.erase("provenance");
  alone.erase("provenance");
  EXPECT_EQ(batch_a, alone);
  EXPECT_EQ(nlohmann::json::parse(slurp(path("out/a_paper.json")))["method"], "paper");
  // Again: all up to date, nothing recomputed (the result files keep their bytes).
  const std::string before = slurp(path("out/a.json"));
  const Output again = run("batch " + path("m.json") + " --out-dir " + path("out"));
  EXPECT_EQ(again.code, 3);
  EXPECT_NE(again.out.find("3 already up to date"), std::string::npos) << again.out;
  EXPECT_EQ(slurp(path("out/a.json")), before);
  // A changed input is recomputed; --force recomputes all.
  std::ofstream(path("b/imu.csv"), std::ios::app) << "\n";
  const Output changed = run("batch " + path("m.json") + " -j 1 --out-dir " + path("out"));
  EXPECT_NE(changed.out.find("2 already up to date"), std::string::npos) << changed.out;
  EXPECT_NE(changed.err.find("b: not_usable"), std::string::npos) << changed.err;
  const Output forced = run("batch " + path("m.json") + " --force --out-dir " + path("out"));
  EXPECT_NE(forced.out.find("0 already up to date"), std::string::npos) << forced.out;
  // --report: one HTML report per recording, kept with its result when up to date.
  const Output reported = run("batch " + path("m.json") + " --report --out-dir " + path("out_r"));
  EXPECT_TRUE(fs::exists(path("out_r/a.html")));
  EXPECT_NE(slurp(path("out_r/a.html")).find("Methods paragraph"), std::string::npos);
  EXPECT_FALSE(fs::exists(path("out_r/gone.html")));
  const Output reported_again = run("batch " + path("m.json") + " --report --out-dir " + path("out_r"));
  EXPECT_NE(reported_again.out.find("3 already up to date"), std::string::npos) << reported_again.out;
  // On a terminal, a progress bar (util-linux's `script` gives the command one).
  if (std::system("command -v script >/dev/null 2>&1") == 0) {
    const std::string cmd = "script -qc '" + std::string(IMUALIGN_BINARY) + " batch " + path("m.json") + " --force --out-dir " +
                            path("out_tty") + "' /dev/null > " + path("tty.txt") + " 2>&1";
    ASSERT_GE(std::system(cmd.c_str()), 0);
    const std::string shown = slurp(path("tty.txt"));
    EXPECT_NE(shown.find("\r[##"), std::string::npos) << shown;
    EXPECT_NE(shown.find("] 4/4"), std::string::npos) << shown;
    EXPECT_EQ(shown.find("batch: [1/4]"), std::string::npos) << shown;
  }
  // A result file edited into something that is not a result is recomputed, not trusted.
  std::ofstream(path("out/a.json")) << R"({"q_marker_imu": [1], "provenance": {}})";
  const Output edited = run("batch " + path("m.json") + " --out-dir " + path("out"));
  EXPECT_NE(edited.err.find("a: usable"), std::string::npos) << edited.err;
  EXPECT_EQ(slurp(path("out/a.json")).find(R"("q_marker_imu": [1])"), std::string::npos);
  // A pipe as an input is a failed row, not a hang; the name "summary" is the batch's own.
  ASSERT_EQ(::mkfifo(path("fifo").c_str(), 0600), 0);
  write("pipe.json", R"({"recordings": [{"name": "p", "imu": "fifo", "optical": "a/optical.csv", "segment": "s"},
    {"name": "a", "imu": "a/imu.csv", "optical": "a/optical.csv", "segment": "s"}]})");
  const Output pipe = run("batch " + path("pipe.json") + " --out-dir " + path("out3"));
  EXPECT_EQ(pipe.code, 3);
  EXPECT_NE(pipe.out.find("p: failed"), std::string::npos) << pipe.out;
  EXPECT_NE(pipe.out.find("not a regular file"), std::string::npos) << pipe.out;
  write("summary.json.m", R"({"recordings": [{"name": "summary", "imu": "a/imu.csv", "optical": "a/optical.csv", "segment": "s"}]})");
  EXPECT_EQ(run("batch " + path("summary.json.m") + " --out-dir " + path("out4")).code, 2);
  // A manifest nested thousands deep is refused, not a stack overflow.
  write("deep.json", R"({"recordings": [{"name": "x", "imu": "a/imu.csv", "optical": "a/optical.csv", "segment": "s", "options": {"x": )" +
                         std::string(5000, '[') + std::string(5000, ']') + "}}]}");
  const Output deep = run("batch " + path("deep.json") + " --out-dir " + path("out5"));
  EXPECT_EQ(deep.code, 2) << deep.err;
  EXPECT_NE(deep.err.find("nested deeper"), std::string::npos) << deep.err;
  // A recording that fails now leaves no earlier result or report of it behind.
  write("moved.json", R"({"recordings": [{"name": "a", "imu": "a/missing.csv", "optical": "a/optical.csv", "segment": "s"}]})");
  ASSERT_TRUE(fs::exists(path("out_r/a.json")));
  ASSERT_TRUE(fs::exists(path("out_r/a.html")));
  EXPECT_EQ(run("batch " + path("moved.json") + " --out-dir " + path("out_r")).code, 3);
  EXPECT_FALSE(fs::exists(path("out_r/a.json")));
  EXPECT_FALSE(fs::exists(path("out_r/a.html")));
  // calibrate --report: a failing run removes an earlier report there, and says so.
  ASSERT_EQ(run("calibrate --imu " + path("a/imu.csv") + " --optical " + path("a/optical.csv") + " --report " + path("r.html")).code, 0);
  ASSERT_TRUE(fs::exists(path("r.html")));
  const Output failed = run("calibrate --imu " + path("nowhere.csv") + " --optical " + path("a/optical.csv") + " --report " + path("r.html"));
  EXPECT_EQ(failed.code, 2);
  EXPECT_FALSE(fs::exists(path("r.html")));
  EXPECT_NE(failed.err.find("no report written to"), std::string::npos) << failed.err;
  // A bad manifest is refused before any work (exit 2).
  write("bad.json", R"({"recordings": [{"name": "x", "imu": "a/imu.csv", "optical": "a/optical.csv", "segment": "s", "options": {"clock_drift": "maybe"}}]})");
  const Output bad = run("batch " + path("bad.json") + " --out-dir " + path("out2"));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("clock_drift"), std::string::npos) << bad.err;
}

TEST_F(Cli, ThreadsDoNotChangeTheResult) {
  ASSERT_EQ(run("simulate --out-dir " + path("sim") + " --seed 3 --duration-s 200").code, 0);
  ASSERT_GT(fs::file_size(path("sim/imu.csv")), std::uintmax_t{8} << 20) << "too small to be parsed in chunks";
  nlohmann::json results[3];
  const char* threads[] = {"1", "2", "3"};
  for (int i = 0; i < 3; ++i) {
    const Output o = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + path("sim/optical.csv") +
                         " --threads " + threads[i] + " --quiet --out " + path("r.json"));
    ASSERT_EQ(o.code, 0) << o.err;
    results[i] = nlohmann::json::parse(slurp(path("r.json")));
    results[i].erase("provenance");
  }
  EXPECT_EQ(results[0].dump(), results[1].dump());
  EXPECT_EQ(results[0].dump(), results[2].dump());
  const Output bad = run("calibrate --imu " + path("sim/imu.csv") + " --optical " + path("sim/optical.csv") + " --threads -2");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--threads"), std::string::npos) << bad.err;
}

// docs/cli.md is the project's own command-line reference: every subcommand's --help appears in it
// verbatim (regenerate with scripts/cli_reference.sh), so that it can never promise another option
// or default than the binary has.
TEST_F(Cli, ReferenceMatchesEverySubcommandsHelp) {
  const std::string doc = slurp(std::string(IMUALIGN_SOURCE_DIR) + "/docs/cli.md");
  ASSERT_FALSE(doc.empty()) << "docs/cli.md is missing";
  for (const char* sub : {"", "calibrate", "calibrate-set", "evaluate", "info", "convert", "perturb", "simulate"}) {
    const Output o = run(std::string(sub) + " --help");
    EXPECT_EQ(o.code, 0) << sub;
    EXPECT_NE(doc.find("```\n" + o.out + "```"), std::string::npos)
        << "docs/cli.md does not hold `imualign " << sub << " --help`; run bash scripts/cli_reference.sh > docs/cli.md";
  }
}

// examples/simulated is what its README's command makes, byte for byte: the committed files stay
// true to the simulator (regenerate them with that command when the simulator changes).
TEST_F(Cli, BundledSimulatedExampleIsWhatItsCommandMakes) {
  const std::string example = std::string(IMUALIGN_SOURCE_DIR) + "/examples/simulated/";
  const std::string readme = slurp(example + "README.md");
  ASSERT_NE(readme.find("simulate --out-dir examples/simulated --seed 7 --duration-s 20 \\\n        --imu-rate-hz 400 "
                        "--optical-rate-hz 100"),
            std::string::npos)
      << "the README's command changed: update this test with it";
  ASSERT_EQ(run("simulate --out-dir " + path("ex") + " --seed 7 --duration-s 20 --imu-rate-hz 400 --optical-rate-hz 100").code, 0);
  for (const char* f : {"imu.csv", "optical.csv", "truth.json"}) {
    EXPECT_TRUE(slurp(path(std::string("ex/") + f)) == slurp(example + f))
        << "examples/simulated/" << f << " is not what its README's command makes; regenerate it";
  }
}

// The README's table of formats lists every entry of the format table, by its title and --format
// name (`imualign info --format` lists the names too): adding a format without documenting it fails.
TEST_F(Cli, ReadmeTableListsEveryFormat) {
  const std::string readme = slurp(std::string(IMUALIGN_SOURCE_DIR) + "/README.md");
  const std::string table = readme.substr(readme.find("### File formats"), readme.find("### Input (generic CSV)") - readme.find("### File formats"));
  const Output o = run("info --format bogus " + path("x"));
  EXPECT_EQ(o.code, 2);
  const std::size_t open = o.err.find("(expected ");
  ASSERT_NE(open, std::string::npos) << o.err;
  std::string names = o.err.substr(open + 10, o.err.find(')', open) - open - 10);
  for (std::string& sep : std::vector<std::string>{" or ", ", "}) {
    for (std::size_t at = names.find(sep); at != std::string::npos; at = names.find(sep)) names.replace(at, sep.size(), " ");
  }
  std::stringstream words(names);
  std::string name;
  int count = 0;
  while (words >> name) {
    ++count;
    EXPECT_NE(table.find("(`" + name + "`"), std::string::npos) << "README's format table lacks --format " << name;
  }
  EXPECT_EQ(count, 8);
}

}  // namespace
