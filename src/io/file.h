// Reading a whole file into memory: one read into a buffer of the file's size (no growing and
// copying; a stringstream's growth took a third of a 10-minute calibration). Files are read, not
// mapped: a mapped file that another program truncates while we read it would crash the process
// (SIGBUS), and with the command line's huge-page allocator reading is as fast.
//
// Large text tables are not read whole: ByteSource reads a regular file piece by piece where it is
// wanted (pread), so that a reader parses each piece while it is in the cache and never holds the
// file's bytes and its values at once.
#pragma once

#include <cstddef>
#include <string>
#include <utility>

namespace imualign::io {

/// The file's bytes. Throws InputError naming the file when it cannot be opened or read.
std::string read_file(const std::string& path);

/// A file's bytes, read where they are wanted: a regular file stays open and is read by offset;
/// a pipe, a device or text given in memory is held in memory whole.
class ByteSource {
 public:
  /// Opens `path`. Throws InputError naming it when it cannot be opened or read.
  static ByteSource open(const std::string& path);
  /// Text in memory; `name` stands for the file in messages. With `by_offset` it is read as a
  /// file is (memory() is nullptr), so that tests and the fuzzer reach the readers' piece seams.
  static ByteSource text(const std::string& name, std::string bytes, bool by_offset = false);

  ByteSource(ByteSource&& other) noexcept;
  ByteSource& operator=(ByteSource&&) = delete;
  ByteSource(const ByteSource&) = delete;
  ByteSource& operator=(const ByteSource&) = delete;
  ~ByteSource();

  const std::string& path() const { return path_; }
  /// The size when opened (bytes).
  std::size_t size() const { return size_; }
  /// The bytes in memory, or nullptr when they are read by offset.
  const char* memory() const { return fd_ < 0 && !by_offset_ ? bytes_.data() : nullptr; }
  /// Copies bytes [offset, offset + n) into `to`; safe on several threads at once. Throws
  /// InputError when the file has become shorter since it was opened, or cannot be read.
  void read(std::size_t offset, std::size_t n, char* to) const;

 private:
  ByteSource(std::string path, int fd, std::size_t size, std::string bytes, bool by_offset)
      : path_(std::move(path)), fd_(fd), size_(size), bytes_(std::move(bytes)), by_offset_(by_offset) {}
  std::string path_;
  int fd_ = -1;
  std::size_t size_ = 0;
  std::string bytes_;  // when fd_ < 0
  bool by_offset_ = false;
};

}  // namespace imualign::io
