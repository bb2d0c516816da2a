#include "gazecast/renderer/camera.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::renderer {
namespace {
constexpr float kPi = 3.14159265358979323846f;
float rad(float d) { return d * kPi / 180.0f; }
Vec3f normalize(Vec3f v) {
  float l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / l, v[1] / l, v[2] / l};
}
Vec3f cross(Vec3f a, Vec3f b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
}  // namespace

Vec3f Camera::eye() const {
  float az = rad(azimuth_deg), el = rad(elevation_deg);
  return {target[0] + distance * std::cos(el) * std::sin(az), target[1] + distance * std::sin(el),
          target[2] + distance * std::cos(el) * std::cos(az)};
}

void Camera::basis(Vec3f& right, Vec3f& up, Vec3f& forward) const {
  Vec3f e = eye();
  forward = normalize({target[0] - e[0], target[1] - e[1], target[2] - e[2]});
  Vec3f world_up = normalize(this->up);  // the member: the parameter `up` is an output
  float along = forward[0] * world_up[0] + forward[1] * world_up[1] + forward[2] * world_up[2];
  if (std::fabs(along) > 0.999f) {
    // Looking along up: any perpendicular will do; for the default up this is the old +-z.
    bool y_up = std::fabs(world_up[1]) > 0.999f;
    world_up = y_up ? Vec3f{0, 0, along > 0 ? 1.0f : -1.0f} : Vec3f{0, 1, 0};
  }
  right = normalize(cross(forward, world_up));
  up = cross(right, forward);
}

RayFrame Camera::ray_frame(int width, int height) const {
  Vec3f r, u, f;
  basis(r, u, f);
  const float tan_half = std::tan(rad(fov_y_deg) * 0.5f);
  const int full_w = window ? window->full_width : width;
  const int full_h = window ? window->full_height : height;
  const float aspect = static_cast<float>(full_w) / static_cast<float>(full_h);
  // The window's centre and half size in the full image's normalized device coordinates.
  float cx = 0, cy = 0, sx = 1, sy = 1;
  if (window) {
    cx = static_cast<float>(2 * window->x + width) / static_cast<float>(full_w) - 1.0f;
    cy = 1.0f - static_cast<float>(2 * window->y + height) / static_cast<float>(full_h);
    sx = static_cast<float>(width) / static_cast<float>(full_w);
    sy = static_cast<float>(height) / static_cast<float>(full_h);
  }
  RayFrame out;
  out.eye = eye();
  for (int a = 0; a < 3; ++a) {
    const float ra = r[a] * tan_half * aspect, ua = u[a] * tan_half;
    out.forward[a] = f[a] + cx * ra + cy * ua;
    out.right[a] = sx * ra;
    out.up[a] = sy * ua;
  }
  return out;
}

Vec3f Camera::ray_direction(float px, float py, int width, int height) const {
  const RayFrame rf = ray_frame(width, height);
  const float nx = 2.0f * px / static_cast<float>(width) - 1.0f;
  const float ny = 1.0f - 2.0f * py / static_cast<float>(height);
  return normalize({rf.forward[0] + nx * rf.right[0] + ny * rf.up[0], rf.forward[1] + nx * rf.right[1] + ny * rf.up[1],
                    rf.forward[2] + nx * rf.right[2] + ny * rf.up[2]});
}

Camera sub_frustum(const Camera& full, int full_width, int full_height, int x, int y) {
  Camera c = full;
  c.window = ViewWindow{full_width, full_height, x, y};
  return c;
}

Camera frame_box(const std::array<double, 3>& half_extent, float aspect, float azimuth_deg, float elevation_deg,
                 float fov_y_deg) {
  Camera c;
  c.azimuth_deg = azimuth_deg;
  c.elevation_deg = elevation_deg;
  c.fov_y_deg = fov_y_deg;
  float radius = static_cast<float>(std::sqrt(half_extent[0] * half_extent[0] + half_extent[1] * half_extent[1] +
                                              half_extent[2] * half_extent[2]));
  float half_v = rad(fov_y_deg) * 0.5f;
  float half_h = std::atan(std::tan(half_v) * aspect);
  float half = std::min(half_v, half_h);
  c.distance = radius / std::sin(half) * 1.05f;
  return c;
}

}  // namespace gazecast::renderer
