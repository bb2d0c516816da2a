#pragma once
// RTP (RFC 3550) fixed header and the RFC 8285 one-byte header extension gazecast uses to carry
// the server's capture time and the frame's position in the stream (docs/PROTOCOL.md).
// Parsing never trusts its input: every length is checked against the datagram's size, so a
// garbage datagram yields an error, never a read out of bounds.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace gazecast::client {

inline constexpr std::uint8_t kPayloadTypeH264 = 96;   // dynamic PT, named in the SDP
inline constexpr std::uint32_t kRtpClock = 90000;      // H.264 video clock (RFC 6184)
inline constexpr std::size_t kRtpFixedHeader = 12;
inline constexpr std::uint8_t kExtCaptureTime = 1;     // extmap id: capture time, 8 bytes
inline constexpr std::uint8_t kExtFrameInfo = 2;       // extmap id: frame info, 8 bytes
inline constexpr std::uint8_t kExtPayloadCrc = 3;      // extmap id: CRC-32 of the payload, 4 bytes
inline constexpr const char* kExtCaptureTimeUri = "urn:gazecast:rtp-hdrext:capture-time-us";
inline constexpr const char* kExtFrameInfoUri = "urn:gazecast:rtp-hdrext:frame-info";
inline constexpr const char* kExtPayloadCrcUri = "urn:gazecast:rtp-hdrext:payload-crc32";

// Where a packet sits in its frame: the server's frame counter (the same on every node's
// stream) and the packet's index among the frame's `packet_count` packets.
struct FrameInfo {
  std::uint32_t frame_index = 0;
  std::uint16_t packet_index = 0;
  std::uint16_t packet_count = 0;
};

struct RtpHeader {
  bool marker = false;
  std::uint8_t payload_type = kPayloadTypeH264;
  std::uint16_t sequence = 0;
  std::uint32_t timestamp = 0;
  std::uint32_t ssrc = 0;
  // From the one-byte header extension (absent when the packet carries none).
  std::optional<std::uint64_t> capture_time_us;  // steady_clock microseconds at the server
  std::optional<FrameInfo> frame_info;
  // CRC-32 of the payload as the sender wrote it. UDP's checksum does not cover a datagram that
  // a middlebox (or our fault relay) cut short or rewrote and re-sent, and RTP has no length
  // field, so without it a truncated slice would reach the decoder as a "complete" frame.
  std::optional<std::uint32_t> payload_crc;
};

// A parsed datagram: the header and a view of the payload inside the caller's buffer.
struct RtpPacketView {
  RtpHeader header;
  std::span<const std::uint8_t> payload;
};

// Appends header (+ extension when capture time or frame info is set) and payload to `out`.
void write_rtp(const RtpHeader& header, std::span<const std::uint8_t> payload, std::vector<std::uint8_t>& out);
// Bytes write_rtp puts before the payload for this header.
std::size_t rtp_header_size(const RtpHeader& header);

// CRC-32 (IEEE 802.3, the zlib polynomial) of `bytes`.
std::uint32_t crc32(std::span<const std::uint8_t> bytes);
// False when the packet carries a payload CRC that its payload does not match.
bool payload_intact(const RtpPacketView& packet);

// Parses one datagram. Errors name what was wrong (too short, version, CSRC/extension/padding
// lengths past the end, malformed extension elements).
std::optional<RtpPacketView> parse_rtp(std::span<const std::uint8_t> datagram, std::string* error = nullptr);

// Extends 16-bit RTP sequence numbers to 64 bits across wrap-around: each new number is placed
// in the cycle that puts it closest to the highest number seen so far (RFC 3550 A.1 in spirit).
class SequenceUnwrapper {
 public:
  std::int64_t unwrap(std::uint16_t sequence);
  void reset() { have_ = false; }

 private:
  bool have_ = false;
  std::int64_t highest_ = 0;
};

// Same for 32-bit RTP timestamps.
class TimestampUnwrapper {
 public:
  std::int64_t unwrap(std::uint32_t timestamp);
  void reset() { have_ = false; }

 private:
  bool have_ = false;
  std::int64_t highest_ = 0;
};

}  // namespace gazecast::client
