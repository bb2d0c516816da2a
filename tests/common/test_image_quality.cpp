// gazecast::quality against values worked out by hand from the definitions in
// common/include/gazecast/common/image_quality.hpp (luma 0.299 R + 0.587 G + 0.114 B; PSNR
// 10 log10(255^2 / MSE) capped at 99 dB; SSIM with c1 = (0.01 * 255)^2 = 6.5025 and
// c2 = (0.03 * 255)^2 = 58.5225 on 8x8 windows every 4 pixels).
#include <gtest/gtest.h>

#include <cmath>

#include "gazecast/common/image_quality.hpp"

namespace q = gazecast::quality;
using gazecast::ImageRGBA8;

namespace {

ImageRGBA8 flat(int w, int h, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
  ImageRGBA8 img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.set(x, y, r, g, b);
  return img;
}

}  // namespace

TEST(ImageQuality, LumaIsBt601WeightsOnFullRangeCodeValues) {
  EXPECT_DOUBLE_EQ(q::luma(255, 0, 0), 76.245);
  EXPECT_DOUBLE_EQ(q::luma(0, 255, 0), 149.685);
  EXPECT_DOUBLE_EQ(q::luma(0, 0, 255), 29.07);
  EXPECT_NEAR(q::luma(10, 20, 30), 18.15, 1e-12);  // 2.99 + 11.74 + 3.42
  EXPECT_NEAR(q::luma(255, 255, 255), 255.0, 1e-12);
  // Alpha does not count; an RGB8 view gives the same plane as the RGBA8 one.
  ImageRGBA8 a(2, 1);
  a.set(0, 0, 10, 20, 30, 0);
  a.set(1, 0, 255, 0, 0, 255);
  const std::uint8_t rgb[] = {10, 20, 30, 255, 0, 0};
  auto pa = q::luma_plane(a);
  auto pb = q::luma_plane(q::RgbView{rgb, 2, 1, 6, 3});
  ASSERT_TRUE(pa.ok());
  ASSERT_TRUE(pb.ok());
  EXPECT_NEAR(pa->at(0, 0), 18.15, 1e-12);
  EXPECT_DOUBLE_EQ(pa->at(1, 0), 76.245);
  EXPECT_EQ(pa->y, pb->y);
}

TEST(ImageQuality, PsnrOfTwoBrighterPixelsInSixteen) {
  // Reference grey 100 everywhere; two pixels at 110: luma error 10 each, SSE 200 over 16 pixels,
  // MSE 12.5, PSNR = 10 log10(65025 / 12.5) = 10 log10(5202) = 37.1617 dB.
  ImageRGBA8 ref = flat(4, 4, 100, 100, 100), test = ref;
  test.set(1, 1, 110, 110, 110);
  test.set(3, 2, 110, 110, 110);
  auto s = q::measure(test, ref);
  ASSERT_TRUE(s.ok());
  EXPECT_NEAR(s->sse, 200.0, 1e-9);
  EXPECT_EQ(s->pixels, 16);
  EXPECT_NEAR(s->mse(), 12.5, 1e-12);
  EXPECT_NEAR(s->psnr_db(), 37.1617, 1e-4);
  EXPECT_EQ(s->windows, 0);  // 4x4 holds no 8x8 window
  EXPECT_TRUE(std::isnan(s->ssim()));
}

TEST(ImageQuality, OneChannelErrorCountsWithItsLumaWeight) {
  // Blue off by 10 in the one pixel: luma error 0.114 * 10 = 1.14, MSE 1.2996.
  auto s = q::measure(flat(1, 1, 100, 100, 110), flat(1, 1, 100, 100, 100));
  ASSERT_TRUE(s.ok());
  EXPECT_NEAR(s->mse(), 1.2996, 1e-12);
  EXPECT_NEAR(s->psnr_db(), 10 * std::log10(65025 / 1.2996), 1e-9);  // 10 log10(50034.6) = 46.9927 dB
  EXPECT_NEAR(s->psnr_db(), 46.9927, 1e-4);
}

TEST(ImageQuality, IdenticalAndNearIdenticalImagesReadTheCap) {
  ImageRGBA8 a = flat(16, 16, 30, 60, 90);
  auto same = q::measure(a, a);
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->sse, 0);
  EXPECT_EQ(same->psnr_db(), q::kPsnrCapDb);
  EXPECT_EQ(q::kPsnrCapDb, 99.0);
  EXPECT_DOUBLE_EQ(same->ssim(), 1.0);  // (2 m^2 + c1) / (2 m^2 + c1) * c2 / c2
  // Blue off by 1 in one pixel of 1920x1080: MSE 0.114^2 / 2073600 = 6.3e-9, 160 dB uncapped.
  ImageRGBA8 big = flat(1920, 1080, 30, 60, 90), near = big;
  near.set(7, 7, 30, 60, 91);
  auto n = q::measure(near, big);
  ASSERT_TRUE(n.ok());
  EXPECT_GT(n->sse, 0);
  EXPECT_EQ(n->psnr_db(), 99.0);
  // A pooled sum with no pixel is NaN, not 99 (nothing was measured).
  EXPECT_TRUE(std::isnan(q::QualitySum{}.psnr_db()));
}

TEST(ImageQuality, SsimOfFlatWindowsDifferingInMean) {
  // One 8x8 window, test 110 and reference 100 everywhere: no variance, no covariance, so
  // SSIM = (2 * 110 * 100 + c1) / (110^2 + 100^2 + c1) = 22006.5025 / 22106.5025 = 0.995476.
  auto s = q::measure(flat(8, 8, 110, 110, 110), flat(8, 8, 100, 100, 100));
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->windows, 1);
  EXPECT_NEAR(s->ssim(), 0.995476, 1e-6);
}

TEST(ImageQuality, SsimOfInvertedStripes) {
  // Columns alternate 0 / 255 in the reference and 255 / 0 in the test: both means 127.5, both
  // variances 127.5^2 = 16256.25, covariance -16256.25, so
  // SSIM = (-32512.5 + c2) / (32512.5 + c2) = -32453.9775 / 32571.0225 = -0.996406.
  ImageRGBA8 ref(8, 8), test(8, 8);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) {
      std::uint8_t v = x % 2 ? 255 : 0;
      ref.set(x, y, v, v, v);
      test.set(x, y, static_cast<std::uint8_t>(255 - v), static_cast<std::uint8_t>(255 - v), static_cast<std::uint8_t>(255 - v));
    }
  auto s = q::measure(test, ref);
  ASSERT_TRUE(s.ok());
  EXPECT_NEAR(s->ssim(), -0.996406, 1e-6);
  EXPECT_NEAR(s->mse(), 255.0 * 255.0, 1e-6);
  EXPECT_NEAR(s->psnr_db(), 0.0, 1e-9);
}

TEST(ImageQuality, WindowGridAndCentreRule) {
  // 16x12: windows at x0 in {0, 4, 8}, y0 in {0, 4}: six windows.
  ImageRGBA8 a = flat(16, 12, 1, 2, 3);
  auto all = q::measure(a, a);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->windows, 6);
  EXPECT_EQ(all->pixels, 16 * 12);
  auto win = q::ssim_windows(*q::luma_plane(a), *q::luma_plane(a));
  ASSERT_TRUE(win.ok());
  ASSERT_EQ(win->size(), 6u);
  EXPECT_EQ((*win)[5].x0, 8);
  EXPECT_EQ((*win)[5].y0, 4);
  // Only pixel (4, 4), the centre pixel of the window at (0, 0), in the mask: one pixel, one window.
  q::PixelMask m(16, 12);
  m.set(4, 4);
  auto one = q::measure(a, a, &m);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->pixels, 1);
  EXPECT_EQ(one->windows, 1);
  // Pixel (5, 5) is no window's centre: one pixel, no window.
  q::PixelMask m2(16, 12);
  m2.set(5, 5);
  auto none = q::measure(a, a, &m2);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->pixels, 1);
  EXPECT_EQ(none->windows, 0);
}

TEST(ImageQuality, MaskSelectsPixels) {
  // 4x2, the error (luma 20) only in column 0. Mask = columns 0 and 1: SSE 2 * 400 over 4 pixels,
  // MSE 200; the complement sees no error.
  ImageRGBA8 ref = flat(4, 2, 50, 50, 50), test = ref;
  test.set(0, 0, 70, 70, 70);
  test.set(0, 1, 70, 70, 70);
  q::PixelMask left(4, 2);
  left.add_rect(0, 0, 2, 2);
  EXPECT_EQ(left.count(), 4u);
  auto in = q::measure(test, ref, &left);
  ASSERT_TRUE(in.ok());
  EXPECT_NEAR(in->mse(), 200.0, 1e-9);
  left.invert();
  auto out = q::measure(test, ref, &left);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out->pixels, 4);
  EXPECT_EQ(out->psnr_db(), 99.0);
  // Pooling adds sums before the log: MSE (800 + 0) / 8 = 100 -> 10 log10(650.25) = 28.1308 dB.
  q::QualitySum pooled = *in;
  pooled.add(*out);
  EXPECT_NEAR(pooled.psnr_db(), 28.1308, 1e-4);
}

TEST(ImageQuality, RectCountsPixelCentres) {
  q::PixelMask m(4, 1);
  m.add_rect(0.4, 0, 2.6, 1);  // centres 0.5, 1.5, 2.5
  EXPECT_EQ(m.count(), 3u);
  EXPECT_TRUE(m.contains(2, 0));
  q::PixelMask n(4, 1);
  n.add_rect(0.6, 0, 2.5, 1);  // centre 1.5 only (0.5 < 0.6, 2.5 not < 2.5)
  EXPECT_EQ(n.count(), 1u);
  EXPECT_TRUE(n.contains(1, 0));
  q::PixelMask c(4, 4);
  c.add_rect(-10, -10, 100, 100);  // clipped
  EXPECT_EQ(c.count(), 16u);
}

TEST(ImageQuality, DiscCountsPixelCentresWithinTheRadius) {
  // Centre (5, 5): the four nearest centres (4.5 / 5.5, 4.5 / 5.5) lie at 0.707, the next eight
  // (e.g. (5.5, 3.5)) at sqrt(0.25 + 2.25) = 1.581, the four diagonal ones at 2.121.
  auto disc = [](double r) {
    q::PixelMask m(10, 10);
    m.add_disc(5, 5, r);
    return m.count();
  };
  EXPECT_EQ(disc(0.5), 0u);
  EXPECT_EQ(disc(0.71), 4u);
  EXPECT_EQ(disc(1.6), 12u);
  EXPECT_EQ(disc(2.2), 16u);
  // A disc at a corner is clipped: centre (0, 0), radius 1.6 -> (0.5, 0.5), (1.5, 0.5), (0.5, 1.5).
  q::PixelMask corner(10, 10);
  corner.add_disc(0, 0, 1.6);
  EXPECT_EQ(corner.count(), 3u);
  EXPECT_TRUE(corner.contains(1, 0));
}

TEST(ImageQuality, SizeMismatchesAreErrors) {
  auto s = q::measure(flat(8, 8, 0, 0, 0), flat(8, 9, 0, 0, 0));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("8x8 vs 8x9"), std::string::npos) << s.error().message;
  q::PixelMask m(4, 4);
  auto t = q::measure(flat(8, 8, 0, 0, 0), flat(8, 8, 0, 0, 0), &m);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().message.find("mask"), std::string::npos) << t.error().message;
  const std::uint8_t px[2] = {0, 0};
  EXPECT_FALSE(q::luma_plane(q::RgbView{px, 1, 1, 2, 2}).ok());
}

TEST(ImageQuality, ErrorOnlyMeasureCountsNoWindows) {
  // 16 x 16 grey 100 with two pixels at 110 (luma error 10 each): SSE 200 over 256 pixels; with
  // a mask of the top half only one of them counts (SSE 100 over 128 pixels). No SSIM windows.
  ImageRGBA8 ref = flat(16, 16, 100, 100, 100), test = ref;
  test.set(1, 1, 110, 110, 110);
  test.set(3, 12, 110, 110, 110);
  const auto a = q::luma_plane(test).value(), b = q::luma_plane(ref).value();
  auto s = q::measure_error(a, b);
  ASSERT_TRUE(s.ok());
  EXPECT_NEAR(s->sse, 200.0, 1e-9);
  EXPECT_EQ(s->pixels, 256);
  EXPECT_EQ(s->windows, 0);
  q::PixelMask top(16, 16);
  top.add_rect(0, 0, 16, 8);
  auto t = q::measure_error(a, b, &top);
  ASSERT_TRUE(t.ok());
  EXPECT_NEAR(t->sse, 100.0, 1e-9);
  EXPECT_EQ(t->pixels, 128);
  q::PixelMask wrong(8, 8);
  EXPECT_FALSE(q::measure_error(a, b, &wrong).ok());
}
