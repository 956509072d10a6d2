// Generic CSV reader and writer (interface.md, "CSV input").
#include "io/csv.h"

#include <fast_float/fast_float.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <exception>
#include <map>
#include <string_view>
#include <unistd.h>

#include "imualign/errors.h"
#include "io/file.h"
#include "pipeline.h"
#include "text_cells.h"
#include "time_axis.h"

namespace imualign {
namespace {

const double kNan = std::numeric_limits<double>::quiet_NaN();


std::string_view trim(std::string_view s) { return io::trim_view(s); }

// Bytes a UTF-8 byte-order mark takes at the start of a file (Excel writes one), else 0.
std::size_t bom_size(std::string_view text) { return text.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0; }

// The header's separator: the most frequent of ',', ';' and tab (spreadsheets in many locales
// write ';' or tabs, and then often decimal commas).
char separator_of(std::string_view header) {
  const auto count = [&](char c) { return std::count(header.begin(), header.end(), c); };
  char best = ',';
  for (char c : {';', '\t'}) {
    if (count(c) > count(best)) best = c;
  }
  return best;
}

// The readers parse into Eigen's vectors and quaternions in place, as rows of doubles.
static_assert(sizeof(Vector3d) == 3 * sizeof(double) && sizeof(Quaterniond) == 4 * sizeof(double));

// Where wanted column i of row k goes: base + k * stride (the caller's series, in place).
struct Destination {
  double* base;
  std::size_t stride;
};

// A table's data rows: how many, and on which lines of the file. Rows are counted in parts, one
// per chunk of the file that a thread parsed.
struct Rows {
  struct Part {
    std::size_t first_row = 0;  // its first row's number in the table (from 0)
    long line_base = 0;         // lines of the file before the part's first line
    // (row, line), both counted in the part (row from 0, line from 1), where a row does not
    // follow on the line after the previous row's: blank or comment lines lie between.
    std::vector<std::pair<std::size_t, long>> breaks;
  };
  std::size_t count = 0;
  std::vector<Part> parts;
  // A row that could not be read, after the `count` rows before it: thrown by the caller once it
  // has checked those (check_time), so that the first problem in the file is the one named.
  std::exception_ptr deferred;

  // Row k's line in the file.
  long line(std::size_t k) const {
    const auto in = std::upper_bound(parts.begin(), parts.end(), k, [](std::size_t v, const Part& p) { return v < p.first_row; });
    const Part& p = *std::prev(in);
    const std::size_t r = k - p.first_row;
    const auto it = std::upper_bound(p.breaks.begin(), p.breaks.end(), r,
                                     [](std::size_t v, const std::pair<std::size_t, long>& b) { return v < b.first; });
    if (it == p.breaks.begin()) return p.line_base + 1 + static_cast<long>(r);
    const auto& b = *std::prev(it);
    return p.line_base + b.second + static_cast<long>(r - b.first);
  }
};

// A table of numbers with named columns; rows are kept as they come (line numbers kept). The
// header is read from the file's head; the data rows are read piece by piece, on as many threads
// as asked, each parsing its chunk of the file (split at line boundaries) while it is in the cache.
class CsvTable {
 public:
  CsvTable(io::ByteSource source, const io::CsvTuning& tuning) : source_(std::move(source)), tuning_(tuning) {
    const std::size_t size = source_.size();
    if (const char* m = source_.memory()) {
      text_ = std::string_view(m, size);
      read_head(true);
      return;
    }
    // The head: from 64 KiB, four times more until the header and the first data row lie in it.
    for (std::size_t want = std::min(size, std::size_t{64} << 10);; want = std::min(size, 4 * want)) {
      head_.resize(want);
      source_.read(0, want, head_.data());
      text_ = head_;
      if (read_head(want == size)) return;
    }
  }

  CsvTable(const CsvTable&) = delete;  // text_ views head_ or the source's bytes
  CsvTable& operator=(const CsvTable&) = delete;

  const std::string& path() const { return source_.path(); }
  long header_line() const { return header_line_; }
  bool has(const std::string& name) const { return columns_.count(name) > 0; }
  const std::vector<std::string>& names() const { return names_; }  // in file order
  std::size_t index(const std::string& name) const {
    const auto it = columns_.find(name);
    if (it == columns_.end()) {
      if (header_is_numbers()) {
        throw InputError(path(), header_line_, 0, "the first row holds numbers, not column names: expected a header row "
                                                  "naming the columns (time, ...); an export without its header cannot be read");
      }
      throw InputError(path(), header_line_, 0, "missing column '" + name + "' (header has: " + joined_names() + ")");
    }
    return it->second;
  }
  // Every cell of the header row (split at commas, tabs and spaces) is a number: data, not names.
  bool header_is_numbers() const {
    std::size_t numbers = 0;
    for (const auto& n : names_) {
      std::size_t i = 0;
      while (i < n.size()) {
        const std::size_t j = n.find_first_of(" \t", i);
        const std::string token = n.substr(i, j == std::string::npos ? std::string::npos : j - i);
        i = j == std::string::npos ? n.size() : j + 1;
        if (token.empty()) continue;
        double v = 0.0;
        const auto r = fast_float::from_chars(token.data(), token.data() + token.size(), v);
        if (r.ec != std::errc() || r.ptr != token.data() + token.size()) return false;
        ++numbers;
      }
    }
    return numbers > 0;
  }
  std::string joined_names() const {
    std::string s;
    for (const auto& n : names_) s += (s.empty() ? "" : ",") + n;
    return io::printable(s.substr(0, 300));
  }

  // The wanted columns of every data row, parsed on `threads` threads (0 = all cores) in chunks
  // split at line boundaries, straight into the caller's series: allocate(n) is called once with
  // n >= the rows (the lines of the data) and returns each wanted column's destination for n rows.
  // The values and any error are the same for any number of threads.
  template <class Allocate>
  Rows read_rows(const std::vector<std::size_t>& wanted, unsigned threads, Allocate&& allocate) const {
    std::vector<int> slot(fields_.size(), -1);
    for (std::size_t i = 0; i < wanted.size(); ++i) slot[wanted[i]] = static_cast<int>(i);
    // A header on the last line without its newline leaves the data's start past the end.
    const std::size_t end = source_.size(), begin = std::min(first_data_pos_, end);
    threads = resolve_threads(threads);
    const std::size_t chunks =
        std::clamp<std::size_t>((end - begin) / std::max<std::size_t>(tuning_.min_chunk_bytes, 1), 1, threads);
    std::vector<std::size_t> cut = {begin};
    for (std::size_t c = 1; c < chunks; ++c) cut.push_back(line_start_after(std::max(begin + (end - begin) * c / chunks, cut.back())));
    cut.push_back(end);
    // f(c) for each chunk, chunk 0 on this thread (f catches its own errors).
    auto on_every_chunk = [chunks](auto&& f) { run_on_threads(chunks, f); };
    // Each chunk's lines bound its rows: every chunk parses into its own stretch of the series,
    // and the stretches close up afterwards where blank or comment lines left rows out.
    std::vector<std::size_t> lines(chunks, 0);
    std::vector<std::exception_ptr> errors(chunks);
    on_every_chunk([&](std::size_t c) {
      try {
        lines[c] = count_lines(cut[c], cut[c + 1]);
      } catch (...) {
        errors[c] = std::current_exception();
      }
    });
    for (const auto& e : errors) {
      if (e) std::rethrow_exception(e);
    }
    // A data row holds a separator per field but one and its line end: no chunk holds more rows
    // than its bytes allow, however many blank lines it has (a 1 MB file of blank lines and 9000
    // columns asked for 72 GB by its lines).
    std::vector<std::size_t> room(chunks + 1, 0);  // room[c]: chunk c's first row
    const std::size_t fields = std::max<std::size_t>(fields_.size(), 1);
    for (std::size_t c = 0; c < chunks; ++c) {
      room[c + 1] = room[c] + std::min(lines[c], (cut[c + 1] - cut[c] + 1) / fields + 1);
    }
    const std::vector<Destination> into = allocate(std::max<std::size_t>(room[chunks], 1));  // never empty series
    Rows out;
    out.parts.resize(chunks);
    std::vector<std::size_t> rows(chunks, 0);
    on_every_chunk([&](std::size_t c) {
      try {
        parse_range(cut[c], cut[c + 1], slot, into, room[c], room[c + 1], &out.parts[c], &rows[c]);
      } catch (...) {
        errors[c] = std::current_exception();
      }
    });
    // The first error in file order: its line is counted from its chunk's start. The rows before
    // it are kept, and the error deferred, so that a problem the caller finds in them (a time
    // going back, a value beyond any sensor) is named first, as the earlier one in the file.
    long base = first_data_line_;
    for (std::size_t c = 0; c < chunks; ++c) {
      if (errors[c]) {
        try {
          std::rethrow_exception(errors[c]);
        } catch (const ChunkError& e) {
          out.deferred = std::make_exception_ptr(InputError(path(), base + e.line, e.column, e.what));
        }
      }
      Rows::Part& part = out.parts[c];
      part.line_base = base;
      part.first_row = out.count;
      if (room[c] != out.count) {  // close up behind rows the chunks before left out
        for (const Destination& d : into) {
          for (std::size_t r = 0; r < rows[c]; ++r) d.base[(out.count + r) * d.stride] = d.base[(room[c] + r) * d.stride];
        }
      }
      out.count += rows[c];
      base += static_cast<long>(lines[c]);
      if (out.deferred) {  // the chunks after it are parsed, but not kept
        out.parts.resize(c + 1);
        break;
      }
    }
    if (out.count == 0) {
      if (out.deferred) std::rethrow_exception(out.deferred);
      throw InputError(path(), header_line_, 0, "no data rows after the header");
    }
    return out;
  }

 private:
  // An error in a chunk, its line counted from the chunk's start (1 = its first line).
  struct ChunkError {
    long line;
    long column;
    std::string what;
  };

  // Reads the header row (and, with ';' or tabs between the cells, looks at the first data row for
  // decimal commas) from text_, the file's head; false when they may lie beyond it.
  bool read_head(bool whole) {
    if (text_.rfind("\xFF\xFE", 0) == 0 || text_.rfind("\xFE\xFF", 0) == 0) {
      throw InputError(path(), 0, 0, "is UTF-16 text (as some Windows tools save it): save it as UTF-8 or ASCII");
    }
    std::size_t pos = bom_size(text_);
    long line = 0;
    std::string_view header;
    bool ended = false;
    const bool found = next_content_line(&pos, &line, &header, &ended);
    if (!whole && !(found && ended)) return false;
    if (!found) {
      throw InputError(path(), 0, 0, text_.empty() ? "the file is empty (expected a header row)"
                                                   : "no header row (only comments or blank lines)");
    }
    header_line_ = line;
    // Old Mac files end their lines with '\r' alone: the whole file would be one header line.
    const std::size_t cr = header.find('\r');
    if (cr != std::string_view::npos && cr + 1 < header.size()) {
      throw InputError(path(), header_line_, 0,
                       "the lines end in a carriage return alone (old Mac format): save the file with LF or CRLF "
                       "line ends");
    }
    separator_ = separator_of(header);
    fields_.clear();
    split(header, &fields_);
    columns_.clear();
    names_.clear();
    for (std::size_t i = 0; i < fields_.size(); ++i) {
      const std::string name(trim(fields_[i]));
      if (name.empty()) continue;
      if (!columns_.emplace(name, i).second) {
        throw InputError(path(), header_line_, static_cast<long>(i + 1), "column '" + name + "' appears twice");
      }
      names_.push_back(name);
    }
    first_data_pos_ = pos;
    first_data_line_ = line;
    // Decimal commas: with ';' or tabs between the cells, a ',' in the first data row's cells.
    if (separator_ != ',') {
      std::string_view first;
      std::size_t p = pos;
      long l = line;
      bool first_ended = false;
      const bool has_first = next_content_line(&p, &l, &first, &first_ended);
      if (!whole && !(has_first && first_ended)) return false;
      decimal_comma_ = has_first && first.find(',') != std::string_view::npos;
    }
    return true;
  }

  // The start of the first line that begins after `at` (or the end).
  std::size_t line_start_after(std::size_t at) const {
    const std::size_t end = source_.size();
    if (const char* m = source_.memory()) {
      const void* nl = std::memchr(m + at, '\n', end - at);
      return nl == nullptr ? end : static_cast<std::size_t>(static_cast<const char*>(nl) - m) + 1;
    }
    char piece[4096];
    while (at < end) {
      const std::size_t n = std::min(sizeof piece, end - at);
      source_.read(at, n, piece);
      if (const void* nl = std::memchr(piece, '\n', n)) return at + static_cast<std::size_t>(static_cast<const char*>(nl) - piece) + 1;
      at += n;
    }
    return end;
  }

  // The lines in [from, to): its newlines, and one more for a last line without its newline.
  std::size_t count_lines(std::size_t from, std::size_t to) const {
    std::size_t lines = 0;
    each_piece(from, to, [&](const char* p, const char* end, bool) {
      lines += static_cast<std::size_t>(std::count(p, end, '\n'));
      return end;
    });
    return lines + (to > from && last_byte(to) != '\n');
  }
  char last_byte(std::size_t to) const {
    char c = 0;
    if (const char* m = source_.memory()) return m[to - 1];
    source_.read(to - 1, 1, &c);
    return c;
  }

  // f(begin, end, last) on the bytes of [from, to), piece by piece from the file (in memory: at
  // once; `last` for the last piece); f returns where it stopped, and the bytes after that come
  // again at the start of the next piece (a line split by the piece's end). A line longer than a
  // piece doubles the read.
  template <class F>
  void each_piece(std::size_t from, std::size_t to, F&& f) const {
    if (const char* m = source_.memory()) {
      f(m + from, m + to, true);
      return;
    }
    std::string buffer;
    std::size_t pos = from, carry = 0;
    while (pos < to) {
      const std::size_t n = std::min(to - pos, std::max(tuning_.piece_bytes, carry));
      if (buffer.size() < carry + n) buffer.resize(carry + n);
      source_.read(pos, n, buffer.data() + carry);
      pos += n;
      const char* stop = f(buffer.data(), buffer.data() + carry + n, pos == to);
      carry = static_cast<std::size_t>(buffer.data() + carry + n - stop);
      std::memmove(buffer.data(), stop, carry);
    }
  }

  // Parses the rows of [from, to) (whole lines) into rows first_row, first_row + 1, ... (before
  // end_row) of `into`; *done counts them, up to an error too.
  void parse_range(std::size_t from, std::size_t to, const std::vector<int>& slot, const std::vector<Destination>& into,
                   std::size_t first_row, std::size_t end_row, Rows::Part* part, std::size_t* done) const {
    std::vector<double> values(into.size());
    // Counted here and handed out on every way out (an error keeps the rows before it): the
    // chunks' counters share a cache line, and a shared counter bumped on every row made the
    // threads fight over it (a third of the parse).
    std::size_t rows = 0;
    struct HandOut {
      const std::size_t& rows;
      std::size_t* done;
      ~HandOut() { *done = rows; }
    } hand_out{rows, done};
    long line = 0, last_row_line = 0;
    each_piece(from, to, [&](const char* p, const char* end, bool last) {
      const char* stop = end;  // whole lines only, but in the last piece
      if (!last) {
        const void* nl = ::memrchr(p, '\n', static_cast<std::size_t>(end - p));
        stop = nl == nullptr ? p : static_cast<const char*>(nl) + 1;
      }
      while (p < stop) {
        const char* eol = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(stop - p)));
        if (eol == nullptr) eol = stop;
        ++line;
        const char* row_end = eol;
        if (row_end > p && row_end[-1] == '\r') --row_end;
        const std::string_view row(p, static_cast<std::size_t>(row_end - p));
        p = eol + 1;
        const std::string_view t = trim(row);
        if (t.empty() || t.front() == '#') continue;
        if (line != last_row_line + 1) part->breaks.emplace_back(rows, line);
        last_row_line = line;
        parse_row(row, slot, values.data(), line);
        const std::size_t k = first_row + rows;
        if (k >= end_row) throw ChunkError{line, 0, "the file changed while it was read (more lines than counted)"};
        for (std::size_t i = 0; i < into.size(); ++i) into[i].base[k * into[i].stride] = values[i];
        ++rows;
      }
      return stop;
    });
  }

  // One row: every field walked once, the wanted ones parsed (fast_float straight from the
  // text; a cell it cannot take whole goes to parse(), which handles blanks, nan, decimal
  // commas and the messages).
  void parse_row(std::string_view row, const std::vector<int>& slot, double* values, long line) const {
    const char* p = row.data();
    const char* const end = row.data() + row.size();
    const std::size_t fields = fields_.size();
    for (std::size_t col = 0; col < fields; ++col) {
      if (col > 0) {
        if (p >= end) throw ChunkError{line, 0, field_count_message(row)};
        ++p;  // the separator
      }
      const int k = slot[col];
      if (k >= 0 && !decimal_comma_) {
        double v = 0.0;
        const auto r = fast_float::from_chars(p, end, v);
        if (r.ec == std::errc() && (r.ptr == end || *r.ptr == separator_) && std::isfinite(v)) {
          values[k] = v;
          p = r.ptr;
          continue;
        }
      }
      const char* cell_end = static_cast<const char*>(std::memchr(p, separator_, static_cast<std::size_t>(end - p)));
      if (cell_end == nullptr) cell_end = end;
      if (k >= 0) {
        try {
          values[k] = parse(std::string_view(p, static_cast<std::size_t>(cell_end - p)), 0, static_cast<long>(col + 1));
        } catch (const InputError& e) {
          throw ChunkError{line, e.column(), e.expected()};
        }
      }
      p = cell_end;
    }
    if (p != end) throw ChunkError{line, 0, field_count_message(row)};
  }
  std::string field_count_message(std::string_view row) const {
    std::vector<std::string_view> cells;
    split(row, &cells);
    return "expected " + std::to_string(fields_.size()) + " fields as in the header, found " + std::to_string(cells.size());
  }

  // The next line of text_ at or after *pos that is neither blank nor a '#' comment; *line counts
  // lines (1-based: it is the number of the line returned); *ended tells whether a newline ends it.
  bool next_content_line(std::size_t* pos, long* line, std::string_view* row, bool* ended) const {
    while (*pos < text_.size()) {
      std::size_t end = text_.find('\n', *pos);
      *ended = end != std::string_view::npos;
      if (!*ended) end = text_.size();
      *row = text_.substr(*pos, end - *pos);
      *pos = end + 1;
      ++*line;
      const std::string_view t = trim(*row);
      if (!t.empty() && t.front() != '#') return true;
    }
    return false;
  }
  void split(std::string_view row, std::vector<std::string_view>* out) const {
    out->clear();
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = row.find(separator_, start);
      if (comma == std::string_view::npos) {
        out->push_back(row.substr(start));
        return;
      }
      out->push_back(row.substr(start, comma - start));
      start = comma + 1;
    }
  }
  double parse(std::string_view cell, long line, long column) const {
    std::string_view s = trim(cell);
    if (s.empty()) return kNan;
    char decimal[64];
    if (decimal_comma_ && s.size() < sizeof decimal) {
      std::copy(s.begin(), s.end(), decimal);
      std::replace(decimal, decimal + s.size(), ',', '.');
      s = std::string_view(decimal, s.size());
    }
    if (s.size() == 3 && (s[0] == 'n' || s[0] == 'N') && (s[1] == 'a' || s[1] == 'A') && (s[2] == 'n' || s[2] == 'N')) {
      return kNan;
    }
    double v = 0.0;
    const auto r = fast_float::from_chars(s.data(), s.data() + s.size(), v);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) {
      throw InputError(path(), line, column,
                       "expected a number (or empty/nan for missing) in column '" + io::printable(column_name(column)) +
                           "', found '" + io::printable(std::string(s.substr(0, 40))) + "'");
    }
    return v;
  }
  std::string column_name(long column) const {
    const auto i = static_cast<std::size_t>(column - 1);
    return i < fields_.size() ? std::string(trim(fields_[i])) : std::string();
  }

  io::ByteSource source_;
  io::CsvTuning tuning_;
  std::string head_;       // the file's first bytes, when it is read by offset
  std::string_view text_;  // the head, or the whole text when it is in memory
  std::vector<std::string_view> fields_;  // the header's cells, in text_
  std::map<std::string, std::size_t> columns_;
  std::vector<std::string> names_;
  long header_line_ = 0;
  std::size_t first_data_pos_ = 0;
  long first_data_line_ = 0;   // lines before the first data row
  char separator_ = ',';
  bool decimal_comma_ = false;
};


std::string shortest(double v) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// The destinations of n rows of `series`' vectors in columns (x, y, z), and of its scalars.
std::vector<Destination> vector_columns(std::vector<Vector3d>* v, std::size_t n, std::size_t per_row = 1) {
  v->resize(n * per_row);
  std::vector<Destination> d;
  for (std::size_t j = 0; j < per_row; ++j) {
    for (Eigen::Index axis = 0; axis < 3; ++axis) d.push_back({v->data()[j].data() + axis, 3 * per_row});
  }
  return d;
}

// The first row (from 0) where a coordinate of the vectors (per_row to a row) lies beyond `limit`;
// `rows` when none does.
std::size_t first_beyond(const std::vector<Vector3d>& v, std::size_t rows, double limit, std::size_t per_row = 1) {
  for (std::size_t i = 0; i < rows * per_row; ++i) {
    if (std::abs(v[i].x()) > limit || std::abs(v[i].y()) > limit || std::abs(v[i].z()) > limit) return i / per_row;
  }
  return rows;
}

// The rows' checks in file order, as if row by row: each row's time (TimeAxis), then its values;
// `first_bad` is the first row whose values fail (rows.count if none) and fail(k) throws its error.
template <class Fail>
void check_time(const std::vector<double>& t, const Rows& rows, const std::string& path, long column, bool strict,
                std::size_t first_bad, Fail&& fail) {
  io::TimeAxis time(path, column, strict);
  const std::size_t last = std::min(first_bad + 1, rows.count);
  std::size_t k = 0;
  for (const Rows::Part& p : rows.parts) {  // the lines part by part, without a search per row
    const std::size_t part_end = std::min(last, &p == &rows.parts.back() ? last : (&p + 1)->first_row);
    std::size_t b = 0;
    long line = p.line_base + 1;
    for (; k < part_end; ++k) {
      const std::size_t r = k - p.first_row;
      if (b < p.breaks.size() && p.breaks[b].first == r) line = p.line_base + p.breaks[b++].second;
      time.check(line, t[k]);
      ++line;
    }
  }
  if (first_bad < rows.count) fail(first_bad);
  if (rows.deferred) std::rethrow_exception(rows.deferred);
  time.finish();
}

ImuSeries read_imu_csv_table(const CsvTable& table, const ReadOptions& options) {
  const std::string& path = table.path();
  std::vector<std::size_t> cols = {table.index("time"), table.index("gyr_x"), table.index("gyr_y"),
                                   table.index("gyr_z")};
  const bool has_acc = !options.gyro_only && table.has("acc_x") && table.has("acc_y") && table.has("acc_z");
  const bool has_mag = !options.gyro_only && table.has("mag_x") && table.has("mag_y") && table.has("mag_z");
  for (const char* axis : {"x", "y", "z"}) {
    if (has_acc) cols.push_back(table.index(std::string("acc_") + axis));
  }
  for (const char* axis : {"x", "y", "z"}) {
    if (has_mag) cols.push_back(table.index(std::string("mag_") + axis));
  }
  ImuSeries imu;
  const Rows rows = table.read_rows(cols, options.threads, [&](std::size_t n) {
    imu.time_s.resize(n);
    std::vector<Destination> d = {{imu.time_s.data(), 1}};
    for (auto* v : {&imu.gyro_imu_rad_s, has_acc ? &imu.acc_imu_m_s2 : nullptr, has_mag ? &imu.mag_imu : nullptr}) {
      if (v == nullptr) continue;
      const std::vector<Destination> xyz = vector_columns(v, n);
      d.insert(d.end(), xyz.begin(), xyz.end());
    }
    return d;
  });
  const std::size_t n = rows.count;
  imu.time_s.resize(n);
  imu.gyro_imu_rad_s.resize(n);
  if (has_acc) imu.acc_imu_m_s2.resize(n);
  if (has_mag) imu.mag_imu.resize(n);
  const std::size_t first_bad = std::min({first_beyond(imu.gyro_imu_rad_s, n, kMaxGyroValue),
                                          has_acc ? first_beyond(imu.acc_imu_m_s2, n, kMaxAccValue) : n,
                                          has_mag ? first_beyond(imu.mag_imu, n, kMaxMagValue) : n});
  check_time(imu.time_s, rows, path, static_cast<long>(cols[0] + 1), options.strict_time, first_bad, [&](std::size_t k) {
    for (std::size_t i = 1; i < cols.size(); ++i) {
      const bool gyro = i < 4, acc = !gyro && has_acc && i < 7;
      const Vector3d& v = gyro ? imu.gyro_imu_rad_s[k] : acc ? imu.acc_imu_m_s2[k] : imu.mag_imu[k];
      io::within(v[static_cast<Eigen::Index>((i - 1) % 3)], gyro ? kMaxGyroValue : acc ? kMaxAccValue : kMaxMagValue,
                 path, rows.line(k), static_cast<long>(cols[i] + 1), gyro ? "gyro" : acc ? "accelerometer" : "magnetometer");
    }
  });
  if (options.gyro_unit == GyroUnit::deg_s) {
    for (Vector3d& w : imu.gyro_imu_rad_s) w *= M_PI / 180.0;
  }
  return imu;
}

OpticalRecording read_optical_csv_table(const CsvTable& table, const ReadOptions& options) {
  const std::string& path = table.path();
  OpticalRecording rec;
  const std::size_t time_col = table.index("time");
  const bool has_quat = table.has("qw") && table.has("qx") && table.has("qy") && table.has("qz");
  if (has_quat && options.marker_labels.empty()) {
    rec.kind = OpticalRecording::Kind::orientation;
    const std::vector<std::size_t> cols = {time_col, table.index("qw"), table.index("qx"), table.index("qy"),
                                           table.index("qz")};
    auto& out = rec.orientation;
    // Columns qw, qx, qy, qz into Eigen's (x, y, z, w); with --quat-order xyzw they hold x, y, z, w.
    const bool wxyz = options.quat_order == QuatOrder::wxyz;
    const Rows rows = table.read_rows(cols, options.threads, [&](std::size_t n) {
      out.time_s.resize(n);
      out.q_world_marker.resize(n);
      double* q = out.q_world_marker.data()->coeffs().data();
      return std::vector<Destination>{{out.time_s.data(), 1}, {q + (wxyz ? 3 : 0), 4}, {q + (wxyz ? 0 : 1), 4},
                                      {q + (wxyz ? 1 : 2), 4}, {q + (wxyz ? 2 : 3), 4}};
    });
    out.time_s.resize(rows.count);
    out.q_world_marker.resize(rows.count);
    std::size_t first_bad = rows.count;
    for (std::size_t k = 0; k < rows.count; ++k) {
      Quaterniond& q = out.q_world_marker[k];
      if (!q.coeffs().allFinite()) {
        q = missing_quat();
        continue;
      }
      const double norm = q.norm();
      if (!(std::abs(norm - 1.0) <= options.max_quat_norm_error)) {
        first_bad = k;
        break;
      }
      q.coeffs() /= norm;
      if (options.invert_quaternions) q = q.conjugate();
    }
    check_time(out.time_s, rows, path, static_cast<long>(time_col + 1), options.strict_time, first_bad, [&](std::size_t k) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "quaternion (columns qw,qx,qy,qz) has norm %.6g, expected a unit quaternion (within %.3g)",
                    out.q_world_marker[k].norm(), options.max_quat_norm_error);
      throw InputError(path, rows.line(k), static_cast<long>(cols[1] + 1), buf);
    });
    return rec;
  }
  if (table.has("gyr_x") && table.has("gyr_y") && table.has("gyr_z")) {
    throw InputError(path, table.header_line(), 0,
                     "holds IMU columns (gyr_x, gyr_y, gyr_z), not markers or orientation: it is an IMU file; give it "
                     "as --imu, and the optical recording as --optical");
  }
  // Marker trajectories: every LABEL with LABEL_x, LABEL_y, LABEL_z, in file order.
  std::vector<std::string> labels;
  for (const auto& name : table.names()) {
    if (name.size() > 2 && name.compare(name.size() - 2, 2, "_x") == 0) {
      const std::string label = name.substr(0, name.size() - 2);
      if (table.has(label + "_y") && table.has(label + "_z")) labels.push_back(label);
    }
  }
  if (labels.empty()) {
    throw InputError(path, table.header_line(), 0,
                     "expected orientation columns qw,qx,qy,qz or marker columns LABEL_x,LABEL_y,LABEL_z (header "
                     "has: " + table.joined_names() + ")");
  }
  std::vector<std::string> chosen;
  for (std::size_t j : io::select_labels(labels, options.marker_labels, path, table.header_line())) chosen.push_back(labels[j]);
  std::vector<std::size_t> cols = {time_col};
  for (const auto& label : chosen) {
    for (const char* axis : {"_x", "_y", "_z"}) cols.push_back(table.index(label + axis));
  }
  rec.kind = OpticalRecording::Kind::markers;
  auto& out = rec.markers;
  out.labels = chosen;
  const std::size_t m = chosen.size();
  const Rows rows = table.read_rows(cols, options.threads, [&](std::size_t n) {
    out.time_s.resize(n);
    std::vector<Destination> d = {{out.time_s.data(), 1}};
    const std::vector<Destination> xyz = vector_columns(&out.positions_world_m, n, m);
    d.insert(d.end(), xyz.begin(), xyz.end());
    return d;
  });
  out.time_s.resize(rows.count);
  out.positions_world_m.resize(rows.count * m);
  const std::size_t first_bad = first_beyond(out.positions_world_m, rows.count, kMaxMarkerValue, m);
  check_time(out.time_s, rows, path, static_cast<long>(time_col + 1), options.strict_time, first_bad, [&](std::size_t k) {
    for (std::size_t i = 1; i < cols.size(); ++i) {
      io::within(out.positions_world_m[k * m + (i - 1) / 3][static_cast<Eigen::Index>((i - 1) % 3)], kMaxMarkerValue,
                 path, rows.line(k), static_cast<long>(cols[i] + 1), "marker position");
    }
  });
  const double scale = options.marker_unit == LengthUnit::mm ? 1e-3 : 1.0;
  for (Vector3d& p : out.positions_world_m) {
    if (!p.allFinite()) p.setConstant(kNan);  // a marker is present only with all three coordinates
    p *= scale;
  }
  return rec;
}

}  // namespace

std::vector<std::string> csv_column_names(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, 0, "cannot open the file");
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    std::string_view t = trim(line);
    if (first) t.remove_prefix(bom_size(t));
    first = false;
    t = trim(t);
    if (t.empty() || t.front() == '#') continue;
    const char separator = separator_of(t);
    std::vector<std::string> names;
    std::size_t start = 0;
    while (true) {
      const std::size_t at = t.find(separator, start);
      names.emplace_back(trim(t.substr(start, at == std::string_view::npos ? std::string_view::npos : at - start)));
      if (at == std::string_view::npos) return names;
      start = at + 1;
    }
  }
  return {};
}

bool csv_is_imu(const std::string& path) {
  const std::vector<std::string> names = csv_column_names(path);
  for (const char* c : {"gyr_x", "gyr_y", "gyr_z"}) {
    if (std::find(names.begin(), names.end(), c) == names.end()) return false;
  }
  return true;
}

ImuSeries read_imu_csv(const std::string& path, const ReadOptions& options) {
  return read_imu_csv(path, options, io::CsvTuning());
}

ImuSeries read_imu_csv(const std::string& path, const ReadOptions& options, const io::CsvTuning& tuning) {
  return read_imu_csv_table(CsvTable(io::ByteSource::open(path), tuning), options);
}

ImuSeries read_imu_csv_text(const std::string& path, std::string text, const ReadOptions& options,
                            const io::CsvTuning& tuning) {
  return read_imu_csv_table(CsvTable(io::ByteSource::text(path, std::move(text), tuning.text_by_offset), tuning), options);
}

OpticalRecording read_optical_csv(const std::string& path, const ReadOptions& options) {
  return read_optical_csv(path, options, io::CsvTuning());
}

OpticalRecording read_optical_csv(const std::string& path, const ReadOptions& options, const io::CsvTuning& tuning) {
  return read_optical_csv_table(CsvTable(io::ByteSource::open(path), tuning), options);
}

OpticalRecording read_optical_csv_text(const std::string& path, std::string text, const ReadOptions& options,
                                       const io::CsvTuning& tuning) {
  return read_optical_csv_table(CsvTable(io::ByteSource::text(path, std::move(text), tuning.text_by_offset), tuning),
                                options);
}

void write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(path, 0, 0, std::string("cannot write the file (") + std::strerror(errno) + ")");
    out << text;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      throw InputError(path, 0, 0, "write failed (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, 0, 0, std::string("cannot replace the file (") + std::strerror(errno) + ")");
  }
}

void write_imu_csv(const std::string& path, const ImuSeries& imu) {
  std::string s = "# imualign IMU: time [s, IMU clock], gyr [rad/s, IMU frame]";
  const bool acc = imu.acc_imu_m_s2.size() == imu.size() && imu.size() > 0;
  const bool mag = imu.mag_imu.size() == imu.size() && imu.size() > 0;
  s += acc ? ", acc [m/s^2]" : "";
  s += mag ? ", mag" : "";
  s += "\ntime,gyr_x,gyr_y,gyr_z";
  s += acc ? ",acc_x,acc_y,acc_z" : "";
  s += mag ? ",mag_x,mag_y,mag_z" : "";
  s += "\n";
  for (std::size_t k = 0; k < imu.size(); ++k) {
    s += shortest(imu.time_s[k]);
    for (int i = 0; i < 3; ++i) s.append(1, ',').append(shortest(imu.gyro_imu_rad_s[k][i]));
    for (int i = 0; i < 3 && acc; ++i) s.append(1, ',').append(shortest(imu.acc_imu_m_s2[k][i]));
    for (int i = 0; i < 3 && mag; ++i) s.append(1, ',').append(shortest(imu.mag_imu[k][i]));
    s += "\n";
  }
  write_file_atomically(path, s);
}

void write_orientation_csv(const std::string& path, const OrientationSeries& orientation) {
  std::string s = "# imualign optical orientation: time [s, optical clock], q_world_marker [w x y z]\n";
  s += "time,qw,qx,qy,qz\n";
  for (std::size_t k = 0; k < orientation.size(); ++k) {
    const auto q = quat_to_wxyz(orientation.q_world_marker[k]);
    s += shortest(orientation.time_s[k]);
    for (double c : q) s.append(1, ',').append(shortest(c));
    s += "\n";
  }
  write_file_atomically(path, s);
}

void write_markers_csv(const std::string& path, const MarkerSeries& markers) {
  std::string s = "# imualign optical markers: time [s, optical clock], positions [m, world frame]\ntime";
  for (const auto& label : markers.labels) {
    for (const char* axis : {"_x", "_y", "_z"}) s.append(1, ',').append(label).append(axis);
  }
  s += "\n";
  for (std::size_t k = 0; k < markers.frames(); ++k) {
    s += shortest(markers.time_s[k]);
    for (std::size_t j = 0; j < markers.markers(); ++j) {
      const Vector3d& p = markers.at(k, j);
      for (int i = 0; i < 3; ++i) s.append(1, ',').append(shortest(p[i]));
    }
    s += "\n";
  }
  write_file_atomically(path, s);
}

}  // namespace imualign
