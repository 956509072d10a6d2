// libFuzzer target: any text given to the CSV readers (IMU and optical) ends in a result or an
// InputError, never a crash or undefined behaviour (scripts/fuzz.sh).
#include <cstddef>
#include <cstdint>
#include <string>

#include "imualign/errors.h"
#include "io/csv.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    imualign::read_imu_csv_text("fuzz.csv", text);
  } catch (const imualign::InputError&) {
  }
  try {
    imualign::read_optical_csv_text("fuzz.csv", text);
  } catch (const imualign::InputError&) {
  }
  return 0;
}
