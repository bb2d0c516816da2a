#include "gazecast/client/server.hpp"

#include <atomic>
#include <csignal>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include <boost/asio.hpp>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/clock.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/retransmit.hpp"
#include "gazecast/client/scene.hpp"
#include "gazecast/client/sdp.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/encoder/wall_encoder.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/log.hpp"

namespace gazecast::client {
namespace {

namespace asio = boost::asio;
using udp = asio::ip::udp;

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop = true; }

// Token bucket: datagrams leave at `rate` bytes/s with bursts of at most `depth` bytes.
class Pacer {
 public:
  Pacer(double rate_bytes_s, double depth) : rate_(rate_bytes_s), depth_(depth), tokens_(depth) {}
  void wait_for(std::size_t bytes) {
    refill();
    if (tokens_ < static_cast<double>(bytes)) {
      const double need_s = (static_cast<double>(bytes) - tokens_) / rate_;
      std::this_thread::sleep_for(std::chrono::duration<double>(need_s));
      refill();
    }
    tokens_ -= static_cast<double>(bytes);
  }

 private:
  void refill() {
    const auto now = std::chrono::steady_clock::now();
    tokens_ = std::min(depth_, tokens_ + std::chrono::duration<double>(now - last_).count() * rate_);
    last_ = now;
  }
  double rate_, depth_, tokens_;
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

struct RegionLog {
  std::uint32_t seq = 0;
  std::uint64_t sent_us = 0;
  std::int64_t recv_us = 0;
  std::int64_t first_frame = -1;
};

// What the back channel told us; written by the receive thread, read by the frame loop.
struct BackChannelState {
  std::mutex mutex;
  std::optional<FovealRegionsMsg> regions;  // the newest set
  std::vector<RegionLog> region_log;
  std::vector<std::int64_t> keyframe_wanted;  // newest request's sent_us per node, -1: none
  std::vector<bool> hello;
  std::uint64_t keyframe_requests = 0;
  std::uint64_t garbage = 0;
  int byes = 0;
  // Retransmission (NACK) counters.
  std::uint64_t nack_messages = 0;
  std::uint64_t nack_sequences = 0;      // sequence numbers asked for
  std::uint64_t retransmitted = 0;       // of which: found in the history and sent again
  std::uint64_t retransmit_unknown = 0;  // of which: no longer (or never) in the history
  std::uint64_t nack_other_ssrc = 0;     // NACK messages for a stream this server did not send
};

// One node's stream as the retransmitter sees it: where it goes and what was sent on it. The
// frame loop writes the history, the back-channel thread reads it.
struct StreamMemory {
  udp::endpoint dest;
  std::uint32_t ssrc = 0;
  std::mutex mutex;
  RetransmitHistory history;
};

class BackChannelReceiver {
 public:
  BackChannelReceiver(const ServerConfig& cfg, BackChannelState& state, std::vector<std::unique_ptr<StreamMemory>>& streams)
      : state_(state), socket_(io_), nodes_(static_cast<int>(streams.size())), streams_(streams) {
    const udp::endpoint ep(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.back_port));
    socket_.open(ep.protocol());
    socket_.bind(ep);  // no SO_REUSEADDR: a second server on this port must fail, not share it
    receive();
    thread_ = std::thread([this] { io_.run(); });
  }
  ~BackChannelReceiver() {
    asio::post(io_, [this] { socket_.close(); });
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }

 private:
  void receive() {
    socket_.async_receive_from(asio::buffer(buffer_), from_, [this](boost::system::error_code ec, std::size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) handle(std::span<const std::uint8_t>(buffer_.data(), n));
      receive();
    });
  }
  void handle(std::span<const std::uint8_t> d) {
    auto msg = decode_back_channel(d);
    std::lock_guard lock(state_.mutex);
    if (!msg) {
      ++state_.garbage;
      return;
    }
    if (auto* r = std::get_if<FovealRegionsMsg>(&*msg)) {
      if (!state_.regions || r->seq > state_.regions->seq) {
        state_.regions = *r;
        state_.region_log.push_back({r->seq, r->sent_us, now_us(), -1});
      }
    } else if (auto* k = std::get_if<KeyframeRequestMsg>(&*msg)) {
      if (k->node < nodes_) {
        ++state_.keyframe_requests;
        auto& w = state_.keyframe_wanted[k->node];
        w = std::max(w, static_cast<std::int64_t>(k->sent_us));
        if (k->hello && !state_.hello[k->node]) {
          state_.hello[k->node] = true;
          log::info("node ", k->node, " said hello");
        }
      }
    } else if (std::get_if<ByeMsg>(&*msg)) {
      ++state_.byes;
    } else if (auto* n = std::get_if<NackMsg>(&*msg)) {
      retransmit(*n);
    }
  }

  // Answers a NACK at once from the history, on this socket (this thread owns it); the frame
  // loop's pacing is not waited for: a retransmission is a few datagrams, and late is useless.
  // Called with state_.mutex held.
  void retransmit(const NackMsg& n) {
    ++state_.nack_messages;
    if (n.node >= nodes_) return;
    StreamMemory& m = *streams_[n.node];
    if (n.ssrc != m.ssrc) {
      ++state_.nack_other_ssrc;  // a node still asking about a previous server's stream
      return;
    }
    std::lock_guard lock(m.mutex);
    for (std::uint16_t seq : unpack_nacks(n.entries)) {
      ++state_.nack_sequences;
      auto d = m.history.find(seq);
      if (d.empty()) {
        ++state_.retransmit_unknown;
        continue;
      }
      boost::system::error_code ec;
      socket_.send_to(asio::buffer(d.data(), d.size()), m.dest, 0, ec);
      ++state_.retransmitted;
    }
  }

  BackChannelState& state_;
  asio::io_context io_;
  udp::socket socket_;
  udp::endpoint from_;
  std::array<std::uint8_t, 2048> buffer_{};
  int nodes_;
  std::vector<std::unique_ptr<StreamMemory>>& streams_;
  std::thread thread_;
};

// One wall frame's worth of encoded node streams, whichever encoder made them.
struct NodeEncoded {
  std::vector<std::uint8_t> annex_b;
  bool idr = false;
  double encode_ms = 0;
  std::optional<foveation::QpMap> qp;  // the map the node was encoded with (foveated modes)
};

class WallSource {
 public:
  virtual ~WallSource() = default;
  // Renders (or replays) frame `index`; the frame counts as captured when this returns.
  virtual void render(std::int64_t index) = 0;
  // Encodes every node's region of the rendered frame.
  virtual Result<std::vector<NodeEncoded>> encode(const std::vector<foveation::PixelRect>& regions) = 0;
  virtual void request_keyframe(int node) = 0;
};

// gazecast::encoder: WallEncoder on the encoder's detailed synthetic scene (RGBA).
class LibrarySource final : public WallSource {
 public:
  static Result<std::unique_ptr<WallSource>> create(const ServerConfig& c) {
    encoder::Mode mode;
    if (c.mode == "fixed") mode = encoder::Mode::medium;
    else if (!encoder::parse_mode(c.mode, mode)) return Error{"server: unknown mode '" + c.mode + "'"};
    encoder::WallLayout layout = encoder::WallLayout::grid(c.columns * c.node_width, c.rows * c.node_height,
                                                           c.wall_width_m, c.wall_height_m, c.columns, c.rows);
    encoder::SessionConfig sc;
    sc.mode = mode;
    sc.fps = c.fps;
    sc.fovea.best_qp = c.best_qp;
    sc.fovea.worst_qp = c.worst_qp;
    sc.budget.cap_mbps = c.budget_mbps;
    sc.encoder.slice_max_size = static_cast<int>(c.max_payload);
    sc.encoder.intra_refresh = c.intra_refresh;
    sc.encoder.keyframe_interval = c.keyframe_interval;
    sc.encoder.preset = "ultrafast";
    sc.encoder.threads = 1;  // one process encodes all nodes; frame threads would add latency
    if (c.mode == "fixed") sc.encoder.base_qp = c.fixed_qp;
    auto we = encoder::WallEncoder::create(layout, sc);
    if (!we) return we.error().wrap("encoder library");
    auto src = std::unique_ptr<LibrarySource>(new LibrarySource(std::move(we.value()), c));
    return std::unique_ptr<WallSource>(std::move(src));
  }
  void render(std::int64_t index) override {
    scene_.render(static_cast<int>(index), cfg_.fps, frame_.width, frame_.height, frame_);
  }
  Result<std::vector<NodeEncoded>> encode(const std::vector<foveation::PixelRect>& regions) override {
    auto wf = wall_.encode(encoder::RgbaView::of(frame_), regions);
    if (!wf) return wf.error();
    std::vector<NodeEncoded> out;
    const bool foveal = cfg_.mode == "foveated" || cfg_.mode == "budgeted";
    for (std::size_t k = 0; k < wf->nodes.size(); ++k) {
      auto& e = wf->nodes[k];
      NodeEncoded n;
      n.annex_b = std::move(e.data);
      n.idr = e.idr;
      n.encode_ms = e.encode_ms;
      if (foveal) n.qp = wall_.foveal_qp_map(k, regions);
      out.push_back(std::move(n));
    }
    return out;
  }
  void request_keyframe(int node) override { wall_.request_keyframe(static_cast<std::size_t>(node)); }

 private:
  LibrarySource(encoder::WallEncoder we, const ServerConfig& c)
      : wall_(std::move(we)), cfg_(c), scene_(1024, 1), frame_(c.columns * c.node_width, c.rows * c.node_height) {}
  encoder::WallEncoder wall_;
  ServerConfig cfg_;
  encoder::SyntheticScene scene_;
  ImageRGBA8 frame_;
};

struct Node {
  H264Packetizer packetizer;
  udp::endpoint dest;
  std::uint32_t ssrc = 0;
  bool sdp_written = false;
  std::int64_t last_idr_us = -1'000'000'000;
  std::uint64_t bytes = 0, packets = 0;
};

// The bounding box (in macroblocks) of the QP map's macroblocks better than `worst`.
nlohmann::json fovea_summary(const foveation::QpMap& qp, int worst) {
  int x0 = qp.mb_width, y0 = qp.mb_height, x1 = -1, y1 = -1, qmin = 99;
  for (int my = 0; my < qp.mb_height; ++my)
    for (int mx = 0; mx < qp.mb_width; ++mx) {
      const int q = qp.at(mx, my);
      qmin = std::min(qmin, q);
      if (q < worst) {
        x0 = std::min(x0, mx); y0 = std::min(y0, my); x1 = std::max(x1, mx); y1 = std::max(y1, my);
      }
    }
  if (x1 < 0) return nullptr;
  return {{"mb", {x0, y0, x1 + 1, y1 + 1}}, {"min_qp", qmin}};
}

}  // namespace

Result<nlohmann::json> run_server(const ServerConfig& cfg) {
  const int nodes_n = cfg.columns * cfg.rows;
  if (nodes_n <= 0 || cfg.node_width <= 0 || cfg.node_height <= 0 || cfg.node_width % 2 || cfg.node_height % 2)
    return Error{"server: need at least one node of positive even size"};
  if (cfg.fps <= 0) return Error{"server: fps must be positive"};
  g_stop = false;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  std::random_device rd;
  std::mt19937 rng(rd());
  const std::uint32_t ts0 = rng();

  asio::io_context io;
  udp::socket send_socket(io);
  send_socket.open(udp::v4());
  send_socket.bind(udp::endpoint(asio::ip::make_address(cfg.address), 0));
  send_socket.set_option(asio::socket_base::send_buffer_size(4 << 20));

  auto source = LibrarySource::create(cfg);
  if (!source) return source.error();
  std::vector<Node> nodes;
  for (int k = 0; k < nodes_n; ++k) {
    PacketizerConfig pc;
    pc.ssrc = rng();
    pc.first_sequence = static_cast<std::uint16_t>(rng());
    pc.max_payload = cfg.max_payload;
    nodes.push_back(Node{H264Packetizer(pc),
                         udp::endpoint(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.base_port + 2 * k)),
                         pc.ssrc});
  }
  // The SDP names SPS and PPS, which the first (IDR) frame carries in-band.
  auto write_sdp = [&](int k, const std::vector<std::span<const std::uint8_t>>& nals) -> Status {
    Node& n = nodes[static_cast<std::size_t>(k)];
    if (cfg.sdp_dir.empty() || n.sdp_written) return ok_status();
    SdpParams sp;
    sp.session_name = "gazecast node " + std::to_string(k);
    sp.address = cfg.address;
    sp.port = cfg.base_port + 2 * k;
    sp.ssrc = n.ssrc;
    for (const auto& nal : nals) {
      if ((nal[0] & 0x1f) == 7 && sp.sps.empty()) sp.sps.assign(nal.begin(), nal.end());
      if ((nal[0] & 0x1f) == 8 && sp.pps.empty()) sp.pps.assign(nal.begin(), nal.end());
    }
    if (sp.sps.empty() || sp.pps.empty()) return ok_status();  // try again with the next IDR
    n.sdp_written = true;
    return write_text_atomic(cfg.sdp_dir / ("node" + std::to_string(k) + ".sdp"), make_sdp(sp));
  };

  BackChannelState state;
  state.keyframe_wanted.assign(static_cast<std::size_t>(nodes_n), -1);
  state.hello.assign(static_cast<std::size_t>(nodes_n), false);
  std::vector<std::unique_ptr<StreamMemory>> streams;
  for (const Node& n : nodes) {
    streams.push_back(std::make_unique<StreamMemory>());
    streams.back()->dest = n.dest;
    streams.back()->ssrc = n.ssrc;
  }
  std::optional<BackChannelReceiver> back;
  try {
    back.emplace(cfg, state, streams);
  } catch (const std::exception& e) {
    return Error{"server: back channel on " + cfg.address + ":" + std::to_string(cfg.back_port) + ": " + e.what()};
  }

  if (cfg.wait_nodes > 0) {
    const auto deadline = std::chrono::steady_clock::now() + cfg.wait_timeout;
    while (!g_stop) {
      int said = 0;
      {
        std::lock_guard lock(state.mutex);
        for (bool h : state.hello) said += h ? 1 : 0;
      }
      if (said >= cfg.wait_nodes) break;
      if (std::chrono::steady_clock::now() > deadline)
        return Error{"server: only " + std::to_string(said) + " of " + std::to_string(cfg.wait_nodes) +
                     " nodes said hello within " + std::to_string(cfg.wait_timeout.count()) + " ms"};
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  log::info("streaming ", nodes_n, " nodes of ", cfg.node_width, "x", cfg.node_height, " at ", cfg.fps, " fps, mode ",
            cfg.mode);

  Pacer pacer(cfg.rate_mbps * 1e6 / 8.0, static_cast<double>(cfg.burst_packets) * (cfg.max_payload + 40));
  nlohmann::json frames_json = nlohmann::json::array();
  const auto start = std::chrono::steady_clock::now();
  const auto period = std::chrono::duration<double>(1.0 / cfg.fps);
  std::uint64_t total_bytes = 0;
  std::int64_t idr_frames = 0;
  std::int64_t frame = 0;
  for (; !g_stop && (cfg.frames == 0 || frame < cfg.frames); ++frame) {
    std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * frame));
    const std::int64_t render_start = now_us();
    (*source)->render(frame);
    const std::int64_t capture = now_us();  // the rendered frame is captured: latency starts here
    std::vector<foveation::PixelRect> regions;
    std::int64_t regions_seq = -1;
    std::vector<std::int64_t> want_key(static_cast<std::size_t>(nodes_n), -1);
    {
      std::lock_guard lock(state.mutex);
      if (state.regions) {
        regions = state.regions->regions;
        regions_seq = state.regions->seq;
        for (auto& l : state.region_log)
          if (l.first_frame < 0 && l.seq <= static_cast<std::uint32_t>(regions_seq)) l.first_frame = frame;
      }
      for (int k = 0; k < nodes_n; ++k) {
        want_key[static_cast<std::size_t>(k)] = state.keyframe_wanted[static_cast<std::size_t>(k)];
        state.keyframe_wanted[static_cast<std::size_t>(k)] = -1;
      }
    }
    const std::uint32_t ts = ts0 + static_cast<std::uint32_t>(frame * kRtpClock / cfg.fps);
    nlohmann::json fj = {{"index", frame}, {"capture_us", capture}, {"render_ms", (capture - render_start) / 1000.0}, {"rtp_timestamp", ts}, {"regions_seq", regions_seq}};
    nlohmann::json nj = nlohmann::json::array();
    for (int k = 0; k < nodes_n; ++k) {
      Node& n = nodes[static_cast<std::size_t>(k)];
      // A request sent before this node's last IDR was sent is answered by that IDR (all
      // stamps are one host's steady clock); after max_idr_wait any request is honoured, so a
      // node whose clock differs still recovers.
      const std::int64_t asked = want_key[static_cast<std::size_t>(k)];
      // Frame 0 is an IDR anyway (requests before it are the nodes' hellos).
      if (frame > 0 && asked >= 0 && (asked > n.last_idr_us || capture - n.last_idr_us >= cfg.max_idr_wait.count() * 1000))
        (*source)->request_keyframe(k);
    }
    auto encoded = (*source)->encode(regions);
    if (!encoded) return encoded.error().wrap("frame " + std::to_string(frame));
    for (int k = 0; k < nodes_n; ++k) {
      Node& n = nodes[static_cast<std::size_t>(k)];
      NodeEncoded& e = (*encoded)[static_cast<std::size_t>(k)];
      if (e.idr) ++idr_frames;
      const auto nals = split_annex_b(e.annex_b);
      if (auto st = write_sdp(k, nals); !st) return st.error();
      auto packets = n.packetizer.packetize(nals, ts, static_cast<std::uint64_t>(capture), static_cast<std::uint32_t>(frame));
      std::size_t bytes = 0;
      {
        StreamMemory& m = *streams[static_cast<std::size_t>(k)];
        std::lock_guard lock(m.mutex);
        for (const auto& p : packets) m.history.remember(static_cast<std::uint16_t>((p[2] << 8) | p[3]), p);
      }
      for (const auto& p : packets) {
        pacer.wait_for(p.size() + 28);
        boost::system::error_code ec;
        send_socket.send_to(asio::buffer(p), n.dest, 0, ec);  // a node not listening is not our error
        bytes += p.size();
      }
      // A node cannot have reacted to an IDR before its last packet left: requests sent until
      // then are answered by it.
      if (e.idr) n.last_idr_us = now_us();
      n.bytes += bytes;
      n.packets += packets.size();
      total_bytes += bytes;
      nj.push_back({{"bytes", bytes}, {"packets", packets.size()}, {"encode_ms", e.encode_ms}, {"idr", e.idr}, {"crc", access_unit_crc(e.annex_b)},
                    {"fovea", e.qp ? fovea_summary(*e.qp, cfg.worst_qp) : nlohmann::json(nullptr)}});
    }
    fj["sent_us"] = now_us();
    fj["nodes"] = std::move(nj);
    frames_json.push_back(std::move(fj));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::this_thread::sleep_for(cfg.linger);
  back.reset();

  nlohmann::json report;
  report["config"] = {{"columns", cfg.columns}, {"rows", cfg.rows}, {"node_width", cfg.node_width},
                      {"node_height", cfg.node_height}, {"fps", cfg.fps}, {"frames", cfg.frames},
                      {"mode", cfg.mode}, {"best_qp", cfg.best_qp}, {"worst_qp", cfg.worst_qp},
                      {"fixed_qp", cfg.fixed_qp}, {"intra_refresh", cfg.intra_refresh},
                      {"keyframe_interval", cfg.keyframe_interval}, {"max_payload", cfg.max_payload},
                      {"rate_mbps", cfg.rate_mbps}, {"base_port", cfg.base_port}, {"back_port", cfg.back_port}};
  report["frames_sent"] = frame;
  report["seconds"] = seconds;
  report["bytes"] = total_bytes;
  report["avg_mbps"] = seconds > 0 ? total_bytes * 8.0 / seconds / 1e6 : 0.0;
  report["idr_frames"] = idr_frames;
  {
    std::lock_guard lock(state.mutex);
    report["keyframe_requests"] = state.keyframe_requests;
    report["back_channel_garbage"] = state.garbage;
    report["retransmission"] = {{"nack_messages", state.nack_messages}, {"sequences_asked", state.nack_sequences},
                                {"retransmitted", state.retransmitted}, {"not_in_history", state.retransmit_unknown},
                                {"other_ssrc", state.nack_other_ssrc}};
    nlohmann::json rl = nlohmann::json::array();
    for (const auto& l : state.region_log)
      rl.push_back({{"seq", l.seq}, {"sent_us", l.sent_us}, {"recv_us", l.recv_us}, {"first_frame", l.first_frame}});
    report["regions_log"] = std::move(rl);
  }
  report["frames"] = std::move(frames_json);
  if (!cfg.report.empty()) {
    auto st = write_json_atomic(cfg.report, report);
    if (!st) return st.error();
  }
  log::info("sent ", frame, " frames, ", total_bytes, " bytes, ", report["avg_mbps"].get<double>(), " Mb/s");
  return report;
}

}  // namespace gazecast::client
