// Screen-aligned level packing of cast samples (remote_levels.hpp, docs/PROTOCOL.md "Level packing").
#include "gazecast/client/remote_levels.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include "gazecast/encoder/frame.hpp"
#include "gazecast/renderer/foveated.hpp"

namespace gazecast::client {
namespace {

int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }
int round16(int v) { return (v + 15) / 16 * 16; }
int screen_cells(int pixels, int level) { return (pixels + (1 << level) - 1) >> level; }

// Milliseconds since `t`, and `t` moved to now (one stage's time).
double lap(std::chrono::steady_clock::time_point& t) {
  const auto now = std::chrono::steady_clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - t).count();
  t = now;
  return ms;
}

// Each window's first cell on the screen for a mask offset: the cell of the level's leftmost
// (topmost) ray, kept inside the screen's cells.
std::array<int, 2> window_origin(const LevelWindow& w, int gaze_x, int gaze_y, int screen_w, int screen_h) {
  const int s = 1 << w.level;
  const int ox = std::clamp(floor_div(gaze_x + w.ext_x0, s), 0, screen_cells(screen_w, w.level) - w.cells_w);
  const int oy = std::clamp(floor_div(gaze_y + w.ext_y0, s), 0, screen_cells(screen_h, w.level) - w.cells_h);
  return {ox, oy};
}

}  // namespace

Result<LevelLayout> LevelLayout::create(const stippling::SamplingMask& mask, const LevelLayoutOptions& o) {
  if (o.max_level < 0 || o.max_level > 6) return Error{"level layout: max_level " + std::to_string(o.max_level) + " (0..6)"};
  if (o.density_block < 1 || o.density_reach < 0) return Error{"level layout: density_block >= 1 and density_reach >= 0"};
  if (mask.ray_count() == 0 || mask.screen_width <= 0 || mask.screen_height <= 0) return Error{"level layout: empty mask"};
  LevelLayout l;
  l.mask_ = &mask;
  const int B = o.density_block;
  const int bw = (mask.mask_width + B - 1) / B, bh = (mask.mask_height + B - 1) / B;
  std::vector<int> count(static_cast<std::size_t>(bw) * bh, 0);
  auto block_of = [&](std::size_t i) {
    const int mx = static_cast<int>(std::floor(mask.ray_x[i])), my = static_cast<int>(std::floor(mask.ray_y[i]));
    return std::array<int, 2>{std::clamp(mx / B, 0, bw - 1), std::clamp(my / B, 0, bh - 1)};
  };
  for (std::size_t i = 0; i < mask.ray_count(); ++i) {
    auto b = block_of(i);
    ++count[static_cast<std::size_t>(b[1]) * bw + b[0]];
  }
  // Summed-area table for the window counts.
  std::vector<long> sat(static_cast<std::size_t>(bw + 1) * (bh + 1), 0);
  for (int y = 0; y < bh; ++y)
    for (int x = 0; x < bw; ++x)
      sat[static_cast<std::size_t>(y + 1) * (bw + 1) + x + 1] = count[static_cast<std::size_t>(y) * bw + x] +
                                                                 sat[static_cast<std::size_t>(y) * (bw + 1) + x + 1] +
                                                                 sat[static_cast<std::size_t>(y + 1) * (bw + 1) + x] -
                                                                 sat[static_cast<std::size_t>(y) * (bw + 1) + x];
  const int R = o.density_reach;
  l.level_.resize(mask.ray_count());
  std::vector<std::array<int, 4>> ext(static_cast<std::size_t>(o.max_level) + 1, {1 << 30, 1 << 30, -(1 << 30), -(1 << 30)});
  for (std::size_t i = 0; i < mask.ray_count(); ++i) {
    auto b = block_of(i);
    const int x0 = std::max(0, b[0] - R), x1 = std::min(bw, b[0] + R + 1);
    const int y0 = std::max(0, b[1] - R), y1 = std::min(bh, b[1] + R + 1);
    const long n = sat[static_cast<std::size_t>(y1) * (bw + 1) + x1] - sat[static_cast<std::size_t>(y0) * (bw + 1) + x1] -
                   sat[static_cast<std::size_t>(y1) * (bw + 1) + x0] + sat[static_cast<std::size_t>(y0) * (bw + 1) + x0];
    const double area = static_cast<double>(x1 - x0) * (y1 - y0) * B * B;
    const double rho = static_cast<double>(std::max<long>(1, n)) / area;
    const int level = std::clamp(static_cast<int>(std::floor(0.5 * std::log2(1.0 / rho) + o.bias)), 0, o.max_level);
    l.level_[i] = static_cast<std::uint8_t>(level);
    const int ox = static_cast<int>(std::floor(mask.ray_x[i])) - mask.screen_width;
    const int oy = static_cast<int>(std::floor(mask.ray_y[i])) - mask.screen_height;
    auto& e = ext[static_cast<std::size_t>(level)];
    e = {std::min(e[0], ox), std::min(e[1], oy), std::max(e[2], ox), std::max(e[3], oy)};
  }
  for (int L = 0; L <= o.max_level; ++L) {
    const auto& e = ext[static_cast<std::size_t>(L)];
    if (e[2] < e[0]) continue;  // no ray of this level
    LevelWindow w;
    w.level = L;
    w.ext_x0 = e[0];
    w.ext_y0 = e[1];
    w.cells_w = std::min((e[2] - e[0]) / (1 << L) + 2, screen_cells(mask.screen_width, L));
    w.cells_h = std::min((e[3] - e[1]) / (1 << L) + 2, screen_cells(mask.screen_height, L));
    l.windows_.push_back(w);
  }
  // Shelves, tallest first, as wide as the widest window.
  std::vector<std::size_t> order(l.windows_.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return l.windows_[a].cells_h > l.windows_[b].cells_h; });
  int width = 16;
  for (const auto& w : l.windows_) width = std::max(width, round16(w.cells_w));
  int x = 0, y = 0, shelf = 0;
  for (std::size_t k : order) {
    auto& w = l.windows_[k];
    if (x + round16(w.cells_w) > width) {
      y += shelf;
      x = 0;
      shelf = 0;
    }
    w.pic_x = x;
    w.pic_y = y;
    x += round16(w.cells_w);
    shelf = std::max(shelf, round16(w.cells_h));
  }
  l.pic_w_ = width;
  l.pic_h_ = std::max(16, y + shelf);
  return l;
}

LevelAssignment LevelLayout::assign(int gaze_x, int gaze_y) const {
  const auto& m = *mask_;
  LevelAssignment a;
  a.gaze_x = gaze_x;
  a.gaze_y = gaze_y;
  std::vector<int> window_of_level(8, -1);
  for (std::size_t k = 0; k < windows_.size(); ++k) {
    window_of_level[static_cast<std::size_t>(windows_[k].level)] = static_cast<int>(k);
    a.origin.push_back(window_origin(windows_[k], gaze_x, gaze_y, m.screen_width, m.screen_height));
  }
  a.rays = stippling::rays_on_screen(m, gaze_x, gaze_y);
  const auto& on = a.rays;
  a.pixel.resize(on.size());
  std::vector<std::uint8_t> used(static_cast<std::size_t>(pic_w_) * pic_h_, 0);
  for (std::size_t k = 0; k < on.size(); ++k) {
    const std::uint32_t i = on[k];
    const int sx = static_cast<int>(std::floor(m.ray_x[i])) + gaze_x - m.screen_width;
    const int sy = static_cast<int>(std::floor(m.ray_y[i])) + gaze_y - m.screen_height;
    const int w = window_of_level[level_[i]];
    const auto& win = windows_[static_cast<std::size_t>(w)];
    const auto& org = a.origin[static_cast<std::size_t>(w)];
    const int px = win.pic_x + (sx >> win.level) - org[0], py = win.pic_y + (sy >> win.level) - org[1];
    const std::uint32_t p = static_cast<std::uint32_t>(py) * static_cast<std::uint32_t>(pic_w_) + static_cast<std::uint32_t>(px);
    a.pixel[k] = p;
    if (used[p]) ++a.shared;
    used[p] = 1;
  }
  return a;
}

int LevelLayout::window_at(int x, int y) const {
  for (std::size_t k = 0; k < windows_.size(); ++k) {
    const auto& w = windows_[k];
    if (x >= w.pic_x && y >= w.pic_y && x < w.pic_x + w.cells_w && y < w.pic_y + w.cells_h) return static_cast<int>(k);
  }
  return -1;
}

std::optional<std::array<double, 3>> LevelLayout::screen_of(const LevelAssignment& a, int x, int y) const {
  const int k = window_at(x, y);
  if (k < 0) return std::nullopt;
  const auto& w = windows_[static_cast<std::size_t>(k)];
  const auto& org = a.origin[static_cast<std::size_t>(k)];
  const double s = 1 << w.level;
  return std::array<double, 3>{(org[0] + x - w.pic_x + 0.5) * s, (org[1] + y - w.pic_y + 0.5) * s, s};
}

namespace {

// A written cell's mean in 8.8 fixed point (n rays, their sum of one channel), rounded half up;
// 0 for an empty cell. Most cells hold one ray or none: no division for them.
std::uint32_t mean_8_8(std::uint32_t sum, std::uint32_t n) {
  if (n > 1) [[unlikely]]
    return static_cast<std::uint32_t>((static_cast<std::uint64_t>(sum) * 256 + n / 2) / n);
  return sum << 8;
}

// floor(x / w) for w in 0..4 without a division (0 for w = 0): x * 0xAAAAAAAB >> 33 is x / 3
// for every 32-bit x.
std::uint32_t div_upto4(std::uint32_t x, std::uint32_t w) {
  static constexpr std::uint64_t kMul[5] = {0, 1, 1, 0xAAAAAAABull, 1};
  static constexpr int kShift[5] = {0, 0, 1, 33, 2};
  return static_cast<std::uint32_t>((x * kMul[w]) >> kShift[w]);
}

// floor(x / w) for x < 2^40, 0 < w < 2^20, as a double division: the quotient's rounding
// cannot cross an integer (the exact quotient is an integer or at least 1/w from one, and
// its ulp is far below that), so it is exact, and cheaper than a 64-bit integer division.
std::uint32_t div_exact(std::uint64_t x, std::uint64_t w) {
  return static_cast<std::uint32_t>(static_cast<double>(x) / static_cast<double>(w));
}

// The push's source for fine column (or row) x of a level from a coarser one of `coarse` cells:
// the bilinear position (x + 0.5) / 2 - 0.5 in quarters, clamped into the coarser level, as
// {first cell, weight of the next one in quarters (0, 1 or 3), the next cell}.
std::array<int, 3> push_source(int x, int coarse) {
  const int f = std::clamp(2 * x - 1, 0, 4 * (coarse - 1));
  const int x0 = f >> 2;
  return {x0, f & 3, std::min(x0 + 1, coarse - 1)};
}

// One window's tile of fill_level_picture (tiles are disjoint). Written and empty cells are
// mixed at random in a stippled mask, so the loops select rather than branch on them.
void fill_window_fixed(const LevelLayout& layout, const LevelWindow& win, std::span<const std::uint32_t> sum,
                       std::span<const std::uint16_t> count, ImageRGBA8& pic, LevelFillScratch& s) {
  const int PW = layout.picture_width();
  const int tw = round16(win.cells_w), th = round16(win.cells_h);
  std::size_t n_levels = 0;
  auto level = [&](int w, int h) -> LevelFillScratch::Level& {
    if (s.levels.size() <= n_levels) s.levels.emplace_back();
    auto& lv = s.levels[n_levels++];
    lv.w = w;
    lv.h = h;
    lv.c.resize(static_cast<std::size_t>(w) * h * 3);
    lv.wt.resize(static_cast<std::size_t>(w) * h);
    return lv;
  };
  // Pull, first halving: from the picture's cells (the tile is a multiple of 16, so every
  // coarser cell has four), each written cell counting once with its mean.
  {
    auto& up = level(tw / 2, th / 2);
    for (int uy = 0; uy < up.h; ++uy) {
      const std::size_t row0 = static_cast<std::size_t>(win.pic_y + 2 * uy) * PW + win.pic_x;
      for (int ux = 0; ux < up.w; ++ux) {
        std::uint32_t w = 0, c0 = 0, c1 = 0, c2 = 0;
        const std::size_t first = row0 + 2 * static_cast<std::size_t>(ux);
        const std::size_t cells[4] = {first, first + 1, first + PW, first + PW + 1};
        for (const std::size_t p : cells) {
          const std::uint32_t n = count[p];
          w += n != 0 ? 1u : 0u;
          if (n > 1) [[unlikely]] {
            c0 += mean_8_8(sum[p * 3 + 0], n);
            c1 += mean_8_8(sum[p * 3 + 1], n);
            c2 += mean_8_8(sum[p * 3 + 2], n);
          } else {  // one ray's colour, or 0 for none
            c0 += sum[p * 3 + 0] << 8;
            c1 += sum[p * 3 + 1] << 8;
            c2 += sum[p * 3 + 2] << 8;
          }
        }
        const std::size_t u = static_cast<std::size_t>(uy) * up.w + ux;
        up.wt[u] = w;
        up.c[u * 3 + 0] = static_cast<std::uint16_t>(div_upto4(c0 + w / 2, w));
        up.c[u * 3 + 1] = static_cast<std::uint16_t>(div_upto4(c1 + w / 2, w));
        up.c[u * 3 + 2] = static_cast<std::uint16_t>(div_upto4(c2 + w / 2, w));
      }
    }
  }
  // Further halvings: each coarser cell the mean of its finer cells weighted by their written cells.
  while (s.levels[n_levels - 1].w > 1 || s.levels[n_levels - 1].h > 1) {
    const int lw = s.levels[n_levels - 1].w, lh = s.levels[n_levels - 1].h;
    auto& up = level((lw + 1) / 2, (lh + 1) / 2);
    const auto& lo = s.levels[n_levels - 2];  // after level(): emplace_back may move the levels
    for (int uy = 0; uy < up.h; ++uy)
      for (int ux = 0; ux < up.w; ++ux) {
        std::uint64_t w = 0, c0 = 0, c1 = 0, c2 = 0;
        for (int y = 2 * uy; y < std::min(2 * uy + 2, lh); ++y)
          for (int x = 2 * ux; x < std::min(2 * ux + 2, lw); ++x) {
            const std::size_t q = static_cast<std::size_t>(y) * lw + x;
            const std::uint64_t lwt = lo.wt[q];
            w += lwt;
            c0 += lwt * lo.c[q * 3 + 0];
            c1 += lwt * lo.c[q * 3 + 1];
            c2 += lwt * lo.c[q * 3 + 2];
          }
        const std::size_t u = static_cast<std::size_t>(uy) * up.w + ux;
        up.wt[u] = static_cast<std::uint32_t>(w);
        if (w == 0) continue;
        up.c[u * 3 + 0] = static_cast<std::uint16_t>(div_exact(c0 + w / 2, w));
        up.c[u * 3 + 1] = static_cast<std::uint16_t>(div_exact(c1 + w / 2, w));
        up.c[u * 3 + 2] = static_cast<std::uint16_t>(div_exact(c2 + w / 2, w));
      }
  }
  auto& top = s.levels[n_levels - 1];
  if (top.wt[0] == 0) std::fill(top.c.begin(), top.c.end(), std::uint16_t{128 << 8});
  // Push: each empty cell of a level from the coarser one, rows blended first (s.row), then
  // columns; quarters in both, so the 16ths round once per level.
  auto push_cols = [&](int fine_w, int coarse_w) {
    s.cols.resize(static_cast<std::size_t>(fine_w));
    for (int x = 0; x < fine_w; ++x) {
      const auto [x0, wx1, x1] = push_source(x, coarse_w);
      s.cols[static_cast<std::size_t>(x)] = {static_cast<std::uint32_t>(x0) * 3, static_cast<std::uint32_t>(wx1),
                                             static_cast<std::uint32_t>(x1) * 3};
    }
  };
  auto push_row = [&](const LevelFillScratch::Level& up, int y) {
    const auto [y0, wy1, y1] = push_source(y, up.h);
    const std::uint32_t wy0 = 4u - static_cast<std::uint32_t>(wy1);
    const std::uint16_t* r0 = up.c.data() + static_cast<std::size_t>(y0) * up.w * 3;
    const std::uint16_t* r1 = up.c.data() + static_cast<std::size_t>(y1) * up.w * 3;
    s.row.resize(static_cast<std::size_t>(up.w) * 3);
    for (std::size_t i = 0; i < s.row.size(); ++i) s.row[i] = wy0 * r0[i] + static_cast<std::uint32_t>(wy1) * r1[i];
  };
  auto blend = [&](int x, int c) {
    const auto& col = s.cols[static_cast<std::size_t>(x)];
    return ((4u - col[1]) * s.row[col[0] + static_cast<std::uint32_t>(c)] + col[1] * s.row[col[2] + static_cast<std::uint32_t>(c)] + 8u) >> 4;
  };
  for (int n = static_cast<int>(n_levels) - 2; n >= 0; --n) {
    auto& lo = s.levels[static_cast<std::size_t>(n)];
    const auto& up = s.levels[static_cast<std::size_t>(n) + 1];
    push_cols(lo.w, up.w);
    for (int y = 0; y < lo.h; ++y) {
      push_row(up, y);
      for (int x = 0; x < lo.w; ++x) {
        const std::size_t q = static_cast<std::size_t>(y) * lo.w + x;
        const bool written = lo.wt[q] > 0;
        for (int c = 0; c < 3; ++c) {
          const std::uint32_t b = blend(x, c);
          lo.c[q * 3 + c] = written ? lo.c[q * 3 + c] : static_cast<std::uint16_t>(b);
        }
      }
    }
  }
  // The tile's cells: written ones their mean rounded half up, empty ones the push from the
  // first halving.
  const auto& up = s.levels.front();
  const int cw = up.w;  // tw / 2: fine column 2i blends coarse i - 1 and i (1:3), 2i + 1 coarse i and i + 1 (3:1)
  s.fine.resize(static_cast<std::size_t>(tw) * 3);
  for (int y = 0; y < th; ++y) {
    push_row(up, y);
    const std::uint32_t* t = s.row.data();
    std::uint8_t* f = s.fine.data();
    auto out = [](std::uint32_t sixteenths) { return static_cast<std::uint8_t>((((sixteenths + 8u) >> 4) + 128u) >> 8); };
    for (int i = 0; i < cw; ++i) {
      const std::size_t l = static_cast<std::size_t>(i > 0 ? i - 1 : 0) * 3, m = static_cast<std::size_t>(i) * 3,
                        r = static_cast<std::size_t>(i + 1 < cw ? i + 1 : i) * 3;
      for (int c = 0; c < 3; ++c) {
        f[(2 * static_cast<std::size_t>(i)) * 3 + c] = out(t[l + c] + 3 * t[m + c]);
        f[(2 * static_cast<std::size_t>(i) + 1) * 3 + c] = out(3 * t[m + c] + t[r + c]);
      }
    }
    const std::size_t row = static_cast<std::size_t>(win.pic_y + y) * PW + win.pic_x;
    std::uint8_t* px = pic.pixels.data() + row * 4;
    const std::uint32_t* sm = sum.data() + row * 3;
    const std::uint16_t* cn = count.data() + row;
    for (int x = 0; x < tw; ++x) {
      const std::uint32_t n = cn[x];
      for (int c = 0; c < 3; ++c) px[x * 4 + c] = n != 0 ? static_cast<std::uint8_t>(sm[x * 3 + c]) : f[x * 3 + c];
      px[x * 4 + 3] = 255;
      if (n > 1) [[unlikely]]
        for (int c = 0; c < 3; ++c) px[x * 4 + c] = static_cast<std::uint8_t>((2 * sm[x * 3 + c] + n) / (2 * n));
    }
  }
}

}  // namespace

void fill_level_picture(const LevelLayout& layout, std::span<const std::uint32_t> sum, std::span<const std::uint16_t> count,
                        ImageRGBA8& pic, LevelFillScratch& s, bool outside_too) {
  const int PW = layout.picture_width(), PH = layout.picture_height();
  if (pic.width != PW || pic.height != PH) pic = ImageRGBA8(PW, PH);
  if (outside_too) {
    std::vector<std::uint8_t> inside(static_cast<std::size_t>(PW) * PH, 0);
    for (const auto& win : layout.windows())
      for (int y = 0; y < round16(win.cells_h); ++y)
        std::fill_n(inside.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(win.pic_y + y) * PW + win.pic_x),
                    round16(win.cells_w), std::uint8_t{1});
    for (std::size_t p = 0; p < inside.size(); ++p)
      if (!inside[p]) {
        std::uint8_t* px = pic.pixels.data() + p * 4;
        px[0] = px[1] = px[2] = 128;
        px[3] = 255;
      }
  }
  for (const auto& win : layout.windows()) fill_window_fixed(layout, win, sum, count, pic, s);
}

std::array<double, 2> MaskHold::apply(double gx, double gy, bool saccade) {
  if (!have_ || saccade || std::hypot(gx - x_, gy - y_) > hold_px_) {
    x_ = gx;
    y_ = gy;
    have_ = true;
  }
  return {x_, y_};
}

LevelSamplesCoder::LevelSamplesCoder(LevelLayout layout, const stippling::SamplingMask& mask, foveation::QpMapParams ramp,
                                     LevelCoderOptions o, encoder::H264Encoder enc, encoder::H264Decoder dec)
    : layout_(std::move(layout)), mask_(&mask), ramp_(ramp), o_(std::move(o)), enc_(std::move(enc)), dec_(std::move(dec)) {
  pic_ = ImageRGBA8(layout_.picture_width(), layout_.picture_height());
  // The packing's and the fill's storage written once now, at set-up: the first frame's pages
  // would otherwise fault in on its gaze-to-photon path (about 20 ms of the first frame's
  // packing and fill on this machine's VM). The picture's pixels outside every tile are painted
  // here once (nothing writes them again); encode() writes every pixel of the tiles.
  const std::size_t cells = static_cast<std::size_t>(layout_.picture_width()) * layout_.picture_height();
  sum_.assign(cells * 3, 0);
  count_.assign(cells, 0);
  fill_level_picture(layout_, sum_, count_, pic_, fill_scratch_, true);
}

Result<LevelSamplesCoder> LevelSamplesCoder::create(const stippling::SamplingMask& mask, const foveation::QpMapParams& ramp_shape,
                                                    const LevelCoderOptions& o) {
  if (o.best_qp < 0 || o.worst_qp < o.best_qp || o.worst_qp > 51) return Error{"levels coder: QPs 0 <= best <= worst <= 51"};
  if (!(o.region_deg > 0)) return Error{"levels coder: region_deg > 0"};
  auto layout = LevelLayout::create(mask, o.layout);
  if (!layout) return layout.error();
  encoder::EncoderConfig ec;
  ec.width = layout->picture_width();
  ec.height = layout->picture_height();
  ec.base_qp = o.worst_qp;
  ec.threads = 1;
  ec.preset = o.preset;
  ec.keyframe_interval = o.keyframe_interval;
  ec.slice_max_size = o.slice_max_size;
  auto enc = encoder::H264Encoder::create(ec);
  if (!enc) return enc.error();
  auto dec = encoder::H264Decoder::create();
  if (!dec) return dec.error();
  foveation::QpMapParams ramp = ramp_shape;
  ramp.best_qp = o.best_qp;
  ramp.worst_qp = o.worst_qp;
  return LevelSamplesCoder(std::move(*layout), mask, ramp, o, std::move(*enc), std::move(*dec));
}

void LevelSamplesCoder::request_keyframe() { enc_->request_keyframe(); }

const LevelAssignment& LevelSamplesCoder::assignment(int gaze_x, int gaze_y) {
  if (!assigned_ || assigned_->gaze_x != gaze_x || assigned_->gaze_y != gaze_y) assigned_ = layout_.assign(gaze_x, gaze_y);
  return *assigned_;
}

Result<encoder::EncodedFrame> LevelSamplesCoder::encode(std::span<const std::uint32_t> cast, int gaze_x, int gaze_y, double tx,
                                                        double ty) {
  stages_ = {};
  auto t = std::chrono::steady_clock::now();
  const auto& a = assignment(gaze_x, gaze_y);
  stages_.assign_ms = lap(t);
  if (a.pixel.size() != cast.size())
    return Error{"levels coder: " + std::to_string(cast.size()) + " cast colours for " + std::to_string(a.pixel.size()) +
                 " rays on screen at mask offset (" + std::to_string(gaze_x) + ", " + std::to_string(gaze_y) + ")"};
  last_shared_ = a.shared;
  const int PW = layout_.picture_width(), PH = layout_.picture_height();
  // sum_ and count_ are zero here (set-up, and each encode clears the cells it wrote).
  for (std::size_t k = 0; k < cast.size(); ++k) {
    const std::uint32_t p = a.pixel[k], c = cast[k];
    sum_[p * 3 + 0] += c & 0xff;
    sum_[p * 3 + 1] += (c >> 8) & 0xff;
    sum_[p * 3 + 2] += (c >> 16) & 0xff;
    ++count_[p];
  }
  stages_.pack_ms = lap(t);
  fill_level_picture(layout_, sum_, count_, pic_, fill_scratch_, false);
  for (const std::uint32_t p : a.pixel) {
    sum_[p * 3 + 0] = sum_[p * 3 + 1] = sum_[p * 3 + 2] = 0;
    count_[p] = 0;
  }
  stages_.fill_ms = lap(t);
  // QP per macroblock: the ramp at the macroblock's screen point nearest the true gaze, lowered
  // per level; macroblocks outside every window are flat grey at the worst QP.
  foveation::QpMap qp;
  qp.mb_width = PW / 16;
  qp.mb_height = PH / 16;
  qp.qp.assign(static_cast<std::size_t>(qp.mb_width) * qp.mb_height, static_cast<std::int8_t>(o_.worst_qp));
  const double region_px = o_.region_deg * mask_->view.display.pixels_per_degree();
  for (int my = 0; my < qp.mb_height; ++my)
    for (int mx = 0; mx < qp.mb_width; ++mx) {
      const int k = layout_.window_at(mx * 16, my * 16);
      if (k < 0) continue;
      const auto& w = layout_.windows()[static_cast<std::size_t>(k)];
      const auto& org = a.origin[static_cast<std::size_t>(k)];
      const double s = 1 << w.level;
      const double x0 = (org[0] + mx * 16 - w.pic_x) * s, y0 = (org[1] + my * 16 - w.pic_y) * s;
      const double dx = std::max({x0 - tx, 0.0, tx - (x0 + 16 * s)}), dy = std::max({y0 - ty, 0.0, ty - (y0 + 16 * s)});
      const int q = foveation::qp_at_normalised_distance(ramp_, std::hypot(dx, dy) / region_px);
      qp.qp[static_cast<std::size_t>(my) * qp.mb_width + mx] = static_cast<std::int8_t>(
          std::clamp(static_cast<int>(std::lround(q - o_.level_qp_step * w.level)), o_.best_qp, o_.worst_qp));
    }
  stages_.convert_ms = lap(t);
  auto coded = enc_->encode(encoder::RgbaView::of(pic_), &qp);
  stages_.x264_ms = lap(t);
  return coded;
}

Result<std::vector<std::uint32_t>> LevelSamplesCoder::decode(std::span<const std::uint8_t> annex_b, int gaze_x, int gaze_y,
                                                             std::uint32_t not_cast) {
  stages_ = {};
  auto t = std::chrono::steady_clock::now();
  auto pics = dec_->decode(annex_b.data(), annex_b.size());
  stages_.x264_ms = lap(t);
  if (!pics) return pics.error();
  if (pics->empty()) return Error{"levels coder: the access unit completed no picture"};
  last_damaged_ = pics->back().damaged;
  const auto& pic = pics->back().picture;
  if (pic.width != layout_.picture_width() || pic.height != layout_.picture_height())
    return Error{"levels coder: decoded picture " + std::to_string(pic.width) + "x" + std::to_string(pic.height) + ", layout " +
                 std::to_string(layout_.picture_width()) + "x" + std::to_string(layout_.picture_height())};
  auto rgba = encoder::yuv420_to_rgba(pic.view());
  if (!rgba) return rgba.error();
  stages_.convert_ms = lap(t);
  const auto& a = assignment(gaze_x, gaze_y);
  stages_.assign_ms = lap(t);
  const auto& on = a.rays;
  std::vector<std::uint32_t> out(mask_->ray_count(), not_cast);
  for (std::size_t k = 0; k < on.size(); ++k) {
    const std::uint8_t* px = rgba->pixels.data() + static_cast<std::size_t>(a.pixel[k]) * 4;
    std::uint32_t c = px[0] | (px[1] << 8) | (px[2] << 16) | (0xffu << 24);
    if (c == not_cast) c ^= 1u;
    out[on[k]] = c;
  }
  stages_.pack_ms = lap(t);
  return out;
}

Result<LevelFrame> LevelSamplesCoder::decode_frame(const ReceivedFrame& f, const ImageRGBA8* previous) {
  if (f.info.coder != SamplesCoder::x264_levels)
    return Error{std::string("levels coder: a ") + to_string(f.info.coder) + " frame is not an x264-levels frame"};
  LevelFrame out;
  if (!f.complete) need_idr_ = true;
  else if (!need_idr_ || annex_b_has_idr(f.bitstream)) {
    if (auto c = decode(f.bitstream, f.info.gaze_x, f.info.gaze_y, renderer::kSampleNotCast)) {
      out.mask_colours = std::move(c).value();
      out.decoded = true;
      out.damaged = last_damaged_;
      need_idr_ = last_damaged_;
      return out;
    }
    need_idr_ = true;
  }
  // Not decoded: the previous picture stays under every cast ray.
  const auto on = stippling::rays_on_screen(*mask_, f.info.gaze_x, f.info.gaze_y);
  const std::vector<std::uint32_t> none(on.size(), renderer::kSampleNotCast);
  const std::vector<std::uint8_t> missing(on.size(), 0);
  out.mask_colours = renderer::mask_order_samples(*mask_, f.info.gaze_x, f.info.gaze_y, none, missing, previous);
  out.damaged = true;
  return out;
}

}  // namespace gazecast::client
