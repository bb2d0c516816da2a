// The foveation prefilter (encoder/prefilter.hpp): exact where the level is 0, removes what a
// level removes, no shifts and no block edges, and fewer bits on a real x264 stream.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/prefilter.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/encoder/wall_encoder.hpp"

using namespace gazecast;
using namespace gazecast::encoder;

namespace {

BlurMap uniform(int mbw, int mbh, float level) {
  return BlurMap{mbw, mbh, std::vector<float>(static_cast<std::size_t>(mbw) * mbh, level)};
}

std::vector<std::uint8_t> noise(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(0, 255);
  std::vector<std::uint8_t> p(static_cast<std::size_t>(w) * h);
  for (auto& v : p) v = static_cast<std::uint8_t>(d(rng));
  return p;
}

// 1-px checkerboard of 64 / 192: all its energy at the Nyquist frequency, which the binomial
// [1 4 6 4 1] / 16 removes exactly (1 - 4 + 6 - 4 + 1 = 0): level 1 and above leave 128.
std::vector<std::uint8_t> checkerboard(int w, int h) {
  std::vector<std::uint8_t> p(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) p[static_cast<std::size_t>(y) * w + x] = ((x + y) & 1) ? 192 : 64;
  return p;
}

}  // namespace

TEST(Prefilter, BlurLevelsFollowTheDetailMap) {
  // log2(detail) - 0.5 within [0, 6]: 1 px and sqrt(2) px keep everything, 2 px is level 0.5,
  // 8 px level 2.5, 1000 px the top (log2 = 9.97).
  const foveation::DetailMap d{2, 2, {1.0f, std::sqrt(2.0f), 2.0f, 8.0f}};
  const BlurMap m = blur_map(d, PrefilterParams{});
  EXPECT_EQ(m.level[0], 0.0f);
  EXPECT_NEAR(m.level[1], 0.0f, 1e-6);
  EXPECT_NEAR(m.level[2], 0.5f, 1e-6);
  EXPECT_NEAR(m.level[3], 2.5f, 1e-6);
  const BlurMap top = blur_map(foveation::DetailMap{1, 1, {1000.0f}}, PrefilterParams{});
  EXPECT_EQ(top.level[0], 6.0f);
}

TEST(Prefilter, FlatPlaneStaysFlatAndLevelZeroIsBitIdentical) {
  const int w = 64, h = 48;
  std::vector<std::uint8_t> flat(static_cast<std::size_t>(w) * h, 137);
  Prefilter f;
  f.apply_plane(flat.data(), w, w, h, uniform(4, 3, 4.0f), 16, 0);
  EXPECT_TRUE(std::all_of(flat.begin(), flat.end(), [](std::uint8_t v) { return v == 137; }));
  auto pic = noise(w, h, 1);
  const auto orig = pic;
  f.apply_plane(pic.data(), w, w, h, uniform(4, 3, 0.0f), 16, 0);
  EXPECT_EQ(pic, orig);
}

TEST(Prefilter, CheckerboardIsRemovedFromLevelOneAndLinearRampsSurvive) {
  const int w = 96, h = 64;
  auto pic = checkerboard(w, h);
  Prefilter f;
  f.apply_plane(pic.data(), w, w, h, uniform(6, 4, 1.0f), 16, 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) ASSERT_NEAR(pic[static_cast<std::size_t>(y) * w + x], 128, 1) << x << "," << y;
  // A ramp (1 grey level per pixel across, half down) is what the pyramid reproduces exactly
  // away from the picture's clamped edges: the levels are not shifted against each other.
  std::vector<std::uint8_t> ramp(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) ramp[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(40 + x + y / 2);
  auto out = ramp;
  f.apply_plane(out.data(), w, w, h, uniform(6, 4, 2.5f), 16, 0);
  for (int y = 24; y < h - 24; ++y)
    for (int x = 24; x < w - 24; ++x)
      ASSERT_NEAR(out[static_cast<std::size_t>(y) * w + x], ramp[static_cast<std::size_t>(y) * w + x], 1) << x << "," << y;
}

TEST(Prefilter, FoveaMacroblocksStayExactAndTheLevelRampsWithoutBlockEdges) {
  // Three macroblock columns: level 0 | 1 | 1. Corners take the least level of their
  // macroblocks, so column 1's level ramps from 0 at its left edge to 1 at its right: the change
  // a pixel sees grows steadily across it (no step at x = 16), column 0 is untouched and
  // column 2 is at level 1 throughout (the checkerboard gone).
  const int w = 48, h = 48;
  auto pic = checkerboard(w, h);
  const auto orig = pic;
  BlurMap m{3, 3, {0, 1, 1, 0, 1, 1, 0, 1, 1}};
  Prefilter f;
  f.apply_plane(pic.data(), w, w, h, m, 16, 0);
  std::vector<double> change(static_cast<std::size_t>(w), 0.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      if (x < 16) {
        ASSERT_EQ(pic[i], orig[i]) << x << "," << y;
      }
      change[static_cast<std::size_t>(x)] += std::abs(pic[i] - orig[i]) / static_cast<double>(h);
    }
  EXPECT_LT(change[16], 64 * 0.1);  // the first blurred column is barely touched (level 1/32)
  for (int x = 17; x < 32; ++x) EXPECT_GE(change[static_cast<std::size_t>(x)], change[static_cast<std::size_t>(x - 1)] - 0.5) << x;
  for (int x = 32; x < w; ++x) EXPECT_NEAR(change[static_cast<std::size_t>(x)], 64, 1.0) << x;
}

TEST(Prefilter, ChromaPlanesTakeTheLevelOneLower) {
  // 4:2:0: a chroma pixel spans two luma pixels, so a luma level of 1 is chroma level 0 (exact)
  // and luma level 2 is chroma level 1 (the chroma checkerboard gone).
  Yuv420Image img(64, 32);
  auto cb = checkerboard(32, 16);
  std::copy(cb.begin(), cb.end(), img.u.begin());
  std::copy(cb.begin(), cb.end(), img.v.begin());
  img.y.assign(img.y.size(), 100);
  Prefilter f;
  f.apply(img, uniform(4, 2, 1.0f), 1);
  EXPECT_EQ(img.u, cb);
  f.apply(img, uniform(4, 2, 2.0f), 0);
  for (auto v : img.v) ASSERT_NEAR(v, 128, 1);
  EXPECT_TRUE(std::all_of(img.y.begin(), img.y.end(), [](std::uint8_t v) { return v == 100; }));
}

TEST(Prefilter, TwoThreadsSharingLumaRowsGiveTheOneThreadPicture) {
  // The two-thread schedule hands luma's full-resolution rows out in bands of 16 to whichever
  // thread is free; every row must come out as the single thread computes it. Odd sizes (a last
  // partial macroblock and band), a level-0 fovea, fractional and level-6 macroblocks; run twice
  // so the second frame reuses the scratch buffers.
  const int w = 333, h = 197, mbw = (w + 15) / 16, mbh = (h + 15) / 16;
  BlurMap map{mbw, mbh, std::vector<float>(static_cast<std::size_t>(mbw) * mbh)};
  for (int y = 0; y < mbh; ++y)
    for (int x = 0; x < mbw; ++x)
      map.level[static_cast<std::size_t>(y) * mbw + x] = std::min(6.0f, 0.37f * static_cast<float>(std::abs(x - 6) + std::abs(y - 5)));
  for (int frame = 0; frame < 2; ++frame) {
    Yuv420Image one(w, h);
    one.y = noise(w, h, 11 + frame);
    one.u = noise(one.chroma_width(), one.chroma_height(), 21 + frame);
    one.v = noise(one.chroma_width(), one.chroma_height(), 31 + frame);
    Yuv420Image two = one;
    const Yuv420Image orig = one;
    Prefilter single, shared;
    single.apply(one, map, 1);
    shared.apply(two, map, 0);
    EXPECT_NE(one.y, orig.y);  // the map does blur
    EXPECT_EQ(two.y, one.y) << frame;
    EXPECT_EQ(two.u, one.u) << frame;
    EXPECT_EQ(two.v, one.v) << frame;
    // The fovea macroblock (level 0, its corners too) is untouched by either.
    for (int y = 5 * 16 + 1; y < 6 * 16 - 1; ++y)
      for (int x = 6 * 16 + 1; x < 7 * 16 - 1; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * w + x;
        ASSERT_EQ(two.y[i], orig.y[i]) << x << "," << y;
      }
  }
}

namespace {

// The real-stream tests' node: 320 x 320 px on a 0.64 m square (2 mm pixels).
WallLayout one_node_of_2mm_pixels() { return WallLayout::grid(320, 320, 0.64, 0.64, 1, 1); }

// A foveated acuity session with the QP 29 floor within 2.5 deg, on one encoder thread.
SessionConfig acuity_session() {
  SessionConfig s;
  s.mode = Mode::foveated;
  s.regions = Regions::acuity;
  s.acuity.floor_deg = 2.5;
  s.acuity.floor_qp = 29;
  s.encoder.threads = 1;
  return s;
}

// One viewer 1 m in front of the node's centre, looking at it.
Gaze viewer_1m_before_the_centre() {
  Gaze gaze;
  gaze.viewers.push_back({{0.32, 0.32, 1.0}, {0.32, 0.32, 0.0}});
  return gaze;
}

}  // namespace

// A real x264 stream: one node of 320 x 320 px on a 0.64 m square (2 mm pixels), a viewer 1 m
// away looking at its centre. The acuity session with the prefilter sends fewer bits than the
// same session without it, and the prefilter map keeps the gaze's macroblocks at level 0.
TEST(Prefilter, BitsFallOnARealX264Stream) {
  const WallLayout layout = one_node_of_2mm_pixels();
  SessionConfig s = acuity_session();
  const Gaze gaze = viewer_1m_before_the_centre();
  SyntheticScene scene(512, 7);
  std::vector<ImageRGBA8> frames(3);
  for (int i = 0; i < 3; ++i) scene.render(i, 30, 320, 320, frames[static_cast<std::size_t>(i)]);
  auto bits_of = [&](bool prefilter) {
    s.prefilter.enabled = prefilter;
    auto enc = WallEncoder::create(layout, s).value();
    std::size_t bits = 0;
    for (const auto& f : frames) bits += enc.encode(RgbaView::of(f), gaze).value().total_bits;
    return static_cast<double>(bits);
  };
  const double with = bits_of(true), without = bits_of(false);
  RecordProperty("bits_ratio_permille", static_cast<int>(1000 * with / without));
  // From 1 m a 2 mm pixel is 0.115 deg: past 0.16 m (9 deg) the viewer resolves only about 3 px,
  // past 0.3 m about 4: most of the picture is low-passed to level 1-2.
  EXPECT_LT(with, 0.8 * without) << with << " vs " << without;
  s.prefilter.enabled = true;
  auto enc = WallEncoder::create(layout, s).value();
  const auto map = enc.prefilter_map(0, gaze);
  ASSERT_TRUE(map.has_value());
  EXPECT_EQ(map->level[static_cast<std::size_t>(9) * 20 + 9], 0.0f);   // the gaze point's corner
  EXPECT_EQ(map->level[static_cast<std::size_t>(10) * 20 + 10], 0.0f);
  EXPECT_GT(map->level[0], 1.0f);                                       // the far corner
  s.prefilter.enabled = false;
  EXPECT_FALSE(WallEncoder::create(layout, s).value().prefilter_map(0, gaze).has_value());
}

// Refinement of a still picture encodes it unfiltered, the first still frame afresh (IDR): after
// a few still frames the decoded picture is at least as close to the source as the same
// refinement without the prefilter, while the first, moving, frame is blurred. (Unfiltered P
// frames on the blurred reference stayed 0.6 dB short here for good: x264 skips macroblocks
// whose residual quantises to zero, the blur stays.)
TEST(Prefilter, RefinementEncodesTheStillPictureUnfiltered) {
  const WallLayout layout = one_node_of_2mm_pixels();
  SessionConfig s = acuity_session();
  s.refine = {.enabled = true, .target_qp = 31, .step = 8};
  const Gaze gaze = viewer_1m_before_the_centre();
  SyntheticScene scene(512, 7);
  ImageRGBA8 pic;
  scene.render(0, 30, 320, 320, pic);
  const Yuv420Image src = rgba_to_yuv420(RgbaView::of(pic)).value();
  auto psnr_after = [&](bool prefilter, int frames) {
    s.prefilter.enabled = prefilter;
    auto enc = WallEncoder::create(layout, s).value();
    auto dec = H264Decoder::create().value();
    double mse = 0;
    for (int f = 0; f < frames; ++f) {
      const auto wf = enc.encode(RgbaView::of(pic), gaze).value();
      const auto pics = dec.decode(wf.nodes[0].data.data(), wf.nodes[0].data.size()).value();
      EXPECT_EQ(pics.size(), 1u);
      if (f + 1 < frames || pics.empty()) continue;
      const Yuv420View v = pics[0].picture.view();
      for (int y = 0; y < 320; ++y)
        for (int x = 0; x < 320; ++x) {
          const double d = static_cast<double>(v.planes[0][y * v.strides[0] + x]) - src.y[static_cast<std::size_t>(y) * 320 + x];
          mse += d * d / (320.0 * 320.0);
        }
    }
    return 10 * std::log10(255.0 * 255.0 / std::max(mse, 1e-9));
  };
  EXPECT_LT(psnr_after(true, 1), psnr_after(false, 1) - 0.5);  // moving: the periphery blurred
  EXPECT_GT(psnr_after(true, 6), psnr_after(false, 6) - 0.3);  // still: refined unfiltered
}
