#pragma once
// One low-latency H.264 stream (one display node's region): libavcodec + libx264, no B-frames,
// zerolatency, slice-max-size so each slice fits a datagram, periodic intra refresh, and a
// per-macroblock QP map that really reaches x264 (docs/ENCODER.md, METHOD.md section 7).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/prefilter.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::encoder {

// Entropy coding of the slices (docs/ENCODER.md "Entropy coding"). preset: what the x264 preset
// chooses (ultrafast: CAVLC; every other preset: CABAC); cavlc / cabac override the preset.
enum class Entropy { preset, cavlc, cabac };
const char* to_string(Entropy e);

struct EncoderConfig {
  int width = 1920;   // even
  int height = 1080;  // even
  int fps = 60;
  // The QP of every macroblock no QP map lowers or raises (and of every macroblock when
  // encode() gets no map). 0..51.
  int base_qp = 31;
  // Upper bound of one slice's size in bytes, so a slice fits one RTP datagram. 0: one slice per frame.
  int slice_max_size = 1200;
  // Periodic intra refresh: a column of intra macroblocks sweeps the picture every
  // `keyframe_interval` frames instead of sending whole IDR frames (only the first frame and
  // requested keyframes are IDR). false: an IDR frame every `keyframe_interval` frames.
  bool intra_refresh = true;
  int keyframe_interval = 60;
  std::string preset = "ultrafast";  // x264 preset; aq-mode is restored to 1 whatever it says
  int threads = 0;                   // 0: libx264 decides; 1: deterministic single thread
  // Given to x264 after the preset (cabac=0|1). CABAC by default, ultrafast included: it codes
  // the foveated periphery's empty macroblocks in a fraction of a bit where CAVLC spends whole
  // bits on each (docs/ENCODER.md "Entropy coding"); costs decoder time, not encoder time.
  Entropy entropy = Entropy::cabac;
  // Extra x264 options (key=value:key=value, x264's own names), given after everything above, so
  // they override it; for experiments with the encoder's analysis (gazecast-bench stream
  // --x264-params). Empty by default.
  std::string x264_params;
};

// Whether `config`'s slices are CABAC-coded (the PPS's entropy_coding_mode_flag): its entropy
// setting, or for Entropy::preset the preset's choice.
bool uses_cabac(const EncoderConfig& config);

// Checks ranges (even sizes, QP, fps, slice size, known preset, entropy); the message names the field.
Status validate(const EncoderConfig& config);

struct NalUnit {
  std::size_t offset = 0;  // of the first byte after the start code, in EncodedFrame::data
  std::size_t size = 0;    // bytes of the NAL unit without its start code
  int type = 0;            // nal_unit_type: 1 slice, 5 IDR slice, 6 SEI, 7 SPS, 8 PPS, ...
};

struct EncodedFrame {
  std::vector<std::uint8_t> data;  // Annex B: start code + NAL unit, repeated
  std::vector<NalUnit> nals;       // in stream order, covering every NAL unit of `data`
  std::int64_t frame_index = 0;    // 0, 1, 2, ... in encode() order (zerolatency: no reordering)
  bool idr = false;                // contains an IDR slice (a decoder can start here)
  double encode_ms = 0;            // wall-clock time of encode(), colour conversion included
  double convert_ms = 0;           // the RGBA -> YUV 4:2:0 conversion's part of encode_ms
  double prefilter_ms = 0;         // the foveation prefilter's part of encode_ms (0: none)

  std::size_t bits() const { return data.size() * 8; }
};

// Move-only; FFmpeg objects live in unique_ptr with custom deleters inside.
class H264Encoder {
 public:
  static Result<H264Encoder> create(const EncoderConfig& config);
  H264Encoder(H264Encoder&&) noexcept;
  H264Encoder& operator=(H264Encoder&&) noexcept;
  H264Encoder(const H264Encoder&) = delete;
  H264Encoder& operator=(const H264Encoder&) = delete;
  ~H264Encoder();

  // Encodes one picture of the configured size. `qp` (optional) holds the absolute QP of every
  // macroblock, mb_width = ceil(width/16) x mb_height = ceil(height/16) raster order, e.g. from
  // foveation::qp_map; macroblocks get exactly these QPs (within 1). Without it every
  // macroblock is at base_qp. zerolatency: one picture in, one frame out. `blur` (optional, same
  // macroblock grid): the foveation prefilter's levels, applied to the YUV picture before x264
  // sees it (encoder/prefilter.hpp); the caller's picture is never changed.
  Result<EncodedFrame> encode(const RgbaView& rgba, const foveation::QpMap* qp = nullptr, const BlurMap* blur = nullptr);
  Result<EncodedFrame> encode(const Yuv420View& yuv, const foveation::QpMap* qp = nullptr, const BlurMap* blur = nullptr);

  // The next encode() emits an IDR frame with SPS/PPS (a client lost the stream).
  void request_keyframe();

  const EncoderConfig& config() const;
  int mb_width() const;
  int mb_height() const;

 private:
  struct Impl;
  explicit H264Encoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Splits an Annex B byte stream into NAL units (3- and 4-byte start codes).
std::vector<NalUnit> parse_annex_b(const std::uint8_t* data, std::size_t size);

}  // namespace gazecast::encoder
