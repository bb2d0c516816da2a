#pragma once
// A planar display wall and the foveal region of a head-tracked user on it.
// Wall frame: origin at the wall's bottom-left corner, x to the right, y up, z out of the wall
// towards the viewers, all in metres. Wall pixels: origin top-left, y down.
#include <optional>

#include "gazecast/foveation/geometry.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::foveation {

struct Wall {
  int width_px = 10800;
  int height_px = 4096;
  double width_m = 6.0;
  double height_m = 2.25;

  // The thesis' wall: 10800x4096 pixels, about 6 m x 2.25 m.
  static Wall thesis() { return Wall{}; }
  double pixels_per_metre_x() const { return width_px / width_m; }
  double pixels_per_metre_y() const { return height_px / height_m; }
  // Wall-plane point (metres) to wall pixel coordinates.
  double to_px_x(double x_m) const { return x_m * pixels_per_metre_x(); }
  double to_px_y(double y_m) const { return (height_m - y_m) * pixels_per_metre_y(); }
  bool valid() const { return width_px > 0 && height_px > 0 && width_m > 0 && height_m > 0; }
};

struct FovealRegionParams {
  double width_deg = 50.0;   // horizontal extent seen from the head
  double height_deg = 50.0;  // vertical extent
};

// The user's foveal region in wall pixels, clipped to the wall: the 50 x 50 degree view
// pyramid from `head` (z > 0) around the view direction towards `look_at` (a wall-plane point;
// default: the foot of the perpendicular from the head), intersected with the wall plane.
// Empty when the head is behind the wall or the region misses it.
PixelRect foveal_region(const Wall& wall, Vec3 head, std::optional<Vec3> look_at = std::nullopt,
                        const FovealRegionParams& params = {});

// The thesis' foveal region as its method describes it (thesis 6.2.1: macroblock quality by the
// distance "to the gaze points of the observers", i.e. to the region's centre): centred on the
// gaze point `look_at` (default: the foot of the perpendicular), width_deg x height_deg seen from
// `head` at the gaze point's distance d (half-sizes d tan(width/2), d tan(height/2)), NOT
// clipped to the wall, so its centre stays the gaze point when it reaches past the wall's edges.
// foveal_region's clipped bounding box of the view pyramid moves the centre away from the gaze
// (clipping, and the pyramid's asymmetric footprint for an oblique view). Empty when the head is
// behind the wall.
PixelRect gaze_centred_region(const Wall& wall, Vec3 head, std::optional<Vec3> look_at = std::nullopt,
                              const FovealRegionParams& params = {});

}  // namespace gazecast::foveation
