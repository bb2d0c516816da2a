#include "gazecast/common/image_quality.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace gazecast::quality {

namespace {

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

Status same_size(int w0, int h0, int w1, int h1, const char* what) {
  if (w0 != w1 || h0 != h1)
    return Error{std::string("image quality: ") + what + " sizes differ (" + size_text(w0, h0) + " vs " + size_text(w1, h1) + ")"};
  return ok_status();
}

// Pixel index range [lo, hi) whose centres (i + 0.5) lie in [a, b), clipped to [0, n).
void centre_span(double a, double b, int n, int* lo, int* hi) {
  // i + 0.5 >= a  <=>  i >= a - 0.5;  i + 0.5 < b  <=>  i < b - 0.5.
  double l = std::ceil(a - 0.5), h = std::ceil(b - 0.5);
  *lo = static_cast<int>(std::clamp(l, 0.0, static_cast<double>(n)));
  *hi = static_cast<int>(std::clamp(h, 0.0, static_cast<double>(n)));
}

}  // namespace

Result<LumaPlane> luma_plane(const RgbView& image) {
  if (image.channels != 3 && image.channels != 4)
    return Error{"image quality: " + std::to_string(image.channels) + " channels (RGB8 has 3, RGBA8 4)"};
  if (image.width < 0 || image.height < 0 || (image.width * image.height > 0 && image.data == nullptr) ||
      image.stride < static_cast<std::ptrdiff_t>(image.channels) * image.width)
    return Error{"image quality: bad image view (" + size_text(image.width, image.height) + ", stride " +
                 std::to_string(image.stride) + ")"};
  LumaPlane p;
  p.width = image.width;
  p.height = image.height;
  p.y.resize(static_cast<std::size_t>(p.width) * p.height);
  for (int y = 0; y < p.height; ++y) {
    const std::uint8_t* row = image.data + y * image.stride;
    double* out = p.y.data() + static_cast<std::size_t>(y) * p.width;
    for (int x = 0; x < p.width; ++x) {
      const std::uint8_t* px = row + static_cast<std::ptrdiff_t>(x) * image.channels;
      out[x] = luma(px[0], px[1], px[2]);
    }
  }
  return p;
}

std::size_t PixelMask::count() const {
  return static_cast<std::size_t>(std::count(flags_.begin(), flags_.end(), std::uint8_t{1}));
}

void PixelMask::add_rect(double x0, double y0, double x1, double y1) {
  int xl, xh, yl, yh;
  centre_span(x0, x1, width_, &xl, &xh);
  centre_span(y0, y1, height_, &yl, &yh);
  for (int y = yl; y < yh; ++y)
    for (int x = xl; x < xh; ++x) set(x, y);
}

void PixelMask::add_disc(double cx, double cy, double radius) {
  if (!(radius >= 0)) return;
  // The bounding box, one pixel wider each side, then the exact test on every pixel centre.
  const int xl = static_cast<int>(std::clamp(std::floor(cx - radius) - 1, 0.0, static_cast<double>(width_)));
  const int xh = static_cast<int>(std::clamp(std::ceil(cx + radius) + 1, 0.0, static_cast<double>(width_)));
  const int yl = static_cast<int>(std::clamp(std::floor(cy - radius) - 1, 0.0, static_cast<double>(height_)));
  const int yh = static_cast<int>(std::clamp(std::ceil(cy + radius) + 1, 0.0, static_cast<double>(height_)));
  for (int y = yl; y < yh; ++y) {
    const double dy = y + 0.5 - cy;
    for (int x = xl; x < xh; ++x) {
      const double dx = x + 0.5 - cx;
      if (dx * dx + dy * dy <= radius * radius) set(x, y);
    }
  }
}

void PixelMask::intersect(const PixelMask& other) {
  const std::size_t n = std::min(flags_.size(), other.flags_.size());
  for (std::size_t i = 0; i < n; ++i) flags_[i] = static_cast<std::uint8_t>(flags_[i] & other.flags_[i]);
}

void PixelMask::invert() {
  for (auto& f : flags_) f = static_cast<std::uint8_t>(f ^ 1);
}

double QualitySum::mse() const {
  if (!(pixels > 0)) return std::numeric_limits<double>::quiet_NaN();
  return sse / pixels;
}

double QualitySum::psnr_db() const {
  const double m = mse();
  if (std::isnan(m)) return m;
  if (m <= 0) return kPsnrCapDb;
  return std::min(kPsnrCapDb, 10.0 * std::log10(255.0 * 255.0 / m));
}

double QualitySum::ssim() const {
  if (!(windows > 0)) return std::numeric_limits<double>::quiet_NaN();
  return ssim_sum / windows;
}

double window_ssim(const LumaPlane& a, const LumaPlane& b, int x0, int y0) {
  constexpr double c1 = (0.01 * 255) * (0.01 * 255);
  constexpr double c2 = (0.03 * 255) * (0.03 * 255);
  constexpr double n = kSsimWindow * kSsimWindow;
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  for (int y = y0; y < y0 + kSsimWindow; ++y) {
    const double* ra = a.y.data() + static_cast<std::size_t>(y) * a.width;
    const double* rb = b.y.data() + static_cast<std::size_t>(y) * b.width;
    for (int x = x0; x < x0 + kSsimWindow; ++x) {
      const double va = ra[x], vb = rb[x];
      sa += va;
      sb += vb;
      saa += va * va;
      sbb += vb * vb;
      sab += va * vb;
    }
  }
  const double ma = sa / n, mb = sb / n;
  const double var_a = saa / n - ma * ma, var_b = sbb / n - mb * mb, cov = sab / n - ma * mb;
  return ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (var_a + var_b + c2));
}

Result<std::vector<SsimWindow>> ssim_windows(const LumaPlane& test, const LumaPlane& reference) {
  if (auto st = same_size(test.width, test.height, reference.width, reference.height, "image"); !st) return st.error();
  std::vector<SsimWindow> out;
  for (int y0 = 0; y0 + kSsimWindow <= test.height; y0 += kSsimStep)
    for (int x0 = 0; x0 + kSsimWindow <= test.width; x0 += kSsimStep) out.push_back({x0, y0, window_ssim(test, reference, x0, y0)});
  return out;
}

Result<QualitySum> measure_error(const LumaPlane& test, const LumaPlane& reference, const PixelMask* mask) {
  if (auto st = same_size(test.width, test.height, reference.width, reference.height, "image"); !st) return st.error();
  if (mask) {
    if (auto st = same_size(test.width, test.height, mask->width(), mask->height(), "image and mask"); !st)
      return st.error();
  }
  QualitySum q;
  for (int y = 0; y < test.height; ++y) {
    for (int x = 0; x < test.width; ++x) {
      if (mask && !mask->contains(x, y)) continue;
      const double d = test.at(x, y) - reference.at(x, y);
      q.sse += d * d;
      q.pixels += 1;
    }
  }
  return q;
}

Result<QualitySum> measure(const LumaPlane& test, const LumaPlane& reference, const PixelMask* mask) {
  auto err = measure_error(test, reference, mask);
  if (!err) return err.error();
  QualitySum q = *err;
  constexpr int c = kSsimWindow / 2;
  for (int y0 = 0; y0 + kSsimWindow <= test.height; y0 += kSsimStep) {
    for (int x0 = 0; x0 + kSsimWindow <= test.width; x0 += kSsimStep) {
      if (mask && !mask->contains(x0 + c, y0 + c)) continue;
      q.ssim_sum += window_ssim(test, reference, x0, y0);
      q.windows += 1;
    }
  }
  return q;
}

Result<QualitySum> measure(const RgbView& test, const RgbView& reference, const PixelMask* mask) {
  auto a = luma_plane(test);
  if (!a) return a.error();
  auto b = luma_plane(reference);
  if (!b) return b.error();
  return measure(*a, *b, mask);
}

}  // namespace gazecast::quality
