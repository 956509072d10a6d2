// Qualisys QTM TSV exports, 3D (marker trajectories): key<TAB>value metadata lines (NO_OF_FRAMES,
// FREQUENCY, MARKER_NAMES, DATA_INCLUDED, ...; FILE_VERSION first in newer QTM), optionally a
// "Frame<TAB>Time<TAB>name X..." header row, then one row per frame; coordinates in mm, missing
// ones empty. The variants exported without the header row, or without Frame/Time columns, are
// read too (time then from FREQUENCY).
#pragma once

#include <string>

#include "imualign/series.h"

namespace imualign {

bool looks_like_qtm_tsv(const std::string& path);

/// Marker trajectories (metres). Throws InputError naming row and column; a 6DOF export is
/// named as not read yet.
MarkerSeries read_qtm_tsv(const std::string& path, std::string* note);

}  // namespace imualign
