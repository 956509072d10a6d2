// C3D reader (www.c3d.org): header and parameter section; Intel, DEC (VAX floats) and SGI/MIPS
// (big-endian) files; integer storage with POINT:SCALE and floating-point storage; the residual
// word (negative = missing, NaN); POINT:LABELS, LABELS2, ... made unique; POINT:UNITS to metres;
// POINT:RATE; frame ranges from the header, POINT:FRAMES and TRIAL:ACTUAL_START/END_FIELD (for
// recordings longer than 65535 frames); analog data stepped over. Malformed files throw
// InputError naming the byte offset; a data section shorter than declared is read as far as it
// goes, with a warning. Never a crash or a hang: every read is bounds-checked.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "imualign/series.h"

namespace imualign {

/// One parameter: type -1 char, 1 byte, 2 int16, 4 float; dims as stored; raw bytes decoded.
struct C3dParameter {
  int type = 0;
  std::vector<int> dims;
  std::vector<double> numbers;       ///< type 1, 2, 4: the values (int16 as signed).
  std::vector<std::string> strings;  ///< type -1: the strings (first dimension = length), right-trimmed.
};

struct C3dFile {
  std::string processor;            ///< "Intel", "DEC" or "MIPS".
  bool float_storage = false;       ///< POINT:SCALE < 0.
  double point_scale = 0.0;         ///< As stored (negative = float storage).
  double point_rate_hz = 0.0;
  int points = 0;                   ///< POINT:USED (or the header).
  int analog_channels = 0;          ///< ANALOG:USED.
  int analog_samples_per_frame = 0;
  long first_frame = 0;             ///< File frame numbers (1-based as stored; TRIAL when present).
  long last_frame = 0;
  std::size_t frames_declared = 0;
  std::size_t frames = 0;           ///< Complete frames read.
  int data_start_block = 0;
  std::size_t invalid_samples = 0;  ///< Point samples whose residual word is negative.
  std::string units;                ///< POINT:UNITS as written ("mm" when absent).
  double unit_to_m = 1e-3;
  std::vector<std::string> raw_labels;  ///< As in the file (trimmed).
  MarkerSeries markers;             ///< Metres; time = frame index / rate, from the first frame.
  std::map<std::string, C3dParameter> parameters;  ///< "GROUP:NAME", upper case.
  std::vector<std::string> warnings;
};

/// Reads a C3D file. Throws InputError (file, byte offset in the message) when it is not one.
C3dFile read_c3d(const std::string& path);
/// The same from bytes in memory; `name` stands for the file in messages.
C3dFile read_c3d_bytes(const std::string& name, std::string bytes);

/// True when the first bytes look like a C3D header (key byte 0x50).
bool looks_like_c3d(const std::string& path);

}  // namespace imualign
