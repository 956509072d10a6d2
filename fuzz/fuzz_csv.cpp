// libFuzzer target: any text given to the CSV readers (IMU and optical) ends in a result or an
// InputError, never a crash or undefined behaviour (scripts/fuzz.sh). Each text is read at once,
// and piece by piece as a file is (pieces of 7 bytes, chunks of 64 on three threads), where the
// result and the error must be the same.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>

#include "imualign/errors.h"
#include "io/csv.h"

namespace {

// The series (or the error's message) as text, to compare the two ways of reading.
template <class Read>
std::string outcome(Read&& read) {
  try {
    const auto series = read();
    std::string s;
    char buf[40];
    for (double t : series.first) s += (std::snprintf(buf, sizeof buf, "%a,", t), buf);
    return s + (std::snprintf(buf, sizeof buf, "%a", series.second), buf);
  } catch (const imualign::InputError& e) {
    return e.what();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  imualign::io::CsvTuning pieces;
  pieces.text_by_offset = true;
  pieces.piece_bytes = 7;
  pieces.min_chunk_bytes = 64;
  imualign::ReadOptions three;
  three.threads = 3;
  for (const imualign::io::CsvTuning& tuning : {imualign::io::CsvTuning(), pieces}) {
    const imualign::ReadOptions& options = tuning.text_by_offset ? three : imualign::ReadOptions();
    const std::string imu = outcome([&] {
      const imualign::ImuSeries s = imualign::read_imu_csv_text("fuzz.csv", text, options, tuning);
      return std::make_pair(s.time_s, s.gyro_imu_rad_s.empty() ? 0.0 : s.gyro_imu_rad_s.back().sum());
    });
    const std::string optical = outcome([&] {
      const imualign::OpticalRecording r = imualign::read_optical_csv_text("fuzz.csv", text, options, tuning);
      return std::make_pair(r.kind == imualign::OpticalRecording::Kind::markers ? r.markers.time_s : r.orientation.time_s,
                            static_cast<double>(r.markers.positions_world_m.size() + r.orientation.q_world_marker.size()));
    });
    static thread_local std::string first;
    if (!tuning.text_by_offset) {
      first = imu + "|" + optical;
    } else if (first != imu + "|" + optical) {
      __builtin_trap();  // read in pieces, the text gave another result
    }
  }
  return 0;
}
