// EyeLink ASC (EDF2ASC output). Sample lines start with a timestamp (ms, integer or with
// -ftime a float) followed by x y pupil for each recorded eye ("." when missing), optional
// velocity/resolution fields and status flags. They sit between START and END; the SAMPLES line
// of each block names the eyes and the rate. Events (SFIX/EFIX, SSACC/ESACC, SBLINK/EBLINK),
// messages and the "**" preamble are skipped, except MSG ... DISPLAY_COORDS / GAZE_COORDS,
// which give the screen size.
// Calibration and validation: edf2asc writes a ">>>>>>> CALIBRATION ... <<<<<<<<<" line and then,
// between "MSG ... !CAL" lines, indented rows of numbers (eye check box, cal coefficients, corner
// correction). Those rows look like samples to a naive reader (timestamp-like first number) but
// are not: samples start at the first column with the timestamp. A numeric row is calibration
// data when it is indented outside a recording block, or when it follows a calibration header
// before the next START; it is counted (ReadReport::calibration_rows), never a sample.
#include <cctype>
#include <cmath>

#include "text.hpp"

namespace gazecast::gaze::detail {

namespace {

bool is_keyword_line(std::string_view s) { return !s.empty() && std::isalpha(static_cast<unsigned char>(s.front())); }

// "DISPLAY_COORDS 0 0 1919 1079" (in a MSG line or on its own, as GAZE_COORDS in older files).
void screen_from_coords(const std::vector<std::string_view>& tok, GazeStream& stream) {
  for (std::size_t i = 0; i + 4 < tok.size(); ++i) {
    if (tok[i] != "DISPLAY_COORDS" && tok[i] != "GAZE_COORDS") continue;
    auto l = parse_double(tok[i + 1]), t = parse_double(tok[i + 2]);
    auto r = parse_double(tok[i + 3]), b = parse_double(tok[i + 4]);
    if (l && t && r && b && *r > *l && *b > *t) {
      if (tok[i] == "DISPLAY_COORDS" || stream.screen_width_px <= 0) {
        stream.screen_width_px = screen_px(*r - *l + 1);
        stream.screen_height_px = screen_px(*b - *t + 1);
      }
    }
    return;
  }
}

}  // namespace

void read_eyelink(const std::vector<Line>& lines, Context& ctx, GazeStream& stream) {
  bool in_block = false, in_calibration = false, left = true, right = false;
  std::size_t block_line = 0;
  double rate = 0;
  std::int64_t last_t = std::numeric_limits<std::int64_t>::min();
  for (const auto& l : lines) {
    std::string_view s = trim(l.text);
    if (s.empty() || s.front() == '#' || s.front() == ';' || s.front() == '/' || s.front() == '*') continue;
    if (s.starts_with(">>>>>>>")) {  // ">>>>>>> CALIBRATION (HV9,P-CR) FOR LEFT: <<<<<<<<<"
      in_calibration = true;
      continue;
    }
    if (is_keyword_line(s)) {
      auto tok = split_tokens(s);
      const auto kw = tok.front();
      if (kw == "START") {
        in_block = true;
        in_calibration = false;
        block_line = l.number;
        bool has_l = false, has_r = false;
        for (auto t : tok) has_l |= t == "LEFT", has_r |= t == "RIGHT";
        if (has_l || has_r) left = has_l, right = has_r;
      } else if (kw == "END") {
        in_block = false;
      } else if (kw == "SAMPLES") {
        bool has_l = false, has_r = false;
        for (std::size_t i = 0; i < tok.size(); ++i) {
          has_l |= tok[i] == "LEFT", has_r |= tok[i] == "RIGHT";
          if (tok[i] == "RATE" && i + 1 < tok.size())
            if (auto r = parse_double(tok[i + 1])) rate = *r;
        }
        if (has_l || has_r) left = has_l, right = has_r;
        if (rate > 0) stream.nominal_rate_hz = rate;
        if (tok.size() > 1 && tok[1] != "GAZE")
          ctx.warn(ctx.at(l.number) + "samples are " + std::string(tok[1]) +
                   ", not GAZE: positions are not screen pixels (convert with edf2asc -sg)");
      } else if (kw == "MSG" || kw == "DISPLAY_COORDS" || kw == "GAZE_COORDS") {
        screen_from_coords(tok, stream);
      }
      // EFIX, ESACC, SBLINK, INPUT, BUTTON, PRESCALER ...: events, not samples.
      continue;
    }
    if (!std::isdigit(static_cast<unsigned char>(s.front())) && s.front() != '-' && s.front() != '.') {
      if (!ctx.bad_row(l.number, "expected a sample line (timestamp x y pupil ...) or an EyeLink keyword")) return;
      continue;
    }
    const bool indented = !l.text.empty() && std::isspace(static_cast<unsigned char>(l.text.front()));
    if (!in_block && (in_calibration || indented)) {
      ++ctx.report().calibration_rows;
      continue;
    }
    auto tok = split_tokens(s);
    bool bino = left && right;
    std::size_t need = bino ? 7 : 4;
    if (tok.size() < need) {
      if (!ctx.bad_row(l.number, std::string("expected ") + (bino ? "a binocular" : "a monocular") + " sample: timestamp " +
                                     (bino ? "xl yl pl xr yr pr" : "x y pupil") + ", got " + std::to_string(tok.size()) +
                                     " fields (truncated line?)"))
        return;
      continue;
    }
    auto t = parse_double(tok[0]);
    auto num_or_missing = [&](std::string_view v, std::optional<double>& out) {
      out = parse_double(v);
      return out.has_value() || is_missing(v);
    };
    std::optional<double> x1, y1, x2, y2, p1, p2;
    bool ok = t && num_or_missing(tok[1], x1) && num_or_missing(tok[2], y1) && num_or_missing(tok[3], p1);
    if (bino) ok = ok && num_or_missing(tok[4], x2) && num_or_missing(tok[5], y2) && num_or_missing(tok[6], p2);
    if (!ok) {
      if (!ctx.bad_row(l.number, "expected numbers or '.' in the sample fields, got '" + std::string(s.substr(0, 60)) + "'")) return;
      continue;
    }
    if (!in_block) ctx.warn(ctx.at(l.number) + "sample outside a START..END block");
    GazeSample g;
    g.t_us = to_us(*t * 1000.0);
    // 2000 Hz files without -ftime write each millisecond twice; the second is 0.5 ms later.
    if (g.t_us == last_t && rate > 1000) g.t_us += static_cast<std::int64_t>(std::llround(1e6 / rate));
    last_t = to_us(*t * 1000.0);
    bool l_ok, r_ok;
    double lx = kNaN, ly = kNaN, rx = kNaN, ry = kNaN;
    if (bino) {
      l_ok = x1 && y1, r_ok = x2 && y2;
      if (l_ok) lx = *x1, ly = *y1;
      if (r_ok) rx = *x2, ry = *y2;
    } else if (left) {
      l_ok = x1 && y1, r_ok = false;
      if (l_ok) lx = *x1, ly = *y1;
    } else {
      r_ok = x1 && y1, l_ok = false;
      if (r_ok) rx = *x1, ry = *y1;
    }
    if (bino && ctx.options().eye == EyeChoice::left) r_ok = false;
    if (bino && ctx.options().eye == EyeChoice::right) l_ok = false;
    if (l_ok && r_ok) g.x_px = 0.5 * (lx + rx), g.y_px = 0.5 * (ly + ry);
    else if (l_ok) g.x_px = lx, g.y_px = ly;
    else if (r_ok) g.x_px = rx, g.y_px = ry;
    else g.x_px = g.y_px = kNaN;
    g.valid = l_ok || r_ok;
    stream.samples.push_back(g);
  }
  if (in_block) {
    std::string msg = ctx.source() + ":" + std::to_string(lines.empty() ? 1 : lines.back().number) +
                      ": file ends inside the recording block that START opened at line " + std::to_string(block_line) +
                      " (expected END; truncated file?)";
    if (ctx.options().strict) ctx.fail(msg);
    else ctx.warn(msg);
  }
}

}  // namespace gazecast::gaze::detail
