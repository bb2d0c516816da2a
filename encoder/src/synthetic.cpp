#include "gazecast/encoder/synthetic.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::encoder {
namespace {

std::uint32_t hash(std::uint32_t x, std::uint32_t y, std::uint32_t seed) {
  std::uint32_t h = x * 0x8da6b343u ^ y * 0xd8163841u ^ seed * 0xcb1ab31fu;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return h;
}

// Periodic value noise: lattice of `cells` cells over the texture, smooth interpolation.
double value_noise(double u, double v, int cells, std::uint32_t seed) {
  double x = u * cells, y = v * cells;
  int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  double fx = x - x0, fy = y - y0;
  auto wrap = [cells](int i) { return static_cast<std::uint32_t>(((i % cells) + cells) % cells); };
  auto val = [&](int i, int j) { return (hash(wrap(i), wrap(j), seed) & 0xffff) / 65535.0; };
  double sx = fx * fx * (3 - 2 * fx), sy = fy * fy * (3 - 2 * fy);
  double a = val(x0, y0) + (val(x0 + 1, y0) - val(x0, y0)) * sx;
  double b = val(x0, y0 + 1) + (val(x0 + 1, y0 + 1) - val(x0, y0 + 1)) * sx;
  return a + (b - a) * sy;
}

}  // namespace

SyntheticScene::SyntheticScene(int texture_size, std::uint32_t seed)
    : size_(std::max(64, texture_size)), rgb_(static_cast<std::size_t>(size_) * size_ * 3) {
  const double two_pi = 6.283185307179586;
  for (int y = 0; y < size_; ++y) {
    for (int x = 0; x < size_; ++x) {
      double u = (x + 0.5) / size_, v = (y + 0.5) / size_;
      double n = 0, amp = 0.5, total = 0;
      for (int o = 0; o < 6; ++o) {
        n += amp * value_noise(u, v, 4 << o, seed + o);
        total += amp;
        amp *= 0.6;
      }
      n /= total;
      // Iso-lines of the noise (like contour plots) and a fine grid of thin lines.
      double iso = std::abs(std::sin(n * 40.0));
      double line = iso < 0.12 ? 0.35 : 1.0;
      if (x % 64 == 0 || y % 64 == 0) line *= 0.5;
      // Rings around a few centres (periodic), glyph-like blocks in some cells.
      double ring = 0.5 + 0.5 * std::sin(two_pi * 24 * std::hypot(u - 0.5, v - 0.5));
      std::uint32_t cell = hash(static_cast<std::uint32_t>(x / 8), static_cast<std::uint32_t>(y / 8), seed + 99);
      bool glyph = (hash(static_cast<std::uint32_t>(x / 128), static_cast<std::uint32_t>(y / 128), seed + 7) & 3) == 0 &&
                   (cell & 1) && ((hash(static_cast<std::uint32_t>(x / 2), static_cast<std::uint32_t>(y / 2), seed) & 3) != 0);
      double r = n * (0.6 + 0.4 * ring), g = n, b = 1.0 - n * (0.7 + 0.3 * ring);
      r *= line;
      g *= line;
      b *= line;
      if (glyph) r = g = b = 0.95;
      std::uint8_t* p = rgb_.data() + (static_cast<std::size_t>(y) * size_ + x) * 3;
      p[0] = static_cast<std::uint8_t>(std::clamp(r * 255.0, 0.0, 255.0));
      p[1] = static_cast<std::uint8_t>(std::clamp(g * 255.0, 0.0, 255.0));
      p[2] = static_cast<std::uint8_t>(std::clamp(b * 255.0, 0.0, 255.0));
    }
  }
}

void SyntheticScene::render(int index, int fps, int width, int height, ImageRGBA8& out, double pan_px_per_s) const {
  if (out.width != width || out.height != height) out = ImageRGBA8(width, height);
  const double t = static_cast<double>(index) / std::max(1, fps);
  // Camera: pans along a slow curve, zooms between 0.8 and 1.25, turns by up to 3 degrees.
  const double zoom = 1.0 + 0.22 * std::sin(0.5 * t);
  const double angle = 0.05 * std::sin(0.3 * t);
  const double cx = pan_px_per_s * t + 0.5 * width, cy = 0.3 * pan_px_per_s * std::sin(0.4 * t) + 0.5 * height;
  const double ca = std::cos(angle) / zoom, sa = std::sin(angle) / zoom;
  const int mask = size_ - 1;
  const bool pow2 = (size_ & mask) == 0;
  auto wrap = [&](int i) { return pow2 ? (i & mask) : ((i % size_) + size_) % size_; };
  for (int y = 0; y < height; ++y) {
    double dy = y - 0.5 * height;
    for (int x = 0; x < width; ++x) {
      double dx = x - 0.5 * width;
      double u = cx + ca * dx - sa * dy, v = cy + sa * dx + ca * dy;
      int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
      double fu = u - u0, fv = v - v0;
      const std::uint8_t* p00 = rgb_.data() + (static_cast<std::size_t>(wrap(v0)) * size_ + wrap(u0)) * 3;
      const std::uint8_t* p10 = rgb_.data() + (static_cast<std::size_t>(wrap(v0)) * size_ + wrap(u0 + 1)) * 3;
      const std::uint8_t* p01 = rgb_.data() + (static_cast<std::size_t>(wrap(v0 + 1)) * size_ + wrap(u0)) * 3;
      const std::uint8_t* p11 = rgb_.data() + (static_cast<std::size_t>(wrap(v0 + 1)) * size_ + wrap(u0 + 1)) * 3;
      std::uint8_t* o = out.at(x, y);
      for (int c = 0; c < 3; ++c) {
        double a = p00[c] + (p10[c] - p00[c]) * fu;
        double b = p01[c] + (p11[c] - p01[c]) * fu;
        o[c] = static_cast<std::uint8_t>(a + (b - a) * fv + 0.5);
      }
      o[3] = 255;
    }
  }
}

}  // namespace gazecast::encoder
