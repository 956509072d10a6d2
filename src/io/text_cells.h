// Internal to src/io: cells of a text export's line, for the vendor readers.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace imualign::io {

/// A cell without surrounding spaces, tabs, quotes, a CR, or a UTF-8 byte-order mark.
inline std::string trim_cell(std::string_view s) {
  if (s.substr(0, 3) == "\xEF\xBB\xBF") s.remove_prefix(3);
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '"')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '"')) s.remove_suffix(1);
  return std::string(s);
}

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
