#include "gazecast/foveation/acuity_qp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace gazecast::foveation {

QpDetailRelation QpDetailRelation::measured_default() {
  // From docs/benchmarks/data/qp_detail.json ("relation"); test_foveation checks they agree.
  return {.qp = {11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51},
          .detail_px = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 3, 3, 3, 4, 4, 6, 6, 6, 8, 8, 12, 12, 12, 16, 16, 16, 24, 24, 32, 32, 32, 48, 48},
          // "classes": 255 x 10^(-PSNR / 20) of the block means, the worse class per QP and size.
          .scales_px = {1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64},
          .rms = {
              {1.762, 1.447, 1.362, 1.315, 1.287, 1.267, 1.241, 1.224, 1.193, 1.191, 1.189, 1.186},
              {1.812, 1.455, 1.363, 1.313, 1.28, 1.258, 1.232, 1.214, 1.183, 1.182, 1.179, 1.176},
              {1.876, 1.474, 1.372, 1.315, 1.279, 1.256, 1.228, 1.21, 1.19, 1.188, 1.186, 1.182},
              {2.029, 1.528, 1.411, 1.345, 1.287, 1.259, 1.224, 1.203, 1.174, 1.171, 1.168, 1.163},
              {2.147, 1.586, 1.453, 1.374, 1.315, 1.284, 1.247, 1.226, 1.197, 1.194, 1.192, 1.187},
              {2.222, 1.612, 1.46, 1.366, 1.31, 1.277, 1.241, 1.219, 1.179, 1.157, 1.155, 1.15},
              {2.404, 1.695, 1.513, 1.397, 1.329, 1.289, 1.249, 1.225, 1.206, 1.202, 1.2, 1.194},
              {2.547, 1.745, 1.536, 1.402, 1.319, 1.273, 1.226, 1.206, 1.197, 1.193, 1.19, 1.183},
              {2.68, 1.807, 1.566, 1.412, 1.321, 1.269, 1.22, 1.201, 1.191, 1.187, 1.183, 1.178},
              {2.943, 1.944, 1.669, 1.492, 1.368, 1.308, 1.248, 1.218, 1.199, 1.194, 1.19, 1.182},
              {3.169, 2.065, 1.735, 1.5, 1.376, 1.303, 1.238, 1.218, 1.203, 1.197, 1.193, 1.184},
              {3.361, 2.157, 1.783, 1.529, 1.375, 1.289, 1.212, 1.175, 1.122, 1.1, 1.094, 1.084},
              {3.747, 2.423, 1.992, 1.693, 1.503, 1.399, 1.306, 1.261, 1.233, 1.225, 1.219, 1.205},
              {4.071, 2.604, 2.104, 1.733, 1.497, 1.364, 1.253, 1.224, 1.2, 1.189, 1.183, 1.172},
              {4.283, 2.75, 2.194, 1.79, 1.539, 1.397, 1.271, 1.235, 1.208, 1.197, 1.19, 1.178},
              {4.771, 3.123, 2.513, 2.088, 1.748, 1.575, 1.401, 1.328, 1.233, 1.195, 1.181, 1.167},
              {5.096, 3.338, 2.617, 2.102, 1.72, 1.505, 1.307, 1.262, 1.221, 1.206, 1.196, 1.183},
              {5.508, 3.677, 2.895, 2.347, 1.914, 1.668, 1.451, 1.355, 1.239, 1.2, 1.185, 1.165},
              {6.036, 4.112, 3.226, 2.619, 2.089, 1.791, 1.501, 1.386, 1.256, 1.23, 1.211, 1.19},
              {6.523, 4.525, 3.544, 2.855, 2.253, 1.913, 1.589, 1.446, 1.278, 1.193, 1.136, 1.104},
              {6.892, 4.837, 3.778, 3.06, 2.381, 2.015, 1.647, 1.495, 1.299, 1.207, 1.161, 1.133},
              {7.563, 5.443, 4.287, 3.523, 2.694, 2.238, 1.771, 1.564, 1.319, 1.204, 1.152, 1.124},
              {8.078, 5.944, 4.695, 3.865, 2.984, 2.497, 2.01, 1.788, 1.535, 1.409, 1.247, 1.184},
              {8.653, 6.493, 5.15, 4.278, 3.296, 2.746, 2.211, 1.97, 1.687, 1.535, 1.368, 1.3},
              {9.359, 7.16, 5.662, 4.7, 3.563, 2.909, 2.262, 1.961, 1.61, 1.435, 1.261, 1.223},
              {10.02, 7.784, 6.195, 5.107, 3.875, 3.113, 2.391, 2.046, 1.639, 1.418, 1.192, 1.062},
              {10.69, 8.325, 6.672, 5.545, 4.162, 3.371, 2.573, 2.199, 1.763, 1.548, 1.292, 1.2},
              {11.78, 9.247, 7.484, 6.263, 4.709, 3.767, 2.841, 2.38, 1.899, 1.668, 1.425, 1.327},
              {12.61, 10.02, 8.126, 6.816, 5.162, 4.089, 3.077, 2.571, 2.03, 1.764, 1.449, 1.305},
              {13.57, 10.95, 8.97, 7.618, 5.807, 4.69, 3.564, 3.023, 2.47, 2.156, 1.859, 1.737},
              {14.59, 12, 9.877, 8.398, 6.431, 5.088, 3.799, 3.125, 2.491, 2.102, 1.72, 1.558},
              {15.54, 12.89, 10.65, 9.116, 6.955, 5.441, 3.993, 3.128, 2.45, 1.975, 1.63, 1.476},
              {16.18, 13.73, 11.43, 9.851, 7.513, 5.838, 4.275, 3.312, 2.509, 2.052, 1.623, 1.439},
              {17.44, 15.29, 12.86, 11.33, 8.688, 6.854, 4.929, 3.86, 2.87, 2.285, 1.778, 1.624},
              {18.44, 16.31, 13.76, 12.24, 9.427, 7.461, 5.425, 4.243, 3.149, 2.488, 1.859, 1.722},
              {19.64, 17.69, 15.07, 13.71, 10.62, 8.571, 6.242, 4.891, 3.608, 2.818, 2.127, 1.855},
              {21.36, 18.9, 16.32, 14.99, 11.71, 9.593, 7.052, 5.535, 4.123, 3.192, 2.45, 2.144},
              {23.1, 20.05, 17.43, 16.3, 12.77, 10.6, 7.875, 6.023, 4.417, 3.383, 2.406, 2.065},
              {24.06, 21.2, 18.64, 17.65, 13.97, 11.77, 8.743, 6.849, 4.988, 3.793, 2.624, 2.254},
              {25.91, 23.31, 20.74, 20.04, 16.1, 14.13, 10.54, 8.508, 6.394, 5.046, 3.584, 3.444},
              {26.57, 24.37, 21.86, 21.27, 17.18, 15.36, 11.24, 9.161, 6.751, 4.985, 3.444, 2.677}}};
}

bool QpDetailRelation::valid() const {
  if (qp.empty() || qp.size() != detail_px.size()) return false;
  if (!rms.empty()) {
    if (rms.size() != qp.size() || scales_px.empty()) return false;
    for (const auto& row : rms)
      if (row.size() != scales_px.size()) return false;
    for (std::size_t j = 0; j < scales_px.size(); ++j)
      if (!(scales_px[j] > 0) || (j > 0 && scales_px[j] <= scales_px[j - 1])) return false;
  }
  for (std::size_t i = 0; i < qp.size(); ++i) {
    if (qp[i] < 0 || qp[i] > 51 || !(detail_px[i] > 0)) return false;
    if (i > 0 && (qp[i] <= qp[i - 1] || detail_px[i] < detail_px[i - 1])) return false;
  }
  return true;
}

int QpDetailRelation::coarsest_qp_within(double px) const {
  int best = qp.front();
  for (std::size_t i = 0; i < qp.size(); ++i)
    if (detail_px[i] <= px) best = qp[i];
  return best;
}

int QpDetailRelation::coarsest_qp_within(double px, double threshold_rms) const {
  if (rms.empty()) return coarsest_qp_within(px);
  int best = qp.front();
  double running = 0;
  for (std::size_t i = 0; i < qp.size(); ++i) {
    double detail = 128;
    for (std::size_t j = 0; j < scales_px.size(); ++j)
      if (rms[i][j] <= threshold_rms) {
        detail = scales_px[j];
        break;
      }
    running = std::max(running, detail);
    if (running <= px) best = qp[i];
  }
  return best;
}

double visibility_threshold_rms(const AcuityQpParams& p, double e) {
  if (p.threshold == AcuityQpParams::Threshold::foveal) return QpDetailRelation::kCt0Rms;
  const double f = 0.5 / resolvable_angle_deg(p.acuity, e);  // cycles per degree
  // Anchored at the relation's own CT0 (the threshold it was measured at), not acuity.gp_ct0.
  const double rise = std::exp(p.acuity.gp_alpha * f * std::max(0.0, e) / p.acuity.gp_e2_deg);
  return std::min(255.0, QpDetailRelation::kCt0Rms * rise);
}

double resolvable_angle_deg(const AcuityParams& a, double e) {
  if (a.model == AcuityModel::geisler_perry) return 0.5 / gp_cutoff_cpd(a, e);
  return mar_deg(a, e);
}

double resolvable_detail_px(const Wall& wall, const Viewer& v, double x_px, double y_px, const AcuityParams& a) {
  const Vec3 p{x_px / wall.pixels_per_metre_x(), wall.height_m - y_px / wall.pixels_per_metre_y(), 0.0};
  const Vec3 ray = p - v.eye;
  const double e = angle_between_deg(ray, v.gaze - v.eye);
  const double pitch = std::max(1.0 / wall.pixels_per_metre_x(), 1.0 / wall.pixels_per_metre_y());
  const double pixel_deg = rad_to_deg(pitch / length(ray));
  return resolvable_angle_deg(a, e) / pixel_deg;
}

namespace {

// Visits every macroblock of the node (x0, y0, width_px x height_px) with the point of it nearest
// the viewer's gaze, in node pixels, and that point's eccentricity for the viewer: the point where
// the viewer needs the most of the macroblock, so one value per macroblock is conservative.
template <class Visit>
void for_each_macroblock_nearest_gaze(const Wall& wall, int x0, int y0, int width_px, int height_px, const Viewer& v,
                                      Visit&& visit) {
  const int mb_width = (width_px + 15) / 16;
  const int mb_height = (height_px + 15) / 16;
  const double gx = v.gaze.x * wall.pixels_per_metre_x() - x0;  // node pixels
  const double gy = (wall.height_m - v.gaze.y) * wall.pixels_per_metre_y() - y0;
  for (int my = 0; my < mb_height; ++my) {
    const double ny = std::clamp(gy, my * 16.0, std::min<double>(height_px, my * 16.0 + 16));
    for (int mx = 0; mx < mb_width; ++mx) {
      const double nx = std::clamp(gx, mx * 16.0, std::min<double>(width_px, mx * 16.0 + 16));
      const Vec3 pt{(nx + x0) / wall.pixels_per_metre_x(), wall.height_m - (ny + y0) / wall.pixels_per_metre_y(), 0.0};
      const double e = angle_between_deg(pt - v.eye, v.gaze - v.eye);
      visit(static_cast<std::size_t>(my) * mb_width + mx, nx + x0, ny + y0, e);
    }
  }
}

}  // namespace

QpMap acuity_qp_map(const Wall& wall, int x0, int y0, int width_px, int height_px, const std::vector<Viewer>& viewers,
                    const AcuityQpParams& p) {
  QpMap m;
  m.mb_width = (width_px + 15) / 16;
  m.mb_height = (height_px + 15) / 16;
  m.qp.assign(static_cast<std::size_t>(m.mb_width) * m.mb_height, static_cast<std::int8_t>(p.worst_qp));
  for (const Viewer& v : viewers) {
    if (!(v.eye.z > 0)) continue;
    for_each_macroblock_nearest_gaze(wall, x0, y0, width_px, height_px, v,
                                     [&](std::size_t cell, double wx, double wy, double e) {
      // A display shows nothing finer than its pixel: a viewer who resolves less than a pixel
      // needs single pixels kept, no more (the Nyquist limit of sampling_density too).
      const double detail = std::max(1.0, resolvable_detail_px(wall, v, wx, wy, p.acuity));
      int q = p.threshold == AcuityQpParams::Threshold::foveal
                  ? p.relation.coarsest_qp_within(detail)
                  : p.relation.coarsest_qp_within(detail, visibility_threshold_rms(p, e));
      if (e <= p.floor_deg) q = std::min(q, p.floor_qp);
      q = std::clamp(q, p.best_qp, p.worst_qp);
      m.qp[cell] = static_cast<std::int8_t>(std::min<int>(m.qp[cell], q));
    });
  }
  return m;
}

DetailMap acuity_detail_map(const Wall& wall, int x0, int y0, int width_px, int height_px, const std::vector<Viewer>& viewers,
                            const AcuityParams& acuity, double fovea_deg) {
  DetailMap m;
  m.mb_width = (width_px + 15) / 16;
  m.mb_height = (height_px + 15) / 16;
  const std::size_t n = static_cast<std::size_t>(m.mb_width) * m.mb_height;
  bool any = false;
  for (const Viewer& v : viewers) any = any || v.eye.z > 0;
  m.detail_px.assign(n, any ? std::numeric_limits<float>::infinity() : 1.0f);
  for (const Viewer& v : viewers) {
    if (!(v.eye.z > 0)) continue;
    for_each_macroblock_nearest_gaze(wall, x0, y0, width_px, height_px, v,
                                     [&](std::size_t cell, double wx, double wy, double e) {
      const double detail = e <= fovea_deg ? 1.0 : std::max(1.0, resolvable_detail_px(wall, v, wx, wy, acuity));
      m.detail_px[cell] = std::min(m.detail_px[cell], static_cast<float>(detail));
    });
  }
  return m;
}

}  // namespace gazecast::foveation
