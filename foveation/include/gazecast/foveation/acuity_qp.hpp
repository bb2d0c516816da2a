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
  // Optional, for thresholds other than CT0: the block-mean RMS error (luma, 0..255) per QP (rows,
  // as `qp`) and block size (columns, `scales_px` ascending), the worse content class. Empty:
  // only detail_px is known.
  std::vector<double> scales_px;
  std::vector<std::vector<double>> rms;
  // The relation measured on gazecast's content classes (the worse of the synthetic scene and
  // the rendered volume per QP), stored in docs/benchmarks/data/qp_detail.json.
  static QpDetailRelation measured_default();
  // The coarsest listed QP whose detail is <= detail_px; the finest listed QP when none is.
  int coarsest_qp_within(double detail_px) const;
  // The same for another visibility threshold (RMS of the block means): detail(QP) is the
  // smallest listed block size whose RMS is within it (a running maximum over QP, as detail_px;
  // 128 px when none is). Without the table (or at the CT0 threshold) it is detail_px.
  int coarsest_qp_within(double detail_px, double threshold_rms) const;
  static constexpr double kCt0Rms = 255.0 / 64.0;  // the threshold detail_px is measured at
  bool valid() const;  // same length, at least one entry, QP ascending in 0..51, detail non-decreasing and > 0
};

struct AcuityQpParams {
  // linear_mar: the minimum angle of resolution; geisler_perry: half the period of the cutoff
  // frequency; gaussian has no angle of resolution and is read as linear_mar.
  AcuityParams acuity{.model = AcuityModel::linear_mar};
  // The visibility threshold of an error at the viewer's resolvable scale. foveal: CT0 (255/64)
  // at every eccentricity, the measured relation as it is. eccentric: the Geisler-Perry
  // contrast threshold's rise with eccentricity at that scale's frequency f = 1 / (2 x resolvable
  // angle), CT0 exp(alpha f e / e2) (alpha, e2 of `acuity`; the frequency term alone, which the
  // fovea's CT0 already leaves out, stays out): 1.9x CT0 at 2.5 deg, 2.3x beyond 20 deg.
  enum class Threshold { foveal, eccentric };
  Threshold threshold = Threshold::foveal;
  // A foveal floor: macroblocks within floor_deg of a viewer's gaze (eccentricity of their point
  // nearest it) take at most floor_qp. The relation judges block means at the viewer's scale;
  // a far viewer's fovea then gets coarse QPs whose per-pixel error (PSNR) is far below a fixed
  // region's core. 0: no floor.
  double floor_deg = 0;
  int floor_qp = 51;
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
// The visibility threshold (RMS, luma 0..255) of AcuityQpParams::threshold at eccentricity e.
double visibility_threshold_rms(const AcuityQpParams& params, double eccentricity_deg);

// One QP per 16x16 macroblock of the wall rectangle [x0, x0 + width) x [y0, y0 + height) (a
// node; wall pixels), raster order. Per viewer, the macroblock is judged at its point nearest
// the gaze point (its finest need) and takes relation.coarsest_qp_within(max(1 px, detail)) (a
// display shows nothing finer than a pixel); the
// macroblock takes the finest QP any viewer needs, within [best_qp, worst_qp]. No viewer (or a
// viewer behind the wall): worst_qp.
QpMap acuity_qp_map(const Wall& wall, int x0_px, int y0_px, int width_px, int height_px,
                    const std::vector<Viewer>& viewers, const AcuityQpParams& params);

// Per 16x16 macroblock (raster order, as acuity_qp_map): the finest detail any tracked viewer
// resolves there, in wall pixels, judged like the QP map at the macroblock's point nearest each
// gaze point, at least 1 (a display shows nothing finer than its pixel). Macroblocks within
// `fovea_deg` of a viewer's gaze are 1: the fovea keeps every pixel whatever the distance. No
// viewer in front of the wall: 1 everywhere (nobody's acuity is known, nothing may be removed).
// The encoder's foveation prefilter (encoder/prefilter.hpp) low-passes each macroblock to it.
struct DetailMap {
  int mb_width = 0;
  int mb_height = 0;
  std::vector<float> detail_px;
};
DetailMap acuity_detail_map(const Wall& wall, int x0_px, int y0_px, int width_px, int height_px,
                            const std::vector<Viewer>& viewers, const AcuityParams& acuity, double fovea_deg);

}  // namespace gazecast::foveation
