#pragma once
// The H.264 RTP payload format (RFC 6184, packetization-mode 1) as gazecast uses it: a NAL unit
// that fits the payload budget travels as a single NAL unit packet, a larger one as FU-A
// fragments; STAP-A is understood on receive. Every packet carries the frame-info and
// capture-time header extensions (rtp.hpp), the last packet of a frame the marker bit.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "gazecast/client/rtp.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

inline constexpr std::uint8_t kNalStapA = 24;
inline constexpr std::uint8_t kNalFuA = 28;

// Splits an Annex B byte stream (3- or 4-byte start codes) into NAL units without their start
// codes. Bytes before the first start code are ignored.
std::vector<std::span<const std::uint8_t>> split_annex_b(std::span<const std::uint8_t> stream);

// CRC-32 of an access unit's NAL units (start codes left out, so 3- and 4-byte start codes give
// the same value): the server reports it per frame and node, the wall per decoded frame, and a
// test compares them to prove a shown frame's bitstream arrived intact.
std::uint32_t access_unit_crc(std::span<const std::uint8_t> annex_b);

struct PacketizerConfig {
  std::uint32_t ssrc = 0;
  std::uint16_t first_sequence = 0;
  // Bytes of RTP payload per datagram (the H.264 part; the RTP header and extension come on top).
  std::size_t max_payload = 1200;
};

// One node's RTP stream. Packets of a frame come out in sending order; sequence numbers run on
// across frames (and wrap at 65535).
class H264Packetizer {
 public:
  explicit H264Packetizer(const PacketizerConfig& config);

  // One datagram per element. `nals` are NAL units without start codes.
  std::vector<std::vector<std::uint8_t>> packetize(std::span<const std::span<const std::uint8_t>> nals,
                                                   std::uint32_t rtp_timestamp, std::uint64_t capture_time_us,
                                                   std::uint32_t frame_index);
  std::uint16_t next_sequence() const { return sequence_; }
  const PacketizerConfig& config() const { return config_; }

 private:
  PacketizerConfig config_;
  std::uint16_t sequence_;
};

// Rebuilds the Annex B access unit from a frame's payloads in sequence order. Fails on a
// malformed payload (an FU-A fragment without its start, an aggregate whose sizes run past its
// end, a NAL type packetization-mode 1 does not allow); the message names the packet.
struct DepacketizedFrame {
  std::vector<std::uint8_t> annex_b;
  bool idr = false;            // holds an IDR slice (type 5)
  bool parameter_sets = false; // holds SPS and PPS
};
Result<DepacketizedFrame> depacketize(std::span<const std::span<const std::uint8_t>> payloads);

}  // namespace gazecast::client
