#pragma once
// The SDP file (RFC 4566, RFC 6184 section 8) that lets a stock receiver take one node's
// stream: `ffmpeg -protocol_whitelist file,udp,rtp -i node0.sdp ...`.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace gazecast::client {

// FEC offered with the stream (fec.hpp): RFC 8627's SDP form, payload type 97 "flexfec", its
// SSRC grouped with the media SSRC as FEC-FR (RFC 5956), L and D and the repair window in its
// fmtp. A receiver that knows no FEC ignores payload type 97.
struct SdpFec {
  std::uint32_t ssrc = 0;
  int columns = 8;               // L
  int rows = 1;                  // D
  int block_frames = 4;          // ours: a block closes after this many frames
  std::int64_t repair_window_us = 50000;  // how long after a media packet its parity may come
};

struct SdpParams {
  std::string session_name = "gazecast";
  std::string address = "127.0.0.1";  // where the node listens
  int port = 5004;                    // RTP port (RTCP, unused, would be port + 1)
  std::uint32_t ssrc = 0;
  // SPS and PPS (NAL units without start codes) for sprop-parameter-sets; may be empty.
  std::vector<std::uint8_t> sps;
  std::vector<std::uint8_t> pps;
  std::optional<SdpFec> fec;
};

std::string make_sdp(const SdpParams& params);
// The FEC a node's SDP offers (nullopt: none, or no well-formed flexfec lines).
std::optional<SdpFec> parse_sdp_fec(const std::string& sdp);
std::string base64(std::span<const std::uint8_t> bytes);

}  // namespace gazecast::client
