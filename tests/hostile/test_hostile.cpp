// Hostile input, as a new user and a hostile tester would give it (issue 9). Every case runs the
// real command line in its own folder, under a ceiling of 10 s and 1 GB of address space, and
// asserts:
//   - the exact exit code (0 usable, 2 input or arguments, 3 undetermined; never 1, never a signal);
//   - what the message names: the file, the row and column where the fault is, the option;
//   - that no input file was changed (byte for byte), whatever the outputs were pointed at;
//   - that no NaN/inf/negative share reaches the summary or the JSON.
// Inputs are a 20 s simulated recording (fixed seed), mutated one fault at a time: the file
// corruptions are applied to the IMU file and to the optical file, and run through `calibrate`,
// `convert` and `info`; then options, file mix-ups and outputs onto inputs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
void spit(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

struct Output {
  int code = -1;
  std::string out, err;
};

const std::string kShared = std::string(IMUALIGN_SHARED_DATA) + "/";

// The base recording, made once: imu.csv, optical.csv (4 markers) and quat.csv (orientation).
const fs::path& base_dir() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("imualign_hostile_base_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    const std::string b = IMUALIGN_BINARY;
    const std::string common = " --seed 5 --duration-s 20 >/dev/null";
    if (std::system((b + " simulate --out-dir " + (d / "m").string() + common).c_str()) != 0 ||
        std::system((b + " simulate --optical-kind quaternion --out-dir " + (d / "q").string() + common).c_str()) != 0) {
      throw std::runtime_error("simulate failed");
    }
    fs::copy_file(d / "m/imu.csv", d / "imu.csv");
    fs::copy_file(d / "m/optical.csv", d / "optical.csv");
    fs::copy_file(d / "q/optical.csv", d / "quat.csv");
    return d;
  }();
  return dir;
}

// Lines of a text file (without their '\n') and back.
std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream s(text);
  std::string l;
  while (std::getline(s, l)) lines.push_back(l);
  return lines;
}
std::string join_lines(const std::vector<std::string>& lines) {
  std::string t;
  for (const auto& l : lines) t += l + "\n";
  return t;
}
std::vector<std::string> cells_of(const std::string& line) {
  std::vector<std::string> c;
  std::stringstream s(line);
  std::string x;
  while (std::getline(s, x, ',')) c.push_back(x);
  return c;
}

// A file corruption: the text of a CSV in, the corrupted text out. Lines and columns are 1-based
// as the messages count them (line 1 is the comment, 2 the header, 3 the first data row).
using Corruption = std::function<std::string(const std::string&)>;

Corruption set_cell(int line, int column, std::string value) {
  return [=](const std::string& text) {
    auto lines = lines_of(text);
    auto c = cells_of(lines[static_cast<std::size_t>(line - 1)]);
    c[static_cast<std::size_t>(column - 1)] = value;
    std::string joined;
    for (std::size_t i = 0; i < c.size(); ++i) joined += (i ? "," : "") + c[i];
    lines[static_cast<std::size_t>(line - 1)] = joined;
    return join_lines(lines);
  };
}
Corruption whole(std::function<std::string(std::string)> f) {
  return [=](const std::string& text) { return f(text); };
}
std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
  return s;
}

// What a case expects. `code` exact; every `names` substring in stderr (or in stdout for code 0:
// a warning); `summary_clean`: no "nan", "inf", "-nan" or negative percentage on stdout.
struct Expect {
  int code = 0;
  std::vector<std::string> names;
};

struct Case {
  std::string name;
  std::function<void(const fs::path&)> make;  // writes the case's files into its folder
  std::string args;                           // relative to the folder
  Expect expect;
  bool needs_data = false;                    // copies a real file from ../shared/data
};

// The case's folder starts with the three base files; `make` then corrupts or adds.
Output run_case(const fs::path& dir, const std::string& args) {
  const std::string cmd = "cd '" + dir.string() + "' && ulimit -v 1048576 && timeout 10 " + IMUALIGN_BINARY + " " +
                          args + " >stdout.txt 2>stderr.txt";
  const int status = std::system(("bash -c \"" + replace_all(cmd, "\"", "\\\"") + "\"").c_str());
  Output o;
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  o.out = slurp(dir / "stdout.txt");
  o.err = slurp(dir / "stderr.txt");
  return o;
}

bool is_output(const fs::path& p) {
  const std::string n = p.filename().string();
  return n.rfind("out", 0) == 0 || n == "stdout.txt" || n == "stderr.txt";
}

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class Hostile : public ::testing::TestWithParam<Case> {};

TEST_P(Hostile, FailsCleanlyAndNamesTheFault) {
  const Case& c = GetParam();
  if (c.needs_data && !fs::exists(kShared)) GTEST_SKIP() << "no " << kShared << " (../shared/data is not here)";
  const fs::path dir = fs::temp_directory_path() / ("imualign_hostile_" + std::to_string(::getpid()) + "_" + c.name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const char* f : {"imu.csv", "optical.csv", "quat.csv"}) fs::copy_file(base_dir() / f, dir / f);
  c.make(dir);
  // Every input as it was before the run (outputs are the files whose names start with "out").
  std::map<std::string, std::string> before;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file() && !e.is_symlink() && !is_output(e.path())) before[e.path().string()] = slurp(e.path());
  }
  const Output o = run_case(dir, c.args);
  EXPECT_EQ(o.code, c.expect.code) << "imualign " << c.args << "\nstdout:\n" << o.out << "\nstderr:\n" << o.err;
  EXPECT_EQ(o.err.find("internal error"), std::string::npos) << o.err;
  for (const auto& n : c.expect.names) {
    const std::string& where = c.expect.code == 0 ? o.out + o.err : o.err;
    EXPECT_NE(where.find(n), std::string::npos) << "expected the message to name '" << n << "'\nstdout:\n"
                                                 << o.out << "\nstderr:\n" << o.err;
  }
  for (const char* bad : {"nan", "inf ", "-nan", "-inf", " -0.0 %", "e+308"}) {
    EXPECT_EQ(o.out.find(bad), std::string::npos) << "summary shows '" << bad << "':\n" << o.out;
  }
  for (const auto& [path, text] : before) {
    ASSERT_TRUE(fs::exists(path)) << path << " was removed";
    EXPECT_TRUE(slurp(path) == text) << path << " was changed";
  }
  if (fs::exists(dir / "out.json")) {
    const std::string json = slurp(dir / "out.json");
    EXPECT_EQ(json.find("NaN"), std::string::npos);
    EXPECT_NO_THROW(nlohmann::json::parse(json));
  }
  fs::remove_all(dir);
}

// --- the table --------------------------------------------------------------------------------

void corrupt(const fs::path& dir, const std::string& file, const Corruption& f) {
  spit(dir / file, f(slurp(dir / file)));
}
std::function<void(const fs::path&)> with(const std::string& file, Corruption f) {
  return [=](const fs::path& dir) { corrupt(dir, file, f); };
}
void nothing(const fs::path&) {}

// Every data row of optical.csv through f(cells) (cells[0] is the time).
Corruption each_row(std::function<void(std::vector<std::string>&)> f) {
  return [=](const std::string& text) {
    auto lines = lines_of(text);
    for (std::size_t i = 2; i < lines.size(); ++i) {
      auto c = cells_of(lines[i]);
      f(c);
      std::string joined;
      for (std::size_t k = 0; k < c.size(); ++k) joined += (k ? "," : "") + c[k];
      lines[i] = joined;
    }
    return join_lines(lines);
  };
}
std::string number_text(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

struct FileFault {
  std::string name;
  std::function<void(const fs::path&, const std::string& file)> make;
  Expect calibrate;     // as --imu or --optical of calibrate; names may hold {file}
  int convert_code;     // `convert FILE`
  int info_code;        // `info FILE` (lenient on time: it reports rather than refuses)
};

// {file} in the expected names is the corrupted file's name.
Expect for_file(Expect e, const std::string& file) {
  for (auto& n : e.names) n = replace_all(n, "{file}", file);
  return e;
}

// The header only: the comment and header lines of the file.
Corruption whole_header_only_impl() {
  return [](const std::string& t) {
    auto l = lines_of(t);
    l.resize(2);
    return join_lines(l);
  };
}

std::vector<FileFault> file_faults() {
  auto edit = [](Corruption f) { return [f](const fs::path& d, const std::string& file) { corrupt(d, file, f); }; };
  auto text = [](std::string t) { return [t](const fs::path& d, const std::string& file) { spit(d / file, t); }; };
  std::vector<FileFault> v;
  v.push_back({"missing", [](const fs::path& d, const std::string& f) { fs::remove(d / f); }, {2, {"{file}", "cannot open"}}, 2, 2});
  v.push_back({"empty", text(""), {2, {"{file}", "empty"}}, 2, 2});
  v.push_back({"directory", [](const fs::path& d, const std::string& f) { fs::remove(d / f); fs::create_directory(d / f); },
               {2, {"{file}", "directory"}}, 2, 2});
  v.push_back({"binary", text(std::string("\x7f" "ELF\x02\x01\x01\0\0\0\0\0\0\0\0\0\x03\0>\0", 20) + std::string(3000, '\x90')),
               {2, {"{file}"}}, 2, 2});
  v.push_back({"header_only", edit(whole_header_only_impl()), {2, {"{file}", "no data"}}, 2, 2});
  v.push_back({"utf16", [](const fs::path& d, const std::string& file) {
                 const std::string t = slurp(d / file);
                 std::string u = "\xFF\xFE";
                 for (char c : t) u += std::string(1, c) + '\0';
                 spit(d / file, u);
               },
               {2, {"{file}", "UTF-16"}}, 2, 2});
  v.push_back({"control_bytes", edit(set_cell(47, 2, "\x01\x02")), {2, {"{file}:47: column 2", "found '?" "?'"}}, 2, 2});
  v.push_back({"bom", edit(whole([](std::string t) { return "\xEF\xBB\xBF" + t; })), {0, {}}, 0, 0});
  v.push_back({"crlf", edit(whole([](std::string t) { return replace_all(t, "\n", "\r\n"); })), {0, {}}, 0, 0});
  v.push_back({"semicolons", edit(whole([](std::string t) { return replace_all(t, ",", ";"); })), {0, {}}, 0, 0});
  v.push_back({"tabs", edit(whole([](std::string t) { return replace_all(t, ",", "\t"); })), {0, {}}, 0, 0});
  v.push_back({"decimal_commas",
               edit(whole([](std::string t) { return replace_all(replace_all(t, ",", ";"), ".", ","); })), {0, {}}, 0, 0});
  v.push_back({"cut_in_last_number", edit(whole([](std::string t) { return t.substr(0, t.size() - 4); })),
               {0, {"{file} does not end with a newline"}}, 0, 0});
  v.push_back({"nan_value", edit(set_cell(40, 2, "nan")), {0, {}}, 0, 0});
  v.push_back({"empty_cell", edit(set_cell(41, 3, "")), {0, {}}, 0, 0});
  v.push_back({"minus_zero", edit(set_cell(42, 2, "-0")), {0, {}}, 0, 0});
  v.push_back({"inf_value", edit(set_cell(43, 2, "inf")), {2, {"{file}:43: column 2"}}, 2, 2});
  v.push_back({"1e308_value", edit(set_cell(44, 3, "1e308")), {2, {"{file}:44: column 3", "beyond"}}, 2, 2});
  v.push_back({"1e160_value", edit(set_cell(45, 4, "1e160")), {2, {"{file}:45: column 4", "beyond"}}, 2, 2});
  v.push_back({"word_value", edit(set_cell(46, 2, "oops")), {2, {"{file}:46: column 2", "oops"}}, 2, 2});
  v.push_back({"duplicate_time", edit([](const std::string& t) {
                 auto l = lines_of(t);
                 l[49] = cells_of(l[48])[0] + l[49].substr(l[49].find(','));
                 return join_lines(l);
               }),
               {2, {"{file}:50: column 1", "strictly increasing"}}, 2, 0});
  v.push_back({"backward_time", edit(set_cell(60, 1, "-5")), {2, {"{file}:60: column 1", "strictly increasing"}}, 2, 0});
  v.push_back({"first_time_-1e308", edit(set_cell(3, 1, "-1e308")), {2, {"{file}:3: column 1", "first row"}}, 2, 0});
  v.push_back({"first_time_-1e5", edit(set_cell(3, 1, "-1e5")), {2, {"{file}:3: column 1", "first row"}}, 2, 0});
  v.push_back({"first_time_-1e9", edit(set_cell(3, 1, "-1e9")), {2, {"{file}:3: column 1", "first row"}}, 2, 0});
  v.push_back({"last_time_1e9", edit([](const std::string& t) {
                 auto l = lines_of(t);
                 const int last = static_cast<int>(l.size());
                 return set_cell(last, 1, "1e9")(t);
               }),
               {2, {"{file}", "last row"}}, 2, 0});
  v.push_back({"time_missing", edit(set_cell(70, 1, "")), {2, {"{file}:70: column 1", "time"}}, 2, 2});
  v.push_back({"extra_column_cells", edit([](const std::string& t) {
                 auto l = lines_of(t);
                 l[80] += ",1,2";
                 return join_lines(l);
               }),
               {2, {"{file}:81"}}, 2, 2});
  v.push_back({"short_row", edit([](const std::string& t) {
                 auto l = lines_of(t);
                 l[90] = l[90].substr(0, l[90].rfind(','));
                 return join_lines(l);
               }),
               {2, {"{file}:91"}}, 2, 2});
  return v;
}

std::vector<Case> cases() {
  std::vector<Case> all;
  const std::string cal = "calibrate --imu imu.csv --optical optical.csv --out out.json";
  for (const FileFault& f : file_faults()) {
    for (const std::string file : {"imu.csv", "optical.csv"}) {
      const std::string tag = f.name + "_" + file.substr(0, file.find('.'));
      auto make = [f, file](const fs::path& d) { f.make(d, file); };
      all.push_back({"calibrate_" + tag, make, cal, for_file(f.calibrate, file)});
      Expect conv{f.convert_code, f.convert_code == 2 ? std::vector<std::string>{file} : std::vector<std::string>{}};
      all.push_back({"convert_" + tag, make, "convert " + file + " --out out.csv", conv});
      Expect info{f.info_code, f.info_code == 2 ? std::vector<std::string>{file} : std::vector<std::string>{}};
      all.push_back({"info_" + tag, make, "info " + file, info});
    }
  }
  // Options: each refused with the option named, or accepted with a warning naming it.
  struct OptionCase {
    std::string name, options;
    Expect expect;
  };
  const std::vector<OptionCase> options = {
      {"max_offset_1e12", "--max-time-offset-s 1e12", {2, {"--max-time-offset-s"}}},
      {"max_offset_inf", "--max-time-offset-s inf", {2, {"--max-time-offset-s", "finite"}}},
      {"max_offset_nan", "--max-time-offset-s nan", {2, {"--max-time-offset-s"}}},
      {"max_offset_zero", "--max-time-offset-s 0", {2, {"--max-time-offset-s"}}},
      {"max_offset_word", "--max-time-offset-s lots", {2, {"--max-time-offset-s"}}},
      {"max_offset_1e9", "--max-time-offset-s 1e9", {0, {}}},
      {"offset_1e300", "--time-offset-s 1e300", {2, {"--time-offset-s"}}},
      {"offset_inf", "--time-offset-s inf", {2, {"--time-offset-s"}}},
      {"offset_nan", "--time-offset-s nan", {2, {"--time-offset-s"}}},
      {"offset_far", "--time-offset-s 1e6", {3, {"insufficient_data", "overlap"}}},
      {"offset_zero", "--time-offset-s 0", {0, {}}},
      {"imu_rate_nan", "--imu-rate-hz nan", {2, {"--imu-rate-hz"}}},
      {"imu_rate_negative", "--imu-rate-hz -5", {2, {"--imu-rate-hz"}}},
      {"rate_window_1000", "--rate-window-s 1000", {2, {"--rate-window-s"}}},
      {"rate_window_zero", "--rate-window-s 0", {2, {"--rate-window-s"}}},
      {"rate_window_inf", "--rate-window-s inf", {2, {"--rate-window-s"}}},
      {"method_bogus", "--method bogus", {2, {"--method"}}},
      {"clock_drift_bogus", "--clock-drift maybe", {2, {"--clock-drift"}}},
      {"gyro_unit_bogus", "--gyro-unit rpm", {2, {"--gyro-unit"}}},
      {"format_bogus", "--format xls", {2, {"--format", "xls"}}},
      {"format_c3d_on_csv", "--format c3d", {2, {"optical.csv"}}},
      {"unknown_option", "--frobnicate", {2, {"--frobnicate"}}},
      {"markers_duplicate", "--markers M1,M1,M2", {2, {"M1", "twice"}}},
      {"markers_two", "--markers M1,M2", {2, {"3 markers"}}},
      {"markers_unknown", "--markers M1,M2,X9", {2, {"X9", "M1, M2, M3, M4"}}},
      {"markers_three", "--markers M1,M2,M3", {0, {}}},
      {"gyro_deg_on_rad", "--gyro-unit deg/s", {2, {"imu.csv", "--gyro-unit"}}},
      {"marker_mm_on_m", "--marker-unit mm", {2, {"optical.csv", "--marker-unit"}}},
      {"drift_with_paper", "--method paper --clock-drift on", {0, {"--clock-drift", "ignored"}}},
      {"window_with_paper", "--method paper --rate-window-s 0.2", {0, {"--rate-window-s", "ignored"}}},
      {"max_with_offset", "--time-offset-s 0 --max-time-offset-s 5", {0, {"--max-time-offset-s", "ignored"}}},
      {"quat_order_with_markers", "--quat-order xyzw", {0, {"--quat-order", "ignored"}}},
      {"rigid_body_on_csv", "--rigid-body B1", {0, {"--rigid-body", "ignored"}}},
      {"truth_missing", "--truth nothere.json", {2, {"nothere.json"}}},
  };
  for (const auto& o : options) all.push_back({"option_" + o.name, nothing, cal + " " + o.options, o.expect});

  // Files mixed up, and the optical stream as orientation.
  const std::string q = "calibrate --imu imu.csv --optical quat.csv --out out.json";
  all.push_back({"mix_imu_as_optical", nothing, "calibrate --imu imu.csv --optical imu.csv", {2, {"imu.csv", "IMU"}}});
  all.push_back({"mix_optical_as_imu", nothing, "calibrate --imu optical.csv --optical optical.csv",
                 {2, {"optical.csv", "gyr_x"}}});
  all.push_back({"mix_swapped", nothing, "calibrate --imu optical.csv --optical imu.csv", {2, {"optical.csv"}}});
  all.push_back({"quaternions", nothing, q, {0, {}}});
  all.push_back({"quat_norm_2", with("quat.csv", set_cell(100, 2, "2")), q, {2, {"quat.csv:100", "norm"}}});
  all.push_back({"quat_1e308", with("quat.csv", set_cell(101, 3, "1e308")), q, {2, {"quat.csv:101"}}});
  all.push_back({"quat_scalar_last",
                 with("quat.csv", each_row([](std::vector<std::string>& c) { std::rotate(c.begin() + 1, c.begin() + 2, c.end()); })),
                 q, {2, {"quat.csv", "--quat-order xyzw"}}});
  all.push_back({"quat_inverse", with("quat.csv", each_row([](std::vector<std::string>& c) {
                                   for (int i = 2; i < 5; ++i) c[static_cast<std::size_t>(i)] = number_text(-std::stod(c[static_cast<std::size_t>(i)]));
                                 })),
                 q, {2, {"quat.csv", "--invert-quaternions"}}});
  all.push_back({"no_overlap", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                 c[0] = number_text(std::stod(c[0]) + 5000.0);
                               })),
                 cal, {3, {"insufficient_data"}}});
  all.push_back({"markers_mm_as_m", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                       for (std::size_t i = 1; i < c.size(); ++i) c[i] = number_text(1000.0 * std::stod(c[i]));
                                     })),
                 cal, {2, {"optical.csv", "--marker-unit mm"}}});
  all.push_back({"gyro_deg_as_rad", with("imu.csv", each_row([](std::vector<std::string>& c) {
                                       for (std::size_t i = 1; i < c.size(); ++i) c[i] = number_text(180.0 / M_PI * std::stod(c[i]));
                                     })),
                 cal, {2, {"imu.csv", "--gyro-unit deg/s"}}});
  all.push_back({"markers_coincident", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                          for (int i = 0; i < 3; ++i) c[static_cast<std::size_t>(4 + i)] = c[static_cast<std::size_t>(1 + i)];
                                        })),
                 cal, {2, {"M1", "M2", "coincide"}}});
  all.push_back({"markers_collinear", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                         for (int i = 0; i < 3; ++i) {
                                           const double a = std::stod(c[static_cast<std::size_t>(1 + i)]);
                                           const double b = std::stod(c[static_cast<std::size_t>(4 + i)]);
                                           c[static_cast<std::size_t>(7 + i)] = number_text(0.5 * (a + b));
                                           c[static_cast<std::size_t>(10 + i)] = number_text(1.5 * b - 0.5 * a);
                                         }
                                       })),
                 cal, {2, {"optical.csv", "line"}}});

  // Outputs onto inputs: refused, every input unchanged (checked for every case).
  auto link = [](const char* target, const char* name, bool hard) {
    return [=](const fs::path& d) {
      if (hard) {
        fs::create_hard_link(d / target, d / name);
      } else {
        fs::create_symlink(target, d / name);
      }
    };
  };
  const std::string inputs = "calibrate --imu imu.csv --optical optical.csv";
  all.push_back({"out_onto_imu", nothing, inputs + " --out imu.csv", {2, {"--out imu.csv", "destroy"}}});
  all.push_back({"out_onto_optical", nothing, inputs + " --out ./optical.csv", {2, {"--out ./optical.csv", "destroy"}}});
  all.push_back({"out_onto_symlink", link("optical.csv", "link.csv", false), inputs + " --out link.csv", {2, {"destroy"}}});
  all.push_back({"out_onto_hardlink", link("imu.csv", "hard.csv", true), inputs + " --out hard.csv", {2, {"destroy"}}});
  all.push_back({"out_onto_truth", [](const fs::path& d) { spit(d / "truth.json", "{}"); },
                 inputs + " --out truth.json --truth truth.json", {2, {"truth.json"}}});
  all.push_back({"out_in_missing_folder", nothing, inputs + " --out nothere/r.json", {2, {"nothere", "does not exist"}}});
  all.push_back({"out_is_folder", [](const fs::path& d) { fs::create_directory(d / "outdir"); }, inputs + " --out outdir",
                 {2, {"outdir", "directory"}}});
  all.push_back({"convert_onto_input", nothing, "convert imu.csv --out imu.csv", {2, {"destroy"}}});
  all.push_back({"convert_onto_other_input", link("imu.csv", "alias.csv", false), "convert alias.csv --out imu.csv",
                 {2, {"destroy"}}});
  all.push_back({"perturb_onto_inputs", nothing, "perturb --imu imu.csv --optical optical.csv --out-dir .",
                 {2, {"--out-dir", "overwrite"}}});
  all.push_back({"perturb_into_file", nothing, "perturb --imu imu.csv --optical optical.csv --out-dir quat.csv",
                 {2, {"--out-dir", "not a folder"}}});
  all.push_back({"simulate_into_file", nothing, "simulate --out-dir quat.csv", {2, {"quat.csv"}}});
  // Real vendor files, cut or corrupted: the binary formats name the file and what is wrong; the
  // text exports name the row and column.
  auto head_of = [](std::string from, std::size_t bytes, std::string to) {
    return [=](const fs::path& d) {
      std::string text = slurp(kShared + from);
      spit(d / to, text.substr(0, std::min(bytes, text.size())));
    };
  };
  const std::string vicon = "c3d/ezc3d/Vicon.c3d", broad = "datasets/broad/02_undisturbed_slow_rotation_B.hdf5";
  const std::string xsens = "imu_exports/xsens_mtmanager/MT_012005D6_031-000_00B421AF.txt";
  all.push_back({"c3d_cut_in_parameters", head_of(vicon, 3000, "cut.c3d"), "calibrate --imu imu.csv --optical cut.c3d",
                 {2, {"cut.c3d", "truncated"}}, true});
  all.push_back({"c3d_cut_in_data", head_of(vicon, 40000, "cut.c3d"), "info cut.c3d", {0, {"file truncated?"}}, true});
  all.push_back({"hdf5_cut", head_of(broad, 100000, "cut.hdf5"), "calibrate --imu cut.hdf5 --optical cut.hdf5",
                 {2, {"cut.hdf5"}}, true});
  all.push_back({"hdf5_as_both", head_of(broad, 1u << 30, "b.hdf5"), "calibrate --imu b.hdf5 --optical b.hdf5 --out out.json",
                 {0, {}}, true});
  all.push_back({"hdf5_convert_needs_stream", head_of(broad, 1u << 30, "b.hdf5"), "convert b.hdf5 --out out.csv",
                 {2, {"--stream"}}, true});
  all.push_back({"xsens_huge_gyro", [=](const fs::path& d) {
                   auto lines = lines_of(slurp(kShared + xsens));
                   std::stringstream row(lines[19]);
                   std::vector<std::string> cells;
                   std::string cell;
                   while (std::getline(row, cell, '\t')) cells.push_back(cell);
                   cells[17] = "1e300";
                   std::string joined;
                   for (std::size_t i = 0; i < cells.size(); ++i) joined += (i ? "\t" : "") + cells[i];
                   lines[19] = joined;
                   spit(d / "x.txt", join_lines(lines));
                 },
                 "calibrate --imu x.txt --optical optical.csv", {2, {"x.txt:20: column 18", "beyond"}}, true});
  // Found by a hostile tester: special outputs, swapped labels, a marker never seen, offsets beyond
  // the spans but within the range allowed, a forced format that the file is not.
  all.push_back({"out_onto_fifo", [](const fs::path& d) { ::mkfifo((d / "fifo").c_str(), 0644); },
                 inputs + " --out fifo", {2, {"--out fifo", "not a regular file"}}});
  all.push_back({"out_empty", nothing, inputs + " --out ''", {2, {"--out is empty"}}});
  all.push_back({"markers_swap_half_the_time", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                                  if (static_cast<long>(std::stod(c[0])) % 2 == 1) {
                                                    for (int i = 0; i < 3; ++i) std::swap(c[static_cast<std::size_t>(1 + i)], c[static_cast<std::size_t>(4 + i)]);
                                                  }
                                                })),
                 cal, {3, {"poor_fit", "swap labels"}}});
  all.push_back({"marker_4_never_seen", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                           for (int i = 0; i < 3; ++i) c[static_cast<std::size_t>(10 + i)] = "";
                                         })),
                 cal, {0, {"marker M4 is never seen"}}});
  all.push_back({"marker_1_never_seen", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                           for (int i = 0; i < 3; ++i) c[static_cast<std::size_t>(1 + i)] = "";
                                         })),
                 cal, {2, {"optical.csv", "M1 is never seen"}}});
  all.push_back({"offset_beyond_the_spans_within_the_range", with("optical.csv", each_row([](std::vector<std::string>& c) {
                                                                c[0] = number_text(std::stod(c[0]) + 100.0);
                                                              })),
                 cal + " --max-time-offset-s 105", {0, {}}});
  all.push_back({"perturb_huge_q_delta", nothing,
                 "perturb --imu imu.csv --optical optical.csv --out-dir outp --q-delta 1e300,1e300,0,0", {0, {}}});
  all.push_back({"info_format_forced_wrongly", nothing, "info imu.csv --format nexus", {2, {"is not a Vicon Nexus CSV"}}});
  all.push_back({"truth_zero_quaternion", [](const fs::path& d) { spit(d / "t.json", "{\"q_marker_imu\": [0, 0, 0, 0]}"); },
                 cal + " --truth t.json", {2, {"t.json", "nonzero"}}});
  all.push_back({"info_directory", [](const fs::path& d) { fs::create_directory(d / "sub"); }, "info sub",
                 {2, {"sub", "directory"}}});
  return all;
}

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
  std::string n = info.param.name;
  for (char& ch : n) {
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  }
  return n;
}

INSTANTIATE_TEST_SUITE_P(Cases, Hostile, ::testing::ValuesIn(cases()), case_name);

}  // namespace
