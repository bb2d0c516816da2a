#include "gazecast/encoder/h264_decoder.hpp"

#include <cstring>
#include <string>

#include "ffmpeg_util.hpp"

extern "C" {
#include <libavutil/imgutils.h>
#include <libavutil/video_enc_params.h>
}

namespace gazecast::encoder {

struct H264Decoder::Impl {
  detail::CodecContextPtr ctx;
  detail::FramePtr frame;
  detail::PacketPtr packet;

  Result<std::vector<DecodedFrame>> drain();
};

H264Decoder::H264Decoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
H264Decoder::H264Decoder(H264Decoder&&) noexcept = default;
H264Decoder& H264Decoder::operator=(H264Decoder&&) noexcept = default;
H264Decoder::~H264Decoder() = default;

Result<H264Decoder> H264Decoder::create(const DecoderOptions& options) {
  detail::route_ffmpeg_log();
  const AVCodec* codec = avcodec_find_decoder(AV_CODEC_ID_H264);
  if (!codec) return Error{"decoder: this FFmpeg has no H.264 decoder"};
  auto impl = std::make_unique<Impl>();
  impl->ctx.reset(avcodec_alloc_context3(codec));
  impl->frame.reset(av_frame_alloc());
  impl->packet.reset(av_packet_alloc());
  if (!impl->ctx || !impl->frame || !impl->packet) return Error{"decoder: out of memory"};
  impl->ctx->thread_count = 1;
  impl->ctx->flags |= AV_CODEC_FLAG_LOW_DELAY;
  if (options.export_qp) impl->ctx->export_side_data |= AV_CODEC_EXPORT_DATA_VIDEO_ENC_PARAMS;
  int rc = avcodec_open2(impl->ctx.get(), codec, nullptr);
  if (rc < 0) return Error{"decoder: opening the H.264 decoder failed: " + detail::av_error(rc)};
  return H264Decoder(std::move(impl));
}

Result<std::vector<DecodedFrame>> H264Decoder::Impl::drain() {
  std::vector<DecodedFrame> out;
  for (;;) {
    int rc = avcodec_receive_frame(ctx.get(), frame.get());
    if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) break;
    if (rc < 0) return Error{"decoder: " + detail::av_error(rc)};
    AVFrame* f = frame.get();
    if (f->format != AV_PIX_FMT_YUV420P && f->format != AV_PIX_FMT_YUVJ420P) {
      av_frame_unref(f);
      return Error{"decoder: expected YUV 4:2:0 8-bit pictures"};
    }
    DecodedFrame d;
    d.picture = Yuv420Image(f->width, f->height);
    av_image_copy_plane(d.picture.y.data(), d.picture.width, f->data[0], f->linesize[0], f->width, f->height);
    av_image_copy_plane(d.picture.u.data(), d.picture.chroma_width(), f->data[1], f->linesize[1],
                        d.picture.chroma_width(), d.picture.chroma_height());
    av_image_copy_plane(d.picture.v.data(), d.picture.chroma_width(), f->data[2], f->linesize[2],
                        d.picture.chroma_width(), d.picture.chroma_height());
    d.key = f->key_frame != 0;
    d.damaged = f->decode_error_flags != 0 || (f->flags & AV_FRAME_FLAG_CORRUPT) != 0;
    d.picture_type = av_get_picture_type_char(f->pict_type);
    d.mb_width = (f->width + 15) / 16;
    d.mb_height = (f->height + 15) / 16;
    if (AVFrameSideData* sd = av_frame_get_side_data(f, AV_FRAME_DATA_VIDEO_ENC_PARAMS)) {
      const auto* par = reinterpret_cast<const AVVideoEncParams*>(sd->data);
      d.mb_qp.assign(static_cast<std::size_t>(d.mb_width) * d.mb_height, par->qp);
      for (unsigned i = 0; i < par->nb_blocks; ++i) {
        const AVVideoBlockParams* b = av_video_enc_params_block(const_cast<AVVideoEncParams*>(par), i);
        int mx = b->src_x / 16;
        int my = b->src_y / 16;
        if (mx < 0 || my < 0 || mx >= d.mb_width || my >= d.mb_height) continue;
        d.mb_qp[static_cast<std::size_t>(my) * d.mb_width + mx] = par->qp + b->delta_qp;
      }
    }
    av_frame_unref(f);
    out.push_back(std::move(d));
  }
  return out;
}

Result<std::vector<DecodedFrame>> H264Decoder::decode(const std::uint8_t* data, std::size_t size) {
  Impl& s = *impl_;
  int rc = av_new_packet(s.packet.get(), static_cast<int>(size));
  if (rc < 0) return Error{"decoder: " + detail::av_error(rc)};
  std::memcpy(s.packet->data, data, size);
  rc = avcodec_send_packet(s.ctx.get(), s.packet.get());
  av_packet_unref(s.packet.get());
  if (rc < 0 && rc != AVERROR(EAGAIN)) return Error{"decoder: bad H.264 access unit: " + detail::av_error(rc)};
  return s.drain();
}

Result<std::vector<DecodedFrame>> H264Decoder::flush() {
  int rc = avcodec_send_packet(impl_->ctx.get(), nullptr);
  if (rc < 0 && rc != AVERROR_EOF) return Error{"decoder: flush: " + detail::av_error(rc)};
  return impl_->drain();
}

}  // namespace gazecast::encoder
