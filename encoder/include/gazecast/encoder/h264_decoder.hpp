#pragma once
// A libavcodec H.264 decoder that also exports the QP of every macroblock
// (AV_CODEC_EXPORT_DATA_VIDEO_ENC_PARAMS): the proof that a QP map reached the bitstream, and
// the reconstruction that quality metrics compare against the source.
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
  int qp_at(int mbx, int mby) const { return mb_qp[static_cast<std::size_t>(mby) * mb_width + mbx]; }
};

// Move-only; FFmpeg objects live in unique_ptr with custom deleters inside.
class H264Decoder {
 public:
  // threads = 1 keeps frame output immediate (no frame-threading delay).
  static Result<H264Decoder> create();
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
