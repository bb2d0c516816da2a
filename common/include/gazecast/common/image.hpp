#pragma once
// 8-bit RGBA images in row-major order, top row first, and PNG I/O for them.
#include <cstdint>
#include <filesystem>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast {

struct ImageRGBA8 {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // width * height * 4

  ImageRGBA8() = default;
  ImageRGBA8(int w, int h) : width(w), height(h), pixels(static_cast<std::size_t>(w) * h * 4, 0) {}
  std::uint8_t* at(int x, int y) { return pixels.data() + (static_cast<std::size_t>(y) * width + x) * 4; }
  const std::uint8_t* at(int x, int y) const {
    return pixels.data() + (static_cast<std::size_t>(y) * width + x) * 4;
  }
  void set(int x, int y, std::uint8_t r, std::uint8_t g, std::uint8_t b, std::uint8_t a = 255) {
    std::uint8_t* p = at(x, y);
    p[0] = r; p[1] = g; p[2] = b; p[3] = a;
  }
};

// Written atomically: a failed write never replaces a good file.
Status write_png(const std::filesystem::path& path, const ImageRGBA8& image);
Result<ImageRGBA8> read_png(const std::filesystem::path& path);

// Maps t in [0, 1] to a perceptually ordered colour (viridis-like), for density and error maps.
void colormap_viridis(double t, std::uint8_t rgb[3]);

}  // namespace gazecast
