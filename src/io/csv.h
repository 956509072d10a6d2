// Internal to src/io: the generic CSV reader of interface.md (errors name file, row and column),
// one entry of the format table behind io/load.h; its writers are public in io/load.h.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "imualign/io/load.h"
#include "imualign/series.h"

namespace imualign {

namespace io {
/// How the table reader splits its work; tests make both small to reach every seam on small files.
struct CsvTuning {
  std::size_t piece_bytes = std::size_t{256} << 10;     ///< read and parsed at a time by each thread (in L2)
  std::size_t min_chunk_bytes = std::size_t{4} << 20;   ///< per thread: a smaller chunk costs more than it saves
  bool text_by_offset = false;  ///< text in memory is read piece by piece, as a file is (tests, fuzzer)
};
}  // namespace io

/// The column names of a generic CSV's header row (after '#' comments and blank lines), trimmed;
/// empty when the file has no header row. Throws InputError when the file cannot be opened.
std::vector<std::string> csv_column_names(const std::string& path);
/// The header names gyr_x, gyr_y and gyr_z: the file is an IMU stream, else an optical one.
bool csv_is_imu(const std::string& path);

/// Columns time, gyr_x, gyr_y, gyr_z; optional acc_*, mag_*. Throws InputError.
ImuSeries read_imu_csv(const std::string& path, const ReadOptions& options = {});
ImuSeries read_imu_csv(const std::string& path, const ReadOptions& options, const io::CsvTuning& tuning);
/// The same from text in memory; `name` stands for the file in messages.
ImuSeries read_imu_csv_text(const std::string& name, std::string text, const ReadOptions& options = {},
                            const io::CsvTuning& tuning = {});

/// Columns time and qw,qx,qy,qz, or time and LABEL_x, LABEL_y, LABEL_z per marker. Throws InputError.
OpticalRecording read_optical_csv(const std::string& path, const ReadOptions& options = {});
OpticalRecording read_optical_csv(const std::string& path, const ReadOptions& options, const io::CsvTuning& tuning);
OpticalRecording read_optical_csv_text(const std::string& name, std::string text, const ReadOptions& options = {},
                                       const io::CsvTuning& tuning = {});

}  // namespace imualign
