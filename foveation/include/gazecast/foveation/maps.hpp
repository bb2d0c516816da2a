#pragma once
// Maps derived from the acuity model: the sampling density Phi for the stippler, and the
// per-macroblock H.264 quantizer map for foveated encoding.
#include <cstdint>
#include <vector>

#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/geometry.hpp"

namespace gazecast::foveation {

// Phi(x, y) in [density_floor, 1] on a width x height grid of viewport-sized pixels.
struct DensityMap {
  int width = 0;
  int height = 0;
  std::vector<float> phi;  // row-major
  float at(int x, int y) const { return phi[static_cast<std::size_t>(y) * width + x]; }
};

// Phi for a grid whose pixel centre (centre_x, centre_y) sits under the gaze. For the sampling
// mask the grid is 2W x 2H with its centre at (W, H): grid pixel (x, y) then stands for viewport
// pixel (x - W + gaze_x, y - H + gaze_y), and the eccentricity uses the view's exact geometry
// for a gaze at the viewport centre.
DensityMap density_map(const View& view, const AcuityParams& acuity, int width, int height,
                       double centre_x, double centre_y);

// Expected number of rays that land on the viewport for a gaze at (gaze_x, gaze_y): the
// integral of Phi over the viewport's pixels.
double expected_rays_on_viewport(const View& view, const AcuityParams& acuity, double gaze_x, double gaze_y);

// Mean Phi over the pixels within `radius_deg` of the gaze.
double mean_density_within(const View& view, const AcuityParams& acuity, double gaze_x, double gaze_y,
                           double radius_deg);

// An axis-aligned rectangle in pixels, [x0, x1) x [y0, y1).
struct PixelRect {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const { return !(x1 > x0 && y1 > y0); }
  double centre_x() const { return 0.5 * (x0 + x1); }
  double centre_y() const { return 0.5 * (y0 + y1); }
};

struct QpMapParams {
  int best_qp = 21;    // the foveal core (H.264 QP, lower is better)
  int worst_qp = 51;   // everything no region asks for
  // Inside a region, r is the elliptical distance from its centre (0 at the centre, 1 at the
  // region's edge). Up to core_radius the QP is best; beyond it quality falls hyperbolically,
  // q(r) = 1 / (1 + (r - core) / falloff), rescaled to reach the worst QP at r = 1.
  double core_radius = 0.2;
  double falloff = 0.15;
};

// QP of one macroblock at normalised distance r from a region's centre.
int qp_at_normalised_distance(const QpMapParams& p, double r);

// One QP per 16x16 macroblock, raster order, ceil(width/16) x ceil(height/16), for a frame of
// width x height pixels and foveal regions given in that frame's pixels. A macroblock takes the
// best (lowest) QP that any region asks for at any of its pixels, i.e. at its point nearest the
// region's centre: the macroblock holding a region's centre always gets the best QP, however
// small the region's core.
struct QpMap {
  int mb_width = 0;
  int mb_height = 0;
  std::vector<std::int8_t> qp;
  int at(int mbx, int mby) const { return qp[static_cast<std::size_t>(mby) * mb_width + mbx]; }
};
QpMap qp_map(int width_px, int height_px, const std::vector<PixelRect>& regions, const QpMapParams& params);

}  // namespace gazecast::foveation
