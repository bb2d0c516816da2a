#pragma once
// Forward error correction for links whose round trip does not fit the reassembly deadline
// (docs/PROTOCOL.md, FEC). FlexFEC-style (RFC 8627): XOR parity packets with a flexible mask
// over a node's media packets, in rows (L consecutive packets) and, with two rows or more,
// columns (every L-th packet), so one loss per row, or a burst of up to L packets (one per
// column), is repaired without a round trip. A block spans the packets of up to `block_frames`
// frames (a P frame of a small node is one or two datagrams: a block of one frame would cost a
// parity packet per frame); its parity goes out right after the block's last frame.
//
// Wire (ours, in the spirit of RFC 8627, not its exact header): an RTP packet of payload type
// 97 on the media stream's port, its own SSRC and sequence numbers, no header extension, the
// timestamp of the block's last frame; payload: media SSRC u32, SN base u16, mask u64 (bit i:
// media packet SN base + i is protected), length recovery u16 (XOR of the protected datagrams'
// lengths), then the XOR of the protected datagrams, each padded with zeros to the longest.
// Whole datagrams are protected (header, extensions, payload), so a recovered one is the
// original byte for byte and passes the same checks (CRC, frame info) as one that arrived.
#include <cstdint>
#include <deque>
#include <map>
#include <span>
#include <vector>

#include "gazecast/client/rtp.hpp"

namespace gazecast::client {

inline constexpr std::uint8_t kPayloadTypeFec = 97;
inline constexpr std::size_t kFecHeaderBytes = 4 + 2 + 8 + 2;
inline constexpr std::size_t kFecMaxSpan = 64;  // packets one parity can name (its mask)

struct FecConfig {
  int columns = 8;       // L: packets per row
  int rows = 1;          // D: rows per block before it closes (1: row parity only)
  int block_frames = 4;  // a block closes after this many frames at the latest
};

// Sender side, one per node stream.
class FecEncoder {
 public:
  FecEncoder(const FecConfig& config, std::uint32_t fec_ssrc, std::uint16_t first_sequence);
  // A media datagram as sent (RTP, payload type 96).
  void add_media(std::span<const std::uint8_t> datagram);
  // The frame whose packets were just added is complete; returns the parity datagrams when this
  // closes the block (after block_frames frames or rows x columns packets), else nothing.
  std::vector<std::vector<std::uint8_t>> end_frame(std::uint32_t rtp_timestamp);
  std::uint64_t parity_packets() const { return parity_packets_; }
  std::uint64_t parity_bytes() const { return parity_bytes_; }

 private:
  std::vector<std::vector<std::uint8_t>> close_block(std::uint32_t rtp_timestamp);
  std::vector<std::uint8_t> parity(const std::vector<std::size_t>& members, std::uint32_t rtp_timestamp);

  FecConfig cfg_;
  std::uint32_t ssrc_;
  std::uint16_t sequence_;
  std::vector<std::vector<std::uint8_t>> block_;
  std::vector<std::vector<std::uint8_t>> pending_;  // parity of a block closed mid-frame
  int frames_in_block_ = 0;
  std::uint64_t parity_packets_ = 0, parity_bytes_ = 0;
};

struct FecStats {
  std::uint64_t parity_received = 0;
  std::uint64_t parity_garbage = 0;   // parity that did not parse
  std::uint64_t recovered = 0;        // media datagrams rebuilt
  std::uint64_t parity_useless = 0;   // expired with two or more of its packets still missing
};

// Receiver side, one per node stream: keeps the recent media datagrams and the parity packets
// that may still repair something; each arrival may complete a repair, and a repaired packet
// may complete another (rows and columns: iterative decoding). Memory is bounded.
class FecDecoder {
 public:
  explicit FecDecoder(std::size_t media_memory = 512, std::size_t parity_memory = 64)
      : media_memory_(media_memory), parity_memory_(parity_memory) {}
  // Any datagram of the node's port: a parity packet (payload type 97) is taken as one, a media
  // packet is remembered. Returns the media datagrams this made recoverable (to be pushed to
  // the assembler as if they had arrived).
  std::vector<std::vector<std::uint8_t>> push(std::span<const std::uint8_t> datagram);
  static bool is_parity(std::span<const std::uint8_t> datagram) {
    return datagram.size() >= 2 && (datagram[1] & 0x7f) == kPayloadTypeFec;
  }
  const FecStats& stats() const { return stats_; }

 private:
  struct Parity {
    std::uint32_t media_ssrc = 0;
    std::uint16_t base = 0;
    std::uint64_t mask = 0;
    std::uint16_t length_recovery = 0;
    std::vector<std::uint8_t> bits;
  };
  void remember(std::uint32_t ssrc, std::uint16_t seq, std::vector<std::uint8_t> datagram);
  bool have(std::uint32_t ssrc, std::uint16_t seq) const;
  // Tries every held parity until none can repair more; appends what was rebuilt.
  void repair(std::vector<std::vector<std::uint8_t>>& out);

  std::size_t media_memory_, parity_memory_;
  std::map<std::pair<std::uint32_t, std::uint16_t>, std::vector<std::uint8_t>> media_;
  std::deque<std::pair<std::uint32_t, std::uint16_t>> media_order_;
  std::deque<Parity> parities_;
  FecStats stats_;
};

}  // namespace gazecast::client
