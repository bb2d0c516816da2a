#pragma once
// Image quality of a decoded picture against its source, on luma, inside or outside a set of
// rectangles (the foveal regions): PSNR and SSIM as the benchmark reports them.
#include <vector>

#include "gazecast/encoder/frame.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::encoder {

// Squared error sums over a pixel set, to be pooled over frames before taking a PSNR.
struct ErrorSum {
  double sse = 0;
  double pixels = 0;
  double ssim_sum = 0;    // sum of per-window SSIM
  double ssim_windows = 0;
  void add(const ErrorSum& o) { sse += o.sse; pixels += o.pixels; ssim_sum += o.ssim_sum; ssim_windows += o.ssim_windows; }
  double psnr_db() const;  // 10 log10(255^2 / MSE); 99 for a perfect match, NaN if empty
  double ssim() const;     // mean SSIM over windows; NaN if empty
};

// Luma error of `decoded` against `source` (same size), split into pixels inside any of
// `regions` (picture coordinates) and pixels outside all of them. SSIM uses 8x8 windows on a
// 4-pixel grid, each window counted on the side its centre falls.
struct RegionQuality {
  ErrorSum inside;
  ErrorSum outside;
};
RegionQuality luma_quality(const Yuv420View& source, const Yuv420View& decoded,
                           const std::vector<foveation::PixelRect>& regions);

}  // namespace gazecast::encoder
