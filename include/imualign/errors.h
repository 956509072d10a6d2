// Typed errors for bad input and bad options. Numerical outcomes (degenerate motion, no
// convergence) are never thrown: they are reported in the result's status.
#pragma once

#include <stdexcept>
#include <string>

namespace imualign {

/// A file that cannot be read as what it should be. Names the file, the 1-based row (line in the
/// file) and column where known (0 = not applicable), and what was expected.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, long row, long column, const std::string& what_expected);
  const std::string& file() const { return file_; }
  long row() const { return row_; }
  long column() const { return column_; }
  /// What was expected, without the file, row and column.
  const std::string& expected() const { return expected_; }

 private:
  std::string file_;
  long row_;
  long column_;
  std::string expected_;
};

/// The data look as if read with the wrong convention (units, quaternion order or direction);
/// the message names the likely mistake and the flag that fixes it.
/// `stream()` says which input holds the mistake, so that a command line can name its file.
class ConventionError : public std::runtime_error {
 public:
  enum class Stream { unknown, imu, optical };
  explicit ConventionError(const std::string& what, Stream stream = Stream::unknown)
      : std::runtime_error(what), stream_(stream) {}
  Stream stream() const { return stream_; }

 private:
  Stream stream_;
};

/// Options or arguments that are invalid before any work is done.
class OptionsError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace imualign
