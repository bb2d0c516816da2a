#include "gazecast/encoder/h264_encoder.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <string>
#include <thread>

#include "ffmpeg_util.hpp"

#include <x264.h>

extern "C" {
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
}

#include "gazecast/common/log.hpp"

namespace gazecast::encoder {

const char* to_string(Entropy e) {
  switch (e) {
    case Entropy::preset: return "preset";
    case Entropy::cavlc: return "cavlc";
    case Entropy::cabac: return "cabac";
  }
  return "?";
}

// x264's presets: only ultrafast turns CABAC off (x264_param_default_preset); tunes leave it.
bool uses_cabac(const EncoderConfig& c) {
  if (c.entropy == Entropy::preset) return c.preset != "ultrafast";
  return c.entropy == Entropy::cabac;
}

Status validate(const EncoderConfig& c) {
  if (c.width <= 0 || c.height <= 0 || c.width % 2 || c.height % 2) {
    return Error{"encoder: width and height must be positive and even, got " + std::to_string(c.width) + "x" +
                 std::to_string(c.height)};
  }
  if (c.fps <= 0 || c.fps > 1000) return Error{"encoder: fps must be in 1..1000, got " + std::to_string(c.fps)};
  if (c.base_qp < 0 || c.base_qp > 51) return Error{"encoder: base_qp must be in 0..51, got " + std::to_string(c.base_qp)};
  if (c.slice_max_size < 0 || (c.slice_max_size > 0 && c.slice_max_size < 100)) {
    return Error{"encoder: slice_max_size must be 0 (off) or at least 100 bytes, got " + std::to_string(c.slice_max_size)};
  }
  if (c.keyframe_interval < 1) return Error{"encoder: keyframe_interval must be at least 1"};
  bool known = false;
  std::string names;
  for (const char* const* n = x264_preset_names; *n; ++n) {
    known = known || c.preset == *n;
    names += std::string(names.empty() ? "" : ", ") + *n;
  }
  if (!known) return Error{"encoder: unknown x264 preset '" + c.preset + "' (one of " + names + ")"};
  if (c.threads < 0) return Error{"encoder: threads must be >= 0"};
  if (c.entropy != Entropy::preset && c.entropy != Entropy::cavlc && c.entropy != Entropy::cabac) {
    return Error{"encoder: entropy must be preset, cavlc or cabac, got " + std::to_string(static_cast<int>(c.entropy))};
  }
  // libavcodec only logs an x264 option it cannot parse; checked here so a typo fails loudly.
  x264_param_t probe;
  x264_param_default(&probe);
  std::size_t from = 0;
  while (from < c.x264_params.size()) {
    std::size_t end = c.x264_params.find(':', from);
    if (end == std::string::npos) end = c.x264_params.size();
    const std::string item = c.x264_params.substr(from, end - from);
    const std::size_t eq = item.find('=');
    const std::string key = item.substr(0, eq), value = eq == std::string::npos ? "1" : item.substr(eq + 1);
    if (key.empty() || x264_param_parse(&probe, key.c_str(), value.c_str()) != 0)
      return Error{"encoder: x264_params: x264 rejects '" + item + "' (in '" + c.x264_params + "')"};
    from = end + 1;
  }
  return ok_status();
}

std::vector<NalUnit> parse_annex_b(const std::uint8_t* d, std::size_t n) {
  std::vector<NalUnit> out;
  std::size_t i = 0;
  auto find_start = [&](std::size_t from, std::size_t& code_len) -> std::size_t {
    for (std::size_t k = from; k + 2 < n; ++k) {
      if (d[k] == 0 && d[k + 1] == 0) {
        if (d[k + 2] == 1) {
          code_len = 3;
          return k;
        }
        if (k + 3 < n && d[k + 2] == 0 && d[k + 3] == 1) {
          code_len = 4;
          return k;
        }
      }
    }
    code_len = 0;
    return n;
  };
  std::size_t len = 0;
  i = find_start(0, len);
  while (i < n) {
    std::size_t begin = i + len;
    std::size_t next_len = 0;
    std::size_t next = find_start(begin, next_len);
    NalUnit u;
    u.offset = begin;
    u.size = next - begin;
    u.type = begin < n ? (d[begin] & 0x1f) : 0;
    if (u.size > 0) out.push_back(u);
    i = next;
    len = next_len;
  }
  return out;
}

struct H264Encoder::Impl {
  EncoderConfig config;
  detail::CodecContextPtr ctx;
  detail::FramePtr frame;
  detail::PacketPtr packet;
  // RGBA -> YUV in horizontal bands, one libswscale context each; band 0 on the caller's
  // thread, the others on short-lived threads (the conversion is half the time of an
  // ultrafast 1080p frame otherwise). Luma is unscaled, so bands change no luma sample.
  std::vector<detail::SwsPtr> sws;
  int mb_w = 0, mb_h = 0;
  std::int64_t next_pts = 0;
  bool keyframe_requested = false;
  std::vector<AVRegionOfInterest> rois;
  Prefilter prefilter;

  Result<EncodedFrame> encode_frame(const foveation::QpMap* qp, const BlurMap* blur, std::chrono::steady_clock::time_point t0);
};

H264Encoder::H264Encoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
H264Encoder::H264Encoder(H264Encoder&&) noexcept = default;
H264Encoder& H264Encoder::operator=(H264Encoder&&) noexcept = default;
H264Encoder::~H264Encoder() = default;

const EncoderConfig& H264Encoder::config() const { return impl_->config; }
int H264Encoder::mb_width() const { return impl_->mb_w; }
int H264Encoder::mb_height() const { return impl_->mb_h; }
void H264Encoder::request_keyframe() { impl_->keyframe_requested = true; }

Result<H264Encoder> H264Encoder::create(const EncoderConfig& c) {
  auto st = validate(c);
  if (!st) return st.error();
  detail::route_ffmpeg_log();
  const AVCodec* codec = avcodec_find_encoder_by_name("libx264");
  if (!codec) return Error{"encoder: this FFmpeg has no libx264 encoder (install libavcodec with x264)"};
  auto impl = std::make_unique<Impl>();
  impl->config = c;
  impl->mb_w = (c.width + 15) / 16;
  impl->mb_h = (c.height + 15) / 16;
  impl->ctx.reset(avcodec_alloc_context3(codec));
  impl->frame.reset(av_frame_alloc());
  impl->packet.reset(av_packet_alloc());
  if (!impl->ctx || !impl->frame || !impl->packet) return Error{"encoder: out of memory"};
  AVCodecContext* ctx = impl->ctx.get();
  ctx->width = c.width;
  ctx->height = c.height;
  ctx->time_base = AVRational{1, c.fps};
  ctx->framerate = AVRational{c.fps, 1};
  ctx->pix_fmt = AV_PIX_FMT_YUV420P;
  ctx->max_b_frames = 0;
  ctx->gop_size = c.keyframe_interval;
  ctx->thread_count = c.threads;
  ctx->color_range = AVCOL_RANGE_MPEG;
  ctx->colorspace = AVCOL_SPC_BT470BG;
  if (av_opt_set(ctx->priv_data, "preset", c.preset.c_str(), 0) < 0) {
    return Error{"encoder: unknown x264 preset '" + c.preset + "'"};
  }
  av_opt_set(ctx->priv_data, "tune", "zerolatency", 0);
  av_opt_set_int(ctx->priv_data, "forced-idr", 1, 0);
  // METHOD.md section 7: a constant base QP that still honours per-macroblock offsets. CRF with
  // qcomp=1 makes the rate factor a constant QP (= crf, no mbtree under zerolatency);
  // ipratio = pbratio = 1 keep I and P at it; aq-mode 1 with a negligible strength keeps the
  // offset path alive (ultrafast sets aq-mode 0, zerolatency + aq-strength 0 drops offsets).
  std::string params = "crf=" + std::to_string(c.base_qp) +
                       ":qcomp=1:ipratio=1:pbratio=1:aq-mode=1:aq-strength=0.001:bframes=0"
                       ":scenecut=0:keyint=" + std::to_string(c.keyframe_interval) +
                       ":min-keyint=" + std::to_string(std::min(c.keyframe_interval, 1 + c.keyframe_interval / 2));
  if (c.intra_refresh) params += ":intra-refresh=1";
  if (c.slice_max_size > 0) params += ":slice-max-size=" + std::to_string(c.slice_max_size);
  // x264-params apply after the preset, so this overrides ultrafast's CAVLC (docs/ENCODER.md).
  if (c.entropy != Entropy::preset) params += c.entropy == Entropy::cabac ? ":cabac=1" : ":cabac=0";
  if (!c.x264_params.empty()) params += ":" + c.x264_params;
  av_opt_set(ctx->priv_data, "x264-params", params.c_str(), 0);
  int rc = avcodec_open2(ctx, codec, nullptr);
  if (rc < 0) return Error{"encoder: opening libx264 failed (" + detail::av_error(rc) + "); x264 params " + params};
  AVFrame* f = impl->frame.get();
  f->format = AV_PIX_FMT_YUV420P;
  f->width = c.width;
  f->height = c.height;
  rc = av_frame_get_buffer(f, 32);
  if (rc < 0) return Error{"encoder: frame buffer: " + detail::av_error(rc)};
  log::debug("encoder: ", c.width, "x", c.height, " x264-params ", params);
  return H264Encoder(std::move(impl));
}

Result<EncodedFrame> H264Encoder::encode(const RgbaView& rgba, const foveation::QpMap* qp, const BlurMap* blur) {
  auto t0 = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  if (rgba.width != s.config.width || rgba.height != s.config.height || !rgba.data) {
    return Error{"encoder: picture is " + std::to_string(rgba.width) + "x" + std::to_string(rgba.height) +
                 ", the encoder " + std::to_string(s.config.width) + "x" + std::to_string(s.config.height)};
  }
  int rc = av_frame_make_writable(s.frame.get());
  if (rc < 0) return Error{"encoder: frame not writable: " + detail::av_error(rc)};
  const int bands = (s.config.threads == 1 || rgba.height < 64) ? 1 : 2;
  if (s.sws.size() != static_cast<std::size_t>(bands)) {
    s.sws.clear();
    for (int b = 0; b < bands; ++b) {
      int y0 = (rgba.height * b / bands) & ~1, y1 = b + 1 == bands ? rgba.height : (rgba.height * (b + 1) / bands) & ~1;
      s.sws.emplace_back(sws_getContext(rgba.width, y1 - y0, AV_PIX_FMT_RGBA, rgba.width, y1 - y0, AV_PIX_FMT_YUV420P,
                                        SWS_BILINEAR, nullptr, nullptr, nullptr));
      if (!s.sws.back()) return Error{"encoder: libswscale has no RGBA -> YUV420P conversion"};
    }
  }
  AVFrame* f = s.frame.get();
  auto convert = [&](int b) {
    int y0 = (rgba.height * b / bands) & ~1, y1 = b + 1 == bands ? rgba.height : (rgba.height * (b + 1) / bands) & ~1;
    const std::uint8_t* src[1] = {rgba.data + y0 * rgba.stride};
    int src_stride[1] = {static_cast<int>(rgba.stride)};
    std::uint8_t* dst[3] = {f->data[0] + static_cast<std::ptrdiff_t>(y0) * f->linesize[0],
                            f->data[1] + static_cast<std::ptrdiff_t>(y0 / 2) * f->linesize[1],
                            f->data[2] + static_cast<std::ptrdiff_t>(y0 / 2) * f->linesize[2]};
    sws_scale(s.sws[static_cast<std::size_t>(b)].get(), src, src_stride, 0, y1 - y0, dst, f->linesize);
  };
  if (bands == 1) {
    convert(0);
  } else {
    std::thread other(convert, 1);
    convert(0);
    other.join();
  }
  const double convert_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  auto out = s.encode_frame(qp, blur, t0);
  if (out) out->convert_ms = convert_ms;
  return out;
}

Result<EncodedFrame> H264Encoder::encode(const Yuv420View& yuv, const foveation::QpMap* qp, const BlurMap* blur) {
  auto t0 = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  if (yuv.width != s.config.width || yuv.height != s.config.height || !yuv.planes[0]) {
    return Error{"encoder: picture is " + std::to_string(yuv.width) + "x" + std::to_string(yuv.height) +
                 ", the encoder " + std::to_string(s.config.width) + "x" + std::to_string(s.config.height)};
  }
  int rc = av_frame_make_writable(s.frame.get());
  if (rc < 0) return Error{"encoder: frame not writable: " + detail::av_error(rc)};
  for (int p = 0; p < 3; ++p) {
    int w = p == 0 ? yuv.width : (yuv.width + 1) / 2;
    int h = p == 0 ? yuv.height : (yuv.height + 1) / 2;
    av_image_copy_plane(s.frame->data[p], s.frame->linesize[p], yuv.planes[p], static_cast<int>(yuv.strides[p]), w, h);
  }
  return s.encode_frame(qp, blur, t0);
}

Result<EncodedFrame> H264Encoder::Impl::encode_frame(const foveation::QpMap* qp, const BlurMap* blur,
                                                     std::chrono::steady_clock::time_point t0) {
  AVFrame* f = frame.get();
  double prefilter_ms = 0;
  if (blur) {
    if (blur->mb_width != mb_w || blur->mb_height != mb_h ||
        blur->level.size() != static_cast<std::size_t>(mb_w) * static_cast<std::size_t>(mb_h)) {
      return Error{"encoder: prefilter map is " + std::to_string(blur->mb_width) + "x" + std::to_string(blur->mb_height) +
                   " macroblocks, the picture " + std::to_string(mb_w) + "x" + std::to_string(mb_h)};
    }
    const auto p0 = std::chrono::steady_clock::now();
    prefilter.apply(f->data, f->linesize, config.width, config.height, *blur, config.threads == 1 ? 1 : 0);
    prefilter_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - p0).count();
  }
  av_frame_remove_side_data(f, AV_FRAME_DATA_REGIONS_OF_INTEREST);
  if (qp) {
    if (qp->mb_width != mb_w || qp->mb_height != mb_h ||
        qp->qp.size() != static_cast<std::size_t>(mb_w) * static_cast<std::size_t>(mb_h)) {
      return Error{"encoder: QP map is " + std::to_string(qp->mb_width) + "x" + std::to_string(qp->mb_height) +
                   " macroblocks, the picture " + std::to_string(mb_w) + "x" + std::to_string(mb_h)};
    }
    // One region per run of equal offsets along a macroblock row. libx264 scales qoffset by
    // 51 (8-bit), so qoffset = d / 51 gives an offset of d QP from the base.
    rois.clear();
    for (int my = 0; my < mb_h; ++my) {
      int mx = 0;
      while (mx < mb_w) {
        int q = std::clamp<int>(qp->at(mx, my), 0, 51);
        int end = mx + 1;
        while (end < mb_w && std::clamp<int>(qp->at(end, my), 0, 51) == q) ++end;
        int d = q - config.base_qp;
        if (d != 0) {
          AVRegionOfInterest r{};
          r.self_size = sizeof(AVRegionOfInterest);
          r.left = mx * 16;
          r.right = std::min(end * 16, config.width);
          r.top = my * 16;
          r.bottom = std::min(my * 16 + 16, config.height);
          r.qoffset = AVRational{d, 51};
          rois.push_back(r);
        }
        mx = end;
      }
    }
    if (!rois.empty()) {
      AVFrameSideData* sd = av_frame_new_side_data(f, AV_FRAME_DATA_REGIONS_OF_INTEREST,
                                                   rois.size() * sizeof(AVRegionOfInterest));
      if (!sd) return Error{"encoder: out of memory for the QP map"};
      std::memcpy(sd->data, rois.data(), rois.size() * sizeof(AVRegionOfInterest));
    }
  }
  f->pts = next_pts;
  if (keyframe_requested) {
    f->pict_type = AV_PICTURE_TYPE_I;
    f->key_frame = 1;
  } else {
    f->pict_type = AV_PICTURE_TYPE_NONE;
    f->key_frame = 0;
  }
  keyframe_requested = false;
  int rc = avcodec_send_frame(ctx.get(), f);
  if (rc < 0) return Error{"encoder: libx264 rejected frame " + std::to_string(next_pts) + ": " + detail::av_error(rc)};
  EncodedFrame out;
  out.frame_index = next_pts++;
  for (;;) {
    rc = avcodec_receive_packet(ctx.get(), packet.get());
    if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) break;
    if (rc < 0) return Error{"encoder: libx264 failed on frame " + std::to_string(out.frame_index) + ": " + detail::av_error(rc)};
    out.data.insert(out.data.end(), packet->data, packet->data + packet->size);
    av_packet_unref(packet.get());
  }
  if (out.data.empty()) {
    return Error{"encoder: libx264 held frame " + std::to_string(out.frame_index) +
                 " back (zerolatency should emit every frame at once)"};
  }
  out.nals = parse_annex_b(out.data.data(), out.data.size());
  out.idr = std::any_of(out.nals.begin(), out.nals.end(), [](const NalUnit& u) { return u.type == 5; });
  out.encode_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out.prefilter_ms = prefilter_ms;
  return out;
}

}  // namespace gazecast::encoder
