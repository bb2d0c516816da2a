#include "gazecast/encoder/frame.hpp"

#include <string>

#include "ffmpeg_util.hpp"

extern "C" {
#include <libavutil/pixfmt.h>
}

namespace gazecast::encoder {

Yuv420Image::Yuv420Image(int w, int h)
    : width(w),
      height(h),
      y(static_cast<std::size_t>(w) * h),
      u(static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2)),
      v(static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2)) {}

Yuv420View Yuv420Image::view() const {
  Yuv420View out;
  out.planes[0] = y.data();
  out.planes[1] = u.data();
  out.planes[2] = v.data();
  out.strides[0] = width;
  out.strides[1] = chroma_width();
  out.strides[2] = chroma_width();
  out.width = width;
  out.height = height;
  return out;
}

Result<RgbaView> crop(const RgbaView& frame, const NodeRegion& node) {
  if (node.x < 0 || node.y < 0 || node.width <= 0 || node.height <= 0 || node.x + node.width > frame.width ||
      node.y + node.height > frame.height) {
    return Error{"node region '" + node.name + "' [" + std::to_string(node.x) + "," + std::to_string(node.y) + " " +
                 std::to_string(node.width) + "x" + std::to_string(node.height) + "] leaves the " +
                 std::to_string(frame.width) + "x" + std::to_string(frame.height) + " frame"};
  }
  RgbaView v;
  v.data = frame.data + node.y * frame.stride + static_cast<std::ptrdiff_t>(node.x) * 4;
  v.width = node.width;
  v.height = node.height;
  v.stride = frame.stride;
  return v;
}

Result<std::vector<RgbaView>> split_frame(const RgbaView& frame, const WallLayout& layout) {
  if (frame.width != layout.width_px || frame.height != layout.height_px) {
    return Error{"frame is " + std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                 " but the wall layout is " + std::to_string(layout.width_px) + "x" + std::to_string(layout.height_px)};
  }
  std::vector<RgbaView> out;
  out.reserve(layout.nodes.size());
  for (const NodeRegion& n : layout.nodes) {
    auto v = crop(frame, n);
    if (!v) return v.error();
    out.push_back(*v);
  }
  return out;
}

namespace {

// The wall converts every decoded picture: a context per call cost its filter set-up each frame.
// One cached context per thread and direction (sws_getCachedContext keeps it while the size and
// formats stay the same), freed when the thread ends.
SwsContext* cached_context(int width, int height, AVPixelFormat from, AVPixelFormat to) {
  thread_local detail::SwsPtr to_yuv;
  thread_local detail::SwsPtr to_rgba;
  detail::SwsPtr& slot = to == AV_PIX_FMT_YUV420P ? to_yuv : to_rgba;
  slot.reset(sws_getCachedContext(slot.release(), width, height, from, width, height, to, SWS_BILINEAR,
                                  nullptr, nullptr, nullptr));
  return slot.get();
}

}  // namespace

Result<Yuv420Image> rgba_to_yuv420(const RgbaView& rgba) {
  if (rgba.width <= 0 || rgba.height <= 0 || rgba.data == nullptr) return Error{"rgba_to_yuv420: empty picture"};
  SwsContext* sws = cached_context(rgba.width, rgba.height, AV_PIX_FMT_RGBA, AV_PIX_FMT_YUV420P);
  if (!sws) return Error{"rgba_to_yuv420: libswscale has no RGBA -> YUV420P conversion"};
  Yuv420Image out(rgba.width, rgba.height);
  const std::uint8_t* src[1] = {rgba.data};
  int src_stride[1] = {static_cast<int>(rgba.stride)};
  std::uint8_t* dst[3] = {out.y.data(), out.u.data(), out.v.data()};
  int dst_stride[3] = {out.width, out.chroma_width(), out.chroma_width()};
  sws_scale(sws, src, src_stride, 0, rgba.height, dst, dst_stride);
  return out;
}

Result<ImageRGBA8> yuv420_to_rgba(const Yuv420View& yuv) {
  if (yuv.width <= 0 || yuv.height <= 0 || yuv.planes[0] == nullptr) return Error{"yuv420_to_rgba: empty picture"};
  SwsContext* sws = cached_context(yuv.width, yuv.height, AV_PIX_FMT_YUV420P, AV_PIX_FMT_RGBA);
  if (!sws) return Error{"yuv420_to_rgba: libswscale has no YUV420P -> RGBA conversion"};
  ImageRGBA8 out(yuv.width, yuv.height);
  int src_stride[3] = {static_cast<int>(yuv.strides[0]), static_cast<int>(yuv.strides[1]),
                       static_cast<int>(yuv.strides[2])};
  std::uint8_t* dst[1] = {out.pixels.data()};
  int dst_stride[1] = {out.width * 4};
  sws_scale(sws, yuv.planes, src_stride, 0, yuv.height, dst, dst_stride);
  return out;
}

}  // namespace gazecast::encoder
