#include "gazecast/client/wall_node.hpp"

#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include <boost/asio.hpp>

#include "gazecast/client/assembler.hpp"
#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/back_channel_guard.hpp"
#include "gazecast/client/clock.hpp"
#include "gazecast/client/display.hpp"
#include "gazecast/client/fec.hpp"
#include "gazecast/client/scene.hpp"
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/foveation/wall.hpp"
#include "gazecast/gaze_sim/simulate.hpp"

namespace gazecast::client {
namespace {

namespace asio = boost::asio;
using udp = asio::ip::udp;

// CPU time and context switches of the calling thread, or of the whole process: which of the
// node's threads takes how much of the cores it shares with the server's ranks (the report's
// "cpu_s"). A voluntary switch is a sleep, so those count the thread's wake-ups.
struct CpuUse {
  double s = 0;
  long voluntary = 0, involuntary = 0;
};
CpuUse cpu_use(bool whole_process) {
  timespec t{};
  clock_gettime(whole_process ? CLOCK_PROCESS_CPUTIME_ID : CLOCK_THREAD_CPUTIME_ID, &t);
  rusage ru{};
  getrusage(whole_process ? RUSAGE_SELF : RUSAGE_THREAD, &ru);
  return {static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) / 1e9, ru.ru_nvcsw, ru.ru_nivcsw};
}
nlohmann::json to_json(const CpuUse& c) {
  return {{"cpu_s", c.s}, {"voluntary_switches", c.voluntary}, {"involuntary_switches", c.involuntary}};
}

// A frame for the decoder, or the news that one was lost. (A plain struct, not a variant: GCC 12
// at -O3 reports false maybe-uninitialized warnings when a variant holding vectors is moved.)
struct DecodeItem {
  bool loss = false;
  std::uint32_t lost_frame = 0;
  AssembledFrame frame;
};

// Receive thread -> decode thread.
class DecodeQueue {
 public:
  void push(DecodeItem item) {
    {
      std::lock_guard lock(mutex_);
      items_.push_back(std::move(item));
      ++pushed_;
    }
    cv_.notify_one();
  }
  void close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  std::optional<DecodeItem> pop() {
    std::unique_lock lock(mutex_);
    cv_.wait(lock, [&] { return closed_ || !items_.empty(); });
    if (items_.empty()) return std::nullopt;
    DecodeItem item = std::move(items_.front());
    items_.pop_front();
    return item;
  }
  // The decode thread calls it when it has finished with what pop() gave it.
  void processed() {
    std::lock_guard lock(mutex_);
    ++processed_;
  }
  // Everything pushed so far has been decoded (or skipped).
  bool drained() {
    std::lock_guard lock(mutex_);
    return processed_ == pushed_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<DecodeItem> items_;
  std::uint64_t pushed_ = 0, processed_ = 0;
  bool closed_ = false;
};

// A decoded frame waiting for the swap.
struct Held {
  std::uint32_t rtp_timestamp = 0;
  std::int64_t capture_us = 0, first_packet_us = 0, complete_us = 0, decoded_us = 0;
  std::int64_t decode_us = 0;  // the decoder's time for this access unit
  std::optional<encoder::Yuv420Image> picture;
  nlohmann::json qp = nullptr;
};

// Decode thread -> swap loop.
struct HeldFrames {
  std::mutex mutex;
  std::condition_variable cv;
  std::map<std::int64_t, Held> frames;
  std::int64_t newest = -1;
  bool receiver_done = false;
};

struct SharedFlags {
  std::atomic<bool> need_keyframe{true};  // a node starts without a picture
  std::atomic<bool> request_now{true};    // a new loss: ask at once, not at the next retry
};

class Receiver {
 public:
  Receiver(const WallNodeConfig& cfg, DecodeQueue& queue, SharedFlags& flags, KeyFileSealer* sealer)
      : cfg_(cfg), queue_(queue), flags_(flags), sealer_(sealer), socket_(io_), back_(io_), timer_(io_),
        assembler_(make_assembler_config(cfg)), rng_(cfg.loss_seed * 7919 + static_cast<std::uint64_t>(cfg.node)),
        server_(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.back_port)) {
    const udp::endpoint ep(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.base_port + 2 * cfg.node));
    socket_.open(ep.protocol());
    // Root may exceed net.core.rmem_max (SO_RCVBUFFORCE); everyone else gets what the cap allows.
    int want = cfg.receive_buffer;
    if (setsockopt(socket_.native_handle(), SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0)
      socket_.set_option(asio::socket_base::receive_buffer_size(cfg.receive_buffer));
    asio::socket_base::receive_buffer_size got;
    socket_.get_option(got);
    receive_buffer_ = got.value();
    socket_.bind(ep);
    back_.open(udp::v4());
    probe_after_us_ = make_assembler_config(cfg).probe_after_us;
    start_us_ = now_us();
    receive();
    tick();
    thread_ = std::thread([this] {
      io_.run();
      cpu_ = cpu_use(false);
    });
  }
  ~Receiver() { stop(); }

  void stop() {
    if (stopped_.exchange(true)) return;
    asio::post(io_, [this] {
      boost::system::error_code ec;
      socket_.close(ec);
      timer_.cancel();
    });
    io_.stop();  // a tick that was already due may re-arm its timer: stop regardless
    if (thread_.joinable()) thread_.join();
    queue_.close();
  }
  bool done() const { return done_; }
  bool got_any() const { return got_any_; }
  const CpuUse& cpu() const { return cpu_; }  // the receive thread's, after stop()
  int receive_buffer() const { return receive_buffer_; }

  // After stop(): what the receiver saw.
  nlohmann::json report() const {
    nlohmann::json drops = nlohmann::json::array();
    for (const auto& d : drops_) drops.push_back({d.frame_index, to_string(d.reason), d.at_us, d.packets_received, d.packets_expected});
    nlohmann::json bursts = nlohmann::json::array();
    for (const auto& b : bursts_) bursts.push_back({b.first, b.second});
    nlohmann::json outages = nlohmann::json::array();
    for (const auto& [from, to] : outages_)
      outages.push_back({{"from_us", from}, {"to_us", to < 0 ? nlohmann::json(nullptr) : nlohmann::json(to)},
                         {"ms", to < 0 ? nlohmann::json(nullptr) : nlohmann::json((to - from) / 1000.0)}});
    const FecStats& fs = fec_.stats();
    return {{"assembler", to_json(assembler_.stats())},
            {"fec", {{"parity_received", fs.parity_received}, {"recovered", fs.recovered}, {"useful", fec_useful_},
                     {"parity_garbage", fs.parity_garbage}, {"parity_useless", fs.parity_useless}}},
            {"outages", outages},
            {"first_datagram_us", got_any_ ? nlohmann::json(first_datagram_us_) : nlohmann::json(nullptr)},
            // The process's CPU from the first datagram to the last frame's completion: what the
            // node took from the cores while the server streamed (null: the stream never ended).
            {"stream_cpu", stream_end_us_ > 0 ? nlohmann::json{{"seconds", (stream_end_us_ - first_datagram_us_) / 1e6},
                                                               {"cpu_s", stream_cpu_s_}}
                                              : nlohmann::json(nullptr)},
            {"drops", drops},
            {"receive_buffer_bytes", receive_buffer_},
            {"keyframe_requests_sent", keyframe_requests_},
            {"nack_messages_sent", nack_messages_},
            {"injected_loss", {{"probability", cfg_.loss}, {"datagrams_dropped", injected_}, {"bursts_us", bursts}}}};
  }

 private:
  static AssemblerConfig make_assembler_config(const WallNodeConfig& cfg) {
    AssemblerConfig a;
    a.deadline_us = cfg.deadline.count() * 1000;
    a.reorder_window_us = cfg.reorder_window.count() * 1000;
    a.nack_max_requests = cfg.nack_requests;
    a.nack_delay_us = cfg.nack_delay.count() * 1000;
    a.nack_retry_us = cfg.nack_retry.count() * 1000;
    // A quarter period of slack: the server's pacing and scheduling jitter on a LAN.
    if (cfg.nack_requests > 0) a.probe_after_us = 1'250'000 / std::max(1, cfg.fps);
    return a;
  }

  void receive() {
    socket_.async_receive(asio::buffer(buffer_), [this](boost::system::error_code ec, std::size_t n) {
      if (ec == asio::error::operation_aborted || !socket_.is_open()) return;
      const std::int64_t now = now_us();
      if (!ec) on_datagram(std::span<const std::uint8_t>(buffer_.data(), n), now);
      receive();
    });
  }

  // Pushes a packet into the assembler; true when it took it (not a duplicate, not too late).
  // The time of the last packet taken decides when a frame lost whole is probed (next_tick_in).
  bool accept(std::span<const std::uint8_t> d, std::int64_t now) {
    const auto before = assembler_.stats().packets_accepted;
    assembler_.push(d, now);
    if (assembler_.stats().packets_accepted == before) return false;
    last_accept_us_ = now;
    return true;
  }

  void on_datagram(std::span<const std::uint8_t> d, std::int64_t now) {
    if (in_outage_) end_outage(now);
    if (!got_any_) {
      first_datagram_us_ = now;
      stream_cpu_s_ = cpu_use(true).s;
    }
    last_datagram_us_ = now;
    got_any_ = true;
    if (cfg_.loss > 0 && std::bernoulli_distribution(cfg_.loss)(rng_)) {
      ++injected_;
      if (!in_burst_) burst_start_ = now;
      in_burst_ = true;
      return;
    }
    if (in_burst_) {
      bursts_.emplace_back(burst_start_, now);  // the burst ends with the first datagram let through
      in_burst_ = false;
    }
    // Parity (payload type 97) goes to the FEC decoder only; media to both. What FEC rebuilds
    // enters the assembler as if it had arrived now.
    if (!FecDecoder::is_parity(d)) accept(d, now);
    for (const auto& r : fec_.push(d)) {
      // Useful when the assembler took it; a parity that overtook the last packet of its row
      // (jitter) rebuilds one that is still on its way, and that copy is then a duplicate.
      if (accept(r, now)) ++fec_useful_;
    }
    drain();
    send_nacks(now);
  }

  // Sealed with the session key (sender id: the node), or plain with --insecure.
  void send_back(const BackChannelMsg& m) {
    const auto plain = encode(m);
    boost::system::error_code ec;
    if (sealer_) back_.send_to(asio::buffer(sealer_->seal(static_cast<std::uint16_t>(cfg_.node), plain)), server_, 0, ec);
    else back_.send_to(asio::buffer(plain), server_, 0, ec);
  }

  // Asks the server again for what the assembler misses (RFC 4585 generic NACK entries).
  void send_nacks(std::int64_t now) {
    std::vector<std::uint16_t> seqs = assembler_.take_nacks(now);
    while (!seqs.empty()) {
      NackMsg m{static_cast<std::uint16_t>(cfg_.node), assembler_.ssrc(), static_cast<std::uint64_t>(now), pack_nacks(seqs)};
      const auto asked = unpack_nacks(m.entries);
      std::erase_if(seqs, [&](std::uint16_t s) { return std::find(asked.begin(), asked.end(), s) != asked.end(); });
      send_back(BackChannelMsg{m});
      ++nack_messages_;
    }
  }

  void drain() {
    for (auto& drop : assembler_.take_drops()) {
      drops_.push_back(drop);
      DecodeItem item;
      item.loss = true;
      item.lost_frame = drop.frame_index;
      queue_.push(std::move(item));
    }
    for (auto& f : assembler_.take_frames()) {
      if (f.stream != stream_) {
        // A new stream (restarted server): its first frames may have gone by before the
        // assembler adopted it, so nothing may be decoded before its next IDR.
        stream_ = f.stream;
        DecodeItem lost;
        lost.loss = true;
        lost.lost_frame = f.frame_index;
        queue_.push(std::move(lost));
      }
      DecodeItem item;
      item.frame = std::move(f);
      queue_.push(std::move(item));
    }
    if (cfg_.frames > 0) {
      auto next = assembler_.next_expected();
      if (next && static_cast<std::int64_t>(*next) >= cfg_.frames && !done_) {
        done_ = true;
        stream_end_us_ = now_us();
        stream_cpu_s_ = cpu_use(true).s - stream_cpu_s_;
      }
    }
  }

  // The server went quiet mid-stream (killed, restarting, network down). The end of a
  // finished stream looks the same until the idle timeout; the report tells them apart
  // (an outage still open at the end with frames_expected not reached).
  void begin_outage(std::int64_t now) {
    in_outage_ = true;
    outages_.push_back({last_datagram_us_, -1});
    log::warn("node ", cfg_.node, ": no datagram from the server for ", (now - last_datagram_us_) / 1000,
              " ms; keeping the last picture");
  }
  void end_outage(std::int64_t now) {
    in_outage_ = false;
    outages_.back().second = now;
    log::warn("node ", cfg_.node, ": stream back after ", (now - outages_.back().first) / 1000, " ms without data");
  }

  void tick() {
    const std::int64_t now = now_us();
    assembler_.poll(now);
    drain();
    send_nacks(now);
    if (flags_.need_keyframe &&
        (flags_.request_now.exchange(false) || now - last_request_us_ >= cfg_.keyframe_retry.count() * 1000)) {
      // Every request says hello until the stream arrives: a wall started before its server
      // loses its first requests (nothing listens yet), and a server waiting for hellos
      // (--wait-nodes) would otherwise never hear one.
      KeyframeRequestMsg m{static_cast<std::uint16_t>(cfg_.node), request_seq_++, static_cast<std::uint64_t>(now),
                           !got_any_};
      send_back(BackChannelMsg{m});
      last_request_us_ = now;
      ++keyframe_requests_;
    }
    if (got_any_ && !in_outage_ && !done_ && now - last_datagram_us_ > cfg_.outage_after.count() * 1000) begin_outage(now);
    if (got_any_ && now - last_datagram_us_ > cfg_.idle_timeout.count() * 1000) done_ = true;
    if (!got_any_ && now - start_us_ > cfg_.start_timeout.count() * 1000) done_ = true;
    timer_.expires_after(std::chrono::microseconds(next_tick_in(now_us())));
    timer_.async_wait([this](boost::system::error_code ec) {
      if (!ec && !stopped_) tick();
    });
  }

  // Every 2 ms while something waits on the clock (an incomplete frame's deadline, NACKs, a key
  // frame not yet come); between frames at the next time the clock decides something (the probe
  // for a frame lost whole, an outage, the idle end), and at least every 20 ms. An idle 2 ms
  // tick woke each of the wall's ranks 500 times a second on the cores the server renders on.
  std::int64_t next_tick_in(std::int64_t now) const {
    constexpr std::int64_t kBusyUs = 2000, kQuietUs = 20000;
    if (!got_any_ || flags_.need_keyframe || in_outage_ || assembler_.next_deadline_us() || assembler_.nacks_pending())
      return kBusyUs;
    std::int64_t next = now + kQuietUs;
    // take_nacks() probes once nothing was accepted for probe_after_us.
    if (probe_after_us_ > 0 && last_accept_us_ + probe_after_us_ > now) next = std::min(next, last_accept_us_ + probe_after_us_);
    if (!done_) next = std::min(next, last_datagram_us_ + cfg_.outage_after.count() * 1000 + 1);
    next = std::min(next, last_datagram_us_ + cfg_.idle_timeout.count() * 1000 + 1);
    return std::clamp<std::int64_t>(next - now, kBusyUs / 4, kQuietUs);
  }

  const WallNodeConfig& cfg_;
  DecodeQueue& queue_;
  SharedFlags& flags_;
  KeyFileSealer* sealer_;  // null: --insecure, plain messages
  FecDecoder fec_;
  std::uint64_t fec_useful_ = 0;  // rebuilt datagrams the assembler did not have yet
  asio::io_context io_;
  udp::socket socket_;
  udp::socket back_;
  asio::steady_timer timer_;
  FrameAssembler assembler_;
  std::mt19937_64 rng_;
  udp::endpoint server_;
  std::array<std::uint8_t, 65536> buffer_{};
  std::thread thread_;
  std::atomic<bool> stopped_{false};
  std::atomic<bool> done_{false};
  int receive_buffer_ = 0;
  std::int64_t stream_end_us_ = 0;
  double stream_cpu_s_ = 0;
  std::int64_t last_accept_us_ = 0;  // a packet the assembler took (the probe's clock)
  std::int64_t probe_after_us_ = 0;
  std::int64_t start_us_ = 0, first_datagram_us_ = 0, last_datagram_us_ = 0, last_request_us_ = -1'000'000'000;
  bool got_any_ = false;
  std::uint32_t request_seq_ = 0;
  std::uint64_t keyframe_requests_ = 0;
  std::uint64_t nack_messages_ = 0;
  std::uint64_t injected_ = 0;
  bool in_burst_ = false;
  std::int64_t burst_start_ = 0;
  std::vector<FrameDrop> drops_;
  std::vector<std::pair<std::int64_t, std::int64_t>> bursts_;
  bool in_outage_ = false;
  std::vector<std::pair<std::int64_t, std::int64_t>> outages_;  // [last datagram, first again] (-1: open)
  std::uint64_t stream_ = 0;
  CpuUse cpu_;
};

struct DecoderStats {
  std::uint64_t decoded = 0, skipped_until_idr = 0, errors = 0, damaged = 0, idr = 0;
  // Every frame handed to the decoder: [key, frame index, access-unit CRC, idr], so a test can
  // check each shown frame's bitstream and its reference chain against the server's report.
  nlohmann::json fed = nlohmann::json::array();
};

nlohmann::json qp_summary(const encoder::DecodedFrame& d) {
  if (d.mb_qp.empty()) return nullptr;
  int qmin = 99, qmax = -1;
  for (int q : d.mb_qp) {
    qmin = std::min(qmin, q);
    qmax = std::max(qmax, q);
  }
  // Bounding box of the macroblocks at (near) the best QP: where the fovea sat in this frame.
  int x0 = d.mb_width, y0 = d.mb_height, x1 = -1, y1 = -1;
  for (int y = 0; y < d.mb_height; ++y)
    for (int x = 0; x < d.mb_width; ++x)
      if (d.mb_qp[static_cast<std::size_t>(y) * d.mb_width + x] <= qmin + 2) {
        x0 = std::min(x0, x); y0 = std::min(y0, y); x1 = std::max(x1, x); y1 = std::max(y1, y);
      }
  return {{"min", qmin}, {"max", qmax}, {"best_mb", {x0, y0, x1 + 1, y1 + 1}}};
}

void decode_one(const WallNodeConfig& cfg, DecodeItem& item, HeldFrames& held, SharedFlags& flags,
                encoder::H264Decoder& decoder, DecoderStats& stats, bool keep_pictures, bool& dirty);

void decode_loop(const WallNodeConfig& cfg, DecodeQueue& queue, HeldFrames& held, SharedFlags& flags,
                 encoder::H264Decoder& decoder, DecoderStats& stats, bool keep_pictures) {
  bool dirty = true;  // no IDR seen yet, or something was lost since the last one
  while (auto item = queue.pop()) {
    decode_one(cfg, *item, held, flags, decoder, stats, keep_pictures, dirty);
    queue.processed();
  }
}

void decode_one(const WallNodeConfig& cfg, DecodeItem& item_ref, HeldFrames& held, SharedFlags& flags,
                encoder::H264Decoder& decoder, DecoderStats& stats, bool keep_pictures, bool& dirty) {
  auto* item = &item_ref;
  {
    if (item->loss) {
      dirty = true;
      flags.need_keyframe = true;
      flags.request_now = true;  // perhaps the very IDR we waited for: ask again at once
      return;
    }
    auto& f = item->frame;
    if (dirty && !f.data.idr) {
      ++stats.skipped_until_idr;  // its references are gone: showing it would show damage
      return;
    }
    stats.fed.push_back({static_cast<std::int64_t>(f.stream << 32) + f.frame_index, f.frame_index,
                         access_unit_crc(f.data.annex_b), f.data.idr});
    const std::int64_t decode_start = now_us();
    auto pics = decoder.decode(f.data.annex_b.data(), f.data.annex_b.size());
    if (!pics) {
      ++stats.errors;
      dirty = true;
      flags.need_keyframe = true;
      log::warn("node ", cfg.node, ": frame ", f.frame_index, ": ", pics.error().message);
      return;
    }
    for (auto& p : *pics) {
      if (p.damaged) {
        ++stats.damaged;
        dirty = true;
        flags.need_keyframe = true;
        continue;
      }
      if (f.data.idr) {
        ++stats.idr;
        dirty = false;
        flags.need_keyframe = false;
      }
      if (dirty) continue;
      ++stats.decoded;
      Held h;
      h.rtp_timestamp = f.rtp_timestamp;
      h.capture_us = static_cast<std::int64_t>(f.capture_us);
      h.first_packet_us = f.first_packet_us;
      h.complete_us = f.complete_us;
      h.decoded_us = now_us();
      h.decode_us = h.decoded_us - decode_start;
      if (keep_pictures) h.picture = std::move(p.picture);
      if (cfg.export_qp) h.qp = qp_summary(p);
      // A restarted server counts frames from 0 again: the stream number keeps the key rising,
      // so the swap rule (which never goes back) takes the new stream's frames.
      const std::int64_t key = static_cast<std::int64_t>(f.stream << 32) + f.frame_index;
      {
        std::lock_guard lock(held.mutex);
        held.frames[key] = std::move(h);
        held.newest = std::max<std::int64_t>(held.newest, key);
      }
      held.cv.notify_all();
    }
  }
}

// Per-stage times of the shown frames (ms): receive-complete (first to last packet), decode,
// swap wait (decoded to display: the other nodes, agreement and barrier), capture to swap.
nlohmann::json wall_stages(const nlohmann::json& swaps) {
  std::vector<double> receive, decode, swap_wait, total;
  for (const auto& x : swaps) {
    receive.push_back((x[4].get<double>() - x[3].get<double>()) / 1000);
    decode.push_back(x[7].get<double>() / 1000);
    swap_wait.push_back((x[6].get<double>() - x[5].get<double>()) / 1000);
    total.push_back((x[6].get<double>() - x[2].get<double>()) / 1000);
  }
  auto summary = [](const std::vector<double>& v) -> nlohmann::json {
    if (v.empty()) return nullptr;
    const Distribution d = summarize(v);
    return {{"p50", d.median}, {"p95", d.p95}, {"max", d.max}};
  };
  return {{"receive", summary(receive)}, {"decode", summary(decode)}, {"swap_wait", summary(swap_wait)},
          {"capture_to_swap", summary(total)}};
}

// Head tracking: the tracking node sends the foveal regions of the simulated users to the
// server, at most twice a frame period.
class HeadTracker {
 public:
  HeadTracker(const WallNodeConfig& cfg, KeyFileSealer* sealer)
      : cfg_(cfg), sealer_(sealer), socket_(io_),
        server_(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.back_port)),
        wall_{cfg.wall_width_px, cfg.wall_height_px, cfg.wall_width_m, cfg.wall_height_m}, walkers_(wall_, cfg.users),
        t0_(now_us()) {
    socket_.open(udp::v4());
    if (cfg.tracking && cfg.heads == "gaze_sim") {
      gaze::WallUsersParams wp;
      wp.wall = {cfg.wall_width_m, cfg.wall_height_m, cfg.wall_width_px, cfg.wall_height_px};
      wp.users = cfg.users;
      wp.seed = cfg.heads_seed;
      wp.rate_hz = cfg.fps;
      const double duration = cfg.frames > 0 ? cfg.frames / static_cast<double>(cfg.fps) + 30.0 : 600.0;
      sim_users_ = gaze::simulate_wall_users(wp, duration);
    }
  }

  void track() {
    if (!cfg_.tracking) return;
    const std::int64_t now = now_us();
    if (now - last_track_us_ < 1'000'000 / cfg_.fps / 2) return;
    last_track_us_ = now;
    FovealRegionsMsg m;
    m.seq = ++seq_;
    m.sent_us = static_cast<std::uint64_t>(now);
    sample_at((now - t0_) / 1e6, m);
    boost::system::error_code ec;
    const auto plain = encode(BackChannelMsg{m});
    if (sealer_) socket_.send_to(asio::buffer(sealer_->seal(kTrackerSender, plain)), server_, 0, ec);
    else socket_.send_to(asio::buffer(plain), server_, 0, ec);
    nlohmann::json rj = nlohmann::json::array();
    for (const auto& r : m.regions) rj.push_back({r.x0, r.y0, r.x1, r.y1});
    nlohmann::json vj = nlohmann::json::array();
    for (const auto& v : m.viewers) vj.push_back({{"eye", {v.eye.x, v.eye.y, v.eye.z}}, {"gaze", {v.gaze.x, v.gaze.y, v.gaze.z}}});
    sends_.push_back({{"seq", m.seq}, {"sent_us", m.sent_us}, {"regions", rj}, {"viewers", vj}});
  }
  nlohmann::json take_sends() { return std::move(sends_); }

 private:
  // The foveal regions and the viewers (eye, gaze point) of all users at time t (seconds since
  // the node started). Walkers look straight ahead. Viewers are kept as the float32 the message
  // carries, so the record of what was sent is what the server got.
  void sample_at(double t, FovealRegionsMsg& m) const {
    auto as_sent = [](foveation::Vec3 p) {
      return foveation::Vec3{static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)};
    };
    if (cfg_.heads != "gaze_sim") {
      m.regions = walkers_.regions_at(t);
      for (const auto& h : walkers_.heads_at(t)) {
        const foveation::Viewer v{as_sent(h), as_sent({h.x, h.y, 0})};
        if (check_viewers({v}, wall_.width_m, wall_.height_m).ok) m.viewers.push_back(v);
      }
      return;
    }
    for (const auto& user : sim_users_) {
      if (user.samples.empty()) continue;
      const auto i = std::min(user.samples.size() - 1, static_cast<std::size_t>(std::max(0.0, t * cfg_.fps)));
      const auto& smp = user.samples[i];
      if (!smp.head) continue;
      const foveation::Vec3 head{smp.head->x_m, smp.head->y_m, smp.head->z_m};
      std::optional<foveation::Vec3> look;
      if (smp.valid)
        look = foveation::Vec3{smp.x_px / wall_.pixels_per_metre_x(), wall_.height_m - smp.y_px / wall_.pixels_per_metre_y(), 0};
      auto r = foveation::foveal_region(wall_, head, look);
      if (!r.empty()) m.regions.push_back(r);
      // A viewer the server would refuse (behind the wall, looking far off it) would cost the
      // whole message: leave just that viewer out.
      const foveation::Viewer v{as_sent(head), as_sent(look.value_or(foveation::Vec3{head.x, head.y, 0}))};
      if (check_viewers({v}, wall_.width_m, wall_.height_m).ok) m.viewers.push_back(v);
    }
  }

  const WallNodeConfig& cfg_;
  KeyFileSealer* sealer_;  // null: --insecure
  asio::io_context io_;
  udp::socket socket_;
  udp::endpoint server_;
  foveation::Wall wall_;
  Walkers walkers_;
  std::vector<gaze::GazeStream> sim_users_;
  std::int64_t t0_;
  std::int64_t last_track_us_ = 0;
  std::uint32_t seq_ = 0;
  nlohmann::json sends_ = nlohmann::json::array();
};

// --save-frames: every node's shown picture as PNG, and on rank 0 the stitched wall picture
// (every rank's picture gathered over MPI and placed at its node's position). A collective:
// every rank decides alike, since all show the same frames in the same order.
class FrameSaver {
 public:
  explicit FrameSaver(const WallNodeConfig& cfg) : cfg_(cfg) {}
  bool enabled() const { return !cfg_.save_dir.empty(); }
  bool wants(std::int64_t frame_index) const {
    return enabled() && (!saved_any_ || frame_index % std::max(1, cfg_.save_every) == 0);
  }
  void save(SwapBarrier& barrier, std::int64_t frame_index, const ImageRGBA8* picture) {
    saved_any_ = true;
    const std::string f = std::to_string(frame_index);
    std::vector<std::uint8_t> mine;
    if (picture) {
      if (auto st = write_png(cfg_.save_dir / ("node" + std::to_string(cfg_.node) + "_" + f + ".png"), *picture); !st)
        log::warn(st.error().message);
      mine = picture->pixels;
    }
    auto all = barrier.gather(mine);
    if (barrier.rank() != 0) return;
    const int cols = std::max(1, cfg_.wall_width_px / cfg_.node_width);
    ImageRGBA8 wall(cfg_.wall_width_px, cfg_.wall_height_px);
    const auto row = static_cast<std::size_t>(cfg_.node_width) * 4;
    for (std::size_t r = 0; r < all.size(); ++r) {
      if (all[r].size() != row * static_cast<std::size_t>(cfg_.node_height)) continue;  // no picture: stays black
      const int x = static_cast<int>(r) % cols * cfg_.node_width, y = static_cast<int>(r) / cols * cfg_.node_height;
      if (x + cfg_.node_width > wall.width || y + cfg_.node_height > wall.height) continue;
      for (int yy = 0; yy < cfg_.node_height; ++yy)
        std::memcpy(wall.at(x, y + yy), all[r].data() + static_cast<std::size_t>(yy) * row, row);
    }
    if (auto st = write_png(cfg_.save_dir / ("wall_" + f + ".png"), wall); !st) log::warn(st.error().message);
  }

 private:
  const WallNodeConfig& cfg_;
  bool saved_any_ = false;
};

// The swap loop: offers the decoded frames, agrees with the other nodes on the one to show,
// converts it, waits for everyone at the barrier and flips together.
class Swapper {
 public:
  Swapper(const WallNodeConfig& cfg, SwapBarrier& barrier, HeldFrames& held, Window* window)
      : cfg_(cfg), barrier_(barrier), held_(held), window_(window), saver_(cfg),
        period_(std::chrono::microseconds(1'000'000 / std::max(1, cfg.fps))) {}

  // Until every node is done (`done()`: the stream ended and everything was decoded).
  template <typename Done, typename Tick>
  void run(Done done, Tick tick) {
    while (true) {
      tick();
      std::vector<std::int64_t> offer = collect_offer(tick);
      const bool finished = done() || (window_ && window_->should_close());
      const std::int64_t round_start = now_us();
      const SwapDecision d = agree_on_frame(barrier_, last_shown_, offer, finished, cfg_.max_lag);
      ++rounds_;
      log::debug("round ", rounds_, " offer ", offer.empty() ? -1 : offer.back(), " (", offer.size(), ") agreed ",
                 d.frame.value_or(-1), " in ", now_us() - round_start, " us");
      retry_soon_ = !d.frame && !offer.empty();
      if (d.frame) show(*d.frame);
      if (d.stop) break;
    }
  }

  std::int64_t rounds() const { return rounds_; }
  nlohmann::json take_swaps() { return std::move(swaps_); }
  nlohmann::json take_qps() { return std::move(qps_); }

 private:
  // Enter the next round when there is something new to offer, or after kIdleRound at most
  // (the end of the stream, a closed window). After a round that found no common frame while
  // this node had frames to offer, come back within a millisecond: the lagging node paces the
  // round, not our timeout. A node with nothing to offer is not needed sooner: the others'
  // round waits for its next frame, which brings it at once. (A round every frame period while
  // the server sent slower than --fps woke every rank of the wall for nothing.) `tick` (the
  // head tracker's sends) still runs every frame period in between.
  template <typename Tick>
  std::vector<std::int64_t> collect_offer(Tick& tick) {
    std::vector<std::int64_t> offer;
    std::unique_lock lock(held_.mutex);
    const auto ready = [&] { return held_.newest > last_offered_ || (held_.newest > last_shown_ && !retry_soon_); };
    const auto start = std::chrono::steady_clock::now();
    const auto deadline = start + (retry_soon_ ? std::chrono::microseconds(1000) : std::max<std::chrono::microseconds>(period_, kIdleRound));
    for (auto next_tick = start + period_;;) {
      if (held_.cv.wait_until(lock, cfg_.tracking ? std::min(deadline, next_tick) : deadline, ready)) break;
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) break;
      lock.unlock();
      tick();
      lock.lock();
      next_tick = now + period_;
    }
    // Bounded: a node that cannot swap (a peer is stuck) keeps only the newest frames. Pruned
    // here, by the thread that offers and looks up, so an offered frame stays until the lookup.
    while (held_.frames.size() > static_cast<std::size_t>(kSwapWindow)) held_.frames.erase(held_.frames.begin());
    for (const auto& [index, h] : held_.frames)
      if (index > last_shown_) offer.push_back(index);
    last_offered_ = std::max(last_offered_, held_.newest);
    return offer;
  }

  void show(std::int64_t key) {
    Held h;
    {
      std::lock_guard lock(held_.mutex);
      auto it = held_.frames.find(key);
      if (it == held_.frames.end()) {
        // Cannot happen: a node only offers what it holds, and holds it until shown.
        log::error("swap: agreed frame ", key, " is not held (broken invariant)");
        std::abort();
      }
      h = std::move(it->second);
      held_.frames.erase(held_.frames.begin(), std::next(it));
    }
    const std::int64_t frame_index = key & 0xffffffff;
    // The first shown frame and every dump_every-th after it. swaps_ gets this frame's entry
    // below, so its size is how many were shown before (the old (n + 1) % k == 1 was the same
    // for k > 1 and never true for k = 1).
    const bool dump_due = cfg_.dump_every > 0 && swaps_.size() % static_cast<std::size_t>(cfg_.dump_every) == 0;
    const bool save_due = saver_.wants(frame_index);
    // Converted only when something looks at it: the window, or a dump or save of this frame
    // (the benchmark keeps pictures for a few saved frames, and converting all the others took
    // CPU from the server's ranks on the same cores).
    std::optional<ImageRGBA8> rgba;
    if (h.picture && (window_ || dump_due || save_due)) {
      auto converted = encoder::yuv420_to_rgba(h.picture->view());
      if (converted) rgba = std::move(converted).value();
      else log::warn("node ", cfg_.node, ": ", converted.error().message);
    }
    if (window_ && rgba) window_->draw(*rgba);
    barrier_.barrier();  // everyone has the picture ready: flip together
    if (window_) window_->swap();
    const std::int64_t shown = now_us();
    swaps_.push_back({key, h.rtp_timestamp, h.capture_us, h.first_packet_us, h.complete_us, h.decoded_us, shown, h.decode_us});
    if (cfg_.export_qp) qps_.push_back({key, h.qp});
    if (rgba && dump_due) {
      char name[64];
      std::snprintf(name, sizeof name, "node%d_frame%06lld.png", cfg_.node, static_cast<long long>(key));
      auto st = write_png(cfg_.dump_dir / name, *rgba);
      if (!st) log::warn(st.error().message);
    }
    if (save_due) saver_.save(barrier_, frame_index, rgba ? &*rgba : nullptr);
    last_shown_ = key;
  }

  const WallNodeConfig& cfg_;
  SwapBarrier& barrier_;
  HeldFrames& held_;
  Window* window_;
  FrameSaver saver_;
  std::chrono::microseconds period_;
  nlohmann::json swaps_ = nlohmann::json::array();
  nlohmann::json qps_ = nlohmann::json::array();
  std::int64_t last_shown_ = -1, last_offered_ = -1;
  std::int64_t rounds_ = 0;
  bool retry_soon_ = false;
  static constexpr std::chrono::microseconds kIdleRound{100'000};
};

}  // namespace

Result<nlohmann::json> run_wall_node(const WallNodeConfig& cfg, SwapBarrier& barrier) {
  encoder::DecoderOptions dopt;
  dopt.export_qp = cfg.export_qp;
  auto decoder = encoder::H264Decoder::create(dopt);
  if (!decoder) return decoder.error();
  std::optional<Window> window;
  if (cfg.window) {
    auto win = Window::open(cfg.node_width, cfg.node_height, "gazecast node " + std::to_string(cfg.node), cfg.window_x, cfg.window_y);
    if (!win) return win.error();
    window.emplace(std::move(win.value()));
  }
  if (!cfg.save_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(cfg.save_dir, ec);
    if (ec) return Error{"--save-frames " + cfg.save_dir.string() + ": " + ec.message()};
  }
  const bool keep_pictures = cfg.window || (!cfg.dump_dir.empty() && cfg.dump_every > 0) || !cfg.save_dir.empty();

  // Receiver (network thread) -> decoder (thread) -> swapper (this thread, with the barrier).
  DecodeQueue queue;
  HeldFrames held;
  SharedFlags flags;
  DecoderStats dstats;
  // The back channel's key (the server writes it when its back channel listens).
  std::unique_ptr<KeyFileSealer> sealer;
  if (!cfg.insecure) {
    if (cfg.key_file.empty())
      return Error{"node " + std::to_string(cfg.node) + ": the back channel needs --key-file (the server's session.key) or --insecure"};
    auto s = KeyFileSealer::open(cfg.key_file, cfg.start_timeout);
    if (!s) return s.error().wrap("node " + std::to_string(cfg.node));
    sealer = std::move(s.value());
  }
  std::optional<Receiver> receiver;
  try {
    receiver.emplace(cfg, queue, flags, sealer.get());
  } catch (const std::exception& e) {
    return Error{"node " + std::to_string(cfg.node) + ": receive socket on port " +
                 std::to_string(cfg.base_port + 2 * cfg.node) + ": " + e.what()};
  }
  CpuUse decoder_cpu;
  std::thread decode_thread([&] {
    decode_loop(cfg, queue, held, flags, *decoder, dstats, keep_pictures);
    decoder_cpu = cpu_use(false);
  });
  HeadTracker tracker(cfg, sealer.get());
  Swapper swapper(cfg, barrier, held, window ? &*window : nullptr);
  swapper.run([&] { return receiver->done() && queue.drained(); }, [&] { tracker.track(); });
  receiver->stop();
  decode_thread.join();
  if (!receiver->got_any())
    return Error{"node " + std::to_string(cfg.node) + ": no stream arrived on " + cfg.address + ":" +
                 std::to_string(cfg.base_port + 2 * cfg.node) + " within " + std::to_string(cfg.start_timeout.count()) +
                 " ms (is gazecast-server running and sending to this port?)"};

  const CpuUse swapper_cpu = cpu_use(false), process_cpu = cpu_use(true);
  nlohmann::json report = receiver->report();
  // Other threads: MPI's (progress, PMIx), libavcodec's none (one decoder thread).
  report["cpu"] = {{"process", to_json(process_cpu)}, {"receiver", to_json(receiver->cpu())},
                   {"decoder", to_json(decoder_cpu)}, {"swapper", to_json(swapper_cpu)},
                   {"other_threads_cpu_s", process_cpu.s - receiver->cpu().s - decoder_cpu.s - swapper_cpu.s}};
  report["node"] = cfg.node;
  report["rank"] = barrier.rank();
  report["ranks"] = barrier.size();
  report["frames_expected"] = cfg.frames;
  report["swap_rounds"] = swapper.rounds();
  report["swaps_columns"] = {"frame", "rtp_timestamp", "capture_us", "first_packet_us", "complete_us", "decoded_us", "display_us", "decode_us"};
  report["swaps"] = swapper.take_swaps();
  report["stages_ms"] = wall_stages(report["swaps"]);
  report["decoder"] = {{"decoded", dstats.decoded}, {"idr", dstats.idr}, {"skipped_until_idr", dstats.skipped_until_idr},
                       {"errors", dstats.errors}, {"damaged", dstats.damaged}};
  report["decoder_fed_columns"] = {"key", "frame", "crc", "idr"};
  report["decoder_fed"] = std::move(dstats.fed);
  report["config"] = {{"deadline_ms", cfg.deadline.count()}, {"nack_requests", cfg.nack_requests}, {"reorder_window_ms", cfg.reorder_window.count()}, {"fps", cfg.fps}, {"loss", cfg.loss},
                      {"window", cfg.window}, {"tracking", cfg.tracking}, {"users", cfg.users}, {"insecure", cfg.insecure},
                      {"heads", cfg.heads}, {"save_frames", cfg.save_dir.string()}, {"save_every", cfg.save_every}};
  if (cfg.tracking) report["region_sends"] = tracker.take_sends();
  if (cfg.export_qp) report["decoded_qp"] = swapper.take_qps();
  if (!cfg.report.empty()) {
    auto st = write_json_atomic(cfg.report, report);
    if (!st) return st.error();
  }
  return report;
}

}  // namespace gazecast::client
