#pragma once
// H.264 for one node's tile, as the streaming path needs it: a low-latency libx264 encoder
// (zerolatency, no B-frames, slice-max-size so a slice fits a datagram, periodic intra refresh,
// per-macroblock QP offsets from a foveation::QpMap, forced IDR on request) and a libavcodec
// decoder that reports the QP of every macroblock.
//
// Adapter: gazecast::encoder's H264Encoder/H264Decoder (encoder/include/...) have the same
// job, but their implementation had not landed when the streaming path was written. This file
// keeps the client building and tested on its own; switching to the encoder library later is a
// change inside server.cpp and wall_node.cpp only (docs/PROTOCOL.md, "Encoder").
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::client {

// Planar YUV 4:2:0, tightly packed, BT.601 limited range.
struct Picture {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> y, u, v;
  Picture() = default;
  Picture(int w, int h)
      : width(w), height(h), y(static_cast<std::size_t>(w) * h),
        u(static_cast<std::size_t>((w + 1) / 2) * ((h + 1) / 2)), v(u.size()) {}
  int chroma_width() const { return (width + 1) / 2; }
  int chroma_height() const { return (height + 1) / 2; }
};

ImageRGBA8 to_rgba(const Picture& p);

struct TileEncoderConfig {
  int width = 320;   // even
  int height = 240;  // even
  int fps = 60;
  int base_qp = 30;  // QP of macroblocks the map does not set (and of all without a map)
  int slice_max_size = 1200;
  bool intra_refresh = true;   // else an IDR every keyframe_interval frames
  int keyframe_interval = 60;
  int threads = 1;
};

struct TileEncoded {
  std::vector<std::uint8_t> annex_b;
  bool idr = false;
  double encode_ms = 0;
};

class TileEncoder {
 public:
  static Result<TileEncoder> create(const TileEncoderConfig& config);
  TileEncoder(TileEncoder&&) noexcept;
  TileEncoder& operator=(TileEncoder&&) noexcept;
  ~TileEncoder();

  // `qp`: absolute QP per macroblock (ceil(w/16) x ceil(h/16)), or null for base_qp everywhere.
  Result<TileEncoded> encode(const Picture& picture, const foveation::QpMap* qp);
  void request_keyframe();
  // SPS and PPS (without start codes), for the SDP's sprop-parameter-sets.
  const std::vector<std::uint8_t>& sps() const;
  const std::vector<std::uint8_t>& pps() const;
  const TileEncoderConfig& config() const;

 private:
  struct Impl;
  explicit TileEncoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct TileDecoded {
  Picture picture;
  int mb_width = 0;
  int mb_height = 0;
  std::vector<int> mb_qp;  // raster order; empty when the decoder exported none
  bool key = false;
  bool damaged = false;    // the decoder flagged errors in this picture
};

class TileDecoder {
 public:
  static Result<TileDecoder> create(bool export_qp = false);
  TileDecoder(TileDecoder&&) noexcept;
  TileDecoder& operator=(TileDecoder&&) noexcept;
  ~TileDecoder();

  // One access unit (Annex B) in; the picture it completes (low delay: at once) out.
  Result<std::vector<TileDecoded>> decode(std::span<const std::uint8_t> access_unit);

 private:
  struct Impl;
  explicit TileDecoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Routes libavcodec's messages into gazecast::log (once per process).
void route_ffmpeg_log();

}  // namespace gazecast::client
