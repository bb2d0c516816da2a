#include "gazecast/renderer/foveated_quality.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace gazecast::renderer {

double QualitySum::psnr_db() const {
  if (samples <= 0) return std::numeric_limits<double>::quiet_NaN();
  double mse = sse / samples;
  if (mse <= 0) return 99.0;
  return std::min(99.0, 10.0 * std::log10(255.0 * 255.0 / mse));
}

double QualitySum::ssim() const {
  return windows > 0 ? ssim_sum / windows : std::numeric_limits<double>::quiet_NaN();
}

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
  std::vector<float> ya(static_cast<std::size_t>(w) * h), yb(ya.size());
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::uint8_t* a = test.at(x, y);
      const std::uint8_t* b = ref.at(x, y);
      double se = 0;
      for (int c = 0; c < 3; ++c) se += (double(a[c]) - double(b[c])) * (double(a[c]) - double(b[c]));
      double e = view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy);
      QualitySum& band = e <= o.fovea_deg ? q.fovea : q.periphery;
      band.sse += se;
      band.samples += 3;
      QualitySum& ring = q.rings[ring_of(e)];
      ring.sse += se;
      ring.samples += 3;
      std::size_t i = static_cast<std::size_t>(y) * w + x;
      ya[i] = static_cast<float>(0.299 * a[0] + 0.587 * a[1] + 0.114 * a[2]);
      yb[i] = static_cast<float>(0.299 * b[0] + 0.587 * b[1] + 0.114 * b[2]);
    }
  }
  const double c1 = (0.01 * 255) * (0.01 * 255), c2 = (0.03 * 255) * (0.03 * 255);
  const double nyquist = 0.5 * view.display.pixels_per_degree();
  for (int y0 = 0; y0 + 8 <= h; y0 += 4) {
    for (int x0 = 0; x0 + 8 <= w; x0 += 4) {
      double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
      for (int y = y0; y < y0 + 8; ++y) {
        for (int x = x0; x < x0 + 8; ++x) {
          std::size_t i = static_cast<std::size_t>(y) * w + x;
          double a = ya[i], b = yb[i];
          sa += a;
          sb += b;
          saa += a * a;
          sbb += b * b;
          sab += a * b;
        }
      }
      const double n = 64;
      double ma = sa / n, mb = sb / n;
      double va = saa / n - ma * ma, vb = sbb / n - mb * mb, cov = sab / n - ma * mb;
      double ssim = ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
      double e = view.eccentricity_deg(x0 + 4.0, y0 + 4.0, gx, gy);
      QualitySum& band = e <= o.fovea_deg ? q.fovea : q.periphery;
      band.ssim_sum += ssim;
      band.windows += 1;
      QualitySum& ring = q.rings[ring_of(e)];
      ring.ssim_sum += ssim;
      ring.windows += 1;
      double weight = std::min(foveation::gp_cutoff_cpd(acuity, e), nyquist);
      q.fwqi_num += weight * ssim;
      q.fwqi_den += weight;
    }
  }
  return q;
}

}  // namespace gazecast::renderer
