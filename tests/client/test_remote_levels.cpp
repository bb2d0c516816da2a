// The screen-aligned level packing of cast samples (client/remote_levels.hpp): levels from a
// hand-built mask's density, the windows' sizes and places, the cell of a ray for a mask offset
// (worked out by hand below), shared cells, the pull-push fill, and a round trip through the
// real x264 encoder and decoder.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>

#include "gazecast/client/remote_levels.hpp"

using namespace gazecast;
using namespace gazecast::client;

namespace {

// A 64x64 screen's 128x128 mask: every pixel of mask [lo, hi)^2 holds a ray (1 ray per pixel),
// and outside it one ray at (8i + 4, 8j + 4) of every 8x8 block (1 ray per 64 pixels).
stippling::SamplingMask square_dense_mask(int lo, int hi) {
  stippling::SamplingMask m;
  m.screen_width = m.screen_height = 64;
  m.mask_width = m.mask_height = 128;
  m.view = foveation::View::centred(foveation::Display::from_diagonal(64, 64, 2.0, 0.6), 64, 64);
  auto dense = [&](int x, int y) { return x >= lo && x < hi && y >= lo && y < hi; };
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      if (dense(x, y) || (x % 8 == 4 && y % 8 == 4)) {
        m.ray_x.push_back(static_cast<float>(x) + 0.5f);
        m.ray_y.push_back(static_cast<float>(y) + 0.5f);
      }
  return m;
}

// The dense square is mask [56, 72)^2, 16 pixels wide.
stippling::SamplingMask two_density_mask() { return square_dense_mask(56, 72); }

std::uint32_t ray_at(const stippling::SamplingMask& m, int x, int y) {
  for (std::size_t i = 0; i < m.ray_count(); ++i)
    if (static_cast<int>(m.ray_x[i]) == x && static_cast<int>(m.ray_y[i]) == y) return static_cast<std::uint32_t>(i);
  ADD_FAILURE() << "no ray at " << x << "," << y;
  return 0;
}

// The packed pixel of mask ray `ray` for a mask offset, or -1 when it is not cast.
long pixel_of(const LevelAssignment& a, std::uint32_t ray) {
  for (std::size_t k = 0; k < a.rays.size(); ++k)
    if (a.rays[k] == ray) return a.pixel[k];
  return -1;
}

LevelLayoutOptions block_density() {
  LevelLayoutOptions o;
  o.density_block = 8;
  o.density_reach = 0;  // each 8x8 block's own count: exact densities 1 and 1/64
  return o;
}

// One side of an x264-levels stream at QP 12 everywhere: near lossless, so colours come back
// within the YUV round trip's rounding.
LevelSamplesCoder near_lossless_coder(const stippling::SamplingMask& m) {
  LevelCoderOptions o;
  o.layout = block_density();
  o.best_qp = o.worst_qp = 12;
  return LevelSamplesCoder::create(m, foveation::QpMapParams{}, o).value();
}

}  // namespace

TEST(RemoteLevels, LevelsAndWindowsFollowTheMaskDensity) {
  const auto m = two_density_mask();
  auto l = LevelLayout::create(m, block_density()).value();
  EXPECT_EQ(l.level_of(ray_at(m, 60, 61)), 0);  // 1 ray per pixel: 1x1 cells
  EXPECT_EQ(l.level_of(ray_at(m, 76, 44)), 3);  // 1 per 64: floor(log2(64) / 2) = 3, 8x8 cells
  ASSERT_EQ(l.windows().size(), 2u);
  // Level 0: offsets -8..7 from the mask centre: 15 / 1 + 2 = 17 cells. Level 3: offsets
  // -60..60, 120 / 8 + 2 = 17 cells, but the screen has only 64 / 8 = 8.
  const auto& w0 = l.windows()[0];
  const auto& w3 = l.windows()[1];
  EXPECT_EQ(w0.level, 0);
  EXPECT_EQ(w0.cells_w, 17);
  EXPECT_EQ(w0.cells_h, 17);
  EXPECT_EQ(w3.level, 3);
  EXPECT_EQ(w3.cells_w, 8);
  EXPECT_EQ(w3.cells_h, 8);
  // Tallest first on shelves as wide as the widest (32 px): level 0 at (0, 0), level 3 below it.
  EXPECT_EQ(w0.pic_x, 0);
  EXPECT_EQ(w0.pic_y, 0);
  EXPECT_EQ(w3.pic_x, 0);
  EXPECT_EQ(w3.pic_y, 32);
  EXPECT_EQ(l.picture_width(), 32);
  EXPECT_EQ(l.picture_height(), 48);
}

TEST(RemoteLevels, CellsAreScreenAlignedForEveryMaskOffset) {
  const auto m = two_density_mask();
  auto l = LevelLayout::create(m, block_density()).value();
  {
    // Gaze (32, 32): mask (60, 61) lands on screen (28, 29); the level-0 window starts at
    // screen (32 - 8, 32 - 8) = (24, 24), so packed (4, 5). Mask (76, 44) lands on (44, 12),
    // level-3 cell (5, 1); that window starts at cell max(0, floor(-28 / 8)) = 0: packed (5, 33).
    auto a = l.assign(32, 32);
    EXPECT_EQ(pixel_of(a, ray_at(m, 60, 61)), 5 * 32 + 4);
    EXPECT_EQ(pixel_of(a, ray_at(m, 76, 44)), 33 * 32 + 5);
    EXPECT_EQ(a.shared, 0u);
    EXPECT_EQ(a.origin[0], (std::array<int, 2>{24, 24}));
  }
  {
    // Gaze (63, 63): the level-0 window would start at 55 but must end on the screen: 64 - 17 = 47.
    // Mask (60, 60) lands on (59, 59): packed (12, 12).
    auto a = l.assign(63, 63);
    EXPECT_EQ(a.origin[0], (std::array<int, 2>{47, 47}));
    EXPECT_EQ(pixel_of(a, ray_at(m, 60, 60)), 12 * 32 + 12);
    EXPECT_EQ(pixel_of(a, ray_at(m, 71, 71)), -1);  // screen (70, 70): not cast
  }
  {
    // The camera's motion is motion inside a window: the same screen pixel is the same packed
    // pixel whichever ray lands there. Gaze (33, 32) puts mask (59, 61) on screen (28, 29), as
    // mask (60, 61) was for gaze (32, 32), and the window moved with the gaze by one cell:
    // packed (28 - 25, 29 - 24) = (3, 5), one to the left of (4, 5): the window's content
    // shifted, as a picture of the screen does when the window follows the gaze.
    auto a = l.assign(33, 32);
    EXPECT_EQ(pixel_of(a, ray_at(m, 59, 61)), 5 * 32 + 3);
    // Level 3: mask (76, 44) now on screen (45, 12), still cell (5, 1), the window still at 0.
    EXPECT_EQ(pixel_of(a, ray_at(m, 76, 44)), 33 * 32 + 5);
  }
}

TEST(RemoteLevels, RaysOfACellShareIt) {
  const auto m = two_density_mask();
  auto o = block_density();
  o.bias = 1;  // the dense rays in 2x2 cells (four per cell), the sparse ones in 16x16 (one each)
  auto l = LevelLayout::create(m, o).value();
  EXPECT_EQ(l.level_of(ray_at(m, 60, 61)), 1);
  EXPECT_EQ(l.level_of(ray_at(m, 76, 44)), 4);
  // Gaze (32, 32): the dense 16x16 block lands on screen [24, 40)^2, 64 whole 2x2 cells: 256
  // rays, 64 first in their cell, 192 sharing. The sparse rays sit 8 px apart in 16x16 cells,
  // 4 per cell: of the 4 x 4 cells of screen 64x64 ... each holds 4 sparse rays but those whose
  // origin is in the dense block; counted by hand below.
  auto a = l.assign(32, 32);
  const auto p0 = pixel_of(a, ray_at(m, 56, 56)), p1 = pixel_of(a, ray_at(m, 57, 57));
  EXPECT_EQ(p0, p1);  // screen (24, 24) and (25, 25): one 2x2 cell
  EXPECT_NE(p0, pixel_of(a, ray_at(m, 58, 56)));
  // Sparse rays on screen: mask (8i + 4, 8j + 4) with 32 <= 8i + 4 < 96, i.e. 8 x 8 = 64
  // positions, minus the 4 inside the dense block (60, 68 in both): 60 rays in 16 cells.
  // The 16x16 cells of screen [16, 32) x ... each cell has 4 positions; the 4 removed ones are
  // one per cell of the 2 x 2 cells around screen (32, 32): 16 cells * 4 - 4 = 60 rays, 16 of
  // them first: 44 shared. Total 192 + 44.
  EXPECT_EQ(a.shared, 192u + 44u);
}

namespace {

// The float pull-push fill, as first written and as the coder used it until session 9 (a fresh
// pyramid per window, every level normalised after the pull, the push's interpolation worked out
// per pixel): the pixels of an RGB float picture whose weight is 0 get averages of the written
// pixels over a pyramid, pushed back down with bilinear interpolation, within each window's tile
// (the window rounded up to 16 x 16) separately; pixels outside every tile become mid grey. The
// fixed-point fill the coder uses now (fill_level_picture) is checked against it.
void reference_fill(const LevelLayout& layout, std::vector<float>& rgb, const std::vector<float>& weight) {
  const int PW = layout.picture_width(), PH = layout.picture_height();
  std::vector<std::uint8_t> inside(static_cast<std::size_t>(PW) * PH, 0);
  for (const auto& win : layout.windows()) {
    const int tw = (win.cells_w + 15) / 16 * 16, th = (win.cells_h + 15) / 16 * 16;
    struct Level {
      int w, h;
      std::vector<float> c, wt;
    };
    std::vector<Level> pyr;
    Level base{tw, th, std::vector<float>(static_cast<std::size_t>(tw) * th * 3), std::vector<float>(static_cast<std::size_t>(tw) * th)};
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        const std::size_t p = static_cast<std::size_t>(win.pic_y + y) * PW + win.pic_x + x, q = static_cast<std::size_t>(y) * tw + x;
        inside[p] = 1;
        const float w = weight[p] > 0 ? 1.0f : 0.0f;
        base.wt[q] = w;
        for (int c = 0; c < 3; ++c) base.c[q * 3 + c] = rgb[p * 3 + c] * w;
      }
    pyr.push_back(std::move(base));
    while (pyr.back().w > 1 || pyr.back().h > 1) {
      const Level& lo = pyr.back();
      Level up{(lo.w + 1) / 2, (lo.h + 1) / 2, {}, {}};
      up.c.assign(static_cast<std::size_t>(up.w) * up.h * 3, 0.0f);
      up.wt.assign(static_cast<std::size_t>(up.w) * up.h, 0.0f);
      for (int y = 0; y < lo.h; ++y)
        for (int x = 0; x < lo.w; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * lo.w + x, u = static_cast<std::size_t>(y / 2) * up.w + x / 2;
          up.wt[u] += lo.wt[q];
          for (int c = 0; c < 3; ++c) up.c[u * 3 + c] += lo.c[q * 3 + c];
        }
      pyr.push_back(std::move(up));
    }
    for (auto& lv : pyr)
      for (std::size_t q = 0; q < lv.wt.size(); ++q)
        if (lv.wt[q] > 0)
          for (int c = 0; c < 3; ++c) lv.c[q * 3 + c] /= lv.wt[q];
    if (pyr.back().wt[0] <= 0) std::fill(pyr.back().c.begin(), pyr.back().c.end(), 128.0f);
    for (int n = static_cast<int>(pyr.size()) - 2; n >= 0; --n) {
      Level& lo = pyr[static_cast<std::size_t>(n)];
      const Level& up = pyr[static_cast<std::size_t>(n) + 1];
      for (int y = 0; y < lo.h; ++y)
        for (int x = 0; x < lo.w; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * lo.w + x;
          if (lo.wt[q] > 0) continue;
          const double fx = std::clamp((x + 0.5) / 2.0 - 0.5, 0.0, up.w - 1.0), fy = std::clamp((y + 0.5) / 2.0 - 0.5, 0.0, up.h - 1.0);
          const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
          const int x1 = std::min(x0 + 1, up.w - 1), y1 = std::min(y0 + 1, up.h - 1);
          const double ax = fx - x0, ay = fy - y0;
          for (int c = 0; c < 3; ++c) {
            auto at = [&](int xx, int yy) { return up.c[(static_cast<std::size_t>(yy) * up.w + xx) * 3 + c]; };
            lo.c[q * 3 + c] = static_cast<float>((1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x1, y0)) +
                                                 ay * ((1 - ax) * at(x0, y1) + ax * at(x1, y1)));
          }
        }
    }
    const Level& out = pyr.front();
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        const std::size_t p = static_cast<std::size_t>(win.pic_y + y) * PW + win.pic_x + x, q = static_cast<std::size_t>(y) * tw + x;
        if (weight[p] > 0) continue;
        for (int c = 0; c < 3; ++c) rgb[p * 3 + c] = out.c[q * 3 + c];
      }
  }
  for (std::size_t p = 0; p < inside.size(); ++p)
    if (!inside[p])
      for (int c = 0; c < 3; ++c) rgb[p * 3 + c] = 128.0f;
}

// A 128x128 mask whose dense square is 40 pixels wide: level 0's tile is 48 wide, so its
// pyramid passes through odd sizes (48, 24, 12, 6, 3, 2, 1).
stippling::SamplingMask wide_dense_mask() { return square_dense_mask(44, 84); }

}  // namespace

TEST(RemoteLevels, TheFloatPullPushFillsEachWindowSmoothlyFromItsOwnCells) {
  const auto m = two_density_mask();
  auto l = LevelLayout::create(m, block_density()).value();
  const int W = l.picture_width(), H = l.picture_height();
  std::vector<float> rgb(static_cast<std::size_t>(W) * H * 3, -1.0f), weight(static_cast<std::size_t>(W) * H, 0.0f);
  auto set = [&](int x, int y, float r, float g, float b) {
    const std::size_t p = static_cast<std::size_t>(y) * W + x;
    rgb[p * 3] = r, rgb[p * 3 + 1] = g, rgb[p * 3 + 2] = b;
    weight[p] = 1;
  };
  set(3, 3, 200, 100, 50);                 // level 0's only cell
  set(0, 32, 10, 20, 30);                  // level 3: two cells
  set(7, 39, 50, 60, 70);
  reference_fill(l, rgb, weight);
  auto px = [&](int x, int y, int c) { return rgb[(static_cast<std::size_t>(y) * W + x) * 3 + c]; };
  // One cell: its window's tile (32x32) takes its colour everywhere; the other window's cells
  // do not leak in.
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      EXPECT_FLOAT_EQ(px(x, y, 0), 200.0f);
      EXPECT_FLOAT_EQ(px(x, y, 2), 50.0f);
    }
  // Two cells: the written ones unchanged, the rest between them, nearer each near it.
  EXPECT_FLOAT_EQ(px(0, 32, 0), 10.0f);
  EXPECT_FLOAT_EQ(px(7, 39, 0), 50.0f);
  for (int y = 32; y < 40; ++y)
    for (int x = 0; x < 8; ++x) {
      EXPECT_GE(px(x, y, 0), 10.0f);
      EXPECT_LE(px(x, y, 0), 50.0f);
    }
  EXPECT_LT(px(1, 33, 0), px(6, 38, 0));
  // Level 3's tile is 16x16 and fills beyond its 8x8 cells; right of it (16..31) no tile: grey.
  EXPECT_GE(px(12, 44, 0), 10.0f);
  EXPECT_LE(px(12, 44, 0), 50.0f);
  EXPECT_FLOAT_EQ(px(20, 40, 1), 128.0f);
  EXPECT_FLOAT_EQ(px(31, 47, 1), 128.0f);
}


namespace {

// fill_level_picture as its comment defines it, worked out per cell on a fresh pyramid (no
// row blends, no division tricks): the coder's fill must give these pixels bit for bit.
ImageRGBA8 reference_fixed_fill(const LevelLayout& layout, const std::vector<std::uint32_t>& sum, const std::vector<std::uint16_t>& count) {
  const int PW = layout.picture_width(), PH = layout.picture_height();
  ImageRGBA8 pic(PW, PH);
  for (std::size_t p = 0; p < pic.pixels.size() / 4; ++p) pic.pixels[p * 4] = pic.pixels[p * 4 + 1] = pic.pixels[p * 4 + 2] = 128, pic.pixels[p * 4 + 3] = 255;
  for (const auto& win : layout.windows()) {
    const int tw = (win.cells_w + 15) / 16 * 16, th = (win.cells_h + 15) / 16 * 16;
    struct Level {
      int w, h;
      std::vector<std::uint64_t> c, wt;  // c: the mean in 1/256 (3 per cell)
    };
    std::vector<Level> pyr;
    Level base{tw, th, std::vector<std::uint64_t>(static_cast<std::size_t>(tw) * th * 3), std::vector<std::uint64_t>(static_cast<std::size_t>(tw) * th)};
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        const std::size_t p = static_cast<std::size_t>(win.pic_y + y) * PW + win.pic_x + x, q = static_cast<std::size_t>(y) * tw + x;
        const std::uint64_t n = count[p];
        base.wt[q] = n > 0 ? 1 : 0;
        for (int c = 0; c < 3; ++c) base.c[q * 3 + c] = n > 0 ? (sum[p * 3 + c] * 256 + n / 2) / n : 0;
      }
    pyr.push_back(std::move(base));
    while (pyr.back().w > 1 || pyr.back().h > 1) {
      const Level& lo = pyr.back();
      Level up{(lo.w + 1) / 2, (lo.h + 1) / 2, {}, {}};
      up.c.assign(static_cast<std::size_t>(up.w) * up.h * 3, 0);
      up.wt.assign(static_cast<std::size_t>(up.w) * up.h, 0);
      std::vector<std::uint64_t> acc(up.c.size(), 0);
      for (int y = 0; y < lo.h; ++y)
        for (int x = 0; x < lo.w; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * lo.w + x, u = static_cast<std::size_t>(y / 2) * up.w + x / 2;
          up.wt[u] += lo.wt[q];
          for (int c = 0; c < 3; ++c) acc[u * 3 + c] += lo.wt[q] * lo.c[q * 3 + c];
        }
      for (std::size_t u = 0; u < up.wt.size(); ++u)
        if (up.wt[u] > 0)
          for (int c = 0; c < 3; ++c) up.c[u * 3 + c] = (acc[u * 3 + c] + up.wt[u] / 2) / up.wt[u];
      pyr.push_back(std::move(up));
    }
    if (pyr.back().wt[0] == 0) std::fill(pyr.back().c.begin(), pyr.back().c.end(), 128u << 8);
    // The bilinear position (x + 0.5) / 2 - 0.5 on the coarser level, clamped: quarters exactly.
    auto source = [](int x, int coarse) {
      const double f = std::clamp((x + 0.5) / 2.0 - 0.5, 0.0, coarse - 1.0);
      const int x0 = static_cast<int>(f);
      return std::array<int, 3>{x0, static_cast<int>(std::lround(4 * (f - x0))), std::min(x0 + 1, coarse - 1)};
    };
    for (int n = static_cast<int>(pyr.size()) - 2; n >= 0; --n) {
      Level& lo = pyr[static_cast<std::size_t>(n)];
      const Level& up = pyr[static_cast<std::size_t>(n) + 1];
      for (int y = 0; y < lo.h; ++y)
        for (int x = 0; x < lo.w; ++x) {
          const std::size_t q = static_cast<std::size_t>(y) * lo.w + x;
          if (lo.wt[q] > 0) continue;
          const auto [x0, ax, x1] = source(x, up.w);
          const auto [y0, ay, y1] = source(y, up.h);
          for (int c = 0; c < 3; ++c) {
            auto at = [&](int xx, int yy) { return up.c[(static_cast<std::size_t>(yy) * up.w + xx) * 3 + c]; };
            const std::uint64_t v = (4 - ax) * ((4 - ay) * at(x0, y0) + ay * at(x0, y1)) + ax * ((4 - ay) * at(x1, y0) + ay * at(x1, y1));
            lo.c[q * 3 + c] = (v + 8) / 16;
          }
        }
    }
    const Level& out = pyr.front();
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        const std::size_t p = static_cast<std::size_t>(win.pic_y + y) * PW + win.pic_x + x, q = static_cast<std::size_t>(y) * tw + x;
        const std::uint64_t n = count[p];
        for (int c = 0; c < 3; ++c)
          pic.pixels[p * 4 + c] = static_cast<std::uint8_t>(n > 0 ? (2 * sum[p * 3 + c] + n) / (2 * n) : (out.c[q * 3 + c] + 128) / 256);
      }
  }
  return pic;
}

// Cells written at random (1-3 rays: shared cells too), integer colours as the cast gives them.
void random_cells(std::size_t n, std::uint32_t per_mille, std::uint32_t& state, std::vector<std::uint32_t>& sum,
                  std::vector<std::uint16_t>& count) {
  auto next = [&] {
    state = state * 1664525u + 1013904223u;
    return state >> 8;
  };
  sum.assign(n * 3, 0);
  count.assign(n, 0);
  for (std::size_t p = 0; p < n; ++p) {
    if (next() % 1000 >= per_mille) continue;
    count[p] = static_cast<std::uint16_t>(next() % 8 == 0 ? 2 + next() % 2 : 1);
    for (int r = 0; r < count[p]; ++r)
      for (int c = 0; c < 3; ++c) sum[p * 3 + c] += next() % 256;
  }
}

}  // namespace

TEST(RemoteLevels, TheFixedPointFillIsItsDefinitionBitForBit) {
  const auto wide = wide_dense_mask();
  const auto small = two_density_mask();
  const auto lw = LevelLayout::create(wide, block_density()).value();
  const auto ls = LevelLayout::create(small, block_density()).value();
  LevelFillScratch scratch;
  std::uint32_t state = 777;
  int case_no = 0;
  // One scratch and one picture through layouts of other sizes and other fractions written
  // (none: mid grey; sparse; dense), as a server's frames would use them.
  ImageRGBA8 pic;
  for (const LevelLayout* l : {&lw, &ls, &lw, &lw, &ls}) {
    const std::uint32_t per_mille = case_no == 0 ? 0u : case_no == 1 ? 30u : case_no == 2 ? 450u : case_no == 3 ? 900u : 200u;
    const std::size_t n = static_cast<std::size_t>(l->picture_width()) * l->picture_height();
    std::vector<std::uint32_t> sum;
    std::vector<std::uint16_t> count;
    random_cells(n, per_mille, state, sum, count);
    const ImageRGBA8 want = reference_fixed_fill(*l, sum, count);
    fill_level_picture(*l, sum, count, pic, scratch, true);
    ASSERT_EQ(pic.width, want.width);
    ASSERT_EQ(pic.height, want.height);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < pic.pixels.size(); ++i) differ += pic.pixels[i] != want.pixels[i] ? 1 : 0;
    EXPECT_EQ(differ, 0u) << "case " << case_no << ": " << differ << " of " << pic.pixels.size() << " bytes differ";
    if (case_no == 0) {
      EXPECT_EQ(pic.pixels[0], 128) << "a window with no ray written is mid grey";
    }
    ++case_no;
  }
}

// The coder's fill (fixed point, since session 9) on the same cells as the float fill's test
// above, with the same expectations on its RGBA8 picture: one cell fills its window's tile, the
// written cells keep their colour, the rest lies between them, nearer each near it, and pixels
// outside every tile are mid grey.
TEST(RemoteLevels, TheFixedPointFillFillsEachWindowSmoothlyFromItsOwnCells) {
  const auto m = two_density_mask();
  auto l = LevelLayout::create(m, block_density()).value();
  const int W = l.picture_width(), H = l.picture_height();
  std::vector<std::uint32_t> sum(static_cast<std::size_t>(W) * H * 3, 0);
  std::vector<std::uint16_t> count(static_cast<std::size_t>(W) * H, 0);
  auto set = [&](int x, int y, std::uint32_t r, std::uint32_t g, std::uint32_t b) {
    const std::size_t p = static_cast<std::size_t>(y) * W + x;
    sum[p * 3] = r, sum[p * 3 + 1] = g, sum[p * 3 + 2] = b;
    count[p] = 1;
  };
  set(3, 3, 200, 100, 50);  // level 0's only cell
  set(0, 32, 10, 20, 30);   // level 3: two cells
  set(7, 39, 50, 60, 70);
  ImageRGBA8 pic;
  LevelFillScratch scratch;
  fill_level_picture(l, sum, count, pic, scratch, true);
  ASSERT_EQ(pic.width, W);
  ASSERT_EQ(pic.height, H);
  auto px = [&](int x, int y, int c) { return static_cast<int>(pic.pixels[(static_cast<std::size_t>(y) * W + x) * 4 + c]); };
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      EXPECT_EQ(px(x, y, 0), 200);
      EXPECT_EQ(px(x, y, 2), 50);
    }
  EXPECT_EQ(px(0, 32, 0), 10);
  EXPECT_EQ(px(7, 39, 0), 50);
  for (int y = 32; y < 40; ++y)
    for (int x = 0; x < 8; ++x) {
      EXPECT_GE(px(x, y, 0), 10);
      EXPECT_LE(px(x, y, 0), 50);
    }
  EXPECT_LT(px(1, 33, 0), px(6, 38, 0));
  EXPECT_GE(px(12, 44, 0), 10);
  EXPECT_LE(px(12, 44, 0), 50);
  EXPECT_EQ(px(20, 40, 1), 128);
  EXPECT_EQ(px(31, 47, 1), 128);
}

// Against the float fill (reference_fill, rounded as the coder rounded it before): written cells
// the same, every other pixel within 1 (the fixed point's 1/256 per level).
TEST(RemoteLevels, TheFixedPointFillIsWithinOneOfTheFloatFill) {
  const auto wide = wide_dense_mask();
  const auto l = LevelLayout::create(wide, block_density()).value();
  const std::size_t n = static_cast<std::size_t>(l.picture_width()) * l.picture_height();
  std::uint32_t state = 4242;
  for (std::uint32_t per_mille : {20u, 300u, 700u}) {
    std::vector<std::uint32_t> sum;
    std::vector<std::uint16_t> count;
    random_cells(n, per_mille, state, sum, count);
    std::vector<float> rgb(n * 3), weight(n);
    for (std::size_t p = 0; p < n; ++p) {
      weight[p] = count[p];
      for (int c = 0; c < 3; ++c) rgb[p * 3 + c] = count[p] > 0 ? static_cast<float>(sum[p * 3 + c]) / count[p] : 0.0f;
    }
    reference_fill(l, rgb, weight);
    ImageRGBA8 pic;
    LevelFillScratch scratch;
    fill_level_picture(l, sum, count, pic, scratch, true);
    int worst = 0;
    for (std::size_t p = 0; p < n; ++p)
      for (int c = 0; c < 3; ++c) {
        const int f = static_cast<int>(std::min(255.0, static_cast<double>(rgb[p * 3 + c]) + 0.5));
        const int d = std::abs(f - pic.pixels[p * 4 + c]);
        if (count[p] > 0) {
          ASSERT_EQ(d, 0) << "written pixel " << p << " at " << per_mille << " per mille";
        }
        worst = std::max(worst, d);
      }
    EXPECT_LE(worst, 1) << per_mille << " per mille";
  }
}

TEST(RemoteLevels, RoundTripThroughX264) {
  const auto m = two_density_mask();
  auto server = near_lossless_coder(m);
  auto client = near_lossless_coder(m);
  const std::uint32_t not_cast = 0x00ff00ffu;
  for (int frame = 0; frame < 3; ++frame) {
    const int gx = 30 + frame, gy = 34;
    const auto on = stippling::rays_on_screen(m, gx, gy);
    // A smooth field over the screen, moving one pixel a frame (the camera's motion), in luma
    // only (r, g, b = v, v + 20, v + 40 have the same chroma everywhere), so 4:2:0's shared
    // chroma of neighbouring cells costs nothing; a ray read one cell off is 2 (level 0) to 16
    // (level 3) off in every channel, a swapped channel 20 or 40.
    std::vector<std::uint32_t> cast(on.size());
    std::vector<std::array<int, 3>> want(m.ray_count(), {-1, -1, -1});
    for (std::size_t k = 0; k < on.size(); ++k) {
      const int sx = static_cast<int>(m.ray_x[on[k]]) + gx - 64, sy = static_cast<int>(m.ray_y[on[k]]) + gy - 64;
      const int v = 10 + 2 * sx + sy + frame, r = v, g = v + 20, b = v + 40;
      cast[k] = static_cast<std::uint32_t>(r) | (static_cast<std::uint32_t>(g) << 8) | (static_cast<std::uint32_t>(b) << 16) | 0xff000000u;
      want[on[k]] = {r, g, b};
    }
    auto coded = server.encode(cast, gx, gy, gx, gy).value();
    EXPECT_EQ(coded.idr, frame == 0);
    auto back = client.decode(coded.data, gx, gy, not_cast).value();
    ASSERT_EQ(back.size(), m.ray_count());
    int worst = 0;
    double sum = 0;
    int n = 0;
    for (std::size_t i = 0; i < back.size(); ++i) {
      if (want[i][0] < 0) {
        EXPECT_EQ(back[i], not_cast) << "ray " << i << " was not cast";
        continue;
      }
      EXPECT_EQ(back[i] >> 24, 0xffu);
      for (int c = 0; c < 3; ++c) {
        const int e = std::abs(static_cast<int>((back[i] >> (8 * c)) & 0xff) - want[i][c]);
        sum += e;
        ++n;
        if (e > 5) ADD_FAILURE() << "ray " << i << " at " << m.ray_x[i] << "," << m.ray_y[i] << " channel " << c << " error " << e;
        worst = std::max(worst, e);
      }
    }
    // QP 12's quantisation and the limited-range YUV round trip: a few levels at most, under one
    // on average (a ray one cell off would add 2 or more).
    EXPECT_LE(worst, 5) << "frame " << frame;
    EXPECT_LT(sum / n, 1.0) << "frame " << frame;
  }
  // The cast list must be the mask offset's: another count is refused with a message.
  std::vector<std::uint32_t> wrong(10, 0xff000000u);
  auto bad = server.encode(wrong, 32, 32, 32, 32);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("10 cast colours"), std::string::npos) << bad.error().message;
}

namespace {

// The cast colours of a luma-only field for a mask offset (as in RoundTripThroughX264).
// saw: a sawtooth pattern instead of the ramp (costly to code: many slices).
std::vector<std::uint32_t> field(const stippling::SamplingMask& m, int gx, int gy, int offset, bool saw = false) {
  const auto on = stippling::rays_on_screen(m, gx, gy);
  std::vector<std::uint32_t> cast(on.size());
  for (std::size_t k = 0; k < on.size(); ++k) {
    const int sx = static_cast<int>(m.ray_x[on[k]]) + gx - 64, sy = static_cast<int>(m.ray_y[on[k]]) + gy - 64;
    const int v = saw ? 40 + (sx * 37) % 60 + (sy * 23) % 50 + offset : 10 + sx + sy + offset;
    cast[k] = static_cast<std::uint32_t>(v) | (static_cast<std::uint32_t>(v + 20) << 8) | (static_cast<std::uint32_t>(v + 40) << 16) |
              0xff000000u;
  }
  return cast;
}

// A frame through the samples payload: chunks as the server sends them, all but `lost` assembled
// as RemoteClient::receive_frame does.
ReceivedFrame through_payload(const encoder::EncodedFrame& coded, int gx, int gy, std::size_t max_payload,
                              std::vector<std::size_t> lost, std::size_t* chunks = nullptr) {
  SamplesFrameInfo info;
  info.gaze_x = static_cast<std::int16_t>(gx);
  info.gaze_y = static_cast<std::int16_t>(gy);
  auto payloads = encode_samples_bitstream(info, coded.data, max_payload).value();
  if (chunks) *chunks = payloads.size();
  std::optional<SamplesFrameAssembly> a;
  for (std::size_t i = 0; i < payloads.size(); ++i) {
    if (std::find(lost.begin(), lost.end(), i) != lost.end()) continue;
    auto c = decode_samples_chunk(payloads[i]).value();
    if (!a) a.emplace(c.frame);
    EXPECT_TRUE(a->add(c));
  }
  ReceivedFrame f;
  f.info = a->frame();
  f.bitstream = a->bytes();
  f.received = a->received();
  f.complete = a->complete();
  return f;
}

}  // namespace

TEST(RemoteLevels, TheSamplesPayloadCarriesTheAccessUnitWhole) {
  const auto m = two_density_mask();
  auto server = near_lossless_coder(m);
  auto client = near_lossless_coder(m);
  auto coded = server.encode(field(m, 32, 32, 0), 32, 32, 32, 32).value();
  std::size_t chunks = 0;
  auto f = through_payload(coded, 32, 32, 112, {}, &chunks);  // 64 bytes of access unit per chunk
  EXPECT_GE(chunks, (coded.data.size() + 63) / 64);
  EXPECT_TRUE(f.complete);
  EXPECT_EQ(f.bitstream, coded.data);
  EXPECT_EQ(f.info.coder, SamplesCoder::x264_levels);
  EXPECT_EQ(f.info.rays_cast, coded.data.size());
  auto lf = client.decode_frame(f, nullptr).value();
  EXPECT_TRUE(lf.decoded);
  EXPECT_FALSE(lf.damaged);
}

TEST(RemoteLevels, ALostChunkKeepsThePreviousPictureUntilTheKeyFrameItAsksFor) {
  const auto m = two_density_mask();
  auto server = near_lossless_coder(m);
  auto client = near_lossless_coder(m);
  ImageRGBA8 previous(64, 64);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) previous.set(x, y, 77, 88, 99, 255);
  const std::uint32_t kept = 77u | (88u << 8) | (99u << 16);
  const auto on = stippling::rays_on_screen(m, 32, 32);
  // Frame 0 (IDR, a ramp) arrives whole and decodes.
  auto c0 = server.encode(field(m, 32, 32, 0), 32, 32, 32, 32).value();
  auto f0 = client.decode_frame(through_payload(c0, 32, 32, 112, {}), &previous).value();
  EXPECT_TRUE(f0.decoded);
  EXPECT_FALSE(f0.damaged);
  EXPECT_NEAR(static_cast<int>(f0.mask_colours[on[0]] & 0xff), static_cast<int>(field(m, 32, 32, 0)[0] & 0xff), 5);
  // Frame 1 (a sawtooth, several chunks) loses one: the previous picture stays, damaged.
  auto c1 = server.encode(field(m, 32, 32, 0, true), 32, 32, 32, 32).value();
  std::size_t chunks = 0;
  through_payload(c1, 32, 32, 112, {}, &chunks);
  ASSERT_GE(chunks, 2u);
  auto f1 = client.decode_frame(through_payload(c1, 32, 32, 112, {1}), &previous).value();
  EXPECT_FALSE(f1.decoded);
  EXPECT_TRUE(f1.damaged);
  for (std::uint32_t i : on) ASSERT_EQ(f1.mask_colours[i] & 0xffffffu, kept) << "ray " << i;
  // Frame 2 arrives whole but predicts from frame 1, which this decoder never saw: skipped too.
  auto c2 = server.encode(field(m, 32, 32, 5, true), 32, 32, 32, 32).value();
  EXPECT_FALSE(c2.idr);
  auto f2 = client.decode_frame(through_payload(c2, 32, 32, 112, {}), &previous).value();
  EXPECT_FALSE(f2.decoded);
  EXPECT_TRUE(f2.damaged);
  // The client asked; the server's next frame is an IDR frame and decodes again.
  server.request_keyframe();
  auto c3 = server.encode(field(m, 32, 32, 10, true), 32, 32, 32, 32).value();
  EXPECT_TRUE(c3.idr);
  auto f3 = client.decode_frame(through_payload(c3, 32, 32, 112, {}), &previous).value();
  EXPECT_TRUE(f3.decoded);
  EXPECT_FALSE(f3.damaged);
  const auto want3 = field(m, 32, 32, 10, true);
  for (std::size_t k = 0; k < on.size(); ++k)
    ASSERT_NEAR(static_cast<int>(f3.mask_colours[on[k]] & 0xff), static_cast<int>(want3[k] & 0xff), 5) << "ray " << on[k];
}

TEST(RemoteLevels, NothingDecodableKeepsThePreviousPicture) {
  const auto m = two_density_mask();
  LevelCoderOptions o;
  o.layout = block_density();
  auto server = LevelSamplesCoder::create(m, foveation::QpMapParams{}, o).value();
  auto client = LevelSamplesCoder::create(m, foveation::QpMapParams{}, o).value();
  auto c0 = server.encode(field(m, 32, 32, 0), 32, 32, 32, 32).value();
  std::size_t chunks = 0;
  through_payload(c0, 32, 32, 112, {}, &chunks);
  std::vector<std::size_t> all_but_last;
  for (std::size_t i = 0; i + 1 < chunks; ++i) all_but_last.push_back(i);
  auto f = through_payload(c0, 32, 32, 112, all_but_last);  // the key frame's parameter sets lost
  ImageRGBA8 previous(64, 64);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) previous.set(x, y, 77, 88, 99, 255);
  auto lf = client.decode_frame(f, &previous).value();
  EXPECT_FALSE(lf.decoded);
  EXPECT_TRUE(lf.damaged);
  for (std::uint32_t i : stippling::rays_on_screen(m, 32, 32)) EXPECT_EQ(lf.mask_colours[i] & 0xffffffu, 77u | (88u << 8) | (99u << 16));
}
