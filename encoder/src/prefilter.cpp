#include "gazecast/encoder/prefilter.hpp"

#include <algorithm>
#include <cmath>
#include <atomic>
#include <thread>

namespace gazecast::encoder {

float BlurMap::max_level() const {
  float m = 0;
  for (float l : level) m = std::max(m, l);
  return m;
}

BlurMap blur_map(const foveation::DetailMap& detail, const PrefilterParams& p) {
  BlurMap m;
  m.mb_width = detail.mb_width;
  m.mb_height = detail.mb_height;
  m.level.resize(detail.detail_px.size());
  for (std::size_t i = 0; i < detail.detail_px.size(); ++i) {
    const double d = detail.detail_px[i];
    const double l = std::isfinite(d) ? std::log2(std::max(1.0, d)) - p.level_offset : p.max_level;
    m.level[i] = static_cast<float>(std::clamp(l, 0.0, static_cast<double>(p.max_level)));
  }
  return m;
}

namespace {

// Mirror at the edges (..., 2, 1, 0, 1, 2, ...): a pattern's phase survives at the border.
int reflect(int x, int n) {
  if (x < 0) x = -x;
  if (x >= n) x = 2 * (n - 1) - x;
  return std::clamp(x, 0, n - 1);
}

// One reduction: the binomial [1 4 6 4 1] / 16 in both directions (edges mirrored), every second
// sample kept. Vertical pass first (whole rows, the even ones only), then the horizontal one on
// half as many rows; `tmp` holds the vertical pass (dh rows of sw).
// The vertical pass of an 8-bit plane: integer sums (at most 16 x 255), eight lanes per SSE2
// instruction; the horizontal pass then divides by 256 at once.
void vertical_u8(const std::uint8_t* src, std::ptrdiff_t stride, int sw, int sh, int dh, std::vector<std::uint16_t>& tmp) {
  tmp.resize(static_cast<std::size_t>(dh) * sw);
  for (int j = 0; j < dh; ++j) {
    const std::uint8_t* r[5];
    for (int d = -2; d <= 2; ++d) r[d + 2] = src + static_cast<std::ptrdiff_t>(reflect(2 * j + d, sh)) * stride;
    const std::uint8_t* __restrict r0 = r[0];
    const std::uint8_t* __restrict r1 = r[1];
    const std::uint8_t* __restrict r2 = r[2];
    const std::uint8_t* __restrict r3 = r[3];
    const std::uint8_t* __restrict r4 = r[4];
    std::uint16_t* __restrict t = tmp.data() + static_cast<std::size_t>(j) * sw;
    for (int x = 0; x < sw; ++x)
      t[x] = static_cast<std::uint16_t>(r0[x] + r4[x] + 4 * (r1[x] + r3[x]) + 6 * r2[x]);
  }
}

template <class T>
void horizontal(const T* tmp, int sw, float* dst, int dw, int dh, float norm) {
  for (int j = 0; j < dh; ++j) {
    const T* __restrict t = tmp + static_cast<std::size_t>(j) * sw;
    float* __restrict o = dst + static_cast<std::size_t>(j) * dw;
    auto edge = [&](int i) {
      const int x = 2 * i;
      return static_cast<float>(t[reflect(x - 2, sw)] + t[reflect(x + 2, sw)] + 4 * (t[reflect(x - 1, sw)] + t[reflect(x + 1, sw)]) +
                                6 * t[reflect(x, sw)]) *
             norm;
    };
    const int lo = std::min(dw, 1), hi = std::max(lo, std::min(dw, (sw - 3) / 2 + 1));  // 2i - 2 >= 0, 2i + 2 < sw
    for (int i = 0; i < lo; ++i) o[i] = edge(i);
    for (int i = lo; i < hi; ++i)
      o[i] = static_cast<float>(t[2 * i - 2] + t[2 * i + 2] + 4 * (t[2 * i - 1] + t[2 * i + 1]) + 6 * t[2 * i]) * norm;
    for (int i = hi; i < dw; ++i) o[i] = edge(i);
  }
}

template <class T>
void reduce(const T* src, std::ptrdiff_t stride, int sw, int sh, float* dst, int dw, int dh, std::vector<float>& tmp) {
  tmp.resize(static_cast<std::size_t>(dh) * sw);
  for (int j = 0; j < dh; ++j) {
    const T* r[5];
    for (int d = -2; d <= 2; ++d) r[d + 2] = src + static_cast<std::ptrdiff_t>(reflect(2 * j + d, sh)) * stride;
    const T* __restrict r0 = r[0];
    const T* __restrict r1 = r[1];
    const T* __restrict r2 = r[2];
    const T* __restrict r3 = r[3];
    const T* __restrict r4 = r[4];
    float* __restrict t = tmp.data() + static_cast<std::size_t>(j) * sw;
    for (int x = 0; x < sw; ++x)
      t[x] = (static_cast<float>(r0[x]) + static_cast<float>(r4[x]) + 4.0f * (static_cast<float>(r1[x]) + static_cast<float>(r3[x])) +
              6.0f * static_cast<float>(r2[x])) *
             (1.0f / 16.0f);
  }
  horizontal(tmp.data(), sw, dst, dw, dh, 1.0f / 16.0f);
}

// Linear expansion of one row of a level to twice its width: a reduction keeps the even
// samples, so output 2m is input m and output 2m + 1 the mean of m and m + 1 (edge clamped);
// a linear ramp comes back exactly.
void expand_row(const float* __restrict r, int n, float* __restrict out, int w) {
  const int pairs = std::min(n - 1, w / 2);
  for (int m = 0; m < pairs; ++m) {
    out[2 * m] = r[m];
    out[2 * m + 1] = 0.5f * (r[m] + r[m + 1]);
  }
  for (int i = 2 * pairs; i < w; ++i) {
    const int m = std::min(i >> 1, n - 1);
    out[i] = (i & 1) ? 0.5f * (r[m] + r[std::min(m + 1, n - 1)]) : r[m];
  }
}

// The same expansion rounded into an 8-bit row: what expand_row then a copy with + 0.5 would
// write, without the float row between them (a fully blurred row of the plane).
void expand_row_u8(const float* __restrict r, int n, std::uint8_t* __restrict out, int w) {
  const int pairs = std::min(n - 1, w / 2);
  for (int m = 0; m < pairs; ++m) {
    out[2 * m] = static_cast<std::uint8_t>(r[m] + 0.5f);
    out[2 * m + 1] = static_cast<std::uint8_t>(0.5f * (r[m] + r[m + 1]) + 0.5f);
  }
  for (int i = 2 * pairs; i < w; ++i) {
    const int m = std::min(i >> 1, n - 1);
    out[i] = static_cast<std::uint8_t>(((i & 1) ? 0.5f * (r[m] + r[std::min(m + 1, n - 1)]) : r[m]) + 0.5f);
  }
}

}  // namespace

bool Prefilter::prepare(Workspace& ws, const std::uint8_t* data, std::ptrdiff_t stride, int width, int height,
                        const BlurMap& map, int shift) {
  ws.active = false;
  if (width <= 0 || height <= 0 || map.mb_width <= 0 || map.mb_height <= 0) return false;
  const float top = map.max_level() - static_cast<float>(shift);
  if (top <= 0) return false;  // nothing to remove: the plane stays as it is
  int levels = static_cast<int>(std::ceil(top));
  std::vector<int>& w = ws.w;
  std::vector<int>& h = ws.h;
  w.assign(1, width);
  h.assign(1, height);
  while (static_cast<int>(w.size()) <= levels) {
    if (w.back() == 1 && h.back() == 1) break;
    w.push_back((w.back() + 1) / 2);
    h.push_back((h.back() + 1) / 2);
  }
  levels = static_cast<int>(w.size()) - 1;
  if (levels <= 0) return false;
  ws.levels.resize(static_cast<std::size_t>(levels) + 1);
  for (int k = 1; k <= levels; ++k) ws.levels[k].resize(static_cast<std::size_t>(w[k]) * h[k]);

  // Corner levels (the least of the macroblocks sharing a corner), shifted to this plane.
  const int mbw = map.mb_width, mbh = map.mb_height, cw = mbw + 1;
  ws.corners.assign(static_cast<std::size_t>(cw) * (mbh + 1), 0.0f);
  for (int cy = 0; cy <= mbh; ++cy) {
    for (int cx = 0; cx <= mbw; ++cx) {
      float m = 1e30f;
      for (int y = std::max(0, cy - 1); y <= std::min(mbh - 1, cy); ++y)
        for (int x = std::max(0, cx - 1); x <= std::min(mbw - 1, cx); ++x)
          m = std::min(m, map.level[static_cast<std::size_t>(y) * mbw + x]);
      ws.corners[static_cast<std::size_t>(cy) * cw + cx] = m - static_cast<float>(shift);
    }
  }

  // The Gaussian pyramid.
  vertical_u8(data, stride, w[0], h[0], h[1], ws.tmp16);
  horizontal(ws.tmp16.data(), w[0], ws.levels[1].data(), w[1], h[1], 1.0f / 256.0f);
  for (int k = 1; k < levels; ++k)
    reduce(ws.levels[k].data(), w[k], w[k], h[k], ws.levels[k + 1].data(), w[k + 1], h[k + 1], ws.tmp);
  ws.active = true;
  return true;
}

// Collapse of level k's rows [j0, j1): R_k = G_k + clamp(level - k, 0, 1) (expand(R_k+1) - G_k),
// needing R_k+1 complete. Rows are independent, so two threads may share one level. Within a
// macroblock's span of a row the level is linear in x: spans wholly at 0 are skipped, spans
// wholly at 1 or more take the expansion as it is.
void Prefilter::collapse(Workspace& ws, RowBuffers& buf, std::uint8_t* data, std::ptrdiff_t stride, const BlurMap& map,
                         int mb_px, int k, int j0, int j1) {
  const int mbw = map.mb_width, mbh = map.mb_height, cw = mbw + 1;
  const int wk = ws.w[k], wn = ws.w[k + 1], hn = ws.h[k + 1];
  buf.up.resize(static_cast<std::size_t>(ws.w[0]));
  buf.col.resize(static_cast<std::size_t>(ws.w[0]));
  buf.rc.resize(static_cast<std::size_t>(cw));
  float* rc = buf.rc.data();
  const float inv_mb = 1.0f / static_cast<float>(mb_px);
  const float step = static_cast<float>(1 << k);  // pixel i of level k stands at plane pixel i 2^k
  const float* next = ws.levels[k + 1].data();
  // Level k's samples are written in place (threads sharing a level take distinct rows).
  float* gk_base = k > 0 ? ws.levels[k].data() : nullptr;
  for (int j = j0; j < j1; ++j) {
    const float v = (static_cast<float>(j) * step + 0.5f) * inv_mb;
    const int cy = std::clamp(static_cast<int>(v), 0, mbh - 1);
    const float fy = std::clamp(v - static_cast<float>(cy), 0.0f, 1.0f);
    const float* c0 = ws.corners.data() + static_cast<std::size_t>(cy) * cw;
    const float* c1 = c0 + cw;
    float row_max = -1e30f, row_min = 1e30f;
    for (int x = 0; x < cw; ++x) {
      rc[x] = c0[x] + fy * (c1[x] - c0[x]) - static_cast<float>(k);
      row_max = std::max(row_max, rc[x]);
      row_min = std::min(row_min, rc[x]);
    }
    if (row_max <= 0) continue;  // this row keeps level k as it is
    // A pixel's level lies between its macroblock's two corner levels: at 1 or more everywhere
    // the row is the expansion itself, written straight into the plane or level k.
    const bool whole_row = row_min >= 1;
    // The level above at this row: its row j / 2, or the mean of two for odd j; then across.
    const int m = j >> 1;
    const float* __restrict ra = next + static_cast<std::size_t>(m) * wn;
    const float* __restrict rb = next + static_cast<std::size_t>(std::min(m + 1, hn - 1)) * wn;
    const float* col = ra;  // an even row: the level above's row as it is
    if (j & 1) {
      float* __restrict mean = buf.col.data();
      for (int i = 0; i < wn; ++i) mean[i] = 0.5f * (ra[i] + rb[i]);
      col = mean;
    }
    float* gk = gk_base ? gk_base + static_cast<std::size_t>(j) * wk : nullptr;
    std::uint8_t* g0 = k == 0 ? data + static_cast<std::ptrdiff_t>(j) * stride : nullptr;
    if (whole_row) {
      if (gk) {
        expand_row(col, wn, gk, wk);
      } else {
        expand_row_u8(col, wn, g0, wk);
      }
      continue;
    }
    float* __restrict up = buf.up.data();
    expand_row(col, wn, up, wk);
    for (int c = 0; c < mbw; ++c) {
      // Level-k pixels whose plane position lies in macroblock c.
      const int i0 = std::min(wk, static_cast<int>((static_cast<long>(c) * mb_px + (1L << k) - 1) >> k));
      const int i1 = c + 1 == mbw ? wk : std::min(wk, static_cast<int>((static_cast<long>(c + 1) * mb_px + (1L << k) - 1) >> k));
      if (i0 >= i1) continue;
      const float diff = rc[c + 1] - rc[c];
      const float slope = diff * step * inv_mb;  // per level-k pixel
      const float l0 = rc[c] + ((static_cast<float>(i0) * step + 0.5f) * inv_mb - static_cast<float>(c)) * diff;
      const float l1 = l0 + slope * static_cast<float>(i1 - 1 - i0);
      if (l0 <= 0 && l1 <= 0) continue;  // the fovea: untouched (bit-identical at level 0)
      if (l0 >= 1 && l1 >= 1) {
        if (gk) {
          std::copy(up + i0, up + i1, gk + i0);
        } else {
          for (int i = i0; i < i1; ++i) g0[i] = static_cast<std::uint8_t>(up[i] + 0.5f);
        }
        continue;
      }
      // Weights clamp(l, 0, 1); a weight of 0 leaves the sample exactly as it is.
      if (gk) {
        for (int i = i0; i < i1; ++i) {
          const float wgt = std::clamp(l0 + slope * static_cast<float>(i - i0), 0.0f, 1.0f);
          gk[i] += wgt * (up[i] - gk[i]);
        }
      } else {
        for (int i = i0; i < i1; ++i) {
          const float l = l0 + slope * static_cast<float>(i - i0);
          if (l <= 0) continue;
          const float s0 = static_cast<float>(g0[i]);
          g0[i] = static_cast<std::uint8_t>(s0 + std::min(l, 1.0f) * (up[i] - s0) + 0.5f);
        }
      }
    }
  }
}

void Prefilter::filter(Workspace& ws, std::uint8_t* data, std::ptrdiff_t stride, int width, int height, const BlurMap& map,
                       int mb_px, int shift) {
  if (!prepare(ws, data, stride, width, height, map, shift)) return;
  for (int k = static_cast<int>(ws.w.size()) - 2; k >= 0; --k) collapse(ws, ws.rows, data, stride, map, mb_px, k, 0, ws.h[k]);
}

void Prefilter::apply_plane(std::uint8_t* data, std::ptrdiff_t stride, int width, int height, const BlurMap& map, int mb_px,
                            int level_shift) {
  filter(ws_[0], data, stride, width, height, map, mb_px, level_shift);
}

void Prefilter::apply(std::uint8_t* const planes[3], const int strides[3], int width, int height, const BlurMap& map,
                      int threads) {
  if (map.max_level() <= 0) return;
  const int cw = (width + 1) / 2, ch = (height + 1) / 2;
  auto chroma = [&] {
    filter(ws_[1], planes[1], strides[1], cw, ch, map, 8, 1);
    filter(ws_[2], planes[2], strides[2], cw, ch, map, 8, 1);
  };
  if (threads == 1) {
    filter(ws_[0], planes[0], strides[0], width, height, map, 16, 0);
    chroma();
    return;
  }
  // Two threads, one hand-off: the second builds the luma pyramid and collapses it down to level
  // 1 while this one filters both chroma planes (half a luma plane's work); then both take bands
  // of luma's full-resolution collapse (its largest pass) from a shared row counter, so neither
  // waits long for the other whichever part is slower. The pixels are those of one thread: every
  // row is computed the same way whoever takes it.
  Workspace& ws = ws_[0];
  std::atomic<bool> luma_ready{false}, luma_none{false};
  std::atomic<int> next_row{0};
  constexpr int kBand = 16;
  auto full_resolution_rows = [&](RowBuffers& buf) {
    for (;;) {
      const int j0 = next_row.fetch_add(kBand);
      if (j0 >= height) return;
      collapse(ws, buf, planes[0], strides[0], map, 16, 0, j0, std::min(height, j0 + kBand));
    }
  };
  std::thread other([&] {
    if (!prepare(ws, planes[0], strides[0], width, height, map, 0)) {
      luma_none.store(true);
      luma_ready.store(true);
      luma_ready.notify_one();
      return;
    }
    for (int k = static_cast<int>(ws.w.size()) - 2; k >= 1; --k) collapse(ws, ws.rows, planes[0], strides[0], map, 16, k, 0, ws.h[k]);
    luma_ready.store(true);
    luma_ready.notify_one();
    full_resolution_rows(ws.rows);
  });
  chroma();
  luma_ready.wait(false);
  if (!luma_none.load()) full_resolution_rows(helper_rows_);
  other.join();
}

void Prefilter::apply(Yuv420Image& image, const BlurMap& map, int threads) {
  std::uint8_t* planes[3] = {image.y.data(), image.u.data(), image.v.data()};
  const int strides[3] = {image.width, image.chroma_width(), image.chroma_width()};
  apply(planes, strides, image.width, image.height, map, threads);
}

}  // namespace gazecast::encoder
