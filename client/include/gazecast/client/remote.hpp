#pragma once
// The remote eye-tracked session (issue 16, docs/ARCHITECTURE.md "The remote session"): one
// viewer, one server. The client sends its gaze every frame (back channel type 16); the server
// renders foveated for the newest gaze, casts only the mask's rays for it and sends their
// colours (samples payload, docs/PROTOCOL.md); the client reconstructs on its own GPU. Lost
// datagrams are asked for again (NACK) until the frame's deadline; what is still missing then
// takes the previous picture's pixels.
//
// These are the session's sockets and timing only (real UDP, POSIX): the renderer calls sit in
// gazecast-server --remote, gazecast-client and gazecast-bench remote.
#include <netinet/in.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/clock.hpp"
#include "gazecast/client/retransmit.hpp"
#include "gazecast/client/samples_payload.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

struct Endpoint {
  std::string host = "127.0.0.1";
  int port = 0;
};
// "HOST:PORT" (an IPv4 address or a name the resolver knows); the message names the part that is wrong.
Result<Endpoint> parse_endpoint(const std::string& text);

// One bound UDP socket, move-only. Receive and send buffers raised (SO_RCVBUFFORCE as root), so
// a frame's few hundred datagrams wait in the kernel instead of being dropped there.
class UdpSocket {
 public:
  static Result<UdpSocket> bind(const std::string& address, int port, int buffer_bytes = 8 << 20);
  UdpSocket(UdpSocket&& o) noexcept : fd_(std::exchange(o.fd_, -1)), port_(o.port_) {}
  UdpSocket& operator=(UdpSocket&& o) noexcept;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  ~UdpSocket();
  int port() const { return port_; }
  bool send_to(std::span<const std::uint8_t> bytes, const sockaddr_in& to) const;
  // Waits up to timeout_us for a datagram; its size, or nullopt on timeout.
  std::optional<std::size_t> receive(std::vector<std::uint8_t>& buffer, sockaddr_in* from, std::int64_t timeout_us) const;

 private:
  UdpSocket(int fd, int port) : fd_(fd), port_(port) {}
  int fd_ = -1;
  int port_ = 0;
};
Result<sockaddr_in> resolve(const Endpoint& endpoint);

// Spreads datagrams at `mbps` (bursts of at most ~1 ms worth), so a frame does not arrive as
// one burst that overflows a receive queue on the way.
class Pacer {
 public:
  explicit Pacer(double mbps) : bytes_per_us_(mbps > 0 ? mbps / 8.0 : 0) {}
  void before_send(std::size_t bytes);

 private:
  double bytes_per_us_;
  double next_us_ = 0;
};

struct RemoteServerConfig {
  std::string address = "127.0.0.1";
  int port = 0;                    // gaze messages and NACKs arrive here (0: any free port)
  std::optional<Endpoint> send_to;  // where the stream goes (default: the sender of the newest gaze)
  SamplesCodecOptions codec;
  double rate_mbps = 400;          // pacing of first transmissions
  std::size_t history = 16384;     // datagrams kept for retransmission
  std::uint32_t ssrc = 0x53414d50;  // "SAMP"
};

struct RemoteServerCounters {
  std::uint64_t gaze_messages = 0;
  std::uint64_t mask_mismatches = 0;  // gaze messages naming another mask (answered, not served)
  std::uint64_t garbage = 0;          // datagrams that were not back-channel messages
  std::uint64_t nack_messages = 0;
  std::uint64_t retransmitted = 0;
  std::uint64_t not_in_history = 0;
  std::uint64_t datagrams_sent = 0;   // first transmissions
  std::uint64_t bytes_sent = 0;       // first transmissions, RTP headers included
  std::uint64_t keyframe_requests = 0;
};

struct SentFrame {
  std::size_t datagrams = 0;
  std::size_t bytes = 0;       // on the wire (RTP headers included)
  double encode_ms = 0;        // coding the samples (0 for pre-packetized streams)
  double send_ms = 0;          // paced sending
};

// The server's sockets: a receiver thread takes gaze messages (keeping the newest) and answers
// NACKs from the history while the caller renders.
class RemoteServer {
 public:
  static Result<std::unique_ptr<RemoteServer>> start(const RemoteServerConfig& config, std::uint64_t mask_hash);
  ~RemoteServer();
  RemoteServer(const RemoteServer&) = delete;
  RemoteServer& operator=(const RemoteServer&) = delete;
  int port() const { return socket_.port(); }
  // The newest gaze with a seq above `after_seq` (-1: any), waiting up to `timeout` for one. A
  // seq far below it is a restarted client and counts as new.
  // arrival_us (optional): when the receiver thread took that gaze off the socket (now_us()).
  std::optional<GazeSampleMsg> wait_gaze(std::int64_t after_seq, std::chrono::milliseconds timeout,
                                         std::int64_t* arrival_us = nullptr);
  // One frame's samples: coded, packetised, paced out and remembered for NACKs.
  Result<SentFrame> send_samples(const SamplesFrameInfo& frame, std::span<const std::uint32_t> colours);
  // One frame's x264-levels access unit (remote_levels.hpp), chunked, paced out, remembered.
  Result<SentFrame> send_bitstream(const SamplesFrameInfo& frame, std::span<const std::uint8_t> annex_b);
  // True once after the client asked for a key frame (back channel type 2: a reference was lost).
  bool take_keyframe_request();
  // A stream packetised elsewhere (the pixel modes of gazecast-bench remote).
  Result<SentFrame> send_datagrams(const std::vector<std::vector<std::uint8_t>>& datagrams);
  // Where the stream goes from now on (instead of the newest gaze's sender).
  Status set_destination(const Endpoint& to);
  RemoteServerCounters counters() const;
  std::uint64_t mask_hash() const { return mask_hash_; }
  void stop();

 private:
  RemoteServer(const RemoteServerConfig& config, UdpSocket socket, std::uint64_t mask_hash);
  void receive_loop();
  std::optional<sockaddr_in> destination() const;
  // Packetises a frame's coded payloads from the stream's next sequence number and paces them
  // out; encode_ms is the time since coding_started (coding plus packetising).
  Result<SentFrame> send_payloads(const std::vector<std::vector<std::uint8_t>>& payloads, const SamplesFrameInfo& frame,
                                  std::chrono::steady_clock::time_point coding_started);

  RemoteServerConfig config_;
  UdpSocket socket_;
  std::uint64_t mask_hash_;
  std::optional<sockaddr_in> fixed_destination_;
  mutable std::mutex mutex_;
  std::condition_variable gaze_cv_;
  std::optional<GazeSampleMsg> newest_;
  std::int64_t newest_arrival_us_ = 0;
  std::optional<sockaddr_in> client_;
  bool keyframe_requested_ = false;
  RetransmitHistory history_;
  RemoteServerCounters counters_;
  std::uint16_t sequence_ = 0;
  std::uint32_t frame_ = 0;
  Pacer pacer_;
  std::atomic<bool> stop_{false};
  std::int64_t last_mismatch_reply_us_ = 0;
  std::thread receiver_;
};

struct RemoteClientConfig {
  Endpoint server;                // where gaze messages and NACKs go
  std::string address = "127.0.0.1";
  int port = 0;                   // the stream arrives here (0: any free port)
  std::int64_t deadline_us = 60000;  // after a frame's first datagram: show what arrived
  bool nack = true;
  std::int64_t nack_delay_us = 2000;  // a gap is asked for after this (reordering on a LAN)
  std::int64_t nack_retry_us = 8000;
  int nack_max_requests = 4;
  // Nothing of the awaited frame yet after this long (and again every time): ask for the next
  // few sequence numbers after the newest datagram, in case the frame was lost whole (a small
  // frame is one or two datagrams). The server answers what it has sent. 0: no probes.
  std::int64_t probe_us = 25000;
  int probe_count = 4;
};

struct ReceivedFrame {
  SamplesFrameInfo info;
  std::vector<std::uint32_t> colours;  // cast order
  std::vector<std::uint8_t> bitstream; // x264_levels: the access unit (bytes not received 0)
  std::vector<std::uint8_t> received;  // per cast ray (x264_levels: per byte)
  std::size_t rays_received = 0;
  bool complete = false;
  std::size_t datagrams = 0, bytes = 0;
  std::size_t chunks = 0, chunks_received = 0;
  std::size_t nacked = 0, repaired = 0;  // datagrams asked for again / of which arrived
  std::int64_t first_us = 0, done_us = 0;
};

struct RemoteClientCounters {
  std::uint64_t datagrams = 0;
  std::uint64_t garbage = 0;   // not a samples datagram (or a chunk that did not fit its frame)
  std::uint64_t stale = 0;     // for an older gaze than the last one sent
  std::uint64_t nack_requests = 0;
};

class RemoteClient {
 public:
  static Result<RemoteClient> create(const RemoteClientConfig& config, std::uint64_t mask_hash);
  int port() const { return socket_.port(); }
  // Sends the gaze (mask hash filled in); the next frame expected is the one rendered for it.
  Status send_gaze(GazeSampleMsg gaze);
  // The frame rendered for the last gaze sent: returned when complete, or at its deadline with
  // what arrived; nullopt when nothing of it came within `timeout_us`. An error when the server
  // holds another mask.
  Result<std::optional<ReceivedFrame>> receive_frame(std::int64_t timeout_us);
  // For other streams on the same socket (gazecast-bench remote's pixel modes).
  std::optional<std::size_t> receive_datagram(std::vector<std::uint8_t>& buffer, std::int64_t timeout_us);
  Status send_nack(std::uint32_t ssrc, std::vector<std::uint16_t> sequences);
  // x264_levels: the picture lost a reference (a slice missing at the deadline); the server's
  // next frame is an IDR frame.
  Status request_keyframe();
  RemoteClientCounters counters() const { return counters_; }

 private:
  RemoteClient(const RemoteClientConfig& config, UdpSocket socket, sockaddr_in server, std::uint64_t mask_hash)
      : config_(config), socket_(std::move(socket)), server_(server), mask_hash_(mask_hash) {}
  RemoteClientConfig config_;
  UdpSocket socket_;
  sockaddr_in server_;
  std::uint64_t mask_hash_;
  std::uint32_t gaze_seq_ = 0;
  std::uint32_t keyframe_seq_ = 0;
  std::uint64_t last_capture_us_ = 0;
  std::optional<std::uint16_t> next_seq_;  // after the newest datagram of the stream
  RemoteClientCounters counters_;
  std::vector<std::uint8_t> buffer_;
};

}  // namespace gazecast::client
