#include "gazecast/foveation/acuity_qp.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::foveation {

QpDetailRelation QpDetailRelation::measured_default() {
  // From docs/benchmarks/data/qp_detail.json ("relation"); test_foveation checks they agree.
  return {.qp = {11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51},
          .detail_px = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 3, 3, 3, 4, 4, 6, 6, 6, 8, 8, 12, 12, 12, 16, 16, 16, 24, 24, 32, 32, 48, 48, 48}};
}

bool QpDetailRelation::valid() const {
  if (qp.empty() || qp.size() != detail_px.size()) return false;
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
        const int q = std::clamp(p.relation.coarsest_qp_within(detail), p.best_qp, p.worst_qp);
        auto& cell = m.qp[static_cast<std::size_t>(my) * m.mb_width + mx];
        cell = static_cast<std::int8_t>(std::min<int>(cell, q));
      }
    }
  }
  return m;
}

}  // namespace gazecast::foveation
