// A whole file in memory: mapped when it is a regular file (no copy, no buffer to grow), read in
// one go otherwise (pipes, devices). Reading through a stringstream took a third of a 10-minute
// calibration; copying into a fresh buffer faults in every page of it.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace imualign::io {

/// The file's bytes as a std::string. Throws InputError naming the file when it cannot be opened
/// or read.
std::string read_file(const std::string& path);

/// The bytes of a file, or of a string already in memory. Move-only.
class FileBytes {
 public:
  FileBytes() = default;
  explicit FileBytes(std::string bytes) : owned_(std::move(bytes)) {}
  /// Maps a regular file read-only; anything else is read (read_file). Throws InputError.
  static FileBytes open(const std::string& path);
  FileBytes(FileBytes&& other) noexcept { *this = std::move(other); }
  FileBytes& operator=(FileBytes&& other) noexcept;
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;
  ~FileBytes();

  std::string_view view() const {
    return mapped_ != nullptr ? std::string_view(static_cast<const char*>(mapped_), mapped_size_) : std::string_view(owned_);
  }

 private:
  std::string owned_;
  void* mapped_ = nullptr;
  std::size_t mapped_size_ = 0;
};

}  // namespace imualign::io
