// Internal to src/io: the one check of a reader's time axis and of its values' physical range,
// shared by every reader (docs/conventions.md, "What the readers refuse").
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "imualign/errors.h"
#include "imualign/series.h"

namespace imualign::io {

/// One step longer than this many times the span of all other steps together, and longer than
/// kMinAbsurdJumpS, is a wrong timestamp (a corrupt first or last row, a clock reset), not a pause:
/// a 20 s trial whose first row says -1e5 s. Two 30 s trials with a 10-minute break between them
/// (ratio 10) are a pause. Buffers that are sized by a time span (the time offset search) thus stay
/// within about 100 times the data.
inline constexpr double kAbsurdJumpRatio = 100.0;
inline constexpr double kMinAbsurdJumpS = 60.0;

/// The time column of a reader: every value finite and, when `strict`, later than the previous
/// row's; at the end no absurd jump. Throws InputError naming file, row and column.
class TimeAxis {
 public:
  TimeAxis(std::string path, long column, bool strict) : path_(std::move(path)), column_(column), strict_(strict) {}

  /// `t` (s) read on `row` of the file.
  void check(long row, double t) {
    if (!std::isfinite(t)) throw InputError(path_, row, column_, "the time is missing (expected seconds)");
    if (count_ > 0) {
      const double step = t - last_;
      if (strict_ && !(step > 0.0)) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "time is not strictly increasing (%.9g s after %.9g s on the previous row)", t,
                      last_);
        throw InputError(path_, row, column_, buf);
      }
      if (!(step <= largest_)) {
        largest_ = step;
        largest_row_ = row;
        largest_from_row_ = last_row_;
        largest_from_ = last_;
        largest_is_first_ = count_ == 1;
      }
    } else {
      first_ = t;
    }
    last_ = t;
    last_row_ = row;
    ++count_;
  }

  /// After the last row (strict readers only): throws when one step is absurd for the recording.
  void finish() const {
    if (!strict_ || count_ < 3) return;
    const double rest = (last_ - first_) - largest_;
    const bool absurd = !std::isfinite(largest_) || !std::isfinite(rest) ||
                        (largest_ > kMinAbsurdJumpS && largest_ > kAbsurdJumpRatio * std::max(rest, 0.0));
    if (!absurd) return;
    // The jump's culprit: the first row when the jump leaves it, the last when it reaches it.
    const bool last = largest_row_ == last_row_ && !largest_is_first_;
    char buf[360];
    std::snprintf(buf, sizeof buf,
                  "the time jumps by %.3g s between %.9g s and %.9g s, while all other %ld steps together span %.6g s: "
                  "%s (a pause would be shorter than %g times the rest)",
                  largest_, largest_from_, largest_from_ + largest_, count_ - 2, std::max(rest, 0.0),
                  largest_is_first_ ? "the first row's timestamp is wrong"
                  : last           ? "the last row's timestamp is wrong"
                                   : "a wrong timestamp or a clock reset",
                  kAbsurdJumpRatio);
    throw InputError(path_, largest_is_first_ ? largest_from_row_ : largest_row_, column_, buf);
  }

  long count() const { return count_; }

 private:
  std::string path_;
  long column_;
  bool strict_;
  long count_ = 0;
  double first_ = 0.0, last_ = 0.0;
  double largest_ = -1.0, largest_from_ = 0.0;
  long largest_row_ = 0, largest_from_row_ = 0, last_row_ = 0;
  bool largest_is_first_ = false;
};


/// A sampling rate a recording can have: finite, above 0, at most 1 MHz. Anything else in a
/// header is no rate at all (and said so), never a division by it.
inline bool plausible_rate(double hz) { return hz > 0.0 && hz <= 1e6; }

/// `v` when |v| <= limit (series.h: kMaxGyroValue, ...) or v is NaN (missing); else throws InputError naming row and column.
inline double within(double v, double limit, const std::string& path, long row, long column, const char* quantity) {
  if (!(std::abs(v) > limit)) return v;
  char buf[200];
  std::snprintf(buf, sizeof buf, "%.6g is beyond any %s (|value| <= %g in either unit the file may hold): a corrupt sample",
                v, quantity, limit);
  throw InputError(path, row, column, buf);
}

}  // namespace imualign::io
