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

/// Text without surrounding spaces, tabs, quotes, CRs or NULs (C3D pads its labels with them):
/// the one trim of every reader.
inline std::string_view trim_view(std::string_view s) {
  auto pad = [](char c) { return c == ' ' || c == '\t' || c == '"' || c == '\r' || c == '\0'; };
  while (!s.empty() && pad(s.front())) s.remove_prefix(1);
  while (!s.empty() && pad(s.back())) s.remove_suffix(1);
  return s;
}

/// A cell without surrounding padding (trim_view) or a UTF-8 byte-order mark.
inline std::string trim_cell(std::string_view s) {
  if (s.substr(0, 3) == "\xEF\xBB\xBF") s.remove_prefix(3);
  return std::string(trim_view(s));
}

/// Text echoed in a message: control bytes (a binary or mis-encoded file) shown as '?'.
inline std::string printable(std::string s) {
  for (char& c : s) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  }
  return s;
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
    throw InputError(path, row, column, "expected a number" + context + ", found '" + printable(text.substr(0, 40)) + "'");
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

/// The one item of a file that `wanted` names (by its name, or by its alias where given: an APDM
/// sensor's id), or the only one when `wanted` is empty: its index. Throws InputError naming the
/// file and every item, and the option that chooses: "the file holds 2 rigid bodies (A, B): choose
/// one with --rigid-body NAME"; "no rigid body 'C' (rigid bodies in the file: A, B)".
inline std::size_t choose_one(const std::vector<std::string>& names, const std::string& wanted, const std::string& path,
                              const std::string& item, const std::string& items, const std::string& option,
                              const std::vector<std::string>& aliases = {}) {
  const std::string list = join(names);
  if (wanted.empty()) {
    if (names.size() == 1) return 0;
    throw InputError(path, 0, 0,
                     names.empty() ? "the file holds no " + items
                                   : "the file holds " + std::to_string(names.size()) + " " + items + " (" + list +
                                         "): choose one with " + option + " NAME");
  }
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == wanted || (i < aliases.size() && aliases[i] == wanted)) return i;
  }
  throw InputError(path, 0, 0, "no " + item + " '" + wanted + "' (" + items + " in the file: " + list + ")");
}

/// The indices of the `wanted` labels among a file's `labels`, in `wanted`'s order (all, in file
/// order, when `wanted` is empty). Throws InputError naming the first label that is not there and
/// every label the file has (at `row`, 0 when none applies).
inline std::vector<std::size_t> select_labels(const std::vector<std::string>& labels, const std::vector<std::string>& wanted,
                                              const std::string& path, long row = 0) {
  std::vector<std::size_t> chosen;
  if (wanted.empty()) {
    for (std::size_t j = 0; j < labels.size(); ++j) chosen.push_back(j);
    return chosen;
  }
  for (const auto& label : wanted) {
    std::size_t j = 0;
    while (j < labels.size() && labels[j] != label) ++j;
    if (j == labels.size()) throw InputError(path, row, 0, "no marker '" + label + "' (markers in the file: " + join(labels) + ")");
    chosen.push_back(j);
  }
  return chosen;
}

}  // namespace imualign::io
