#pragma once
// A perspective orbit camera around a target, in the volume's world space (the volume box is
// centred on the origin, its longest side spanning [-0.5, 0.5]). Azimuth turns about +y,
// elevation lifts towards +y; at (0, 0) the camera sits on +z looking down -z.
#include <array>
#include <optional>

namespace gazecast::renderer {

using Vec3f = std::array<float, 3>;

// An off-axis part of a larger picture: pixels [x, x + width) x [y, y + height) of a
// full_width x full_height image (width and height are the size rendered). A tiled display's
// nodes, each rendering its own window of one camera, together show one seamless picture.
struct ViewWindow {
  int full_width = 0;
  int full_height = 0;
  int x = 0;
  int y = 0;
};

// What the raycaster needs of a camera for a width x height image: the ray through normalized
// device coordinates (nx, ny) in [-1, 1]^2 (nx = -1 the left edge, ny = +1 the top edge) has
// the direction normalize(forward + nx * right + ny * up). With a window, forward is off the
// view axis (no longer unit) and right / up are scaled to the window's share of the image.
struct RayFrame {
  Vec3f eye{0, 0, 0};
  Vec3f forward{0, 0, -1};
  Vec3f right{1, 0, 0};
  Vec3f up{0, 1, 0};
};

struct Camera {
  Vec3f target{0, 0, 0};
  float distance = 2.5f;
  float azimuth_deg = 30.0f;
  float elevation_deg = 20.0f;
  float fov_y_deg = 35.0f;  // vertical field of view
  // The world direction that appears upwards (roll): any vector not along the view direction.
  Vec3f up{0, 1, 0};

  Vec3f eye() const;
  // Orthonormal basis: forward points from the eye to the target.
  void basis(Vec3f& right, Vec3f& up, Vec3f& forward) const;
  // Unset: the camera's whole symmetric frustum. Set: only that window of the full image
  // (an off-axis sub-frustum); the aspect ratio is then the full image's.
  std::optional<ViewWindow> window;

  // Direction (unit) of the ray through the continuous pixel position (px, py) of a
  // width x height image; pixel (i, j)'s centre is (i + 0.5, j + 0.5), row 0 on top.
  Vec3f ray_direction(float px, float py, int width, int height) const;
  RayFrame ray_frame(int width, int height) const;
};

// `full` seen through the window [x, x + w) x [y, y + h) of its full_width x full_height image:
// pixel (i, j) of the w x h picture rendered with it is pixel (x + i, y + j) of the full one.
Camera sub_frustum(const Camera& full, int full_width, int full_height, int x, int y);

// A camera that frames a box of the given half extent at the given view angles: the bounding
// sphere fits the vertical and horizontal field of view with a small margin.
Camera frame_box(const std::array<double, 3>& half_extent, float aspect, float azimuth_deg = 30.0f,
                 float elevation_deg = 20.0f, float fov_y_deg = 35.0f);

}  // namespace gazecast::renderer
