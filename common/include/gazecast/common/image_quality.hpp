#pragma once
// Image quality of a test image against a reference: PSNR and SSIM on luma, over all pixels or
// over the pixels of a mask. The one implementation every benchmark uses, so that a dB figure
// from `bench render` and one from `bench stream` mean the same thing.
//
// Definitions (docs/BENCHMARKS.md, "Image quality", repeats them):
// - Luma: Y = 0.299 R + 0.587 G + 0.114 B on the 8-bit code values (BT.601 weights, full range
//   0..255, gamma-encoded values as stored, alpha ignored, no rounding). Images in YUV are
//   converted to RGB first, so a decoded H.264 picture and a rendered frame are measured alike.
// - PSNR: 10 log10(255^2 / MSE), MSE the mean squared luma difference over the counted pixels,
//   pooled (sum of squared errors and pixel counts added over images before the log).
//   Capped at kPsnrCapDb: identical images (MSE 0) read 99 dB, and so does any closer match.
// - SSIM: Wang, Bovik, Sheikh, Simoncelli 2004 with K1 = 0.01, K2 = 0.03, L = 255, on square
//   8x8 windows of uniform weight placed every 4 pixels (x0, y0 multiples of 4, windows wholly
//   inside the image), population (1/64) variances. A window is counted when its centre pixel
//   (x0 + 4, y0 + 4) is counted; the reported SSIM is the mean over counted windows.
// - Mask: one flag per pixel; a pixel (x, y) with centre (x + 0.5, y + 0.5) is counted when its
//   flag is set. No mask counts every pixel.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::quality {

inline constexpr double kPsnrCapDb = 99.0;
inline constexpr int kSsimWindow = 8;
inline constexpr int kSsimStep = 4;

inline double luma(std::uint8_t r, std::uint8_t g, std::uint8_t b) { return 0.299 * r + 0.587 * g + 0.114 * b; }

// A non-owning view of 8-bit RGB (channels 3) or RGBA (channels 4) pixels, top row first.
struct RgbView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;  // bytes between rows, >= channels * width
  int channels = 4;

  static RgbView of(const ImageRGBA8& image) {
    return {image.pixels.data(), image.width, image.height, static_cast<std::ptrdiff_t>(image.width) * 4, 4};
  }
};

// Luma of every pixel, row-major.
struct LumaPlane {
  int width = 0;
  int height = 0;
  std::vector<double> y;
  double at(int x, int yy) const { return y[static_cast<std::size_t>(yy) * width + x]; }
};
Result<LumaPlane> luma_plane(const RgbView& image);
inline Result<LumaPlane> luma_plane(const ImageRGBA8& image) { return luma_plane(RgbView::of(image)); }

// Which pixels count.
class PixelMask {
 public:
  PixelMask() = default;
  PixelMask(int width, int height, bool value = false)
      : width_(width), height_(height), flags_(static_cast<std::size_t>(width) * height, value ? 1 : 0) {}
  int width() const { return width_; }
  int height() const { return height_; }
  bool contains(int x, int y) const { return flags_[static_cast<std::size_t>(y) * width_ + x] != 0; }
  void set(int x, int y, bool value = true) { flags_[static_cast<std::size_t>(y) * width_ + x] = value ? 1 : 0; }
  std::size_t count() const;
  // Adds the pixels whose centre lies in [x0, x1) x [y0, y1) (picture coordinates, pixel edges
  // at integers; the rectangle is clipped to the image).
  void add_rect(double x0, double y0, double x1, double y1);
  // Adds the pixels whose centre lies within `radius` of (cx, cy) (distance <= radius).
  void add_disc(double cx, double cy, double radius);
  // Removes the pixels not set in `other` (same size).
  void intersect(const PixelMask& other);
  void invert();

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<std::uint8_t> flags_;
};

// Sums over a set of pixels and windows: pool over images with add(), then read.
struct QualitySum {
  double sse = 0;       // sum of squared luma differences
  double pixels = 0;    // counted pixels
  double ssim_sum = 0;  // sum of SSIM over counted windows
  double windows = 0;   // counted windows
  void add(const QualitySum& o) {
    sse += o.sse;
    pixels += o.pixels;
    ssim_sum += o.ssim_sum;
    windows += o.windows;
  }
  double mse() const;      // NaN when no pixel was counted
  double psnr_db() const;  // min(kPsnrCapDb, 10 log10(255^2 / MSE)); NaN when no pixel was counted
  double ssim() const;     // mean window SSIM; NaN when no window was counted
};

// SSIM of the 8x8 window with top-left pixel (x0, y0).
double window_ssim(const LumaPlane& test, const LumaPlane& reference, int x0, int y0);

// One SSIM window: top-left corner and value; centre pixel (x0 + 4, y0 + 4).
struct SsimWindow {
  int x0 = 0;
  int y0 = 0;
  double ssim = 0;
};
// Every window of the grid above, for callers that pool windows by their own weights
// (eccentricity rings, foveation-weighted quality). Fails when the sizes differ.
Result<std::vector<SsimWindow>> ssim_windows(const LumaPlane& test, const LumaPlane& reference);

// PSNR and SSIM sums of `test` against `reference` over the pixels of `mask` (nullptr: all).
// Fails when the images (or the mask) differ in size.
Result<QualitySum> measure(const LumaPlane& test, const LumaPlane& reference, const PixelMask* mask = nullptr);
Result<QualitySum> measure(const RgbView& test, const RgbView& reference, const PixelMask* mask = nullptr);
inline Result<QualitySum> measure(const ImageRGBA8& test, const ImageRGBA8& reference, const PixelMask* mask = nullptr) {
  return measure(RgbView::of(test), RgbView::of(reference), mask);
}

// The squared-error sums of measure() alone (no SSIM windows: ssim_sum = windows = 0), for
// callers that need a PSNR of every frame of a large picture.
Result<QualitySum> measure_error(const LumaPlane& test, const LumaPlane& reference, const PixelMask* mask = nullptr);

}  // namespace gazecast::quality
