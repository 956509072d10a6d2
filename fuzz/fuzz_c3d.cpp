// libFuzzer target: any bytes given to the C3D reader end in a result or an InputError, never a
// crash, a hang or undefined behaviour (run under AddressSanitizer and UBSan: scripts/fuzz.sh).
#include <cstddef>
#include <cstdint>
#include <string>

#include "imualign/errors.h"
#include "io/c3d.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    imualign::C3dReadOptions options;
    options.analog = true;  // every section decoded
    imualign::read_c3d_bytes("fuzz.c3d", std::string(reinterpret_cast<const char*>(data), size), options);
  } catch (const imualign::InputError&) {
  }
  return 0;
}
