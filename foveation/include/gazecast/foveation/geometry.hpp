#pragma once
// Display geometry: where every pixel sits in front of the eye, and the exact visual angle
// between two pixels. Walls are seen from close by, so no small-angle shortcut is taken.
#include <cmath>

namespace gazecast::foveation {

inline constexpr double kPi = 3.14159265358979323846;
inline double deg_to_rad(double d) { return d * kPi / 180.0; }
inline double rad_to_deg(double r) { return r * 180.0 / kPi; }

struct Vec3 {
  double x = 0, y = 0, z = 0;
};
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double length(Vec3 a) { return std::sqrt(dot(a, a)); }

// Angle between two directions in degrees; atan2 keeps it accurate for tiny and large angles.
double angle_between_deg(Vec3 a, Vec3 b);

// A flat monitor seen by one eye on the perpendicular through the screen centre.
// Pixel coordinates are continuous: pixel (i, j) covers [i, i+1) x [j, j+1), origin top-left.
struct Display {
  int width_px = 1920;
  int height_px = 1080;
  double width_m = 0.531317;    // 24" 16:9
  double height_m = 0.298866;
  double distance_m = 0.60;     // eye to screen plane

  // Physical size from the diagonal and the pixel aspect (square pixels assumed).
  static Display from_diagonal(int width_px, int height_px, double diagonal_inch, double distance_m);
  // The thesis' set-up: a 24" 1920x1080 monitor seen from 60 cm.
  static Display thesis_monitor() { return from_diagonal(1920, 1080, 24.0, 0.60); }

  double pitch_x_m() const { return width_m / width_px; }
  double pitch_y_m() const { return height_m / height_px; }
  // Pixels per degree of visual angle at the screen centre (one pixel subtends 1/ppd degrees).
  double pixels_per_degree() const;
  // Visual angle of one pixel at the screen centre, in degrees.
  double pixel_angle_deg() const { return 1.0 / pixels_per_degree(); }

  // Vector from the eye to a point of the screen given in display pixels.
  Vec3 eye_to(double x_px, double y_px) const;
  // Exact angle between the view rays to (x, y) and to the gaze point, in degrees.
  double eccentricity_deg(double x_px, double y_px, double gaze_x_px, double gaze_y_px) const;
  bool valid() const;
};

// What we render: a viewport of width x height pixels placed on a display (centred by default),
// with the display's pixel pitch. Viewport pixel coordinates may lie outside the viewport (the
// sampling mask is twice its size); their geometry extends the screen plane.
struct View {
  Display display;
  int width_px = 1024;
  int height_px = 1024;
  double origin_x_px = 448;  // viewport's top-left corner on the display
  double origin_y_px = 28;

  static View centred(const Display& d, int width_px, int height_px);
  double eccentricity_deg(double x_px, double y_px, double gaze_x_px, double gaze_y_px) const {
    return display.eccentricity_deg(x_px + origin_x_px, y_px + origin_y_px, gaze_x_px + origin_x_px,
                                    gaze_y_px + origin_y_px);
  }
};

}  // namespace gazecast::foveation
