// Pupil Core (Pupil Player raw data export).
// gaze_positions.csv: gaze_timestamp (s, Pupil time), world_index, confidence, norm_pos_x,
// norm_pos_y (0..1, origin bottom-left of the world camera image), base_data, gaze_point_3d_*...
// gaze_positions_on_surface_<name>.csv (surface tracker): world_timestamp, world_index,
// gaze_timestamp, x_norm, y_norm (0..1, origin bottom-left of the surface), x_scaled, y_scaled,
// on_surf, confidence. Map the screen as a surface to get screen coordinates.
#include <cmath>

#include "text.hpp"

namespace gazecast::gaze::detail {

void read_pupil(const std::vector<Line>& lines, Context& ctx, GazeStream& stream, bool surface) {
  const Line* head = nullptr;
  for (const auto& l : lines)
    if (!trim(l.text).empty()) {
      head = &l;
      break;
    }
  std::vector<std::string> names;
  for (auto n : split_fields(head->text, ',')) names.push_back(lower(trim(n)));
  auto col = [&](std::string_view k) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == k) return static_cast<int>(i);
    return -1;
  };
  int c_t = col("gaze_timestamp"), c_conf = col("confidence");
  int c_x = col(surface ? "x_norm" : "norm_pos_x"), c_y = col(surface ? "y_norm" : "norm_pos_y");
  int c_on = surface ? col("on_surf") : -1;
  if (c_t < 0 || c_x < 0 || c_y < 0 || c_conf < 0 || (surface && c_on < 0)) {
    ctx.fail(ctx.at(head->number) + (surface ? "Pupil surface header needs gaze_timestamp, x_norm, y_norm, on_surf and confidence"
                                             : "Pupil header needs gaze_timestamp, confidence, norm_pos_x and norm_pos_y"));
    return;
  }
  int w = ctx.options().screen_width_px, h = ctx.options().screen_height_px;
  if (w <= 0 || h <= 0) {
    ctx.fail(ctx.at(head->number) + "Pupil positions are normalised (0..1); give the screen size (width and height in pixels)");
    return;
  }
  stream.screen_width_px = w;
  stream.screen_height_px = h;
  int need = std::max({c_t, c_x, c_y, c_conf, c_on}) + 1;
  for (const auto& l : lines) {
    if (l.number <= head->number || trim(l.text).empty()) continue;
    auto f = split_fields(l.text, ',');
    if (static_cast<int>(f.size()) < need) {
      if (!ctx.bad_row(l.number, "expected at least " + std::to_string(need) + " comma-separated fields, got " +
                                     std::to_string(f.size()) + " (truncated row?)"))
        return;
      continue;
    }
    auto t = parse_double(f[c_t]), conf = parse_double(f[c_conf]);
    auto x = parse_double(f[c_x]), y = parse_double(f[c_y]);
    if (!t || !conf || (!x && !is_missing(f[c_x])) || (!y && !is_missing(f[c_y]))) {
      if (!ctx.bad_row(l.number, "expected numbers in gaze_timestamp, confidence and the normalised position")) return;
      continue;
    }
    GazeSample g;
    g.t_us = to_us(*t * 1e6);
    g.x_px = x ? *x * w : kNaN;
    g.y_px = y ? (1.0 - *y) * h : kNaN;  // Pupil's origin is bottom-left, ours top-left
    g.valid = x && y && *conf >= ctx.options().pupil_min_confidence;
    if (surface) g.valid = g.valid && lower(trim(f[c_on])) == "true";
    stream.samples.push_back(g);
  }
}

}  // namespace gazecast::gaze::detail
