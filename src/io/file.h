// Reading a whole file into memory: one read into a buffer of the file's size (no growing and
// copying; a stringstream's growth took a third of a 10-minute calibration). Files are read, not
// mapped: a mapped file that another program truncates while we read it would crash the process
// (SIGBUS), and with the command line's huge-page allocator reading is as fast.
#pragma once

#include <string>

namespace imualign::io {

/// The file's bytes. Throws InputError naming the file when it cannot be opened or read.
std::string read_file(const std::string& path);

}  // namespace imualign::io
