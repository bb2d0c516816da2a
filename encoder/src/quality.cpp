#include "gazecast/encoder/quality.hpp"

#include <cmath>
#include <limits>

namespace gazecast::encoder {

double ErrorSum::psnr_db() const {
  if (!(pixels > 0)) return std::numeric_limits<double>::quiet_NaN();
  double mse = sse / pixels;
  if (mse <= 0) return 99.0;
  return 10.0 * std::log10(255.0 * 255.0 / mse);
}

double ErrorSum::ssim() const {
  if (!(ssim_windows > 0)) return std::numeric_limits<double>::quiet_NaN();
  return ssim_sum / ssim_windows;
}

RegionQuality luma_quality(const Yuv420View& src, const Yuv420View& dec, const std::vector<foveation::PixelRect>& regions) {
  RegionQuality q;
  const int w = std::min(src.width, dec.width);
  const int h = std::min(src.height, dec.height);
  // Per-row inside spans would be faster; a per-pixel mask is simple and cheap enough here.
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(w) * h, 0);
  for (const auto& r : regions) {
    if (r.empty()) continue;
    int x0 = std::max(0, static_cast<int>(std::floor(r.x0)));
    int y0 = std::max(0, static_cast<int>(std::floor(r.y0)));
    int x1 = std::min(w, static_cast<int>(std::ceil(r.x1)));
    int y1 = std::min(h, static_cast<int>(std::ceil(r.y1)));
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) mask[static_cast<std::size_t>(y) * w + x] = 1;
    }
  }
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* a = src.planes[0] + y * src.strides[0];
    const std::uint8_t* b = dec.planes[0] + y * dec.strides[0];
    const std::uint8_t* m = mask.data() + static_cast<std::size_t>(y) * w;
    double sse_in = 0, sse_out = 0;
    int n_in = 0;
    for (int x = 0; x < w; ++x) {
      double d = static_cast<double>(a[x]) - b[x];
      if (m[x]) {
        sse_in += d * d;
        ++n_in;
      } else {
        sse_out += d * d;
      }
    }
    q.inside.sse += sse_in;
    q.inside.pixels += n_in;
    q.outside.sse += sse_out;
    q.outside.pixels += w - n_in;
  }
  // SSIM (Wang et al. 2004) on 8x8 windows stepped by 4, constants for 8-bit.
  constexpr double c1 = (0.01 * 255) * (0.01 * 255);
  constexpr double c2 = (0.03 * 255) * (0.03 * 255);
  for (int y = 0; y + 8 <= h; y += 4) {
    for (int x = 0; x + 8 <= w; x += 4) {
      double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
      for (int j = 0; j < 8; ++j) {
        const std::uint8_t* a = src.planes[0] + (y + j) * src.strides[0] + x;
        const std::uint8_t* b = dec.planes[0] + (y + j) * dec.strides[0] + x;
        for (int i = 0; i < 8; ++i) {
          double va = a[i], vb = b[i];
          sa += va;
          sb += vb;
          saa += va * va;
          sbb += vb * vb;
          sab += va * vb;
        }
      }
      constexpr double n = 64;
      double ma = sa / n, mb = sb / n;
      double va = saa / n - ma * ma, vb = sbb / n - mb * mb, cov = sab / n - ma * mb;
      double s = ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
      ErrorSum& side = mask[static_cast<std::size_t>(y + 4) * w + x + 4] ? q.inside : q.outside;
      side.ssim_sum += s;
      side.ssim_windows += 1;
    }
  }
  return q;
}

}  // namespace gazecast::encoder
