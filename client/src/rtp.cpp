#include "gazecast/client/rtp.hpp"
#include "byte_order.hpp"

#include <array>

namespace gazecast::client {
namespace {

using wire::get16, wire::get32, wire::get64, wire::put16, wire::put32, wire::put64;

std::size_t extension_body_size(const RtpHeader& h) {
  std::size_t n = 0;
  if (h.capture_time_us) n += 1 + 8;
  if (h.frame_info) n += 1 + 8;
  if (h.payload_crc) n += 1 + 4;
  return (n + 3) / 4 * 4;  // padded to 32-bit words
}

std::nullopt_t fail(std::string* error, const char* what) {
  if (error) *error = what;
  return std::nullopt;
}

}  // namespace

std::size_t rtp_header_size(const RtpHeader& header) {
  std::size_t ext = extension_body_size(header);
  return kRtpFixedHeader + (ext ? 4 + ext : 0);
}

void write_rtp(const RtpHeader& h, std::span<const std::uint8_t> payload, std::vector<std::uint8_t>& out) {
  const std::size_t ext = extension_body_size(h);
  out.reserve(out.size() + rtp_header_size(h) + payload.size());
  out.push_back(static_cast<std::uint8_t>(0x80 | (ext ? 0x10 : 0)));  // V=2, P=0, X, CC=0
  out.push_back(static_cast<std::uint8_t>((h.marker ? 0x80 : 0) | (h.payload_type & 0x7f)));
  put16(out, h.sequence);
  put32(out, h.timestamp);
  put32(out, h.ssrc);
  if (ext) {
    put16(out, 0xBEDE);  // RFC 8285 one-byte header profile
    put16(out, static_cast<std::uint16_t>(ext / 4));
    const std::size_t start = out.size();
    if (h.capture_time_us) {
      out.push_back(static_cast<std::uint8_t>((kExtCaptureTime << 4) | (8 - 1)));
      put64(out, *h.capture_time_us);
    }
    if (h.frame_info) {
      out.push_back(static_cast<std::uint8_t>((kExtFrameInfo << 4) | (8 - 1)));
      put32(out, h.frame_info->frame_index);
      put16(out, h.frame_info->packet_index);
      put16(out, h.frame_info->packet_count);
    }
    if (h.payload_crc) {
      out.push_back(static_cast<std::uint8_t>((kExtPayloadCrc << 4) | (4 - 1)));
      put32(out, *h.payload_crc);
    }
    while (out.size() - start < ext) out.push_back(0);  // padding bytes (id 0)
  }
  out.insert(out.end(), payload.begin(), payload.end());
}

std::optional<RtpPacketView> parse_rtp(std::span<const std::uint8_t> d, std::string* error) {
  if (d.size() < kRtpFixedHeader) return fail(error, "shorter than an RTP header");
  const std::uint8_t b0 = d[0];
  if ((b0 >> 6) != 2) return fail(error, "RTP version is not 2");
  const bool padding = (b0 & 0x20) != 0;
  const bool extension = (b0 & 0x10) != 0;
  const std::size_t csrc = b0 & 0x0f;
  RtpPacketView v;
  v.header.marker = (d[1] & 0x80) != 0;
  v.header.payload_type = d[1] & 0x7f;
  v.header.sequence = get16(&d[2]);
  v.header.timestamp = get32(&d[4]);
  v.header.ssrc = get32(&d[8]);
  std::size_t pos = kRtpFixedHeader + 4 * csrc;
  std::size_t end = d.size();
  if (pos > end) return fail(error, "CSRC list past the end");
  if (padding) {
    const std::size_t pad = d[end - 1];
    if (pad == 0 || pad > end - pos) return fail(error, "bad padding length");
    end -= pad;
  }
  if (extension) {
    if (end - pos < 4) return fail(error, "extension header past the end");
    const std::uint16_t profile = get16(&d[pos]);
    const std::size_t words = get16(&d[pos + 2]);
    pos += 4;
    if (words * 4 > end - pos) return fail(error, "extension body past the end");
    const std::size_t ext_end = pos + words * 4;
    if (profile == 0xBEDE) {
      std::size_t i = pos;
      while (i < ext_end) {
        const std::uint8_t id = d[i] >> 4;
        if (id == 0) {  // padding byte
          ++i;
          continue;
        }
        if (id == 15) break;  // reserved: stop parsing (RFC 8285 4.2)
        const std::size_t len = static_cast<std::size_t>(d[i] & 0x0f) + 1;
        ++i;
        if (len > ext_end - i) return fail(error, "extension element past the end");
        if (id == kExtCaptureTime && len == 8) v.header.capture_time_us = get64(&d[i]);
        if (id == kExtFrameInfo && len == 8) {
          FrameInfo f;
          f.frame_index = get32(&d[i]);
          f.packet_index = get16(&d[i + 4]);
          f.packet_count = get16(&d[i + 6]);
          v.header.frame_info = f;
        }
        if (id == kExtPayloadCrc && len == 4) v.header.payload_crc = get32(&d[i]);
        i += len;
      }
    }  // other profiles (two-byte, vendor) are skipped whole
    pos = ext_end;
  }
  v.payload = d.subspan(pos, end - pos);
  return v;
}

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t b : bytes) c = table[(c ^ b) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

bool payload_intact(const RtpPacketView& packet) {
  return !packet.header.payload_crc || *packet.header.payload_crc == crc32(packet.payload);
}

std::int64_t SequenceUnwrapper::unwrap(std::uint16_t s) {
  if (!have_) {
    have_ = true;
    highest_ = s;
    return highest_;
  }
  const std::int64_t cycle = highest_ & ~std::int64_t{0xffff};
  std::int64_t best = cycle + s;
  for (std::int64_t c : {cycle - 0x10000, cycle + 0x10000}) {
    const std::int64_t cand = c + s;
    if ((cand > highest_ ? cand - highest_ : highest_ - cand) < (best > highest_ ? best - highest_ : highest_ - best))
      best = cand;
  }
  if (best > highest_) highest_ = best;
  return best;
}

std::int64_t TimestampUnwrapper::unwrap(std::uint32_t t) {
  if (!have_) {
    have_ = true;
    highest_ = t;
    return highest_;
  }
  const std::int64_t cycle = highest_ & ~std::int64_t{0xffffffff};
  std::int64_t best = cycle + t;
  for (std::int64_t c : {cycle - 0x100000000LL, cycle + 0x100000000LL}) {
    const std::int64_t cand = c + t;
    if ((cand > highest_ ? cand - highest_ : highest_ - cand) < (best > highest_ ? best - highest_ : highest_ - best))
      best = cand;
  }
  if (best > highest_) highest_ = best;
  return best;
}

}  // namespace gazecast::client
