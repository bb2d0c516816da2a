#include "gazecast/client/tile_codec.hpp"

#include <algorithm>
#include <chrono>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <mutex>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/frame.h>
#include <libavutil/log.h>
#include <libavutil/video_enc_params.h>
#include <x264.h>
}

#include "gazecast/common/log.hpp"

namespace gazecast::client {

namespace {
std::uint8_t clamp8(int v) { return static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v)); }
}  // namespace

ImageRGBA8 to_rgba(const Picture& p) {
  ImageRGBA8 img(p.width, p.height);
  const int cw = p.chroma_width();
  for (int yy = 0; yy < p.height; ++yy) {
    for (int xx = 0; xx < p.width; ++xx) {
      const int c = 298 * (p.y[static_cast<std::size_t>(yy) * p.width + xx] - 16);
      const std::size_t ci = static_cast<std::size_t>(yy / 2) * cw + xx / 2;
      const int d = p.u[ci] - 128, e = p.v[ci] - 128;
      img.set(xx, yy, clamp8((c + 409 * e + 128) >> 8), clamp8((c - 100 * d - 208 * e + 128) >> 8),
              clamp8((c + 516 * d + 128) >> 8));
    }
  }
  return img;
}

void route_ffmpeg_log() {
  static std::once_flag once;
  std::call_once(once, [] {
    av_log_set_level(AV_LOG_ERROR);
    av_log_set_callback([](void*, int level, const char* fmt, va_list args) {
      if (level > av_log_get_level()) return;
      char line[512];
      std::vsnprintf(line, sizeof line, fmt, args);
      std::string s(line);
      while (!s.empty() && s.back() == '\n') s.pop_back();
      if (s.empty()) return;
      if (level <= AV_LOG_ERROR) log::warn("ffmpeg: ", s);  // decode errors after loss are expected
      else log::debug("ffmpeg: ", s);
    });
  });
}

// ---------------------------------------------------------------------------------------------
struct TileEncoder::Impl {
  TileEncoderConfig config;
  std::unique_ptr<x264_t, void (*)(x264_t*)> enc{nullptr, x264_encoder_close};
  std::vector<float> offsets;
  std::vector<std::uint8_t> sps, pps;
  bool keyframe_requested = false;
  std::int64_t pts = 0;
};

TileEncoder::TileEncoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TileEncoder::TileEncoder(TileEncoder&&) noexcept = default;
TileEncoder& TileEncoder::operator=(TileEncoder&&) noexcept = default;
TileEncoder::~TileEncoder() = default;

Result<TileEncoder> TileEncoder::create(const TileEncoderConfig& c) {
  if (c.width <= 0 || c.height <= 0 || c.width % 2 || c.height % 2)
    return Error{"tile encoder: width and height must be positive and even"};
  if (c.base_qp < 0 || c.base_qp > 51) return Error{"tile encoder: base_qp must be in 0..51"};
  if (c.fps <= 0) return Error{"tile encoder: fps must be positive"};
  auto impl = std::make_unique<Impl>();
  impl->config = c;
  x264_param_t p;
  if (x264_param_default_preset(&p, "ultrafast", "zerolatency") < 0) return Error{"x264: preset not found"};
  p.i_log_level = X264_LOG_ERROR;
  p.i_threads = c.threads;
  p.b_sliced_threads = 0;
  p.i_width = c.width;
  p.i_height = c.height;
  p.i_csp = X264_CSP_I420;
  p.i_fps_num = static_cast<std::uint32_t>(c.fps);
  p.i_fps_den = 1;
  p.i_timebase_num = 1;
  p.i_timebase_den = static_cast<std::uint32_t>(c.fps);
  p.b_vfr_input = 0;
  p.i_bframe = 0;
  p.i_keyint_max = c.keyframe_interval;
  p.i_keyint_min = 1;
  p.b_intra_refresh = c.intra_refresh ? 1 : 0;
  p.i_slice_max_size = c.slice_max_size;
  p.b_repeat_headers = 1;
  p.b_annexb = 1;
  // Constant base QP that still honours per-macroblock offsets (METHOD.md section 7).
  p.rc.i_rc_method = X264_RC_CRF;
  p.rc.f_rf_constant = static_cast<float>(c.base_qp);
  p.rc.f_qcompress = 1.0f;
  p.rc.f_ip_factor = 1.0f;
  p.rc.f_pb_factor = 1.0f;
  p.rc.i_aq_mode = X264_AQ_VARIANCE;
  p.rc.f_aq_strength = 0.001f;
  p.rc.i_qp_min = 0;
  p.rc.i_qp_max = 51;
  p.rc.i_qp_step = 51;
  if (x264_param_apply_profile(&p, "high") < 0) return Error{"x264: profile 'high' rejected"};
  impl->enc.reset(x264_encoder_open(&p));
  if (!impl->enc) return Error{"x264: encoder_open failed"};
  x264_nal_t* nals = nullptr;
  int n = 0;
  if (x264_encoder_headers(impl->enc.get(), &nals, &n) < 0) return Error{"x264: no headers"};
  for (int i = 0; i < n; ++i) {
    // p_payload includes the start code (b_annexb); i_payload counts it.
    const std::uint8_t* d = nals[i].p_payload;
    int len = nals[i].i_payload;
    int skip = (len >= 4 && d[0] == 0 && d[1] == 0 && d[2] == 0 && d[3] == 1) ? 4 : 3;
    std::vector<std::uint8_t> body(d + skip, d + len);
    if (nals[i].i_type == NAL_SPS) impl->sps = std::move(body);
    if (nals[i].i_type == NAL_PPS) impl->pps = std::move(body);
  }
  const int mbw = (c.width + 15) / 16, mbh = (c.height + 15) / 16;
  impl->offsets.assign(static_cast<std::size_t>(mbw) * mbh, 0.0f);
  return TileEncoder(std::move(impl));
}

Result<TileEncoded> TileEncoder::encode(const Picture& pic, const foveation::QpMap* qp) {
  Impl& s = *impl_;
  if (pic.width != s.config.width || pic.height != s.config.height)
    return Error{"tile encoder: picture is " + std::to_string(pic.width) + "x" + std::to_string(pic.height) +
                 ", encoder " + std::to_string(s.config.width) + "x" + std::to_string(s.config.height)};
  const auto t0 = std::chrono::steady_clock::now();
  x264_picture_t in;
  x264_picture_init(&in);
  in.img.i_csp = X264_CSP_I420;
  in.img.i_plane = 3;
  in.img.plane[0] = const_cast<std::uint8_t*>(pic.y.data());
  in.img.plane[1] = const_cast<std::uint8_t*>(pic.u.data());
  in.img.plane[2] = const_cast<std::uint8_t*>(pic.v.data());
  in.img.i_stride[0] = pic.width;
  in.img.i_stride[1] = pic.chroma_width();
  in.img.i_stride[2] = pic.chroma_width();
  in.i_pts = s.pts++;
  if (s.keyframe_requested) {
    in.i_type = X264_TYPE_IDR;
    s.keyframe_requested = false;
  }
  if (qp) {
    if (qp->qp.size() != s.offsets.size()) return Error{"tile encoder: QP map has the wrong number of macroblocks"};
    for (std::size_t i = 0; i < s.offsets.size(); ++i)
      s.offsets[i] = static_cast<float>(qp->qp[i] - s.config.base_qp);
    in.prop.quant_offsets = s.offsets.data();
  }
  x264_picture_t out;
  x264_nal_t* nals = nullptr;
  int n = 0;
  const int bytes = x264_encoder_encode(s.enc.get(), &nals, &n, &in, &out);
  if (bytes < 0) return Error{"x264: encode failed"};
  TileEncoded e;
  e.annex_b.reserve(static_cast<std::size_t>(bytes));
  for (int i = 0; i < n; ++i) {
    e.annex_b.insert(e.annex_b.end(), nals[i].p_payload, nals[i].p_payload + nals[i].i_payload);
    if (nals[i].i_type == NAL_SLICE_IDR) e.idr = true;
  }
  e.encode_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return e;
}

void TileEncoder::request_keyframe() { impl_->keyframe_requested = true; }
const std::vector<std::uint8_t>& TileEncoder::sps() const { return impl_->sps; }
const std::vector<std::uint8_t>& TileEncoder::pps() const { return impl_->pps; }
const TileEncoderConfig& TileEncoder::config() const { return impl_->config; }

// ---------------------------------------------------------------------------------------------
namespace {
struct CodecContextDeleter {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct FrameDeleter {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct PacketDeleter {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
std::string av_error(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}
}  // namespace

struct TileDecoder::Impl {
  std::unique_ptr<AVCodecContext, CodecContextDeleter> ctx;
  std::unique_ptr<AVFrame, FrameDeleter> frame;
  std::unique_ptr<AVPacket, PacketDeleter> packet;
};

TileDecoder::TileDecoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TileDecoder::TileDecoder(TileDecoder&&) noexcept = default;
TileDecoder& TileDecoder::operator=(TileDecoder&&) noexcept = default;
TileDecoder::~TileDecoder() = default;

Result<TileDecoder> TileDecoder::create(bool export_qp) {
  route_ffmpeg_log();
  const AVCodec* codec = avcodec_find_decoder(AV_CODEC_ID_H264);
  if (!codec) return Error{"libavcodec: no H.264 decoder"};
  auto impl = std::make_unique<Impl>();
  impl->ctx.reset(avcodec_alloc_context3(codec));
  impl->frame.reset(av_frame_alloc());
  impl->packet.reset(av_packet_alloc());
  if (!impl->ctx || !impl->frame || !impl->packet) return Error{"libavcodec: out of memory"};
  impl->ctx->thread_count = 1;  // no frame-threading delay
  impl->ctx->flags |= AV_CODEC_FLAG_LOW_DELAY;
  if (export_qp) impl->ctx->export_side_data |= AV_CODEC_EXPORT_DATA_VIDEO_ENC_PARAMS;
  if (int rc = avcodec_open2(impl->ctx.get(), codec, nullptr); rc < 0)
    return Error{"libavcodec: opening the H.264 decoder: " + av_error(rc)};
  return TileDecoder(std::move(impl));
}

Result<std::vector<TileDecoded>> TileDecoder::decode(std::span<const std::uint8_t> au) {
  Impl& s = *impl_;
  std::vector<TileDecoded> out;
  av_packet_unref(s.packet.get());
  if (av_new_packet(s.packet.get(), static_cast<int>(au.size())) < 0) return Error{"libavcodec: out of memory"};
  std::memcpy(s.packet->data, au.data(), au.size());
  int rc = avcodec_send_packet(s.ctx.get(), s.packet.get());
  if (rc < 0 && rc != AVERROR(EAGAIN)) return Error{"H.264 decode: " + av_error(rc)};
  while (true) {
    rc = avcodec_receive_frame(s.ctx.get(), s.frame.get());
    if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) break;
    if (rc < 0) return Error{"H.264 decode: " + av_error(rc)};
    AVFrame* f = s.frame.get();
    if (f->format != AV_PIX_FMT_YUV420P && f->format != AV_PIX_FMT_YUVJ420P) {
      av_frame_unref(f);
      return Error{"H.264 decode: unexpected pixel format"};
    }
    TileDecoded d;
    d.picture = Picture(f->width, f->height);
    for (int yy = 0; yy < f->height; ++yy)
      std::memcpy(&d.picture.y[static_cast<std::size_t>(yy) * f->width], f->data[0] + yy * f->linesize[0],
                  static_cast<std::size_t>(f->width));
    const int cw = d.picture.chroma_width();
    for (int yy = 0; yy < d.picture.chroma_height(); ++yy) {
      std::memcpy(&d.picture.u[static_cast<std::size_t>(yy) * cw], f->data[1] + yy * f->linesize[1], static_cast<std::size_t>(cw));
      std::memcpy(&d.picture.v[static_cast<std::size_t>(yy) * cw], f->data[2] + yy * f->linesize[2], static_cast<std::size_t>(cw));
    }
    d.key = f->key_frame != 0 || f->pict_type == AV_PICTURE_TYPE_I;
    d.damaged = f->decode_error_flags != 0 || (f->flags & AV_FRAME_FLAG_CORRUPT) != 0;
    if (const AVFrameSideData* sd = av_frame_get_side_data(f, AV_FRAME_DATA_VIDEO_ENC_PARAMS)) {
      const auto* par = reinterpret_cast<const AVVideoEncParams*>(sd->data);
      d.mb_width = (f->width + 15) / 16;
      d.mb_height = (f->height + 15) / 16;
      d.mb_qp.assign(static_cast<std::size_t>(d.mb_width) * d.mb_height, par->qp);
      for (unsigned i = 0; i < par->nb_blocks; ++i) {
        const AVVideoBlockParams* b = av_video_enc_params_block(const_cast<AVVideoEncParams*>(par), i);
        const int mbx = b->src_x / 16, mby = b->src_y / 16;
        if (mbx >= 0 && mby >= 0 && mbx < d.mb_width && mby < d.mb_height)
          d.mb_qp[static_cast<std::size_t>(mby) * d.mb_width + mbx] = par->qp + b->delta_qp;
      }
    }
    av_frame_unref(f);
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace gazecast::client
