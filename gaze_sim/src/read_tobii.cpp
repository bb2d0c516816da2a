// Tobii TSV exports.
// Pro Lab (and Pro SDK based tools): "Recording timestamp [ms|μs]", "Gaze point X/Y" (average of
// the eyes, display pixels), "Validity left/right" = Valid|Invalid, a "Sensor" column that mixes
// eye-tracker rows with mouse/gyroscope/accelerometer rows, and event rows without gaze.
// Tobii Studio: "Timestamp" (ms), per-eye LGazePos2dx/y, RGazePos2dx/y (or GazePointXLeft...),
// LValidity/RValidity codes 0 (surely this eye) .. 4 (surely not); -1 marks a missing value.
#include <cmath>

#include "text.hpp"

namespace gazecast::gaze::detail {

namespace {

struct Columns {
  std::vector<ColumnName> names;
  int find(std::initializer_list<std::string_view> keys) const {
    for (auto k : keys)
      for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i].key == k) return static_cast<int>(i);
    return -1;
  }
};

const Line* header_line(const std::vector<Line>& lines) {
  for (const auto& l : lines)
    if (!trim(l.text).empty()) return &l;
  return nullptr;
}

std::string_view field(const std::vector<std::string_view>& f, int c) {
  return c >= 0 && c < static_cast<int>(f.size()) ? trim(f[c]) : std::string_view{};
}

// Keeps raw timestamps until the unit is known, then scales them to microseconds.
void apply_time_unit(GazeStream& stream, const std::vector<double>& raw, double us_per_unit) {
  for (std::size_t i = 0; i < raw.size(); ++i) stream.samples[i].t_us = to_us(raw[i] * us_per_unit);
}

double unit_scale(const std::string& unit) {
  if (unit == "ms") return 1000.0;
  if (unit == "us" || unit == "\xce\xbcs" || unit == "\xc2\xb5s" || unit == "microseconds") return 1.0;
  if (unit == "s") return 1e6;
  return 0;  // not stated
}

// Some exports hold positions normalised to the display (0..1): Tobii SDK based tools, and Pro
// Lab's "(MCSnorm)" columns. Scales them to the caller's screen, or to the assumed one.
void scale_normalised(Context& ctx, GazeStream& stream, double max_abs) {
  if (!(max_abs > 0 && max_abs <= 1.5)) return;
  // The file's own size first (Pro Lab's recording resolution), then the caller's, then assumed.
  int w = stream.screen_width_px, h = stream.screen_height_px;
  if (w <= 0 || h <= 0) w = ctx.options().screen_width_px, h = ctx.options().screen_height_px;
  if (w <= 0 || h <= 0) {
    w = ctx.options().normalised_screen_width_px, h = ctx.options().normalised_screen_height_px;
    if (w <= 0 || h <= 0) {
      ctx.fail(ctx.source() + ": gaze positions are normalised (0..1); give the screen size to map them to pixels");
      return;
    }
    ctx.report().screen_assumed = true;
  }
  stream.screen_width_px = w;
  stream.screen_height_px = h;
  for (auto& g : stream.samples) g.x_px *= w, g.y_px *= h;
}

}  // namespace

void read_tobii_pro_lab(const std::vector<Line>& lines, Context& ctx, GazeStream& stream) {
  const Line* head = header_line(lines);
  Columns cols;
  for (auto n : split_fields(head->text, '\t')) cols.names.push_back(normalise_column(n));
  int c_t = cols.find({"recordingtimestamp"});
  int c_x = cols.find({"gazepointx"}), c_y = cols.find({"gazepointy"});
  int c_lx = cols.find({"gazepointleftx"}), c_ly = cols.find({"gazepointlefty"});
  int c_rx = cols.find({"gazepointrightx"}), c_ry = cols.find({"gazepointrighty"});
  int c_vl = cols.find({"validityleft"}), c_vr = cols.find({"validityright"});
  int c_sensor = cols.find({"sensor"});
  int c_w = cols.find({"recordingresolutionwidth"}), c_h = cols.find({"recordingresolutionheight"});
  if (c_t < 0 || ((c_x < 0 || c_y < 0) && (c_lx < 0 || c_ly < 0 || c_rx < 0 || c_ry < 0))) {
    ctx.fail(ctx.at(head->number) + "Tobii Pro Lab header needs 'Recording timestamp' and 'Gaze point X'/'Gaze point Y' columns");
    return;
  }
  int need = std::max({c_t, c_x, c_y, c_lx, c_ly, c_rx, c_ry, c_vl, c_vr}) + 1;
  double scale = unit_scale(cols.names[c_t].unit);
  std::vector<double> raw;
  double max_abs = 0;
  for (const auto& l : lines) {
    if (l.number <= head->number || trim(l.text).empty()) continue;
    auto f = split_fields(l.text, '\t');
    if (static_cast<int>(f.size()) < need) {
      if (!ctx.bad_row(l.number, "expected " + std::to_string(cols.names.size()) + " tab-separated fields, got " +
                                     std::to_string(f.size()) + " (truncated row?)"))
        return;
      continue;
    }
    // Rows of other sensors (mouse, gyroscope, accelerometer) are not gaze samples.
    if (c_sensor >= 0) {
      auto sensor = lower(field(f, c_sensor));
      if (!sensor.empty() && sensor != "eye tracker") continue;
    }
    auto t = parse_double(field(f, c_t), true);
    if (!t) {
      if (!ctx.bad_row(l.number, "expected a number in 'Recording timestamp' (column " + std::to_string(c_t + 1) + "), got '" +
                                     std::string(field(f, c_t)) + "'"))
        return;
      continue;
    }
    auto gx = parse_double(field(f, c_x), true), gy = parse_double(field(f, c_y), true);
    bool has_avg = c_x >= 0 && c_y >= 0;
    bool eye_cols = c_lx >= 0 && c_ly >= 0 && c_rx >= 0 && c_ry >= 0;
    // Event rows (Event column only) carry no gaze at all: skip them, they are not samples.
    bool any_gaze = (has_avg && (!field(f, c_x).empty() || !field(f, c_y).empty())) ||
                    (eye_cols && (!field(f, c_lx).empty() || !field(f, c_rx).empty())) || !field(f, c_vl).empty() ||
                    !field(f, c_vr).empty();
    if (!any_gaze) continue;
    auto valid_word = [&](int c) {
      auto v = lower(field(f, c));
      return v == "valid" || v == "0" || v == "1";
    };
    bool validity_known = c_vl >= 0 || c_vr >= 0;
    bool any_eye_valid = (c_vl >= 0 && valid_word(c_vl)) || (c_vr >= 0 && valid_word(c_vr));
    GazeSample g;
    if (has_avg && ctx.options().eye == EyeChoice::average) {
      if ((!gx && !is_missing(field(f, c_x))) || (!gy && !is_missing(field(f, c_y)))) {
        if (!ctx.bad_row(l.number, "expected numbers in 'Gaze point X'/'Gaze point Y', got '" + std::string(field(f, c_x)) +
                                       "', '" + std::string(field(f, c_y)) + "'"))
          return;
        continue;
      }
      g.x_px = gx ? *gx : kNaN;
      g.y_px = gy ? *gy : kNaN;
    } else if (eye_cols) {
      auto lx = parse_double(field(f, c_lx), true), ly = parse_double(field(f, c_ly), true);
      auto rx = parse_double(field(f, c_rx), true), ry = parse_double(field(f, c_ry), true);
      bool l_ok = lx && ly && (c_vl < 0 || valid_word(c_vl)), r_ok = rx && ry && (c_vr < 0 || valid_word(c_vr));
      if (ctx.options().eye == EyeChoice::left) r_ok = false;
      if (ctx.options().eye == EyeChoice::right) l_ok = false;
      if (l_ok && r_ok) g.x_px = 0.5 * (*lx + *rx), g.y_px = 0.5 * (*ly + *ry);
      else if (l_ok) g.x_px = *lx, g.y_px = *ly;
      else if (r_ok) g.x_px = *rx, g.y_px = *ry;
      else g.x_px = g.y_px = kNaN;
      any_eye_valid = l_ok || r_ok;
    } else {
      g.x_px = gx ? *gx : kNaN;
      g.y_px = gy ? *gy : kNaN;
    }
    g.valid = std::isfinite(g.x_px) && std::isfinite(g.y_px) && (!validity_known || any_eye_valid);
    if (g.valid) max_abs = std::max({max_abs, std::abs(g.x_px), std::abs(g.y_px)});
    if (stream.screen_width_px <= 0 && c_w >= 0 && c_h >= 0) {
      auto w = parse_double(field(f, c_w)), h = parse_double(field(f, c_h));
      if (w && h && *w > 0 && *h > 0) stream.screen_width_px = screen_px(*w), stream.screen_height_px = screen_px(*h);
    }
    raw.push_back(*t);
    stream.samples.push_back(g);
  }
  apply_time_unit(stream, raw, scale > 0 ? scale : infer_us_per_unit(raw));
  scale_normalised(ctx, stream, max_abs);
}

void read_tobii_studio(const std::vector<Line>& lines, Context& ctx, GazeStream& stream) {
  const Line* head = header_line(lines);
  Columns cols;
  for (auto n : split_fields(head->text, '\t')) cols.names.push_back(normalise_column(n));
  int c_t = cols.find({"timestamp", "time", "recordingtimestamp"});
  int c_lx = cols.find({"lgazepos2dx", "gazepointxleft"}), c_ly = cols.find({"lgazepos2dy", "gazepointyleft"});
  int c_rx = cols.find({"rgazepos2dx", "gazepointxright"}), c_ry = cols.find({"rgazepos2dy", "gazepointyright"});
  int c_vl = cols.find({"lvalidity", "validityleft"}), c_vr = cols.find({"rvalidity", "validityright"});
  if (c_t < 0 || c_lx < 0 || c_ly < 0 || c_rx < 0 || c_ry < 0) {
    ctx.fail(ctx.at(head->number) +
             "Tobii Studio header needs Timestamp (or Time), LGazePos2dx, LGazePos2dy, RGazePos2dx and RGazePos2dy columns");
    return;
  }
  int need = std::max({c_t, c_lx, c_ly, c_rx, c_ry, c_vl, c_vr}) + 1;
  double scale = unit_scale(cols.names[c_t].unit);
  std::vector<double> raw;
  double max_abs = 0;
  for (const auto& l : lines) {
    if (l.number <= head->number || trim(l.text).empty()) continue;
    auto f = split_fields(l.text, '\t');
    if (static_cast<int>(f.size()) < need) {
      if (!ctx.bad_row(l.number, "expected at least " + std::to_string(need) + " tab-separated fields, got " +
                                     std::to_string(f.size()) + " (truncated row?)"))
        return;
      continue;
    }
    auto t = parse_double(field(f, c_t), true);
    auto lx = parse_double(field(f, c_lx), true), ly = parse_double(field(f, c_ly), true);
    auto rx = parse_double(field(f, c_rx), true), ry = parse_double(field(f, c_ry), true);
    auto vl = c_vl >= 0 ? parse_int(field(f, c_vl)) : std::optional<std::int64_t>(0);
    auto vr = c_vr >= 0 ? parse_int(field(f, c_vr)) : std::optional<std::int64_t>(0);
    if (!t || !lx || !ly || !rx || !ry || !vl || !vr || *vl < -1 || *vl > 4 || *vr < -1 || *vr > 4) {
      if (!ctx.bad_row(l.number, "expected a timestamp, four gaze coordinates and validity codes 0..4 (-1 for missing)"))
        return;
      continue;
    }
    // Codes 0 and 1: the tracker is (almost) sure this is the eye; 2..4 and -1: do not use it.
    bool l_ok = *vl >= 0 && *vl <= 1 && *lx != -1 && *ly != -1;
    bool r_ok = *vr >= 0 && *vr <= 1 && *rx != -1 && *ry != -1;
    if (ctx.options().eye == EyeChoice::left) r_ok = false;
    if (ctx.options().eye == EyeChoice::right) l_ok = false;
    GazeSample g;
    if (l_ok && r_ok) g.x_px = 0.5 * (*lx + *rx), g.y_px = 0.5 * (*ly + *ry);
    else if (l_ok) g.x_px = *lx, g.y_px = *ly;
    else if (r_ok) g.x_px = *rx, g.y_px = *ry;
    else g.x_px = g.y_px = kNaN;
    g.valid = l_ok || r_ok;
    if (g.valid) max_abs = std::max({max_abs, std::abs(g.x_px), std::abs(g.y_px)});
    raw.push_back(*t);
    stream.samples.push_back(g);
  }
  apply_time_unit(stream, raw, scale > 0 ? scale : infer_us_per_unit(raw));
  scale_normalised(ctx, stream, max_abs);
}

}  // namespace gazecast::gaze::detail
