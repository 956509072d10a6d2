// Internal to src/io: cells of a text export's line, for the vendor readers.
#pragma once

#include <fast_float/fast_float.h>

#include <cmath>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "imualign/errors.h"

namespace imualign::io {

/// A cell without surrounding spaces, tabs, quotes, a CR, or a UTF-8 byte-order mark.
inline std::string trim_cell(std::string_view s) {
  if (s.substr(0, 3) == "\xEF\xBB\xBF") s.remove_prefix(3);
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '"')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '"')) s.remove_suffix(1);
  return std::string(s);
}

/// A cell as a number: empty = missing (NaN); anything that is not wholly a finite number throws
/// InputError naming file, row and column ("expected a number<context>, found '...'"). Readers
/// that take words such as NaN for missing check them before.
inline double number_cell(const std::string& text, const std::string& path, long row, long column,
                          const std::string& context = "") {
  if (text.empty()) return std::numeric_limits<double>::quiet_NaN();
  double v = 0.0;
  const auto r = fast_float::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size() || !std::isfinite(v)) {
    throw InputError(path, row, column, "expected a number" + context + ", found '" + text.substr(0, 40) + "'");
  }
  return v;
}

/// A line with no cells, or one empty cell: a blank line.
inline bool blank(const std::vector<std::string>& cells) { return cells.empty() || (cells.size() == 1 && cells[0].empty()); }

/// Names joined for a message: "a, b, c".
inline std::string join(const std::vector<std::string>& names, const char* separator = ", ") {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : separator) + n;
  return s;
}

/// The trimmed cells of a line, split at `separator` outside double quotes; a trailing separator
/// gives a last, empty cell.
inline std::vector<std::string> split_cells(std::string_view line, char separator) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  bool quoted = false;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i < line.size() && line[i] == '"') quoted = !quoted;
    if (i == line.size() || (line[i] == separator && !quoted)) {
      cells.push_back(trim_cell(line.substr(start, i - start)));
      start = i + 1;
    }
  }
  return cells;
}

}  // namespace imualign::io
