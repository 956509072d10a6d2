// libFuzzer target: any bytes as a file given to the format detection, `info`, and the IMU and
// optical loaders — so every vendor text reader (Nexus, Motive, QTM 3D/6D, Xsens, APDM) and the
// generic CSV — end in a result or one of our errors, never a crash, a hang or undefined
// behaviour (scripts/fuzz.sh). HDF5 input is skipped: that parser is libhdf5's, not ours.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "imualign/errors.h"
#include "imualign/io/load.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  if (bytes.rfind("\x89HDF", 0) == 0) return 0;
  static const std::string path = "/tmp/imualign_fuzz_text_" + std::to_string(::getpid()) + ".txt";
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  imualign::ReadOptions options;
  options.imu_rate_hz = 100.0;  // lets rate-less Xsens exports through to their data rows
  auto attempt = [](auto&& f) {
    try {
      f();
    } catch (const imualign::InputError&) {
    } catch (const imualign::OptionsError&) {
    }
  };
  attempt([&] { imualign::describe_file(path, options); });
  attempt([&] { imualign::load_imu(path, options); });
  attempt([&] { imualign::load_optical(path, options); });
  return 0;
}
