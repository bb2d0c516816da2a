#include "gazecast/client/h264_rtp.hpp"

#include <algorithm>
#include <stdexcept>

namespace gazecast::client {
namespace {

constexpr std::uint8_t kStartCode[4] = {0, 0, 0, 1};

void append_nal(std::vector<std::uint8_t>& out, std::span<const std::uint8_t> nal, DepacketizedFrame& f) {
  out.insert(out.end(), std::begin(kStartCode), std::end(kStartCode));
  out.insert(out.end(), nal.begin(), nal.end());
  const int type = nal[0] & 0x1f;
  if (type == 5) f.idr = true;
  if (type == 7 || type == 8) f.parameter_sets = true;
}

}  // namespace

std::vector<std::span<const std::uint8_t>> split_annex_b(std::span<const std::uint8_t> s) {
  std::vector<std::span<const std::uint8_t>> nals;
  const std::size_t n = s.size();
  std::size_t i = 0;
  std::size_t start = n;  // payload start of the current NAL, n = none yet
  while (i + 3 <= n) {
    if (s[i] == 0 && s[i + 1] == 0 && s[i + 2] == 1) {
      if (start < n) {
        std::size_t end = i;
        while (end > start && s[end - 1] == 0) --end;  // trailing zero of a 4-byte start code
        if (end > start) nals.push_back(s.subspan(start, end - start));
      }
      i += 3;
      start = i;
    } else {
      ++i;
    }
  }
  if (start < n) nals.push_back(s.subspan(start));
  return nals;
}

std::uint32_t access_unit_crc(std::span<const std::uint8_t> annex_b) {
  std::vector<std::uint8_t> joined;
  for (auto nal : split_annex_b(annex_b)) joined.insert(joined.end(), nal.begin(), nal.end());
  return crc32(joined);
}

H264Packetizer::H264Packetizer(const PacketizerConfig& config) : config_(config), sequence_(config.first_sequence) {
  if (config_.max_payload < 16) throw std::invalid_argument("H264Packetizer: max_payload below 16 bytes");
}

std::vector<std::vector<std::uint8_t>> H264Packetizer::packetize(std::span<const std::span<const std::uint8_t>> nals,
                                                                 std::uint32_t rtp_timestamp,
                                                                 std::uint64_t capture_time_us,
                                                                 std::uint32_t frame_index) {
  // First cut payloads, then write headers: each packet's frame info names the packet count.
  std::vector<std::vector<std::uint8_t>> payloads;
  const std::size_t max = config_.max_payload;
  for (const auto& nal : nals) {
    if (nal.empty()) continue;
    if (nal.size() <= max) {
      payloads.emplace_back(nal.begin(), nal.end());
      continue;
    }
    // FU-A: indicator keeps F and NRI, header carries S/E and the original type.
    const std::uint8_t indicator = static_cast<std::uint8_t>((nal[0] & 0xe0) | kNalFuA);
    const std::uint8_t type = nal[0] & 0x1f;
    const std::size_t chunk = max - 2;
    for (std::size_t pos = 1; pos < nal.size(); pos += chunk) {
      const std::size_t len = std::min(chunk, nal.size() - pos);
      std::vector<std::uint8_t> p;
      p.reserve(len + 2);
      p.push_back(indicator);
      std::uint8_t header = type;
      if (pos == 1) header |= 0x80;
      if (pos + len == nal.size()) header |= 0x40;
      p.push_back(header);
      p.insert(p.end(), nal.begin() + static_cast<std::ptrdiff_t>(pos), nal.begin() + static_cast<std::ptrdiff_t>(pos + len));
      payloads.push_back(std::move(p));
    }
  }
  if (payloads.size() > 0xffff) throw std::length_error("H264Packetizer: frame needs more than 65535 packets");
  std::vector<std::vector<std::uint8_t>> out;
  out.reserve(payloads.size());
  for (std::size_t i = 0; i < payloads.size(); ++i) {
    RtpHeader h;
    h.marker = i + 1 == payloads.size();
    h.payload_type = kPayloadTypeH264;
    h.sequence = sequence_++;
    h.timestamp = rtp_timestamp;
    h.ssrc = config_.ssrc;
    h.capture_time_us = capture_time_us;
    h.frame_info = FrameInfo{frame_index, static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(payloads.size())};
    h.payload_crc = crc32(payloads[i]);
    std::vector<std::uint8_t> d;
    write_rtp(h, payloads[i], d);
    out.push_back(std::move(d));
  }
  return out;
}

Result<DepacketizedFrame> depacketize(std::span<const std::span<const std::uint8_t>> payloads) {
  DepacketizedFrame f;
  std::vector<std::uint8_t> fu;  // the NAL unit an FU-A run is rebuilding
  bool in_fu = false;
  for (std::size_t k = 0; k < payloads.size(); ++k) {
    const auto p = payloads[k];
    auto bad = [&](const char* what) { return Error{"packet " + std::to_string(k) + " of the frame: " + what}; };
    if (p.empty()) return bad("empty payload");
    if (p[0] & 0x80) return bad("forbidden_zero_bit set");
    const std::uint8_t type = p[0] & 0x1f;
    if (in_fu && type != kNalFuA) return bad("FU-A run cut short");
    if (type >= 1 && type <= 23) {
      append_nal(f.annex_b, p, f);
    } else if (type == kNalStapA) {
      std::size_t i = 1;
      while (i < p.size()) {
        if (p.size() - i < 2) return bad("STAP-A size field past the end");
        const std::size_t len = (static_cast<std::size_t>(p[i]) << 8) | p[i + 1];
        i += 2;
        if (len == 0 || len > p.size() - i) return bad("STAP-A unit past the end");
        append_nal(f.annex_b, p.subspan(i, len), f);
        i += len;
      }
    } else if (type == kNalFuA) {
      if (p.size() < 3) return bad("FU-A shorter than 3 bytes");
      const bool start = (p[1] & 0x80) != 0;
      const bool end = (p[1] & 0x40) != 0;
      if (start && end) return bad("FU-A with both start and end bits");
      if (start) {
        if (in_fu) return bad("FU-A start inside a run");
        in_fu = true;
        fu.clear();
        fu.push_back(static_cast<std::uint8_t>((p[0] & 0xe0) | (p[1] & 0x1f)));
      } else if (!in_fu) {
        return bad("FU-A fragment without its start");
      } else if ((fu[0] & 0x1f) != (p[1] & 0x1f)) {
        return bad("FU-A fragment of another NAL type");
      }
      fu.insert(fu.end(), p.begin() + 2, p.end());
      if (end) {
        append_nal(f.annex_b, fu, f);
        in_fu = false;
      }
    } else {
      return bad("NAL/packet type not allowed in packetization-mode 1");
    }
  }
  if (in_fu) return Error{"frame ends inside an FU-A run"};
  if (f.annex_b.empty()) return Error{"frame holds no NAL unit"};
  return f;
}

}  // namespace gazecast::client
