#pragma once
// Perceptual QP maps for a display wall: per macroblock, the coarsest H.264 QP whose error no
// tracked viewer can resolve, from each viewer's eye position, gaze point and acuity, and a
// measured relation between QP and the finest detail a decoded picture keeps.
#include <vector>

#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/foveation/wall.hpp"

namespace gazecast::foveation {

// A head-tracked viewer: the eye (wall frame, metres, z > 0 in front of the wall) and the
// wall-plane point looked at (metres, z = 0).
struct Viewer {
  Vec3 eye;
  Vec3 gaze;
};

// QP -> finest detail kept. For each QP (ascending), detail_px is the smallest block size s
// (pixels) at which the s x s block means of the decoded luma match the source's within the
// visibility threshold (RMS error <= 255 / 64, the minimal contrast threshold CT0 = 1/64 of the
// Geisler-Perry model); errors confined to finer scales average out over a block of s pixels.
// Non-decreasing in QP. Measured by `gazecast-bench qp-detail` (docs/ENCODER.md).
struct QpDetailRelation {
  std::vector<int> qp;
  std::vector<double> detail_px;
  // The relation measured on gazecast's content classes (the worse of the synthetic scene and
  // the rendered volume per QP), stored in docs/benchmarks/data/qp_detail.json.
  static QpDetailRelation measured_default();
  // The coarsest listed QP whose detail is <= detail_px; the finest listed QP when none is.
  int coarsest_qp_within(double detail_px) const;
  bool valid() const;  // same length, at least one entry, QP ascending in 0..51, detail non-decreasing and > 0
};

struct AcuityQpParams {
  // linear_mar: the minimum angle of resolution; geisler_perry: half the period of the cutoff
  // frequency; gaussian has no angle of resolution and is read as linear_mar.
  AcuityParams acuity{.model = AcuityModel::linear_mar};
  int best_qp = 0;    // bounds on the map
  int worst_qp = 51;
  QpDetailRelation relation = QpDetailRelation::measured_default();
};

// Minimum angle of resolution (degrees) of the chosen model at eccentricity e.
double resolvable_angle_deg(const AcuityParams& acuity, double eccentricity_deg);

// The finest detail the viewer resolves at wall pixel (x_px, y_px), in wall pixels: the
// resolvable angle at the point's eccentricity (angle between the rays to it and to the gaze
// point) over the angle one pixel there subtends from the eye. Oblique views foreshorten a pixel
// along one direction only; its other extent, pitch / distance, is the larger and is used, so the
// map never asks for less than the viewer may see.
double resolvable_detail_px(const Wall& wall, const Viewer& viewer, double x_px, double y_px,
                            const AcuityParams& acuity);

// One QP per 16x16 macroblock of the wall rectangle [x0, x0 + width) x [y0, y0 + height) (a
// node; wall pixels), raster order. Per viewer, the macroblock is judged at its point nearest
// the gaze point (its finest need) and takes relation.coarsest_qp_within(max(1 px, detail)) (a
// display shows nothing finer than a pixel); the
// macroblock takes the finest QP any viewer needs, within [best_qp, worst_qp]. No viewer (or a
// viewer behind the wall): worst_qp.
QpMap acuity_qp_map(const Wall& wall, int x0_px, int y0_px, int width_px, int height_px,
                    const std::vector<Viewer>& viewers, const AcuityQpParams& params);

}  // namespace gazecast::foveation
