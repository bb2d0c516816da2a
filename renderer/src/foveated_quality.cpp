#include "gazecast/renderer/foveated_quality.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::renderer {

void FoveatedQuality::add(const FoveatedQuality& o) {
  fovea.add(o.fovea);
  periphery.add(o.periphery);
  if (rings.size() < o.rings.size()) rings.resize(o.rings.size());
  for (std::size_t i = 0; i < o.rings.size(); ++i) rings[i].add(o.rings[i]);
  fwqi_num += o.fwqi_num;
  fwqi_den += o.fwqi_den;
}

FoveatedQuality compare_foveated(const ImageRGBA8& test, const ImageRGBA8& ref, const foveation::View& view,
                                 const foveation::AcuityParams& acuity, double gx, double gy, const QualityOptions& o) {
  FoveatedQuality q;
  q.rings.resize(static_cast<std::size_t>(std::max(1, o.rings)));
  if (test.width != ref.width || test.height != ref.height || test.width <= 0) return q;
  const int w = test.width, h = test.height;
  auto ring_of = [&](double e) {
    return std::min(static_cast<std::size_t>(e / o.ring_deg), q.rings.size() - 1);
  };
  auto la = quality::luma_plane(test);
  auto lb = quality::luma_plane(ref);
  if (!la || !lb) return q;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double d = la->at(x, y) - lb->at(x, y);
      const double e = view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy);
      QualitySum& band = e <= o.fovea_deg ? q.fovea : q.periphery;
      band.sse += d * d;
      band.pixels += 1;
      QualitySum& ring = q.rings[ring_of(e)];
      ring.sse += d * d;
      ring.pixels += 1;
    }
  }
  auto windows = quality::ssim_windows(*la, *lb);
  if (!windows) return q;
  const double nyquist = 0.5 * view.display.pixels_per_degree();
  constexpr int c = quality::kSsimWindow / 2;
  for (const quality::SsimWindow& win : *windows) {
    // The window's place is its centre pixel's centre, as gazecast::quality counts it in a mask.
    const double e = view.eccentricity_deg(win.x0 + c + 0.5, win.y0 + c + 0.5, gx, gy);
    QualitySum& band = e <= o.fovea_deg ? q.fovea : q.periphery;
    band.ssim_sum += win.ssim;
    band.windows += 1;
    QualitySum& ring = q.rings[ring_of(e)];
    ring.ssim_sum += win.ssim;
    ring.windows += 1;
    const double weight = std::min(foveation::gp_cutoff_cpd(acuity, e), nyquist);
    q.fwqi_num += weight * win.ssim;
    q.fwqi_den += weight;
  }
  return q;
}

}  // namespace gazecast::renderer
