// Format detection, the common post-processing of every reader, and the plain gazecast CSV.
#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "gazecast/gaze_sim/read.hpp"
#include "text.hpp"

namespace gazecast::gaze {

using namespace detail;

const char* to_string(Format f) {
  switch (f) {
    case Format::tobii_pro_lab: return "tobii-pro-lab";
    case Format::tobii_studio: return "tobii-studio";
    case Format::eyelink_asc: return "eyelink-asc";
    case Format::pupil_gaze: return "pupil-gaze-positions";
    case Format::pupil_surface: return "pupil-surface-gaze";
    case Format::csv: return "csv";
    case Format::unknown: break;
  }
  return "unknown";
}

namespace {

bool starts_with_keyword(std::string_view line, std::string_view kw) {
  if (line.substr(0, kw.size()) != kw) return false;
  return line.size() == kw.size() || std::isspace(static_cast<unsigned char>(line[kw.size()]));
}

bool has(const std::string& haystack, std::string_view needle) { return haystack.find(needle) != std::string::npos; }

const char* stream_format(Format f) {
  switch (f) {
    case Format::tobii_pro_lab:
    case Format::tobii_studio: return "tobii";
    case Format::eyelink_asc: return "eyelink";
    case Format::pupil_gaze:
    case Format::pupil_surface: return "pupil";
    default: return "csv";
  }
}

}  // namespace

Format detect_format(std::string_view text) {
  auto lines = split_lines(text.substr(0, 64 * 1024));
  std::size_t seen = 0;
  for (const auto& l : lines) {
    std::string_view s = trim(l.text);
    if (s.empty()) continue;
    if (++seen > 200) break;
    // EyeLink: EDF2ASC's "**" preamble, or its keyword lines.
    if (s.substr(0, 2) == "**") {
      if (has(lower(s), "edf") || has(lower(s), "eyelink")) return Format::eyelink_asc;
      continue;
    }
    for (std::string_view kw : {"MSG", "START", "SAMPLES", "EVENTS", "PRESCALER", "SFIX", "EFIX", "SBLINK"})
      if (starts_with_keyword(s, kw)) return Format::eyelink_asc;
    if (s.front() == '#') continue;  // gazecast CSV comments
    // The first other line is a header (or, for headerless CSV, data).
    std::string head = lower(s);
    if (s.find('\t') != std::string_view::npos) {
      if (has(head, "recording timestamp") && has(head, "gaze point")) return Format::tobii_pro_lab;
      if (has(head, "lgazepos2dx") || has(head, "gazepointxleft")) return Format::tobii_studio;
    }
    if (has(head, "gaze_timestamp") && has(head, "norm_pos_x")) return Format::pupil_gaze;
    if (has(head, "x_norm") && has(head, "on_surf")) return Format::pupil_surface;
    auto fields = split_fields(s, ',');
    if (fields.size() >= 3) {
      auto k = normalise_column(fields[0]).key;
      if (k == "tus" || k == "timeus" || k == "timestampus") return Format::csv;
      if (parse_double(fields[0]) && (parse_double(fields[1]) || is_missing(fields[1]))) return Format::csv;
    }
    return Format::unknown;
  }
  return Format::unknown;
}

namespace detail {

double infer_us_per_unit(const std::vector<double>& raw) {
  std::vector<double> steps;
  for (std::size_t i = 1; i < raw.size(); ++i)
    if (raw[i] > raw[i - 1]) steps.push_back(raw[i] - raw[i - 1]);
  if (steps.empty()) return 1000.0;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  return steps[steps.size() / 2] < 100.0 ? 1000.0 : 1.0;
}

// Plain CSV: optional header naming columns, else t_us,x,y[,valid[,head_x_m,head_y_m,head_z_m]].
void read_csv(const std::vector<Line>& lines, Context& ctx, GazeStream& stream) {
  int col_t = 0, col_x = 1, col_y = 2, col_valid = 3, col_hx = 4, col_hy = 5, col_hz = 6;
  double t_scale = 1.0;
  bool header_seen = false;
  for (const auto& l : lines) {
    std::string_view s = trim(l.text);
    if (s.empty()) continue;
    if (s.front() == '#') {
      // "# key=value ..." comments may carry the screen size and the nominal rate.
      for (auto tok : split_tokens(s.substr(1))) {
        auto eq = tok.find('=');
        if (eq == std::string_view::npos) continue;
        auto key = tok.substr(0, eq);
        auto val = parse_double(tok.substr(eq + 1));
        if (!val) continue;
        if (key == "screen_width_px") stream.screen_width_px = screen_px(*val);
        if (key == "screen_height_px") stream.screen_height_px = screen_px(*val);
        if (key == "rate_hz") stream.nominal_rate_hz = *val;
      }
      continue;
    }
    auto f = split_fields(s, ',');
    if (!header_seen && stream.samples.empty() && !parse_double(f[0])) {
      header_seen = true;
      col_t = col_x = col_y = col_valid = col_hx = col_hy = col_hz = -1;
      for (std::size_t i = 0; i < f.size(); ++i) {
        auto k = normalise_column(f[i]).key;
        int c = static_cast<int>(i);
        if (k == "tus" || k == "timeus" || k == "timestampus") col_t = c, t_scale = 1.0;
        else if (k == "tms" || k == "timems") col_t = c, t_scale = 1000.0;
        else if (k == "x" || k == "xpx") col_x = c;
        else if (k == "y" || k == "ypx") col_y = c;
        else if (k == "valid") col_valid = c;
        else if (k == "headxm") col_hx = c;
        else if (k == "headym") col_hy = c;
        else if (k == "headzm") col_hz = c;
      }
      if (col_t < 0 || col_x < 0 || col_y < 0) {
        ctx.fail(ctx.at(l.number) + "CSV header must name t_us (or t_ms), x and y columns");
        return;
      }
      continue;
    }
    auto field = [&](int c) -> std::string_view { return c >= 0 && c < static_cast<int>(f.size()) ? f[c] : std::string_view{}; };
    int need = std::max({col_t, col_x, col_y}) + 1;
    if (static_cast<int>(f.size()) < need) {
      if (!ctx.bad_row(l.number, "expected at least " + std::to_string(need) + " comma-separated fields (t_us,x,y), got " +
                                     std::to_string(f.size())))
        return;
      continue;
    }
    auto t = parse_double(field(col_t));
    if (!t) {
      if (!ctx.bad_row(l.number, "expected a timestamp, got '" + std::string(field(col_t)) + "'")) return;
      continue;
    }
    GazeSample g;
    g.t_us = to_us(*t * t_scale);
    // Integer microseconds are read as integers: a double holds them exactly only up to 2^53
    // (285 years), and the gazecast CSV must read back the times it wrote (fuzz/gaze.cpp).
    if (t_scale == 1.0)
      if (auto ti = parse_int(field(col_t))) g.t_us = std::clamp(*ti, -(std::int64_t{1} << 62), std::int64_t{1} << 62);
    auto x = parse_double(field(col_x)), y = parse_double(field(col_y));
    if ((!x && !is_missing(field(col_x))) || (!y && !is_missing(field(col_y)))) {
      if (!ctx.bad_row(l.number, "expected numbers for x and y (or nan), got '" + std::string(field(col_x)) + "', '" +
                                     std::string(field(col_y)) + "'"))
        return;
      continue;
    }
    g.x_px = x ? *x : kNaN;
    g.y_px = y ? *y : kNaN;
    g.valid = x && y;
    if (col_valid >= 0 && col_valid < static_cast<int>(f.size()) && !trim(field(col_valid)).empty()) {
      auto v = lower(trim(field(col_valid)));
      if (v == "0" || v == "false") g.valid = false;
      else if (v != "1" && v != "true") {
        if (!ctx.bad_row(l.number, "expected valid to be 0 or 1, got '" + v + "'")) return;
        continue;
      }
    }
    auto hx = parse_double(field(col_hx)), hy = parse_double(field(col_hy)), hz = parse_double(field(col_hz));
    if (hx && hy && hz) g.head = HeadPosition{*hx, *hy, *hz};
    stream.samples.push_back(g);
  }
}

}  // namespace detail

GazeResult<Recording> parse_recording(std::string_view text, const std::string& source, const ReadOptions& options) {
  Recording rec;
  Format f = detect_format(text);
  rec.report.format = f;
  if (f == Format::unknown) {
    // Name the first line that is not blank so the user sees what we saw.
    std::size_t line = 1;
    for (const auto& l : split_lines(text.substr(0, 64 * 1024)))
      if (!trim(l.text).empty()) {
        line = l.number;
        break;
      }
    return GazeResult<Recording>::failure(
        source + ":" + std::to_string(line) +
        ": not a gaze recording gazecast knows (expected a Tobii Pro Lab/Studio TSV export, an EyeLink ASC file, "
        "a Pupil gaze_positions.csv or a CSV with t_us,x,y columns)");
  }
  auto lines = split_lines(text);
  Context ctx(source, options, rec.report);
  GazeStream& s = rec.stream;
  s.source = source;
  s.format = stream_format(f);
  switch (f) {
    case Format::tobii_pro_lab: read_tobii_pro_lab(lines, ctx, s); break;
    case Format::tobii_studio: read_tobii_studio(lines, ctx, s); break;
    case Format::eyelink_asc: read_eyelink(lines, ctx, s); break;
    case Format::pupil_gaze: read_pupil(lines, ctx, s, false); break;
    case Format::pupil_surface: read_pupil(lines, ctx, s, true); break;
    case Format::csv: read_csv(lines, ctx, s); break;
    case Format::unknown: break;
  }
  if (ctx.failed()) return GazeResult<Recording>::failure(ctx.error());
  if (s.samples.empty())
    return GazeResult<Recording>::failure(source + ": no gaze samples found in this " + to_string(f) + " file" +
                                          (rec.report.skipped_rows ? " (every sample row was malformed; first: " +
                                                                         rec.report.warnings.front() + ")"
                                                                   : ""));
  if (s.screen_width_px <= 0 && options.screen_width_px > 0) s.screen_width_px = options.screen_width_px;
  if (s.screen_height_px <= 0 && options.screen_height_px > 0) s.screen_height_px = options.screen_height_px;

  // Time order: trackers write in order, but Pupil's binocular mapper can emit out of order.
  for (std::size_t i = 1; i < s.samples.size(); ++i)
    if (s.samples[i].t_us < s.samples[i - 1].t_us) ++rec.report.reordered;
  if (rec.report.reordered)
    std::stable_sort(s.samples.begin(), s.samples.end(), [](const GazeSample& a, const GazeSample& b) { return a.t_us < b.t_us; });
  s.origin_us = s.samples.front().t_us;
  // Times are kept relative to the first sample; a file whose clock spans more than int64
  // microseconds (a corrupted timestamp) cannot be represented that way.
  std::int64_t span = 0;
  if (__builtin_sub_overflow(s.samples.back().t_us, s.origin_us, &span))
    return GazeResult<Recording>::failure(source + ": timestamps from " + std::to_string(s.origin_us) + " to " +
                                          std::to_string(s.samples.back().t_us) +
                                          " span more than a 64-bit microsecond clock holds (corrupted time column?)");
  for (auto& g : s.samples) g.t_us -= s.origin_us;
  return rec;
}

GazeResult<Recording> read_recording(const std::filesystem::path& path, const ReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return GazeResult<Recording>::failure(path.string() + ": cannot open the file for reading");
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) return GazeResult<Recording>::failure(path.string() + ": read error");
  return parse_recording(buf.str(), path.string(), options);
}

std::string format_csv(const GazeStream& stream) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "# gazecast gaze csv: source=%s format=%s screen_width_px=%d screen_height_px=%d rate_hz=%g\n",
                stream.source.empty() ? "-" : stream.source.c_str(), stream.format.empty() ? "-" : stream.format.c_str(),
                stream.screen_width_px, stream.screen_height_px, stream.nominal_rate_hz);
  out += line;
  bool heads = std::any_of(stream.samples.begin(), stream.samples.end(), [](const GazeSample& g) { return g.head.has_value(); });
  out += heads ? "t_us,x_px,y_px,valid,head_x_m,head_y_m,head_z_m\n" : "t_us,x_px,y_px,valid\n";
  out.reserve(out.size() + stream.samples.size() * (heads ? 56 : 32));
  for (const auto& g : stream.samples) {
    int n;
    if (std::isfinite(g.x_px) && std::isfinite(g.y_px))
      n = std::snprintf(line, sizeof line, "%" PRId64 ",%.2f,%.2f,%d", g.t_us, g.x_px, g.y_px, g.valid ? 1 : 0);
    else
      n = std::snprintf(line, sizeof line, "%" PRId64 ",nan,nan,%d", g.t_us, g.valid ? 1 : 0);
    out.append(line, static_cast<std::size_t>(n));
    if (heads) {
      if (g.head)
        n = std::snprintf(line, sizeof line, ",%.4f,%.4f,%.4f", g.head->x_m, g.head->y_m, g.head->z_m);
      else
        n = std::snprintf(line, sizeof line, ",,,");
      out.append(line, static_cast<std::size_t>(n));
    }
    out += '\n';
  }
  return out;
}

}  // namespace gazecast::gaze
