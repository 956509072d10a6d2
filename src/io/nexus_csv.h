// Vicon Nexus CSV exports: the Trajectories section (marker positions). A full export may hold
// several sections (Devices, Trajectories, Model Outputs, ...), each: a title row, a rate row, a
// names row (every third column from the third), "Frame,Sub Frame,X,Y,Z,...", a units row, then
// one row per frame; missing markers are empty cells.
#pragma once

#include <string>

#include <string>
#include <vector>

#include "io/csv.h"

namespace imualign {

/// True when the file's first non-empty line is a Nexus section title.
bool looks_like_nexus_csv(const std::string& path);

/// One section of a Nexus export (Devices, Trajectories, Model Outputs, ...): its title, rate,
/// the names of its third row (devices or markers, non-empty cells), and its data rows.
struct NexusSection {
  std::string title;
  double rate_hz = 0.0;
  std::vector<std::string> names;
  std::size_t columns = 0;  ///< Cells of the Frame,Sub Frame,... row, the first two included.
  std::size_t rows = 0;
  long first_row = 0;       ///< 1-based line of the title.
};

/// The sections of a Nexus export, in file order. Throws InputError when the file cannot be read.
std::vector<NexusSection> nexus_sections(const std::string& path);

/// Marker trajectories (metres, time from the first frame). Throws InputError naming row and column.
MarkerSeries read_nexus_trajectories(const std::string& path, const ReadOptions& options, std::string* note);

}  // namespace imualign
