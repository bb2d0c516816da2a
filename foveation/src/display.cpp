#include <cmath>

#include "gazecast/foveation/geometry.hpp"

namespace gazecast::foveation {

double angle_between_deg(Vec3 a, Vec3 b) {
  return rad_to_deg(std::atan2(length(cross(a, b)), dot(a, b)));
}

Display Display::from_diagonal(int w, int h, double diagonal_inch, double distance) {
  double diag_px = std::hypot(static_cast<double>(w), static_cast<double>(h));
  double pitch = diagonal_inch * 0.0254 / diag_px;
  return Display{w, h, w * pitch, h * pitch, distance};
}

double Display::pixels_per_degree() const {
  // The centre pixel spans [-p/2, p/2] on the plane at distance d.
  double half = 0.5 * pitch_x_m();
  return 1.0 / rad_to_deg(2.0 * std::atan(half / distance_m));
}

Vec3 Display::eye_to(double x_px, double y_px) const {
  return {(x_px - 0.5 * width_px) * pitch_x_m(), (y_px - 0.5 * height_px) * pitch_y_m(), distance_m};
}

double Display::eccentricity_deg(double x_px, double y_px, double gx, double gy) const {
  return angle_between_deg(eye_to(x_px, y_px), eye_to(gx, gy));
}

bool Display::valid() const {
  return width_px > 0 && height_px > 0 && width_m > 0 && height_m > 0 && distance_m > 0 &&
         std::isfinite(width_m) && std::isfinite(height_m) && std::isfinite(distance_m);
}

View View::centred(const Display& d, int w, int h) {
  return View{d, w, h, 0.5 * (d.width_px - w), 0.5 * (d.height_px - h)};
}

}  // namespace gazecast::foveation
