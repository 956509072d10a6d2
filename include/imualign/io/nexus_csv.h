// Vicon Nexus CSV exports: the Trajectories section (marker positions). A full export may hold
// several sections (Devices, Trajectories, Model Outputs, ...), each: a title row, a rate row, a
// names row (every third column from the third), "Frame,Sub Frame,X,Y,Z,...", a units row, then
// one row per frame; missing markers are empty cells.
#pragma once

#include <string>

#include "imualign/series.h"

namespace imualign {

/// True when the file's first non-empty line is a Nexus section title.
bool looks_like_nexus_csv(const std::string& path);

/// Marker trajectories (metres, time from the first frame). Throws InputError naming row and column.
MarkerSeries read_nexus_trajectories(const std::string& path, std::string* note);

}  // namespace imualign
