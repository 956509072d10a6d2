// C3D reader (www.c3d.org): header and parameter section; Intel, DEC (VAX floats) and SGI/MIPS
// (big-endian) files; integer storage with POINT:SCALE and floating-point storage; the residual
// word (negative = missing, NaN); POINT:LABELS, LABELS2, ... made unique; POINT:UNITS to metres;
// POINT:RATE; frame ranges from the header, POINT:FRAMES and TRIAL:ACTUAL_START/END_FIELD (for
// recordings longer than 65535 frames); analog data, read on request with ANALOG:SCALE, OFFSET
// and GEN_SCALE, else stepped over; events (the header's event block and the EVENT group); the
// ROTATION group (rigid-body 4x4 matrices, Theia3D and others) as q_world_marker. Malformed files throw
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

/// An event: from the header's event block (label only, up to 18) or an EVENT/EVENTS group.
struct C3dEvent {
  std::string label, context, description;
  double time_s = 0.0;   ///< As stored: seconds of the trial (EVENT:TIMES minutes*60 + seconds).
  bool from_header = false;
};

/// One rigid body of the ROTATION group: per rotation frame a 4x4 transform body -> world, stored
/// column by column (16 floats) plus a reliability float (negative = not tracked).
struct C3dRigidBody {
  std::string label;
  OrientationSeries orientation;             ///< q_world_marker; missing_quat() = not tracked.
  std::vector<Vector3d> position_world_m;    ///< The translation column, metres (NaN = not tracked).
  std::size_t not_rotations = 0;             ///< Matrices that were no rotation, taken as missing.
};

struct C3dReadOptions {
  /// Decode the analog values (C3dFile::analog). Off: they are stepped over, which keeps memory
  /// small for long recordings with many channels. Default: false.
  bool analog = false;
};

struct C3dFile {
  std::string processor;            ///< "Intel", "DEC" or "MIPS".
  bool float_storage = false;       ///< POINT:SCALE < 0.
  double point_scale = 0.0;         ///< As stored (negative = float storage).
  double point_rate_hz = 0.0;
  int points = 0;                   ///< POINT:USED (or the header).
  int analog_channels = 0;          ///< ANALOG:USED.
  int analog_samples_per_frame = 0;
  double analog_rate_hz = 0.0;      ///< ANALOG:RATE, else point rate x samples per frame.
  std::vector<std::string> analog_labels;  ///< ANALOG:LABELS, LABELS2, ... (unique).
  std::vector<std::string> analog_units;   ///< ANALOG:UNITS per channel ("" when absent).
  /// [channel][sample] = (raw - OFFSET) * SCALE * GEN_SCALE; only with C3dReadOptions::analog.
  std::vector<std::vector<double>> analog;
  std::vector<C3dEvent> events;     ///< Header events, then EVENT (or EVENTS) group events.
  double rotation_rate_hz = 0.0;    ///< Point rate x ROTATION:RATIO (0: no ROTATION group).
  std::vector<C3dRigidBody> rigid_bodies;  ///< The ROTATION group, in file order.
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
C3dFile read_c3d(const std::string& path, const C3dReadOptions& options = {});
/// The same from bytes in memory; `name` stands for the file in messages.
C3dFile read_c3d_bytes(const std::string& name, std::string bytes, const C3dReadOptions& options = {});

/// True when the first bytes look like a C3D header (key byte 0x50).
bool looks_like_c3d(const std::string& path);

}  // namespace imualign
