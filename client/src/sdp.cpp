#include "gazecast/client/sdp.hpp"

#include <cstdio>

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
  s += "m=video " + std::to_string(p.port) + " RTP/AVP " + std::to_string(kPayloadTypeH264) + "\r\n";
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
  s += "a=ssrc:" + std::to_string(p.ssrc) + " cname:gazecast\r\n";
  s += "a=recvonly\r\n";
  return s;
}

}  // namespace gazecast::client
