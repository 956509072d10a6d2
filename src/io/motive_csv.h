// OptiTrack Motive CSV exports (format versions 1.2x and later): a key/value first row (Format
// Version, Export Frame Rate, Rotation Type, Length Units, ...), labelled rows of column type
// ("Rigid Body", "Rigid Body Marker", "Marker"), name and quantity ("Rotation", "Position"), a
// "Frame,Time,..." row, then data. Rigid-body quaternions are written X,Y,Z,W. The parser keys
// off the labelled rows, not fixed row numbers.
#pragma once

#include <string>
#include <vector>

#include "io/csv.h"

namespace imualign {

bool looks_like_motive_csv(const std::string& path);

/// The rigid bodies with rotation columns, in file order, as --rigid-body takes them. Throws
/// InputError when the file is not the Motive layout.
std::vector<std::string> motive_rigid_bodies(const std::string& path);

/// A rigid body's orientation (q_world_marker; options.rigid_body picks one of several) or, with
/// options.marker_labels, marker trajectories. Throws InputError naming row and column, or
/// listing the rigid bodies / markers when a name is wrong.
OpticalRecording read_motive_csv(const std::string& path, const ReadOptions& options, std::string* note);

}  // namespace imualign
