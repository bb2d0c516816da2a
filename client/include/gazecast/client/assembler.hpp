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
  // delays the frames behind it. Not while NACKs for them are still due (a retransmission may
  // come). 0: wait for the deadline only.
  std::int64_t reorder_window_us = 5000;
  std::uint8_t payload_type = kPayloadTypeH264;
  std::size_t max_pending_frames = 128;  // frames held at once; beyond, the oldest is dropped
  std::size_t max_frame_bytes = 8u << 20;
  // A new SSRC (a restarted server) is adopted after this many consecutive valid packets.
  int ssrc_switch_packets = 16;
  // Retransmission requests (generic NACK, RFC 4585 6.2.1; docs/PROTOCOL.md): a packet known to
  // be missing (a gap in the sequence numbers, or a frame's packet count says more are due) is
  // asked for once it has been missing `nack_delay_us` (what reordering on a LAN may take), then
  // again every `nack_retry_us`, at most `nack_max_requests` times, and never after its frame's
  // deadline. Once the NACK round trip is measured, a retry waits for the answer to the last
  // request (srtt + 4 rttvar) where the deadline still leaves time for the retry's own answer
  // after that. 0 requests: take_nacks() never returns anything.
  int nack_max_requests = 4;
  std::int64_t nack_delay_us = 2000;
  std::int64_t nack_retry_us = 8000;
  // A frame lost whole leaves no gap until the next frame arrives, a frame period later. With
  // the sender's frame period known, a receiver that has accepted nothing for this long asks
  // once for the next sequence number (a probe: the sender answers if it sent it, and counts
  // it as not in its history if not). 0: no probes.
  std::int64_t probe_after_us = 0;
};

struct AssembledFrame {
  std::uint32_t frame_index = 0;
  std::uint32_t rtp_timestamp = 0;
  std::uint64_t capture_us = 0;        // server's capture time (steady clock)
  std::int64_t first_packet_us = 0;    // arrival of the frame's first packet
  std::int64_t complete_us = 0;        // arrival of the packet that completed it
  std::size_t packets = 0;
  std::size_t payload_bytes = 0;
  // How many times the stream restarted (new SSRC, or followed backwards) before this frame:
  // frame indices start again with a restarted server, so (stream, frame_index) is the key.
  std::uint64_t stream = 0;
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
  std::uint64_t corrupt = 0;             // of which: payload does not match its CRC (cut short, rewritten)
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
  std::uint64_t nack_requests = 0;       // sequence numbers asked for (each retry counts)
  std::uint64_t nacked_packets = 0;      // distinct sequence numbers asked for at least once
  std::uint64_t nack_recovered = 0;      // of which: arrived afterwards
  std::uint64_t nack_probes = 0;         // of nack_requests: probes for the next sequence number
  // Smoothed round trip of a NACK (first request to the packet's arrival; 0: none measured).
  // A frame is not given up for the reorder window while srtt + 4 rttvar have not passed since
  // its last request: on a link with delay the answer is that far away.
  std::int64_t nack_rtt_us = 0;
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
  // Sequence numbers (the 16 bits on the wire) to ask the sender for now; marks them asked.
  std::vector<std::uint16_t> take_nacks(std::int64_t now_us);
  // The SSRC of the stream being assembled (0 before the first packet).
  std::uint32_t ssrc() const { return ssrc_.value_or(0); }

  // When poll() next has something to decide (the oldest pending frame's deadline); nullopt
  // when nothing is pending.
  std::optional<std::int64_t> next_deadline_us() const;
  // Packets known to be missing that take_nacks() may still ask for (or probe for): the
  // receiver keeps polling it often while there are any, even with no frame pending.
  bool nacks_pending() const { return !missing_.empty(); }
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

  struct Missing {
    std::int64_t noticed_us = 0;
    std::int64_t last_request_us = 0;
    int requests = 0;
    std::int64_t first_request_us = 0;
  };
  // Bookkeeping of what has not arrived (for take_nacks).
  void note_seen(std::int64_t seq, std::int64_t now_us);
  std::int64_t retry_interval_us() const;
  std::int64_t retry_spacing_us(const Missing& m) const;
  void note_accepted(std::int64_t seq, std::int64_t frame_first_seq, std::int64_t frame_last_seq, std::int64_t now_us);
  void forget_missing_through(std::int64_t seq);
  // A packet below `below_seq` is missing and will still be asked for (or was, recently).
  bool awaiting_retransmission(std::int64_t below_seq, std::int64_t now_us) const;
  // The frame index on the wire extended to 64 bits as a serial number (RFC 1982) around the
  // next expected index, so a forged index 2^31 ahead reads as old, not as far in the future.
  std::int64_t extend_frame_index(std::uint32_t index) const;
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
  std::optional<std::int64_t> last_released_;  // frame index of the newest frame released
  std::map<std::int64_t, Pending> pending_;    // by frame index
  std::map<std::int64_t, Missing> missing_;    // by extended sequence number
  std::optional<std::int64_t> highest_known_seq_;  // highest sequence number known to exist
  std::int64_t last_accept_us_ = 0;
  std::optional<std::int64_t> probed_seq_;  // the last sequence number probed for
  std::int64_t probed_at_us_ = 0;           // when
  std::int64_t srtt_us_ = 0;                // smoothed NACK round trip (0: none yet)
  std::int64_t rttvar_us_ = 0;              // ...and its mean deviation
  std::vector<AssembledFrame> ready_;
  std::vector<FrameDrop> drops_;
};

}  // namespace gazecast::client
