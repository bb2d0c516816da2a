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
              {1.763, 1.447, 1.361, 1.315, 1.286, 1.266, 1.241, 1.223, 1.192, 1.19, 1.188, 1.185},
              {1.811, 1.455, 1.363, 1.312, 1.28, 1.258, 1.232, 1.214, 1.183, 1.181, 1.178, 1.175},
              {1.876, 1.475, 1.372, 1.315, 1.279, 1.256, 1.228, 1.209, 1.19, 1.188, 1.186, 1.182},
              {2.03, 1.529, 1.412, 1.346, 1.288, 1.26, 1.225, 1.204, 1.173, 1.17, 1.167, 1.162},
              {2.147, 1.586, 1.454, 1.375, 1.316, 1.284, 1.248, 1.226, 1.198, 1.195, 1.192, 1.187},
              {2.222, 1.611, 1.459, 1.365, 1.309, 1.276, 1.241, 1.218, 1.178, 1.157, 1.154, 1.15},
              {2.405, 1.695, 1.514, 1.396, 1.329, 1.289, 1.248, 1.225, 1.206, 1.203, 1.2, 1.194},
              {2.546, 1.744, 1.536, 1.401, 1.318, 1.272, 1.226, 1.204, 1.195, 1.191, 1.188, 1.181},
              {2.68, 1.808, 1.568, 1.414, 1.322, 1.271, 1.221, 1.201, 1.19, 1.186, 1.183, 1.177},
              {2.943, 1.944, 1.668, 1.49, 1.367, 1.306, 1.247, 1.217, 1.199, 1.194, 1.19, 1.182},
              {3.168, 2.063, 1.733, 1.497, 1.373, 1.299, 1.235, 1.219, 1.204, 1.198, 1.194, 1.185},
              {3.363, 2.159, 1.787, 1.531, 1.378, 1.292, 1.214, 1.177, 1.124, 1.103, 1.097, 1.089},
              {3.747, 2.421, 1.99, 1.69, 1.501, 1.395, 1.302, 1.257, 1.234, 1.226, 1.221, 1.208},
              {4.07, 2.603, 2.103, 1.731, 1.496, 1.363, 1.253, 1.224, 1.199, 1.187, 1.182, 1.169},
              {4.284, 2.749, 2.193, 1.792, 1.541, 1.397, 1.273, 1.23, 1.204, 1.193, 1.185, 1.171},
              {4.768, 3.122, 2.507, 2.084, 1.741, 1.565, 1.389, 1.315, 1.221, 1.183, 1.171, 1.158},
              {5.092, 3.338, 2.615, 2.102, 1.722, 1.505, 1.309, 1.258, 1.217, 1.201, 1.191, 1.178},
              {5.504, 3.675, 2.896, 2.344, 1.912, 1.664, 1.447, 1.349, 1.233, 1.213, 1.199, 1.179},
              {6.037, 4.115, 3.226, 2.625, 2.09, 1.796, 1.511, 1.391, 1.255, 1.228, 1.209, 1.188},
              {6.53, 4.535, 3.547, 2.858, 2.258, 1.925, 1.598, 1.468, 1.292, 1.206, 1.136, 1.109},
              {6.905, 4.848, 3.786, 3.061, 2.387, 2.018, 1.65, 1.498, 1.314, 1.216, 1.159, 1.131},
              {7.562, 5.452, 4.288, 3.536, 2.701, 2.249, 1.782, 1.565, 1.313, 1.197, 1.148, 1.118},
              {8.086, 5.949, 4.704, 3.867, 2.991, 2.504, 2.012, 1.803, 1.541, 1.414, 1.254, 1.192},
              {8.65, 6.494, 5.156, 4.271, 3.285, 2.747, 2.202, 1.955, 1.68, 1.527, 1.364, 1.292},
              {9.376, 7.169, 5.689, 4.726, 3.584, 2.946, 2.288, 2.007, 1.64, 1.479, 1.268, 1.206},
              {10.04, 7.796, 6.212, 5.117, 3.876, 3.113, 2.375, 2.045, 1.625, 1.433, 1.204, 1.075},
              {10.68, 8.358, 6.711, 5.573, 4.206, 3.395, 2.626, 2.232, 1.831, 1.57, 1.328, 1.217},
              {11.76, 9.293, 7.518, 6.303, 4.748, 3.817, 2.879, 2.408, 1.933, 1.703, 1.44, 1.346},
              {12.63, 9.984, 8.101, 6.786, 5.119, 4.071, 3.033, 2.529, 1.993, 1.69, 1.393, 1.224},
              {13.54, 10.95, 8.97, 7.63, 5.819, 4.678, 3.58, 2.972, 2.43, 2.088, 1.762, 1.637},
              {14.6, 11.95, 9.846, 8.373, 6.401, 5.037, 3.763, 3.04, 2.41, 1.999, 1.638, 1.478},
              {15.52, 12.9, 10.66, 9.139, 6.98, 5.461, 4.034, 3.22, 2.473, 2.059, 1.701, 1.561},
              {16.16, 13.73, 11.43, 9.855, 7.511, 5.857, 4.272, 3.35, 2.509, 2.078, 1.587, 1.446},
              {17.43, 15.35, 12.89, 11.36, 8.694, 6.883, 4.932, 3.887, 2.939, 2.312, 1.814, 1.616},
              {18.45, 16.35, 13.83, 12.3, 9.493, 7.556, 5.507, 4.254, 3.195, 2.489, 1.904, 1.662},
              {19.67, 17.58, 15.03, 13.65, 10.58, 8.53, 6.147, 4.809, 3.495, 2.736, 2.038, 1.853},
              {21.36, 18.9, 16.31, 15.05, 11.74, 9.672, 7.118, 5.544, 4.082, 3.128, 2.339, 2.102},
              {23.1, 20.02, 17.43, 16.32, 12.81, 10.67, 8.002, 6.248, 4.601, 3.513, 2.446, 2.146},
              {24, 21.19, 18.64, 17.63, 13.96, 11.8, 8.718, 6.855, 4.991, 3.826, 2.659, 2.267},
              {26.04, 23.29, 20.71, 20.03, 16.07, 14.15, 10.52, 8.509, 6.278, 5.055, 3.559, 3.524},
              {26.69, 24.31, 21.82, 21.23, 17.18, 15.34, 11.27, 9.158, 6.687, 5.038, 3.292, 2.698}}};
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
