#pragma once
// A perspective orbit camera around a target, in the volume's world space (the volume box is
// centred on the origin, its longest side spanning [-0.5, 0.5]). Azimuth turns about +y,
// elevation lifts towards +y; at (0, 0) the camera sits on +z looking down -z.
#include <array>

namespace gazecast::renderer {

using Vec3f = std::array<float, 3>;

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
  // Direction (unit) of the ray through the continuous pixel position (px, py) of a
  // width x height image; pixel (i, j)'s centre is (i + 0.5, j + 0.5), row 0 on top.
  Vec3f ray_direction(float px, float py, int width, int height) const;
};

// A camera that frames a box of the given half extent at the given view angles: the bounding
// sphere fits the vertical and horizontal field of view with a small margin.
Camera frame_box(const std::array<double, 3>& half_extent, float aspect, float azimuth_deg = 30.0f,
                 float elevation_deg = 20.0f, float fov_y_deg = 35.0f);

}  // namespace gazecast::renderer
