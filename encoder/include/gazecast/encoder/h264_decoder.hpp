#pragma once
// A libavcodec H.264 decoder that also exports the QP of every macroblock
// (AV_CODEC_EXPORT_DATA_VIDEO_ENC_PARAMS): the proof that a QP map reached the bitstream, and
// the reconstruction that quality metrics compare against the source. The wall decodes with it
// too (low delay: a picture out for every access unit in; a damaged flag after packet loss).
#include <cstdint>
#include <memory>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/encoder/frame.hpp"

namespace gazecast::encoder {

struct DecodedFrame {
  Yuv420Image picture;
  int mb_width = 0;
  int mb_height = 0;
  std::vector<int> mb_qp;  // QP per macroblock, raster order (empty if the decoder gave none)
  bool key = false;        // an IDR / I picture
  char picture_type = '?';  // 'I', 'P', 'B'
  // The decoder flagged errors in this picture (missing slices or references after a loss):
  // what it shows is concealed, not what was encoded.
  bool damaged = false;
  int qp_at(int mbx, int mby) const { return mb_qp[static_cast<std::size_t>(mby) * mb_width + mbx]; }
};

struct DecoderOptions {
  // Per-macroblock QP in DecodedFrame::mb_qp (costs a side-data copy per picture).
  bool export_qp = true;
};

// Move-only; FFmpeg objects live in unique_ptr with custom deleters inside.
class H264Decoder {
 public:
  // One thread and AV_CODEC_FLAG_LOW_DELAY: every picture comes out with its own access unit
  // (no frame-threading or reordering delay; our streams have no B-frames).
  static Result<H264Decoder> create(const DecoderOptions& options = {});
  H264Decoder(H264Decoder&&) noexcept;
  H264Decoder& operator=(H264Decoder&&) noexcept;
  H264Decoder(const H264Decoder&) = delete;
  H264Decoder& operator=(const H264Decoder&) = delete;
  ~H264Decoder();

  // Feeds one access unit (Annex B, e.g. EncodedFrame::data); returns the pictures it completes.
  Result<std::vector<DecodedFrame>> decode(const std::uint8_t* data, std::size_t size);
  // Drains the decoder at the end of a stream.
  Result<std::vector<DecodedFrame>> flush();

 private:
  struct Impl;
  explicit H264Decoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gazecast::encoder
