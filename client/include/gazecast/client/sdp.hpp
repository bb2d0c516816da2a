#pragma once
// The SDP file (RFC 4566, RFC 6184 section 8) that lets a stock receiver take one node's
// stream: `ffmpeg -protocol_whitelist file,udp,rtp -i node0.sdp ...`.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace gazecast::client {

struct SdpParams {
  std::string session_name = "gazecast";
  std::string address = "127.0.0.1";  // where the node listens
  int port = 5004;                    // RTP port (RTCP, unused, would be port + 1)
  std::uint32_t ssrc = 0;
  // SPS and PPS (NAL units without start codes) for sprop-parameter-sets; may be empty.
  std::vector<std::uint8_t> sps;
  std::vector<std::uint8_t> pps;
};

std::string make_sdp(const SdpParams& params);
std::string base64(std::span<const std::uint8_t> bytes);

}  // namespace gazecast::client
