#include "gazecast/client/sdp.hpp"

#include <cstdio>
#include <sstream>

#include "gazecast/client/fec.hpp"
#include "gazecast/client/rtp.hpp"

namespace gazecast::client {

std::string base64(std::span<const std::uint8_t> b) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 3 <= b.size(); i += 3) {
    const unsigned v = (b[i] << 16) | (b[i + 1] << 8) | b[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (b.size() - i == 1) {
    const unsigned v = b[i] << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (b.size() - i == 2) {
    const unsigned v = (b[i] << 16) | (b[i + 1] << 8);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

std::string make_sdp(const SdpParams& p) {
  std::string s;
  s += "v=0\r\n";
  s += "o=- " + std::to_string(p.ssrc) + " 1 IN IP4 " + p.address + "\r\n";
  s += "s=" + p.session_name + "\r\n";
  s += "c=IN IP4 " + p.address + "\r\n";
  s += "t=0 0\r\n";
  s += "m=video " + std::to_string(p.port) + " RTP/AVP " + std::to_string(kPayloadTypeH264) +
       (p.fec ? " " + std::to_string(kPayloadTypeFec) : std::string()) + "\r\n";
  s += "a=rtpmap:" + std::to_string(kPayloadTypeH264) + " H264/90000\r\n";
  std::string fmtp = "a=fmtp:" + std::to_string(kPayloadTypeH264) + " packetization-mode=1";
  if (p.sps.size() >= 4) {
    char level[8];
    std::snprintf(level, sizeof level, "%02X%02X%02X", p.sps[1], p.sps[2], p.sps[3]);
    fmtp += ";profile-level-id=";
    fmtp += level;
  }
  if (!p.sps.empty() && !p.pps.empty()) fmtp += ";sprop-parameter-sets=" + base64(p.sps) + "," + base64(p.pps);
  s += fmtp + "\r\n";
  s += "a=extmap:" + std::to_string(kExtCaptureTime) + " " + kExtCaptureTimeUri + "\r\n";
  s += "a=extmap:" + std::to_string(kExtFrameInfo) + " " + kExtFrameInfoUri + "\r\n";
  s += "a=extmap:" + std::to_string(kExtPayloadCrc) + " " + kExtPayloadCrcUri + "\r\n";
  if (p.fec) {
    const std::string pt = std::to_string(kPayloadTypeFec);
    s += "a=rtpmap:" + pt + " flexfec/90000\r\n";
    s += "a=fmtp:" + pt + " repair-window=" + std::to_string(p.fec->repair_window_us) + ";L=" +
         std::to_string(p.fec->columns) + ";D=" + std::to_string(p.fec->rows) + ";ToP=" + (p.fec->rows > 1 ? "1" : "0") +
         ";block-frames=" + std::to_string(p.fec->block_frames) + "\r\n";
    s += "a=ssrc-group:FEC-FR " + std::to_string(p.ssrc) + " " + std::to_string(p.fec->ssrc) + "\r\n";
  }
  s += "a=ssrc:" + std::to_string(p.ssrc) + " cname:gazecast\r\n";
  if (p.fec) s += "a=ssrc:" + std::to_string(p.fec->ssrc) + " cname:gazecast\r\n";
  s += "a=recvonly\r\n";
  return s;
}

std::optional<SdpFec> parse_sdp_fec(const std::string& sdp) {
  const std::string fmtp = "a=fmtp:" + std::to_string(kPayloadTypeFec) + " ";
  const std::string group = "a=ssrc-group:FEC-FR ";
  std::optional<SdpFec> fec;
  bool grouped = false;
  std::istringstream in(sdp);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind(fmtp, 0) == 0) {
      SdpFec f;
      std::istringstream params(line.substr(fmtp.size()));
      std::string kv;
      while (std::getline(params, kv, ';')) {
        const auto eq = kv.find('=');
        if (eq == std::string::npos) continue;
        const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
        try {
          if (k == "repair-window") f.repair_window_us = std::stoll(v);
          else if (k == "L") f.columns = std::stoi(v);
          else if (k == "D") f.rows = std::stoi(v);
          else if (k == "block-frames") f.block_frames = std::stoi(v);
        } catch (const std::exception&) {
          return std::nullopt;  // a number that is none: not an offer we understand
        }
      }
      if (f.columns < 1 || f.columns > static_cast<int>(kFecMaxSpan) || f.rows < 1 || f.block_frames < 1) return std::nullopt;
      if (fec) f.ssrc = fec->ssrc;  // the group line came first
      fec = f;
    } else if (line.rfind(group, 0) == 0) {
      std::istringstream ids(line.substr(group.size()));
      unsigned long media = 0, repair = 0;
      if (ids >> media >> repair) {
        grouped = true;
        if (fec) fec->ssrc = static_cast<std::uint32_t>(repair);
        else {
          fec = SdpFec{};
          fec->ssrc = static_cast<std::uint32_t>(repair);
        }
      }
    }
  }
  if (!fec || !grouped) return std::nullopt;
  return fec;
}

}  // namespace gazecast::client
