#include "gazecast/foveation/acuity_qp.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::foveation {

QpDetailRelation QpDetailRelation::measured_default() {
  // From docs/benchmarks/data/qp_detail.json ("relation"); test_foveation checks they agree.
  return {.qp = {11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51},
          .detail_px = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 3, 3, 3, 4, 4, 6, 6, 6, 8, 8, 12, 12, 12, 16, 16, 16, 24, 24, 32, 32, 48, 48, 48},
          // "classes": 255 x 10^(-PSNR / 20) of the block means, the worse class per QP and size.
          .scales_px = {1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64},
          .rms = {
              {1.761, 1.446, 1.36, 1.314, 1.285, 1.265, 1.24, 1.222, 1.193, 1.191, 1.189, 1.186},
              {1.812, 1.457, 1.365, 1.315, 1.282, 1.26, 1.234, 1.215, 1.183, 1.182, 1.179, 1.176},
              {1.878, 1.478, 1.375, 1.319, 1.282, 1.259, 1.231, 1.212, 1.19, 1.188, 1.186, 1.182},
              {2.029, 1.531, 1.413, 1.348, 1.291, 1.263, 1.228, 1.207, 1.174, 1.171, 1.168, 1.163},
              {2.147, 1.589, 1.457, 1.378, 1.319, 1.288, 1.251, 1.23, 1.197, 1.194, 1.192, 1.187},
              {2.223, 1.616, 1.464, 1.37, 1.315, 1.282, 1.246, 1.223, 1.183, 1.157, 1.155, 1.15},
              {2.404, 1.698, 1.517, 1.401, 1.334, 1.295, 1.255, 1.231, 1.206, 1.202, 1.2, 1.194},
              {2.548, 1.75, 1.542, 1.409, 1.326, 1.28, 1.232, 1.207, 1.197, 1.193, 1.19, 1.183},
              {2.678, 1.81, 1.569, 1.415, 1.325, 1.275, 1.225, 1.201, 1.191, 1.187, 1.183, 1.178},
              {2.942, 1.95, 1.676, 1.499, 1.378, 1.317, 1.256, 1.226, 1.199, 1.194, 1.19, 1.182},
              {3.17, 2.072, 1.744, 1.511, 1.389, 1.314, 1.249, 1.218, 1.203, 1.197, 1.193, 1.184},
              {3.36, 2.163, 1.793, 1.54, 1.386, 1.301, 1.223, 1.186, 1.133, 1.1, 1.094, 1.084},
              {3.737, 2.421, 1.993, 1.694, 1.506, 1.401, 1.304, 1.26, 1.233, 1.225, 1.219, 1.205},
              {4.057, 2.598, 2.102, 1.733, 1.498, 1.363, 1.253, 1.224, 1.2, 1.189, 1.183, 1.172},
              {4.278, 2.755, 2.203, 1.802, 1.554, 1.413, 1.286, 1.235, 1.208, 1.197, 1.19, 1.178},
              {4.756, 3.112, 2.498, 2.07, 1.73, 1.554, 1.383, 1.308, 1.213, 1.195, 1.181, 1.167},
              {5.084, 3.337, 2.62, 2.104, 1.731, 1.515, 1.317, 1.262, 1.221, 1.206, 1.196, 1.183},
              {5.501, 3.683, 2.903, 2.359, 1.927, 1.688, 1.458, 1.366, 1.244, 1.2, 1.185, 1.165},
              {6.018, 4.101, 3.215, 2.619, 2.089, 1.797, 1.515, 1.393, 1.256, 1.23, 1.211, 1.19},
              {6.507, 4.524, 3.54, 2.87, 2.265, 1.929, 1.597, 1.46, 1.282, 1.195, 1.136, 1.104},
              {6.861, 4.828, 3.773, 3.07, 2.396, 2.025, 1.661, 1.508, 1.307, 1.215, 1.161, 1.133},
              {7.54, 5.441, 4.296, 3.533, 2.714, 2.271, 1.793, 1.594, 1.347, 1.223, 1.152, 1.124},
              {8.048, 5.933, 4.687, 3.854, 2.982, 2.489, 1.995, 1.789, 1.526, 1.393, 1.228, 1.18},
              {8.594, 6.464, 5.129, 4.26, 3.274, 2.717, 2.172, 1.924, 1.628, 1.474, 1.311, 1.263},
              {9.318, 7.148, 5.701, 4.727, 3.608, 2.951, 2.292, 1.972, 1.618, 1.424, 1.261, 1.223},
              {9.982, 7.748, 6.167, 5.106, 3.863, 3.138, 2.382, 2.033, 1.627, 1.431, 1.19, 1.097},
              {10.69, 8.335, 6.692, 5.572, 4.239, 3.429, 2.631, 2.241, 1.8, 1.596, 1.321, 1.227},
              {11.78, 9.259, 7.498, 6.313, 4.774, 3.849, 2.915, 2.448, 1.989, 1.702, 1.476, 1.34},
              {12.61, 9.97, 8.086, 6.779, 5.167, 4.104, 3.066, 2.508, 2, 1.695, 1.423, 1.264},
              {13.57, 10.93, 8.951, 7.623, 5.855, 4.683, 3.587, 2.996, 2.418, 2.087, 1.773, 1.644},
              {14.59, 11.96, 9.813, 8.38, 6.411, 5.037, 3.786, 3.061, 2.383, 1.989, 1.66, 1.463},
              {15.54, 12.91, 10.7, 9.193, 7.076, 5.57, 4.122, 3.306, 2.595, 2.107, 1.762, 1.605},
              {16.18, 13.75, 11.43, 9.897, 7.61, 5.947, 4.4, 3.434, 2.658, 2.128, 1.702, 1.514},
              {17.44, 15.37, 12.89, 11.42, 8.776, 6.948, 5.045, 3.954, 3, 2.34, 1.888, 1.625},
              {18.44, 16.2, 13.71, 12.23, 9.468, 7.525, 5.481, 4.297, 3.265, 2.574, 1.971, 1.722},
              {19.64, 17.54, 14.97, 13.58, 10.58, 8.534, 6.19, 4.833, 3.558, 2.734, 2.095, 1.778},
              {21.36, 18.81, 16.27, 15.04, 11.77, 9.663, 7.144, 5.507, 4.149, 3.089, 2.364, 2.141},
              {23.1, 20.07, 17.52, 16.4, 12.9, 10.78, 7.996, 6.195, 4.513, 3.396, 2.409, 2.078},
              {24.06, 21.2, 18.68, 17.73, 14.08, 11.92, 8.898, 7.072, 5.119, 3.997, 2.896, 2.49},
              {25.91, 23.38, 20.87, 20.21, 16.32, 14.32, 10.69, 8.556, 6.339, 4.967, 3.413, 3.519},
              {26.57, 24.17, 21.65, 21.08, 17.09, 15.18, 11.22, 9.113, 6.546, 4.969, 3.349, 2.702}}};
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

QpMap acuity_qp_map(const Wall& wall, int x0, int y0, int width_px, int height_px, const std::vector<Viewer>& viewers,
                    const AcuityQpParams& p) {
  QpMap m;
  m.mb_width = (width_px + 15) / 16;
  m.mb_height = (height_px + 15) / 16;
  m.qp.assign(static_cast<std::size_t>(m.mb_width) * m.mb_height, static_cast<std::int8_t>(p.worst_qp));
  for (const Viewer& v : viewers) {
    if (!(v.eye.z > 0)) continue;
    const double gx = v.gaze.x * wall.pixels_per_metre_x() - x0;  // node pixels
    const double gy = (wall.height_m - v.gaze.y) * wall.pixels_per_metre_y() - y0;
    for (int my = 0; my < m.mb_height; ++my) {
      const double ny = std::clamp(gy, my * 16.0, std::min<double>(height_px, my * 16.0 + 16));
      for (int mx = 0; mx < m.mb_width; ++mx) {
        const double nx = std::clamp(gx, mx * 16.0, std::min<double>(width_px, mx * 16.0 + 16));
        // A display shows nothing finer than its pixel: a viewer who resolves less than a pixel
        // needs single pixels kept, no more (the Nyquist limit of sampling_density too).
        const double detail = std::max(1.0, resolvable_detail_px(wall, v, nx + x0, ny + y0, p.acuity));
        const Vec3 pt{(nx + x0) / wall.pixels_per_metre_x(), wall.height_m - (ny + y0) / wall.pixels_per_metre_y(), 0.0};
        const double e = angle_between_deg(pt - v.eye, v.gaze - v.eye);
        int q = p.threshold == AcuityQpParams::Threshold::foveal
                    ? p.relation.coarsest_qp_within(detail)
                    : p.relation.coarsest_qp_within(detail, visibility_threshold_rms(p, e));
        if (e <= p.floor_deg) q = std::min(q, p.floor_qp);
        q = std::clamp(q, p.best_qp, p.worst_qp);
        auto& cell = m.qp[static_cast<std::size_t>(my) * m.mb_width + mx];
        cell = static_cast<std::int8_t>(std::min<int>(cell, q));
      }
    }
  }
  return m;
}

}  // namespace gazecast::foveation
