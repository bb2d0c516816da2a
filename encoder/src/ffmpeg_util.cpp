#include "ffmpeg_util.hpp"

#include <cstdarg>
#include <cstdio>
#include <mutex>
#include <string>

extern "C" {
#include <libavutil/log.h>
}

#include "gazecast/common/log.hpp"

namespace gazecast::encoder::detail {
namespace {

// Whether the message comes from a decoder (the H.264 decoder logs with its AVCodecContext).
bool from_decoder(void* avcl) {
  if (!avcl) return false;
  const AVClass* cls = *static_cast<const AVClass* const*>(avcl);
  if (!cls) return false;
  const AVClassCategory cat = cls->get_category ? cls->get_category(avcl) : cls->category;
  return cat == AV_CLASS_CATEGORY_DECODER;
}

void callback(void* avcl, int level, const char* fmt, va_list args) {
  if (level > AV_LOG_WARNING) return;  // info and chatter stay quiet
  char line[1024];
  int print_prefix = 1;
  va_list copy;
  va_copy(copy, args);
  av_log_format_line(avcl, level, fmt, copy, line, sizeof line, &print_prefix);
  va_end(copy);
  std::string text(line);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (text.empty()) return;
  // libavcodec's H.264 decoder warns on every frame with more than 32 slices (MAX_SLICES: it
  // keys per-slice reference tables by slice number modulo 32 for deblocking). Our slices all
  // share one reference list, so the aliasing is harmless; slice-max-size streams of big
  // regions have hundreds of slices. Said once, at info.
  if (text.find("Possibly too many slices") != std::string::npos) {
    static std::once_flag once;
    std::call_once(once, [&] { log::info("ffmpeg (said once): ", text); });
    return;
  }
  // A decoder's errors follow packet loss on the wall, where they are expected: the picture is
  // flagged damaged (DecodedFrame::damaged) and the node asks for a key frame. So they are
  // warnings, and its warnings (concealment chatter) debug lines.
  if (from_decoder(avcl)) {
    if (level <= AV_LOG_ERROR) log::warn("ffmpeg: ", text);
    else log::debug("ffmpeg: ", text);
  } else if (level <= AV_LOG_ERROR) {
    log::error("ffmpeg: ", text);
  } else {
    log::warn("ffmpeg: ", text);
  }
}

}  // namespace

void route_ffmpeg_log() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_callback(callback); });
}

}  // namespace gazecast::encoder::detail
