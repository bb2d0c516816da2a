#include "gazecast/foveation/maps.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::foveation {

DensityMap density_map(const View& view, const AcuityParams& acuity, int width, int height, double cx,
                       double cy) {
  DensityMap m{width, height, std::vector<float>(static_cast<std::size_t>(width) * height)};
  const double pixel_deg = view.display.pixel_angle_deg();
  // The grid centre stands for the viewport centre; grid offsets are viewport pixel offsets.
  const double gx = 0.5 * view.width_px;
  const double gy = 0.5 * view.height_px;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      double vx = gx + (x + 0.5 - cx);
      double vy = gy + (y + 0.5 - cy);
      double e = view.eccentricity_deg(vx, vy, gx, gy);
      m.phi[static_cast<std::size_t>(y) * width + x] = static_cast<float>(sampling_density(acuity, e, pixel_deg));
    }
  }
  return m;
}

double expected_rays_on_viewport(const View& view, const AcuityParams& acuity, double gaze_x, double gaze_y) {
  const double pixel_deg = view.display.pixel_angle_deg();
  double sum = 0;
  for (int y = 0; y < view.height_px; ++y) {
    for (int x = 0; x < view.width_px; ++x) {
      sum += sampling_density(acuity, view.eccentricity_deg(x + 0.5, y + 0.5, gaze_x, gaze_y), pixel_deg);
    }
  }
  return sum;
}

double mean_density_within(const View& view, const AcuityParams& acuity, double gaze_x, double gaze_y,
                           double radius_deg) {
  const double pixel_deg = view.display.pixel_angle_deg();
  int reach = static_cast<int>(std::ceil(radius_deg / pixel_deg * 1.5)) + 1;
  double sum = 0;
  long count = 0;
  for (int y = static_cast<int>(gaze_y) - reach; y <= static_cast<int>(gaze_y) + reach; ++y) {
    for (int x = static_cast<int>(gaze_x) - reach; x <= static_cast<int>(gaze_x) + reach; ++x) {
      double e = view.eccentricity_deg(x + 0.5, y + 0.5, gaze_x, gaze_y);
      if (e > radius_deg) continue;
      sum += sampling_density(acuity, e, pixel_deg);
      ++count;
    }
  }
  return count ? sum / static_cast<double>(count) : 0.0;
}

int qp_at_normalised_distance(const QpMapParams& p, double r) {
  if (r >= 1.0) return p.worst_qp;
  if (r <= p.core_radius) return p.best_qp;
  auto q = [&](double rr) { return 1.0 / (1.0 + (rr - p.core_radius) / p.falloff); };
  double q_edge = q(1.0);
  double quality = (q(r) - q_edge) / (1.0 - q_edge);  // 1 at the core, 0 at the edge
  double qp = p.worst_qp - quality * (p.worst_qp - p.best_qp);
  return std::clamp(static_cast<int>(std::lround(qp)), std::min(p.best_qp, p.worst_qp),
                    std::max(p.best_qp, p.worst_qp));
}

QpMap qp_map(int width_px, int height_px, const std::vector<PixelRect>& regions, const QpMapParams& params) {
  QpMap m;
  m.mb_width = (width_px + 15) / 16;
  m.mb_height = (height_px + 15) / 16;
  m.qp.assign(static_cast<std::size_t>(m.mb_width) * m.mb_height, static_cast<std::int8_t>(params.worst_qp));
  for (const PixelRect& r : regions) {
    if (r.empty()) continue;
    double hw = 0.5 * (r.x1 - r.x0);
    double hh = 0.5 * (r.y1 - r.y0);
    int mbx0 = std::max(0, static_cast<int>(std::floor(r.x0 / 16)));
    int mby0 = std::max(0, static_cast<int>(std::floor(r.y0 / 16)));
    int mbx1 = std::min(m.mb_width - 1, static_cast<int>(std::floor(r.x1 / 16)));
    int mby1 = std::min(m.mb_height - 1, static_cast<int>(std::floor(r.y1 / 16)));
    for (int my = mby0; my <= mby1; ++my) {
      for (int mx = mbx0; mx <= mbx1; ++mx) {
        // The macroblock's point nearest the region centre (the macroblock clipped to the frame):
        // one QP serves all its pixels, so it must meet the finest one's need. Sampling the
        // macroblock centre instead lets a core smaller than a macroblock miss every macroblock.
        double nx = std::clamp(r.centre_x(), mx * 16.0, std::min<double>(width_px, mx * 16.0 + 16));
        double ny = std::clamp(r.centre_y(), my * 16.0, std::min<double>(height_px, my * 16.0 + 16));
        double dx = (nx - r.centre_x()) / hw;
        double dy = (ny - r.centre_y()) / hh;
        int qp = qp_at_normalised_distance(params, std::sqrt(dx * dx + dy * dy));
        auto& cell = m.qp[static_cast<std::size_t>(my) * m.mb_width + mx];
        cell = static_cast<std::int8_t>(std::min<int>(cell, qp));
      }
    }
  }
  return m;
}

}  // namespace gazecast::foveation
