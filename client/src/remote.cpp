#include "gazecast/client/remote.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>

#include "gazecast/common/log.hpp"

namespace gazecast::client {

Result<Endpoint> parse_endpoint(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size())
    return Error{"'" + text + "' is not HOST:PORT"};
  Endpoint e;
  e.host = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  char* end = nullptr;
  long p = std::strtol(port.c_str(), &end, 10);
  if (*end != '\0' || p < 1 || p > 65535) return Error{"'" + text + "': port '" + port + "' is not 1..65535"};
  e.port = static_cast<int>(p);
  return e;
}

Result<sockaddr_in> resolve(const Endpoint& e) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const int rc = getaddrinfo(e.host.c_str(), nullptr, &hints, &res);
  if (rc != 0 || !res) return Error{"cannot resolve '" + e.host + "': " + gai_strerror(rc)};
  sockaddr_in a{};
  std::memcpy(&a, res->ai_addr, sizeof(a));
  freeaddrinfo(res);
  a.sin_port = htons(static_cast<std::uint16_t>(e.port));
  return a;
}

Result<UdpSocket> UdpSocket::bind(const std::string& address, int port, int buffer_bytes) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Error{std::string("socket: ") + std::strerror(errno)};
  UdpSocket s(fd, 0);
  for (int opt : {SO_RCVBUF, SO_SNDBUF}) (void)setsockopt(fd, SOL_SOCKET, opt, &buffer_bytes, sizeof(buffer_bytes));
  (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &buffer_bytes, sizeof(buffer_bytes));  // root only; else the cap above
  auto where = resolve(Endpoint{address, port == 0 ? 1 : port});
  if (!where) return where.error();
  sockaddr_in a = *where;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof(a)) != 0)
    return Error{"bind " + address + ":" + std::to_string(port) + ": " + std::strerror(errno)};
  socklen_t len = sizeof(a);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  s.port_ = ntohs(a.sin_port);
  return s;
}

UdpSocket& UdpSocket::operator=(UdpSocket&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(o.fd_, -1);
    port_ = o.port_;
  }
  return *this;
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpSocket::send_to(std::span<const std::uint8_t> bytes, const sockaddr_in& to) const {
  const ssize_t n = ::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof(to));
  return n == static_cast<ssize_t>(bytes.size());
}

std::optional<std::size_t> UdpSocket::receive(std::vector<std::uint8_t>& buffer, sockaddr_in* from,
                                              std::int64_t timeout_us) const {
  if (buffer.size() < 65536) buffer.resize(65536);
  pollfd p{fd_, POLLIN, 0};
  const int ms = timeout_us <= 0 ? 0 : static_cast<int>((timeout_us + 999) / 1000);
  if (::poll(&p, 1, ms) <= 0) return std::nullopt;
  sockaddr_in a{};
  socklen_t len = sizeof(a);
  const ssize_t n = ::recvfrom(fd_, buffer.data(), buffer.size(), MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&a), &len);
  if (n < 0) return std::nullopt;
  if (from) *from = a;
  return static_cast<std::size_t>(n);
}

void Pacer::before_send(std::size_t bytes) {
  if (bytes_per_us_ <= 0) return;
  const double now = static_cast<double>(now_us());
  if (next_us_ < now - 1000) next_us_ = now;  // idle: no credit beyond one burst
  next_us_ += static_cast<double>(bytes) / bytes_per_us_;
  if (next_us_ > now + 1000) std::this_thread::sleep_for(std::chrono::microseconds(static_cast<std::int64_t>(next_us_ - now)));
}

// ---------------------------------------------------------------------------------------- server

RemoteServer::RemoteServer(const RemoteServerConfig& config, UdpSocket socket, std::uint64_t mask_hash)
    : config_(config), socket_(std::move(socket)), mask_hash_(mask_hash), history_(config.history),
      pacer_(config.rate_mbps) {}

Result<std::unique_ptr<RemoteServer>> RemoteServer::start(const RemoteServerConfig& config, std::uint64_t mask_hash) {
  auto sock = UdpSocket::bind(config.address, config.port);
  if (!sock) return sock.error().wrap("remote server");
  std::unique_ptr<RemoteServer> s(new RemoteServer(config, std::move(sock).value(), mask_hash));
  if (config.send_to) {
    auto to = resolve(*config.send_to);
    if (!to) return to.error().wrap("remote server: --send-to");
    s->fixed_destination_ = *to;
  }
  s->receiver_ = std::thread([p = s.get()] { p->receive_loop(); });
  return s;
}

RemoteServer::~RemoteServer() { stop(); }

void RemoteServer::stop() {
  stop_ = true;
  if (receiver_.joinable()) receiver_.join();
}

std::optional<sockaddr_in> RemoteServer::destination() const {
  if (fixed_destination_) return fixed_destination_;
  return client_;
}

Status RemoteServer::set_destination(const Endpoint& to) {
  auto a = resolve(to);
  if (!a) return a.error().wrap("remote server: stream destination");
  std::unique_lock lock(mutex_);
  fixed_destination_ = *a;
  return ok_status();
}

void RemoteServer::receive_loop() {
  std::vector<std::uint8_t> buf;
  while (!stop_) {
    sockaddr_in from{};
    auto n = socket_.receive(buf, &from, 20000);
    if (!n) continue;
    auto msg = decode_back_channel(std::span<const std::uint8_t>(buf.data(), *n));
    std::unique_lock lock(mutex_);
    if (!msg) {
      ++counters_.garbage;
      continue;
    }
    if (auto* g = std::get_if<GazeSampleMsg>(&*msg)) {
      ++counters_.gaze_messages;
      if (g->mask_hash != mask_hash_) {
        ++counters_.mask_mismatches;
        const std::int64_t now = now_us();
        if (now - last_mismatch_reply_us_ > 200000) {  // one reply per 0.2 s, not one per message
          last_mismatch_reply_us_ = now;
          log::error("remote server: a client with mask ", hash_hex(g->mask_hash), " asked for frames; this server's mask is ",
                     hash_hex(mask_hash_), ": answered with the mask identity, rendering nothing for it");
          SamplesFrameInfo f;
          f.mask_hash = mask_hash_;
          f.gaze_capture_us = g->capture_us;
          auto payloads = encode_samples(f, {});
          if (payloads) {
            std::uint16_t seq = sequence_++;
            auto dgs = packetize_samples(*payloads, config_.ssrc, seq, 0, static_cast<std::uint64_t>(now));
            sockaddr_in to = fixed_destination_ ? *fixed_destination_ : from;
            for (const auto& d : dgs) socket_.send_to(d, to);
          }
        }
        continue;
      }
      if (!newest_ || g->seq > newest_->seq || g->seq + 100 < newest_->seq) {  // far below: a restarted client
        newest_ = *g;
        newest_arrival_us_ = now_us();
      }
      client_ = from;
      gaze_cv_.notify_all();
    } else if (std::get_if<KeyframeRequestMsg>(&*msg)) {
      ++counters_.keyframe_requests;
      keyframe_requested_ = true;
    } else if (auto* nack = std::get_if<NackMsg>(&*msg)) {
      ++counters_.nack_messages;
      auto to = destination();
      if (!to) continue;
      for (std::uint16_t seq : unpack_nacks(nack->entries)) {
        auto d = history_.find(seq);
        if (d.empty()) {
          ++counters_.not_in_history;
          continue;
        }
        socket_.send_to(d, *to);
        ++counters_.retransmitted;
      }
    } else {
      ++counters_.garbage;
    }
  }
}

std::optional<GazeSampleMsg> RemoteServer::wait_gaze(std::int64_t after_seq, std::chrono::milliseconds timeout,
                                                     std::int64_t* arrival_us) {
  std::unique_lock lock(mutex_);
  auto fresh = [&] {
    if (!newest_) return false;
    const auto seq = static_cast<std::int64_t>(newest_->seq);
    return seq > after_seq || seq + 100 < after_seq;
  };
  gaze_cv_.wait_for(lock, timeout, fresh);
  if (fresh()) {
    if (arrival_us) *arrival_us = newest_arrival_us_;
    return newest_;
  }
  return std::nullopt;
}

Result<SentFrame> RemoteServer::send_datagrams(const std::vector<std::vector<std::uint8_t>>& datagrams) {
  std::optional<sockaddr_in> to;
  {
    std::unique_lock lock(mutex_);
    to = destination();
  }
  if (!to) return Error{"remote server: no client has sent its gaze yet"};
  SentFrame out;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& d : datagrams) {
    if (d.size() >= 4) {
      std::unique_lock lock(mutex_);
      history_.remember(static_cast<std::uint16_t>((d[2] << 8) | d[3]), d);
    }
    pacer_.before_send(d.size());
    socket_.send_to(d, *to);
    out.bytes += d.size();
    ++out.datagrams;
  }
  out.send_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::unique_lock lock(mutex_);
  counters_.datagrams_sent += out.datagrams;
  counters_.bytes_sent += out.bytes;
  return out;
}

Result<SentFrame> RemoteServer::send_samples(const SamplesFrameInfo& frame, std::span<const std::uint32_t> colours) {
  const auto t0 = std::chrono::steady_clock::now();
  SamplesFrameInfo f = frame;
  f.mask_hash = mask_hash_;
  auto payloads = encode_samples(f, colours, config_.codec);
  if (!payloads) return payloads.error();
  return send_payloads(*payloads, frame, t0);
}

Result<SentFrame> RemoteServer::send_bitstream(const SamplesFrameInfo& frame, std::span<const std::uint8_t> annex_b) {
  const auto t0 = std::chrono::steady_clock::now();
  SamplesFrameInfo f = frame;
  f.mask_hash = mask_hash_;
  auto payloads = encode_samples_bitstream(f, annex_b, config_.codec.max_payload);
  if (!payloads) return payloads.error();
  return send_payloads(*payloads, frame, t0);
}

Result<SentFrame> RemoteServer::send_payloads(const std::vector<std::vector<std::uint8_t>>& payloads,
                                              const SamplesFrameInfo& frame,
                                              std::chrono::steady_clock::time_point coding_started) {
  std::uint16_t seq;
  {
    std::unique_lock lock(mutex_);
    seq = sequence_;
  }
  auto dgs = packetize_samples(payloads, config_.ssrc, seq, frame.frame_index * 1500u, static_cast<std::uint64_t>(now_us()));
  {
    std::unique_lock lock(mutex_);
    sequence_ = seq;
  }
  const double encode_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - coding_started).count();
  auto sent = send_datagrams(dgs);
  if (sent) sent->encode_ms = encode_ms;
  return sent;
}

bool RemoteServer::take_keyframe_request() {
  std::unique_lock lock(mutex_);
  return std::exchange(keyframe_requested_, false);
}

RemoteServerCounters RemoteServer::counters() const {
  std::unique_lock lock(mutex_);
  return counters_;
}

// ---------------------------------------------------------------------------------------- client

Result<RemoteClient> RemoteClient::create(const RemoteClientConfig& config, std::uint64_t mask_hash) {
  auto server = resolve(config.server);
  if (!server) return server.error().wrap("remote client: --server");
  auto sock = UdpSocket::bind(config.address, config.port);
  if (!sock) return sock.error().wrap("remote client");
  return RemoteClient(config, std::move(sock).value(), *server, mask_hash);
}

Status RemoteClient::send_gaze(GazeSampleMsg g) {
  g.seq = gaze_seq_++;
  g.mask_hash = mask_hash_;
  last_capture_us_ = g.capture_us;
  if (!socket_.send_to(encode(BackChannelMsg{g}), server_))
    return Error{std::string("remote client: sending the gaze: ") + std::strerror(errno)};
  return ok_status();
}

Status RemoteClient::send_nack(std::uint32_t ssrc, std::vector<std::uint16_t> sequences) {
  while (!sequences.empty()) {
    NackMsg m;
    m.ssrc = ssrc;
    m.sent_us = static_cast<std::uint64_t>(now_us());
    m.entries = pack_nacks(sequences);
    auto covered = unpack_nacks(m.entries);
    counters_.nack_requests += covered.size();
    if (!socket_.send_to(encode(BackChannelMsg{m}), server_)) return Error{"remote client: sending a NACK failed"};
    std::erase_if(sequences, [&](std::uint16_t s) { return std::find(covered.begin(), covered.end(), s) != covered.end(); });
  }
  return ok_status();
}

Status RemoteClient::request_keyframe() {
  KeyframeRequestMsg m;
  m.seq = keyframe_seq_++;
  m.sent_us = static_cast<std::uint64_t>(now_us());
  if (!socket_.send_to(encode(BackChannelMsg{m}), server_)) return Error{"remote client: sending a key frame request failed"};
  return ok_status();
}

std::optional<std::size_t> RemoteClient::receive_datagram(std::vector<std::uint8_t>& buffer, std::int64_t timeout_us) {
  auto n = socket_.receive(buffer, nullptr, timeout_us);
  if (n) ++counters_.datagrams;
  return n;
}

Result<std::optional<ReceivedFrame>> RemoteClient::receive_frame(std::int64_t timeout_us) {
  const std::int64_t start = now_us();
  std::optional<SamplesFrameAssembly> assembly;
  ReceivedFrame out;
  // Per datagram of the frame: its sequence number, arrival, NACK requests made.
  std::uint16_t seq0 = 0;
  std::vector<std::uint8_t> have;
  std::vector<int> asked;
  std::vector<std::int64_t> last_ask;
  int highest = -1;
  std::int64_t last_arrival = 0;
  std::int64_t last_probe = start;
  auto finish = [&](bool complete) -> Result<std::optional<ReceivedFrame>> {
    out.info = assembly->frame();
    out.colours = assembly->colours();
    out.bitstream = assembly->bytes();
    out.received = assembly->received();
    out.rays_received = assembly->received_rays();
    out.complete = complete;
    out.chunks_received = assembly->chunks_received();
    out.done_us = now_us();
    return std::optional<ReceivedFrame>(std::move(out));
  };
  for (;;) {
    const std::int64_t now = now_us();
    if (assembly && now >= out.first_us + config_.deadline_us) return finish(false);
    if (!assembly && now >= start + timeout_us) return std::optional<ReceivedFrame>{};
    // Waiting for a frame's first datagram wakes up for the probes (a frame lost whole sends
    // nothing that would wake the socket).
    const bool probing = config_.nack && config_.probe_us > 0;
    std::int64_t wait = assembly ? std::min<std::int64_t>(out.first_us + config_.deadline_us - now, 2000)
                                 : std::min<std::int64_t>(start + timeout_us - now, probing ? config_.probe_us : timeout_us);
    auto n = socket_.receive(buffer_, nullptr, std::max<std::int64_t>(wait, 0));
    if (n) {
      ++counters_.datagrams;
      RtpHeader h;
      auto chunk = parse_samples_datagram(std::span<const std::uint8_t>(buffer_.data(), *n), &h);
      if (!chunk) {
        ++counters_.garbage;
        continue;
      }
      const std::uint16_t next = static_cast<std::uint16_t>(h.sequence + 1);
      if (!next_seq_ || static_cast<std::int16_t>(next - *next_seq_) > 0) next_seq_ = next;
      if (chunk->frame.mask_hash != mask_hash_) {
        return Error{"the server's sampling mask (hash " + hash_hex(chunk->frame.mask_hash) +
                     ") is not this client's --mask file (hash " + hash_hex(mask_hash_) +
                     "): both ends need the same mask file"};
      }
      if (chunk->chunk_count == 0 || chunk->frame.gaze_capture_us != last_capture_us_) {
        ++counters_.stale;
        continue;
      }
      if (assembly && chunk->frame.frame_index != assembly->frame().frame_index) {
        ++counters_.stale;
        continue;
      }
      if (!assembly) {
        assembly.emplace(chunk->frame);
        out.first_us = now_us();
        out.chunks = chunk->chunk_count;
        seq0 = static_cast<std::uint16_t>(h.sequence - chunk->chunk_index);
        have.assign(chunk->chunk_count, 0);
        asked.assign(chunk->chunk_count, 0);
        last_ask.assign(chunk->chunk_count, 0);
      }
      if (!assembly->add(*chunk)) {
        ++counters_.garbage;
        continue;
      }
      const std::size_t idx = chunk->chunk_index;
      if (idx < have.size() && !have[idx]) {
        have[idx] = 1;
        if (asked[idx] > 0) ++out.repaired;
      }
      ++out.datagrams;
      out.bytes += *n;
      highest = std::max(highest, static_cast<int>(idx));
      last_arrival = now_us();
      if (assembly->complete()) return finish(true);
    }
    if (!assembly) {
      const std::int64_t t = now_us();
      if (config_.nack && config_.probe_us > 0 && next_seq_ && t - last_probe >= config_.probe_us) {
        last_probe = t;
        std::vector<std::uint16_t> probe;
        for (int i = 0; i < config_.probe_count; ++i) probe.push_back(static_cast<std::uint16_t>(*next_seq_ + i));
        if (auto s = send_nack(0, probe); !s) return s.error();
      }
      continue;
    }
    if (!config_.nack) continue;
    // Missing datagrams: gaps below the highest seen, and everything after it once the stream
    // has been quiet for the reorder delay (the frame's last datagrams were lost).
    const std::int64_t t = now_us();
    const bool tail_lost = t - last_arrival >= config_.nack_delay_us;
    std::vector<std::uint16_t> ask;
    for (std::size_t i = 0; i < have.size(); ++i) {
      if (have[i]) continue;
      if (static_cast<int>(i) > highest && !tail_lost) continue;
      if (asked[i] >= config_.nack_max_requests) continue;
      const std::int64_t due = asked[i] == 0 ? last_arrival + (static_cast<int>(i) > highest ? 0 : config_.nack_delay_us)
                                             : last_ask[i] + config_.nack_retry_us;
      if (t < due) continue;
      ask.push_back(static_cast<std::uint16_t>(seq0 + i));
      ++asked[i];
      last_ask[i] = t;
    }
    if (!ask.empty()) {
      out.nacked += ask.size();
      if (auto s = send_nack(0, ask); !s) return s.error();
    }
  }
}

}  // namespace gazecast::client
