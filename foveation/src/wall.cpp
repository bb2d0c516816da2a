#include "gazecast/foveation/wall.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace gazecast::foveation {

namespace {
Vec3 normalise(Vec3 v) { return v * (1.0 / length(v)); }
}  // namespace

PixelRect foveal_region(const Wall& wall, Vec3 head, std::optional<Vec3> look_at, const FovealRegionParams& p) {
  if (!(head.z > 0) || !wall.valid()) return {};
  Vec3 target = look_at.value_or(Vec3{head.x, head.y, 0.0});
  Vec3 forward = normalise(target - head);
  if (!(forward.z < 0)) return {};  // not looking at the wall
  // Right and up axes of the view: keep "up" as close to the wall's y as the direction allows.
  Vec3 world_up{0, 1, 0};
  Vec3 right = cross(forward, world_up);
  if (length(right) < 1e-9) right = {1, 0, 0};
  right = normalise(right);
  Vec3 up = normalise(cross(right, forward));
  double tx = std::tan(deg_to_rad(0.5 * p.width_deg));
  double ty = std::tan(deg_to_rad(0.5 * p.height_deg));

  double min_x = wall.width_m, max_x = 0, min_y = wall.height_m, max_y = 0;
  bool any = false;
  const std::array<std::array<double, 2>, 4> corners{{{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}};
  for (auto [sx, sy] : corners) {
    Vec3 dir = forward + right * (sx * tx) + up * (sy * ty);
    double hit_x, hit_y;
    if (dir.z < -1e-9) {
      double t = head.z / -dir.z;
      hit_x = head.x + dir.x * t;
      hit_y = head.y + dir.y * t;
    } else {
      // The corner ray never meets the wall: the region extends to the wall's edge that way.
      hit_x = dir.x > 0 ? wall.width_m : (dir.x < 0 ? 0.0 : head.x);
      hit_y = dir.y > 0 ? wall.height_m : (dir.y < 0 ? 0.0 : head.y);
    }
    min_x = std::min(min_x, hit_x);
    max_x = std::max(max_x, hit_x);
    min_y = std::min(min_y, hit_y);
    max_y = std::max(max_y, hit_y);
    any = true;
  }
  if (!any) return {};
  min_x = std::clamp(min_x, 0.0, wall.width_m);
  max_x = std::clamp(max_x, 0.0, wall.width_m);
  min_y = std::clamp(min_y, 0.0, wall.height_m);
  max_y = std::clamp(max_y, 0.0, wall.height_m);
  PixelRect r{wall.to_px_x(min_x), wall.to_px_y(max_y), wall.to_px_x(max_x), wall.to_px_y(min_y)};
  if (r.empty()) return {};
  return r;
}

PixelRect gaze_centred_region(const Wall& wall, Vec3 head, std::optional<Vec3> look_at, const FovealRegionParams& p) {
  if (!(head.z > 0) || !wall.valid()) return {};
  const Vec3 target = look_at.value_or(Vec3{head.x, head.y, 0.0});
  const double d = length(target - head);
  const double hw = d * std::tan(deg_to_rad(0.5 * p.width_deg)), hh = d * std::tan(deg_to_rad(0.5 * p.height_deg));
  return {wall.to_px_x(target.x - hw), wall.to_px_y(target.y + hh), wall.to_px_x(target.x + hw), wall.to_px_y(target.y - hh)};
}

}  // namespace gazecast::foveation
