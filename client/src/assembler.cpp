#include "gazecast/client/assembler.hpp"

#include <cstdlib>

#include <nlohmann/json.hpp>

namespace gazecast::client {

const char* to_string(DropReason r) {
  switch (r) {
    case DropReason::incomplete: return "incomplete";
    case DropReason::missing: return "missing";
    case DropReason::malformed: return "malformed";
    case DropReason::overflow: return "overflow";
  }
  return "?";
}

nlohmann::json to_json(const AssemblerStats& s) {
  return {{"datagrams", s.datagrams},
          {"bytes", s.bytes},
          {"packets_accepted", s.packets_accepted},
          {"garbage", s.garbage},
          {"corrupt", s.corrupt},
          {"foreign_ssrc", s.foreign_ssrc},
          {"duplicates", s.duplicates},
          {"late_packets", s.late_packets},
          {"frames_complete", s.frames_complete},
          {"frames_dropped", s.frames_dropped},
          {"dropped_incomplete", s.dropped_incomplete},
          {"dropped_missing", s.dropped_missing},
          {"dropped_malformed", s.dropped_malformed},
          {"dropped_overflow", s.dropped_overflow},
          {"ssrc_switches", s.ssrc_switches},
          {"resyncs", s.resyncs},
          {"nack_requests", s.nack_requests},
          {"nacked_packets", s.nacked_packets},
          {"nack_recovered", s.nack_recovered},
          {"nack_probes", s.nack_probes},
          {"nack_rtt_ms", s.nack_rtt_us / 1000.0}};
}

namespace {
constexpr std::int64_t kMaxGapEvents = 4096;
constexpr int kLateRunResync = 64;
// At most this many sequence numbers become "missing" at once: a larger jump is a restart or a
// forged packet, and asking for thousands of packets would only flood the back channel.
constexpr std::int64_t kMaxMissingSpan = 512;
}  // namespace

FrameAssembler::FrameAssembler(const AssemblerConfig& config) : config_(config) {}

std::optional<std::uint32_t> FrameAssembler::next_expected() const {
  if (!next_expected_) return std::nullopt;
  return static_cast<std::uint32_t>(*next_expected_);
}

void FrameAssembler::reset_stream(std::uint32_t ssrc) {
  ssrc_ = ssrc;
  seq_.reset();
  next_expected_.reset();
  last_released_.reset();
  pending_.clear();
  missing_.clear();
  highest_known_seq_.reset();
  probed_seq_.reset();
  candidate_run_ = 0;
}

std::int64_t FrameAssembler::extend_frame_index(std::uint32_t index) const {
  if (!next_expected_) return index;
  const auto delta = static_cast<std::int32_t>(index - static_cast<std::uint32_t>(*next_expected_));
  return *next_expected_ + delta;
}

void FrameAssembler::note_seen(std::int64_t seq, std::int64_t now_us) {
  auto it = missing_.find(seq);
  if (it == missing_.end()) return;
  if (it->second.requests > 0) {
    ++stats_.nack_recovered;
    // The round trip of a NACK: from its first request (retries sent before the answer could
    // come do not make it shorter; a lost first request makes the sample long, on the safe side).
    const std::int64_t sample = now_us - it->second.first_request_us;
    if (srtt_us_ == 0) {  // RFC 6298 2.2 and 2.3: smoothed round trip and its variation
      srtt_us_ = sample;
      rttvar_us_ = sample / 2;
    } else {
      rttvar_us_ = (3 * rttvar_us_ + std::abs(srtt_us_ - sample)) / 4;
      srtt_us_ = (7 * srtt_us_ + sample) / 8;
    }
    stats_.nack_rtt_us = srtt_us_;
  }
  missing_.erase(it);
}

std::int64_t FrameAssembler::retry_interval_us() const {
  // How long the answer to the last request may still be on its way: one round trip, give or
  // take its variation (RFC 6298's retransmission timeout, srtt + 4 rttvar, without its 1 s
  // floor). Requests themselves keep the short nack_retry spacing: each is another chance
  // against a lost retransmission, which on a 20 ms link with a 40 ms deadline only a request
  // sent in the first 20 ms has.
  // Before the first answer there is no round trip to go by: the answer may come at any time
  // before the deadline (RFC 6298 starts as conservatively, with a 1 s timeout). Giving up
  // after the last short-spaced request instead dropped the frames of a session's first second
  // on a 40 ms link (their answers came 42 ms after the first request), and each dropped frame
  // cost a key frame whose own packets were lost in turn.
  if (srtt_us_ == 0) return config_.deadline_us;
  return std::max(config_.nack_retry_us, srtt_us_ + 4 * rttvar_us_);
}

// A retry sent while the answer to the last request may still be on its way asks the server for
// a second copy of the same datagram, and those copies spend its retransmission budget: at a
// 40 ms round trip, four requests 8 ms apart had the server answer most missing datagrams four
// times, the budget ran dry after a lost key frame and the frames behind it were lost (wall-delay
// benchmark, docs/benchmarks/wall.md). So where the deadline leaves room to wait for that answer
// and still have a retry answered, wait. Where it does not (a 20 ms round trip with a 40 ms
// deadline), keep the short spacing: each early request is another chance against a lost
// retransmission, and only early ones can still be answered in time.
std::int64_t FrameAssembler::retry_spacing_us(const Missing& m) const {
  if (srtt_us_ == 0) return config_.nack_retry_us;
  const std::int64_t wait = retry_interval_us();
  const bool retry_after_wait_in_time = m.last_request_us + wait + srtt_us_ <= m.noticed_us + config_.deadline_us;
  return retry_after_wait_in_time ? wait : config_.nack_retry_us;
}

void FrameAssembler::note_accepted(std::int64_t seq, std::int64_t frame_first_seq, std::int64_t frame_last_seq,
                                   std::int64_t now_us) {
  // Joining a stream: what came before this packet's frame is not ours to ask for.
  if (!highest_known_seq_) highest_known_seq_ = frame_first_seq - 1;
  const std::int64_t top = std::max(seq, frame_last_seq);
  if (top <= *highest_known_seq_) return;
  const std::int64_t from = std::max(*highest_known_seq_ + 1, top - kMaxMissingSpan + 1);
  for (std::int64_t s = from; s <= top; ++s) {
    if (s == seq) continue;
    Missing m{now_us, 0, 0};
    // The probe asked for it already. Counting that request keeps the round trip honest: its
    // answer comes a round trip after the probe, and timed from the request the gap triggers
    // (a frame period later) it read 16-27 ms on a 40 ms link, so the wall gave up on
    // retransmissions that were still on their way.
    if (probed_seq_ && *probed_seq_ == s) {
      m = Missing{now_us, probed_at_us_, 1, probed_at_us_};
      ++stats_.nacked_packets;
    }
    missing_.emplace(s, m);
  }
  highest_known_seq_ = top;
}

// Still to be asked for, or asked for less than a retry interval ago (its answer may be on the way).
bool FrameAssembler::awaiting_retransmission(std::int64_t below_seq, std::int64_t now_us) const {
  if (config_.nack_max_requests <= 0) return false;
  for (auto it = missing_.begin(); it != missing_.end() && it->first < below_seq; ++it)
    if (now_us - it->second.noticed_us <= config_.deadline_us &&
        (it->second.requests < config_.nack_max_requests || now_us - it->second.last_request_us < retry_interval_us()))
      return true;
  return false;
}

void FrameAssembler::forget_missing_through(std::int64_t seq) {
  missing_.erase(missing_.begin(), missing_.upper_bound(seq));
}

std::vector<std::uint16_t> FrameAssembler::take_nacks(std::int64_t now_us) {
  std::vector<std::uint16_t> out;
  if (config_.nack_max_requests <= 0) return out;
  for (auto it = missing_.begin(); it != missing_.end();) {
    Missing& m = it->second;
    if (now_us - m.noticed_us > config_.deadline_us) {  // its frame is past saving
      it = missing_.erase(it);
      continue;
    }
    const bool due = m.requests == 0 ? now_us - m.noticed_us >= config_.nack_delay_us
                                     : now_us - m.last_request_us >= retry_spacing_us(m);
    if (due && m.requests < config_.nack_max_requests) {
      if (m.requests == 0) {
        ++stats_.nacked_packets;
        m.first_request_us = now_us;
      }
      ++m.requests;
      ++stats_.nack_requests;
      m.last_request_us = now_us;
      out.push_back(static_cast<std::uint16_t>(it->first & 0xffff));
    }
    ++it;
  }
  if (config_.probe_after_us > 0 && highest_known_seq_ && now_us - last_accept_us_ >= config_.probe_after_us) {
    const std::int64_t next = *highest_known_seq_ + 1;
    if (probed_seq_ != next) {
      probed_seq_ = next;
      probed_at_us_ = now_us;
      ++stats_.nack_probes;
      ++stats_.nack_requests;
      out.push_back(static_cast<std::uint16_t>(next & 0xffff));
    }
  }
  return out;
}

void FrameAssembler::push(std::span<const std::uint8_t> datagram, std::int64_t now_us) {
  ++stats_.datagrams;
  stats_.bytes += datagram.size();
  auto parsed = parse_rtp(datagram);
  if (!parsed || parsed->header.payload_type != config_.payload_type || !parsed->header.frame_info ||
      parsed->payload.empty()) {
    ++stats_.garbage;
    poll(now_us);
    return;
  }
  const RtpHeader& h = parsed->header;
  const FrameInfo& fi = *h.frame_info;
  if (fi.packet_count == 0 || fi.packet_index >= fi.packet_count || h.marker != (fi.packet_index + 1 == fi.packet_count)) {
    ++stats_.garbage;
    poll(now_us);
    return;
  }
  if (!payload_intact(*parsed)) {
    // Cut short or rewritten on the way: as good as lost (and asked for again like a loss).
    ++stats_.garbage;
    ++stats_.corrupt;
    poll(now_us);
    return;
  }
  if (!ssrc_) {
    reset_stream(h.ssrc);
  } else if (h.ssrc != *ssrc_) {
    if (h.ssrc == candidate_ssrc_) {
      ++candidate_run_;
    } else {
      candidate_ssrc_ = h.ssrc;
      candidate_run_ = 1;
    }
    if (candidate_run_ < config_.ssrc_switch_packets) {
      ++stats_.foreign_ssrc;
      poll(now_us);
      return;
    }
    // A new stream (the server restarted): what is pending of the old one is lost.
    for (auto& [index, p] : pending_) drop(index, DropReason::incomplete, now_us, &p);
    pending_.clear();
    reset_stream(h.ssrc);
    ++stats_.ssrc_switches;
  } else {
    candidate_run_ = 0;
  }

  const std::int64_t seq = seq_.unwrap(h.sequence);
  note_seen(seq, now_us);
  const std::int64_t index = extend_frame_index(fi.frame_index);
  if (!next_expected_) next_expected_ = index;
  if (index < *next_expected_) {
    // Many late packets in a row: the stream went backwards (a restart with the same SSRC, or
    // a corrupt packet that pushed us ahead). Follow it.
    if (++late_run_ >= kLateRunResync) {
      for (auto& [k, old] : pending_) drop(k, DropReason::incomplete, now_us, &old);
      pending_.clear();
      next_expected_ = index;
      last_released_.reset();
      late_run_ = 0;
      ++stats_.resyncs;
    } else {
      ++stats_.late_packets;
      poll(now_us);
      return;
    }
  }
  late_run_ = 0;
  if (last_released_ && index - *last_released_ >= (std::int64_t{1} << 31)) {
    // Half the index space or more past the last frame released: consumers compare 32-bit
    // indices as serial numbers and would take it for an old frame (the index window follows
    // next_expected_, which frames dropped since that release have moved on). No real stream
    // jumps 2^31 frames; a forged or corrupt index.
    ++stats_.garbage;
    poll(now_us);
    return;
  }
  auto it = pending_.find(index);
  if (it == pending_.end()) {
    Pending p;
    p.rtp_timestamp = h.timestamp;
    p.capture_us = h.capture_time_us.value_or(0);
    p.packet_count = fi.packet_count;
    p.base_sequence = seq - fi.packet_index;
    p.first_packet_us = now_us;
    it = pending_.emplace(index, std::move(p)).first;
    // Bounded memory: the oldest pending frames go first.
    while (pending_.size() > config_.max_pending_frames) {
      auto oldest = pending_.begin();
      drop(oldest->first, DropReason::overflow, now_us, &oldest->second);
      if (*next_expected_ <= oldest->first) next_expected_ = oldest->first + 1;
      pending_.erase(oldest);
    }
    it = pending_.find(index);
    if (it == pending_.end()) {
      poll(now_us);
      return;
    }
  }
  Pending& p = it->second;
  if (p.rtp_timestamp != h.timestamp || p.packet_count != fi.packet_count || p.base_sequence != seq - fi.packet_index) {
    ++stats_.garbage;  // claims to belong to this frame but disagrees with its other packets
    poll(now_us);
    return;
  }
  if (p.packets.count(seq)) {
    ++stats_.duplicates;
    poll(now_us);
    return;
  }
  if (p.bytes + parsed->payload.size() > config_.max_frame_bytes) {
    ++stats_.garbage;
    poll(now_us);
    return;
  }
  ++stats_.packets_accepted;
  note_accepted(seq, p.base_sequence, p.base_sequence + p.packet_count - 1, now_us);
  last_accept_us_ = now_us;
  p.bytes += parsed->payload.size();
  p.last_packet_us = now_us;
  p.packets.emplace(seq, Packet{std::vector<std::uint8_t>(parsed->payload.begin(), parsed->payload.end())});
  if (p.complete()) p.complete_us = now_us;
  poll(now_us);
}

void FrameAssembler::drop(std::int64_t index, DropReason reason, std::int64_t now_us, const Pending* p) {
  ++stats_.frames_dropped;
  switch (reason) {
    case DropReason::incomplete: ++stats_.dropped_incomplete; break;
    case DropReason::missing: ++stats_.dropped_missing; break;
    case DropReason::malformed: ++stats_.dropped_malformed; break;
    case DropReason::overflow: ++stats_.dropped_overflow; break;
  }
  FrameDrop d;
  d.frame_index = static_cast<std::uint32_t>(index);
  d.reason = reason;
  d.at_us = now_us;
  if (p) {
    d.packets_received = p->packets.size();
    d.packets_expected = p->packet_count;
    forget_missing_through(p->base_sequence + p->packet_count - 1);
  }
  drops_.push_back(d);
}

void FrameAssembler::release(std::int64_t index, Pending& p) {
  forget_missing_through(p.base_sequence + p.packet_count - 1);
  std::vector<std::span<const std::uint8_t>> payloads;
  payloads.reserve(p.packets.size());
  for (const auto& [seq, pkt] : p.packets) payloads.emplace_back(pkt.payload);
  auto data = depacketize(payloads);
  if (!data) {
    drop(index, DropReason::malformed, p.last_packet_us, &p);
    return;
  }
  AssembledFrame f;
  f.frame_index = static_cast<std::uint32_t>(index);
  f.rtp_timestamp = p.rtp_timestamp;
  f.capture_us = p.capture_us;
  f.first_packet_us = p.first_packet_us;
  f.complete_us = p.last_packet_us;
  f.packets = p.packets.size();
  f.payload_bytes = p.bytes;
  f.stream = stats_.ssrc_switches + stats_.resyncs;
  f.data = std::move(data.value());
  last_released_ = index;
  ++stats_.frames_complete;
  ready_.push_back(std::move(f));
}

std::optional<std::int64_t> FrameAssembler::later_complete_since() const {
  std::optional<std::int64_t> best;
  for (auto it = std::next(pending_.begin()); it != pending_.end(); ++it)
    if (it->second.complete_us >= 0 && (!best || it->second.complete_us < *best)) best = it->second.complete_us;
  return best;
}

void FrameAssembler::poll(std::int64_t now_us) {
  while (!pending_.empty() && next_expected_) {
    auto it = pending_.begin();
    const std::int64_t index = it->first;
    Pending& p = it->second;
    // A later frame complete for a while: what the head frame lacks is lost, not late.
    auto overtaken = [&] {
      if (config_.reorder_window_us <= 0) return false;
      // What the head lacks is still being asked for: a retransmission is on its way, not lost
      // yet (the deadline still bounds the wait).
      const std::int64_t gap_end = index > *next_expected_ ? p.base_sequence : p.base_sequence + p.packet_count;
      if (awaiting_retransmission(gap_end, now_us)) return false;
      std::optional<std::int64_t> since;
      if (index > *next_expected_ && p.complete_us >= 0) since = p.complete_us;  // the gap is before `p`
      else since = later_complete_since();
      return since && now_us - *since >= config_.reorder_window_us;
    };
    if (index > *next_expected_) {
      // Frames between next_expected and this one never sent a packet: wait for stragglers as
      // long as this frame's own deadline (or the reorder window), then count them as missing.
      if (now_us - p.first_packet_us < config_.deadline_us && !overtaken()) break;
      if (index - *next_expected_ > kMaxGapEvents) {
        // A jump this large is a restarted or corrupt stream, not loss: one event, no flood.
        drop(*next_expected_, DropReason::missing, now_us, nullptr);
      } else {
        for (std::int64_t k = *next_expected_; k < index; ++k) drop(k, DropReason::missing, now_us, nullptr);
      }
      next_expected_ = index;
      continue;
    }
    if (p.complete()) {
      release(index, p);
    } else if (now_us - p.first_packet_us >= config_.deadline_us || overtaken()) {
      drop(index, DropReason::incomplete, now_us, &p);
    } else {
      break;
    }
    pending_.erase(it);
    next_expected_ = index + 1;
  }
}

std::optional<std::int64_t> FrameAssembler::next_deadline_us() const {
  if (pending_.empty()) return std::nullopt;
  std::int64_t t = pending_.begin()->second.first_packet_us + config_.deadline_us;
  if (config_.reorder_window_us > 0)
    if (auto since = later_complete_since()) t = std::min(t, *since + config_.reorder_window_us);
  return t;
}

std::vector<AssembledFrame> FrameAssembler::take_frames() {
  std::vector<AssembledFrame> out;
  out.swap(ready_);
  return out;
}

std::vector<FrameDrop> FrameAssembler::take_drops() {
  std::vector<FrameDrop> out;
  out.swap(drops_);
  return out;
}

}  // namespace gazecast::client
