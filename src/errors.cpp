#include "imualign/errors.h"

namespace imualign {
namespace {
std::string format_location(const std::string& file, long row, long column, const std::string& what) {
  std::string s = file;
  if (row > 0) s.append(":").append(std::to_string(row));
  if (column > 0) s.append(": column ").append(std::to_string(column));
  s.append(": ").append(what);
  return s;
}
}  // namespace

InputError::InputError(std::string file, long row, long column, const std::string& what_expected)
    : std::runtime_error(format_location(file, row, column, what_expected)),
      file_(std::move(file)),
      row_(row),
      column_(column),
      expected_(what_expected) {}

}  // namespace imualign
