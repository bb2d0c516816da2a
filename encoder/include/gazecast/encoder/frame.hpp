#pragma once
// Frames the encoder takes: non-owning views of RGBA8 or planar YUV 4:2:0 pixels, and the
// splitter that cuts a wall frame into node regions without copying.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/encoder/layout.hpp"

namespace gazecast::encoder {

// RGBA8, top row first; stride in bytes between rows (>= 4 * width).
struct RgbaView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;

  static RgbaView of(const ImageRGBA8& image) {
    return {image.pixels.data(), image.width, image.height, static_cast<std::ptrdiff_t>(image.width) * 4};
  }
};

// Planar YUV 4:2:0 (BT.601 limited range, as the encoder writes it): plane 0 is luma at
// width x height, planes 1 and 2 are chroma at ceil(width/2) x ceil(height/2).
struct Yuv420View {
  const std::uint8_t* planes[3] = {nullptr, nullptr, nullptr};
  std::ptrdiff_t strides[3] = {0, 0, 0};
  int width = 0;
  int height = 0;
};

// An owning YUV 4:2:0 picture (tightly packed planes).
struct Yuv420Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> y, u, v;

  Yuv420Image() = default;
  Yuv420Image(int w, int h);
  int chroma_width() const { return (width + 1) / 2; }
  int chroma_height() const { return (height + 1) / 2; }
  Yuv420View view() const;
};

// The sub-view of `frame` that node region `node` covers. Fails when the region leaves the frame.
Result<RgbaView> crop(const RgbaView& frame, const NodeRegion& node);

// One view per node of the layout, in layout order. Fails when the frame's size is not the
// layout's wall size.
Result<std::vector<RgbaView>> split_frame(const RgbaView& frame, const WallLayout& layout);

// RGBA -> YUV 4:2:0 with libswscale (BT.601, limited range), the conversion the encoder uses;
// benchmarks convert the source with it to compare against decoded pictures.
Result<Yuv420Image> rgba_to_yuv420(const RgbaView& rgba);
// YUV 4:2:0 -> RGBA with libswscale (alpha 255).
Result<ImageRGBA8> yuv420_to_rgba(const Yuv420View& yuv);

}  // namespace gazecast::encoder
