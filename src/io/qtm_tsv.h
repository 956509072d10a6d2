// Qualisys QTM TSV exports: key<TAB>value metadata lines (NO_OF_FRAMES, FREQUENCY, DATA_INCLUDED,
// MARKER_NAMES or BODY_NAMES, ...; FILE_VERSION first in newer QTM, EVENT lines), optionally a
// "Frame<TAB>Time<TAB>..." header row, then one row per frame; missing values empty (or NaN).
//  - 3D (marker trajectories): "name X, name Y, name Z" per marker, mm. The variants exported
//    without the header row, or without Frame/Time columns, are read too (time then from
//    FREQUENCY).
//  - 6D (rigid bodies, *_6D.tsv): per body X, Y, Z (mm), Roll, Pitch, Yaw (deg), Residual (mm),
//    Rot[0]..Rot[8]: the rotation matrix body -> lab listed column by column (Rot[0..2] = the
//    first column), read as q_world_marker. The Euler angles are not used: their order can be
//    changed in QTM's settings; the matrix cannot.
#pragma once

#include <string>
#include <vector>

#include "io/csv.h"

namespace imualign {

bool looks_like_qtm_tsv(const std::string& path);

/// DATA_INCLUDED is 6D (a rigid-body export). Throws InputError when the file cannot be read.
bool qtm_tsv_is_6d(const std::string& path);

/// The rigid bodies of a 6D export (BODY_NAMES), as --rigid-body takes them. Throws InputError.
std::vector<std::string> qtm_6d_bodies(const std::string& path);

/// An EVENT line of the metadata: EVENT<TAB>label<TAB>frame<TAB>time (s, as QTM writes it).
struct QtmEvent {
  std::string label;
  long frame = 0;
  double time_s = 0.0;
};
std::vector<QtmEvent> qtm_events(const std::string& path);

/// Marker trajectories (metres) of a 3D export. Throws InputError naming row and column; a 6D
/// export is named as such.
MarkerSeries read_qtm_tsv(const std::string& path, const ReadOptions& options, std::string* note);

/// The orientation of one rigid body of a 6D export: options.rigid_body, or the only one (else
/// the bodies are listed). Untracked frames (empty, NaN or an all-zero matrix) are missing; a
/// matrix that is not a rotation (|R^T R - I| > 0.01, or det < 0) is an error naming row and
/// column. Throws InputError.
OrientationSeries read_qtm_6d_tsv(const std::string& path, const ReadOptions& options, std::string* note);

}  // namespace imualign
