#pragma once
// The receive side of one node's stream, without sockets or clocks of its own: datagrams in
// (with their arrival time), whole frames out in frame order. It is the jitter/reorder buffer:
// packets are ordered by extended sequence number (wrap-around safe), frames are reassembled by
// RTP timestamp and frame index, a frame still incomplete `deadline_us` after its first packet
// is dropped, and every drop and every rejected datagram is counted.
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/rtp.hpp"

namespace gazecast::client {

struct AssemblerConfig {
  std::int64_t deadline_us = 40000;     // incomplete this long after its first packet: dropped
  // Dropped earlier when a later frame has been complete for this long: the missing packets
  // are not merely reordered (they would have come by then), so waiting for the deadline only
  // delays the frames behind it. 0: wait for the deadline only.
  std::int64_t reorder_window_us = 5000;
  std::uint8_t payload_type = kPayloadTypeH264;
  std::size_t max_pending_frames = 128;  // frames held at once; beyond, the oldest is dropped
  std::size_t max_frame_bytes = 8u << 20;
  // A new SSRC (a restarted server) is adopted after this many consecutive valid packets.
  int ssrc_switch_packets = 16;
};

struct AssembledFrame {
  std::uint32_t frame_index = 0;
  std::uint32_t rtp_timestamp = 0;
  std::uint64_t capture_us = 0;        // server's capture time (steady clock)
  std::int64_t first_packet_us = 0;    // arrival of the frame's first packet
  std::int64_t complete_us = 0;        // arrival of the packet that completed it
  std::size_t packets = 0;
  std::size_t payload_bytes = 0;
  DepacketizedFrame data;
};

enum class DropReason { incomplete, missing, malformed, overflow };
const char* to_string(DropReason r);

struct FrameDrop {
  std::uint32_t frame_index = 0;
  DropReason reason = DropReason::incomplete;
  std::int64_t at_us = 0;
  std::size_t packets_received = 0;
  std::size_t packets_expected = 0;
};

struct AssemblerStats {
  std::uint64_t datagrams = 0;           // every datagram pushed
  std::uint64_t bytes = 0;
  std::uint64_t packets_accepted = 0;
  std::uint64_t garbage = 0;             // not RTP, wrong payload type, no frame info, inconsistent
  std::uint64_t foreign_ssrc = 0;        // another stream's packets (before a switch)
  std::uint64_t duplicates = 0;
  std::uint64_t late_packets = 0;        // for a frame already released or dropped
  std::uint64_t frames_complete = 0;
  std::uint64_t frames_dropped = 0;      // all reasons below together
  std::uint64_t dropped_incomplete = 0;
  std::uint64_t dropped_missing = 0;     // no packet of the frame ever arrived
  std::uint64_t dropped_malformed = 0;   // complete, but its payloads did not depacketize
  std::uint64_t dropped_overflow = 0;
  std::uint64_t ssrc_switches = 0;
  std::uint64_t resyncs = 0;             // the stream jumped back; followed it
};
nlohmann::json to_json(const AssemblerStats& s);

class FrameAssembler {
 public:
  explicit FrameAssembler(const AssemblerConfig& config = {});

  // Takes one datagram that arrived at `now_us`. Never throws on bad input.
  void push(std::span<const std::uint8_t> datagram, std::int64_t now_us);
  // Releases what the clock allows: complete frames in order, incomplete ones past the deadline
  // as drops. push() calls it too.
  void poll(std::int64_t now_us);

  // Frames released since the last call, in frame order.
  std::vector<AssembledFrame> take_frames();
  std::vector<FrameDrop> take_drops();

  // When poll() next has something to decide (the oldest pending frame's deadline); nullopt
  // when nothing is pending.
  std::optional<std::int64_t> next_deadline_us() const;
  const AssemblerStats& stats() const { return stats_; }
  // The next frame index the assembler will release (nullopt before the first packet).
  std::optional<std::uint32_t> next_expected() const;

 private:
  struct Packet {
    std::vector<std::uint8_t> payload;
  };
  struct Pending {
    std::uint32_t rtp_timestamp = 0;
    std::uint64_t capture_us = 0;
    std::uint16_t packet_count = 0;
    std::int64_t base_sequence = 0;  // extended sequence number of packet 0
    std::int64_t first_packet_us = 0;
    std::int64_t last_packet_us = 0;
    std::int64_t complete_us = -1;  // when the last missing packet arrived (-1: not complete)
    std::size_t bytes = 0;
    std::map<std::int64_t, Packet> packets;  // by extended sequence number
    bool complete() const { return packets.size() == packet_count; }
  };

  void drop(std::int64_t index, DropReason reason, std::int64_t now_us, const Pending* p);
  void release(std::int64_t index, Pending& p);
  void reset_stream(std::uint32_t ssrc);
  // The earliest completion time of a pending frame after the head one (nullopt: none).
  std::optional<std::int64_t> later_complete_since() const;

  AssemblerConfig config_;
  AssemblerStats stats_;
  std::optional<std::uint32_t> ssrc_;
  std::uint32_t candidate_ssrc_ = 0;
  int candidate_run_ = 0;
  int late_run_ = 0;
  SequenceUnwrapper seq_;
  std::optional<std::int64_t> next_expected_;  // frame index
  std::map<std::int64_t, Pending> pending_;    // by frame index
  std::vector<AssembledFrame> ready_;
  std::vector<FrameDrop> drops_;
};

}  // namespace gazecast::client
