// Reading a whole file into memory in one read, into a buffer sized from the file: no growing
// and copying (a stringstream's growth took a third of a 10-minute calibration's time).
#pragma once

#include <string>

namespace imualign::io {

/// The file's bytes. Throws InputError naming the file when it cannot be opened or read.
std::string read_file(const std::string& path);

}  // namespace imualign::io
