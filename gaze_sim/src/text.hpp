#pragma once
// Internal: line splitting, field splitting and locale-free number parsing for the readers.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/gaze_sim/read.hpp"

namespace gazecast::gaze::detail {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Microseconds from a file's time value (already scaled): rounded, and clamped to +-2^62 so
// that a corrupted timestamp cannot overflow the arithmetic after it (parse_recording rejects
// a recording whose clock then spans more than int64 holds).
inline std::int64_t to_us(double us) {
  constexpr double kLimit = 4611686018427387904.0;  // 2^62
  if (!(us > -kLimit)) return -(std::int64_t{1} << 62);  // NaN too
  if (!(us < kLimit)) return std::int64_t{1} << 62;
  return static_cast<std::int64_t>(std::llround(us));
}

// A screen size in pixels the file states, or 0 (unknown) when it is not a plausible one.
inline int screen_px(double v) {
  return std::isfinite(v) && v >= 1 && v <= 1 << 20 ? static_cast<int>(std::lround(v)) : 0;
}

struct Line {
  std::string_view text;
  std::size_t number;  // 1-based
};

// Splits on '\n', drops a trailing '\r' and a leading UTF-8 byte-order mark.
inline std::vector<Line> split_lines(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::vector<Line> lines;
  std::size_t start = 0, number = 1;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = text.substr(start, end - start);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    lines.push_back({l, number++});
    start = end + 1;
  }
  return lines;
}

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

inline std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Splits a delimited line; double quotes protect delimiters (CSV) and are removed.
inline std::vector<std::string_view> split_fields(std::string_view line, char delim) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (true) {
    std::size_t start = i;
    bool quoted = i < line.size() && line[i] == '"';
    if (quoted) {
      std::size_t close = line.find('"', i + 1);
      if (close == std::string_view::npos) close = line.size();
      out.push_back(line.substr(i + 1, close - i - 1));
      i = line.find(delim, close);
    } else {
      i = line.find(delim, start);
      out.push_back(line.substr(start, i == std::string_view::npos ? std::string_view::npos : i - start));
    }
    if (i == std::string_view::npos) break;
    ++i;
  }
  return out;
}

// Whitespace-separated tokens (EyeLink).
inline std::vector<std::string_view> split_tokens(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    std::size_t start = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

inline bool is_missing(std::string_view s) {
  s = trim(s);
  return s.empty() || s == "." || s == "nan" || s == "NaN" || s == "NAN" || s == "NA" || s == "N/A";
}

// A finite number, the whole field ("1.5", "-3e2"; with comma_decimal also "1,5").
inline std::optional<double> parse_double(std::string_view s, bool comma_decimal = false) {
  s = trim(s);
  if (s.empty()) return std::nullopt;
  std::string buf;
  if (comma_decimal && s.find(',') != std::string_view::npos) {
    buf.assign(s);
    for (auto& c : buf) if (c == ',') c = '.';
    s = buf;
  }
  if (s.front() == '+') s.remove_prefix(1);
  double v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

inline std::optional<std::int64_t> parse_int(std::string_view s) {
  s = trim(s);
  if (s.empty()) return std::nullopt;
  std::int64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

// Column names compared without case, spaces/underscores or a unit suffix: "Gaze point X [DACS px]"
// -> "gazepointx", unit "dacs px".
struct ColumnName {
  std::string key;
  std::string unit;
};
inline ColumnName normalise_column(std::string_view raw) {
  ColumnName c;
  std::string_view s = trim(raw);
  std::size_t open = s.find_first_of("[(");
  if (open != std::string_view::npos) {
    std::size_t close = s.find_first_of("])", open);
    c.unit = lower(trim(s.substr(open + 1, close == std::string_view::npos ? std::string_view::npos : close - open - 1)));
    s = s.substr(0, open);
  }
  for (char ch : s)
    if (!std::isspace(static_cast<unsigned char>(ch)) && ch != '_' && ch != '-')
      c.key.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
  return c;
}

// Shared bookkeeping of one read: where we are, what went wrong, strict or lenient.
class Context {
 public:
  Context(std::string source, const ReadOptions& options, ReadReport& report)
      : source_(std::move(source)), options_(options), report_(report) {}

  [[nodiscard]] std::string at(std::size_t line) const { return source_ + ":" + std::to_string(line) + ": "; }
  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] const ReadOptions& options() const { return options_; }
  ReadReport& report() { return report_; }

  // A malformed row. Returns false when the read must stop (strict); the message is in error().
  bool bad_row(std::size_t line, const std::string& what) {
    std::string msg = at(line) + what;
    if (options_.strict) {
      error_ = msg;
      return false;
    }
    ++report_.skipped_rows;
    warn(msg);
    return true;
  }
  void warn(const std::string& msg) {
    if (report_.warnings.size() < kMaxWarnings) report_.warnings.push_back(msg);
  }
  void fail(std::string msg) { error_ = std::move(msg); }
  [[nodiscard]] bool failed() const { return !error_.empty(); }
  [[nodiscard]] const std::string& error() const { return error_; }

 private:
  static constexpr std::size_t kMaxWarnings = 10;
  std::string source_;
  const ReadOptions& options_;
  ReadReport& report_;
  std::string error_;
};

// Format readers (read_*.cpp). Each fills `stream` (raw timestamps in microseconds in t_us);
// parse_recording then sorts, rebases the clock to the first sample and checks the result.
void read_tobii_pro_lab(const std::vector<Line>& lines, Context& ctx, GazeStream& stream);
void read_tobii_studio(const std::vector<Line>& lines, Context& ctx, GazeStream& stream);
void read_eyelink(const std::vector<Line>& lines, Context& ctx, GazeStream& stream);
void read_pupil(const std::vector<Line>& lines, Context& ctx, GazeStream& stream, bool surface);
void read_csv(const std::vector<Line>& lines, Context& ctx, GazeStream& stream);

// Picks the scale of timestamps whose unit a file does not state: given raw values, returns
// 1000 (milliseconds) when the median step is below 100 units, else 1 (microseconds).
double infer_us_per_unit(const std::vector<double>& raw);

}  // namespace gazecast::gaze::detail
