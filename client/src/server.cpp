#include "gazecast/client/server.hpp"

#include <atomic>
#include <csignal>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include <boost/asio.hpp>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/clock.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/scene.hpp"
#include "gazecast/client/sdp.hpp"
#include "gazecast/client/tile_codec.hpp"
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
  std::vector<bool> keyframe_wanted;
  std::vector<bool> hello;
  std::uint64_t keyframe_requests = 0;
  std::uint64_t garbage = 0;
  int byes = 0;
};

class BackChannelReceiver {
 public:
  BackChannelReceiver(const ServerConfig& cfg, BackChannelState& state, int nodes)
      : state_(state), socket_(io_), nodes_(nodes) {
    const udp::endpoint ep(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.back_port));
    socket_.open(ep.protocol());
    socket_.set_option(udp::socket::reuse_address(true));
    socket_.bind(ep);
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
        state_.keyframe_wanted[k->node] = true;
        if (k->hello && !state_.hello[k->node]) {
          state_.hello[k->node] = true;
          log::info("node ", k->node, " said hello");
        }
      }
    } else if (std::get_if<ByeMsg>(&*msg)) {
      ++state_.byes;
    }
  }

  BackChannelState& state_;
  asio::io_context io_;
  udp::socket socket_;
  udp::endpoint from_;
  std::array<std::uint8_t, 2048> buffer_{};
  int nodes_;
  std::thread thread_;
};

struct Node {
  int x = 0, y = 0;
  TileEncoder encoder;
  H264Packetizer packetizer;
  udp::endpoint dest;
  Picture picture;
  std::int64_t last_idr_us = -1'000'000'000;
  std::uint64_t bytes = 0, packets = 0;
};

}  // namespace

Result<nlohmann::json> run_server(const ServerConfig& cfg) {
  const int nodes_n = cfg.columns * cfg.rows;
  if (nodes_n <= 0 || cfg.node_width <= 0 || cfg.node_height <= 0 || cfg.node_width % 2 || cfg.node_height % 2)
    return Error{"server: need at least one node of positive even size"};
  if (cfg.fps <= 0) return Error{"server: fps must be positive"};
  if (cfg.mode != "foveated" && cfg.mode != "fixed") return Error{"server: mode must be 'foveated' or 'fixed'"};
  g_stop = false;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  const foveation::Wall wall{cfg.columns * cfg.node_width, cfg.rows * cfg.node_height, cfg.wall_width_m, cfg.wall_height_m};
  std::random_device rd;
  std::mt19937 rng(rd());
  const std::uint32_t ts0 = rng();

  asio::io_context io;
  udp::socket send_socket(io);
  send_socket.open(udp::v4());
  send_socket.bind(udp::endpoint(asio::ip::make_address(cfg.address), 0));
  send_socket.set_option(asio::socket_base::send_buffer_size(4 << 20));

  std::vector<Node> nodes;
  const int base_qp = cfg.mode == "fixed" ? cfg.fixed_qp : cfg.worst_qp;
  for (int k = 0; k < nodes_n; ++k) {
    TileEncoderConfig ec;
    ec.width = cfg.node_width;
    ec.height = cfg.node_height;
    ec.fps = cfg.fps;
    ec.base_qp = base_qp;
    ec.slice_max_size = static_cast<int>(cfg.max_payload);
    ec.intra_refresh = cfg.intra_refresh;
    ec.keyframe_interval = cfg.keyframe_interval;
    auto enc = TileEncoder::create(ec);
    if (!enc) return enc.error().wrap("node " + std::to_string(k));
    PacketizerConfig pc;
    pc.ssrc = rng();
    pc.first_sequence = static_cast<std::uint16_t>(rng());
    pc.max_payload = cfg.max_payload;
    Node n{(k % cfg.columns) * cfg.node_width, (k / cfg.columns) * cfg.node_height, std::move(enc.value()),
           H264Packetizer(pc),
           udp::endpoint(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.base_port + 2 * k)),
           Picture(cfg.node_width, cfg.node_height)};
    if (!cfg.sdp_dir.empty()) {
      SdpParams sp;
      sp.session_name = "gazecast node " + std::to_string(k);
      sp.address = cfg.address;
      sp.port = cfg.base_port + 2 * k;
      sp.ssrc = pc.ssrc;
      sp.sps = n.encoder.sps();
      sp.pps = n.encoder.pps();
      auto st = write_text_atomic(cfg.sdp_dir / ("node" + std::to_string(k) + ".sdp"), make_sdp(sp));
      if (!st) return st.error();
    }
    nodes.push_back(std::move(n));
  }

  BackChannelState state;
  state.keyframe_wanted.assign(static_cast<std::size_t>(nodes_n), false);
  state.hello.assign(static_cast<std::size_t>(nodes_n), false);
  std::optional<BackChannelReceiver> back;
  try {
    back.emplace(cfg, state, nodes_n);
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

  foveation::QpMapParams qpp;
  qpp.best_qp = cfg.best_qp;
  qpp.worst_qp = cfg.worst_qp;
  Pacer pacer(cfg.rate_mbps * 1e6 / 8.0, static_cast<double>(cfg.burst_packets) * (cfg.max_payload + 40));
  nlohmann::json frames_json = nlohmann::json::array();
  const auto start = std::chrono::steady_clock::now();
  const auto period = std::chrono::duration<double>(1.0 / cfg.fps);
  std::uint64_t total_bytes = 0;
  std::int64_t idr_frames = 0;
  std::int64_t frame = 0;
  for (; !g_stop && (cfg.frames == 0 || frame < cfg.frames); ++frame) {
    std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * frame));
    const std::int64_t capture = now_us();
    std::vector<foveation::PixelRect> regions;
    std::int64_t regions_seq = -1;
    std::vector<bool> want_key(static_cast<std::size_t>(nodes_n), false);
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
        state.keyframe_wanted[static_cast<std::size_t>(k)] = false;
      }
    }
    const std::uint32_t ts = ts0 + static_cast<std::uint32_t>(frame * kRtpClock / cfg.fps);
    nlohmann::json fj = {{"index", frame}, {"capture_us", capture}, {"rtp_timestamp", ts}, {"regions_seq", regions_seq}};
    nlohmann::json nj = nlohmann::json::array();
    for (int k = 0; k < nodes_n; ++k) {
      Node& n = nodes[static_cast<std::size_t>(k)];
      draw_synthetic(n.picture, frame, n.x, n.y, wall.width_px, wall.height_px);
      if (want_key[static_cast<std::size_t>(k)] && capture - n.last_idr_us >= cfg.min_idr_gap.count() * 1000)
        n.encoder.request_keyframe();
      std::optional<foveation::QpMap> qp;
      nlohmann::json fovea = nullptr;
      if (cfg.mode == "foveated") {
        std::vector<foveation::PixelRect> local;
        for (const auto& r : regions)
          local.push_back({r.x0 - n.x, r.y0 - n.y, r.x1 - n.x, r.y1 - n.y});
        qp = foveation::qp_map(cfg.node_width, cfg.node_height, local, qpp);
        int x0 = qp->mb_width, y0 = qp->mb_height, x1 = -1, y1 = -1, qmin = 99;
        for (int my = 0; my < qp->mb_height; ++my)
          for (int mx = 0; mx < qp->mb_width; ++mx) {
            const int q = qp->at(mx, my);
            qmin = std::min(qmin, q);
            if (q < cfg.worst_qp) {
              x0 = std::min(x0, mx); y0 = std::min(y0, my); x1 = std::max(x1, mx); y1 = std::max(y1, my);
            }
          }
        if (x1 >= 0) fovea = {{"mb", {x0, y0, x1 + 1, y1 + 1}}, {"min_qp", qmin}};
      }
      auto enc = n.encoder.encode(n.picture, qp ? &*qp : nullptr);
      if (!enc) return enc.error().wrap("frame " + std::to_string(frame) + ", node " + std::to_string(k));
      if (enc->idr) {
        n.last_idr_us = capture;
        ++idr_frames;
      }
      const auto nals = split_annex_b(enc->annex_b);
      auto packets = n.packetizer.packetize(nals, ts, static_cast<std::uint64_t>(capture), static_cast<std::uint32_t>(frame));
      std::size_t bytes = 0;
      for (const auto& p : packets) {
        pacer.wait_for(p.size() + 28);
        boost::system::error_code ec;
        send_socket.send_to(asio::buffer(p), n.dest, 0, ec);  // a node not listening is not our error
        bytes += p.size();
      }
      n.bytes += bytes;
      n.packets += packets.size();
      total_bytes += bytes;
      nj.push_back({{"bytes", bytes}, {"packets", packets.size()}, {"encode_ms", enc->encode_ms}, {"idr", enc->idr},
                    {"fovea", fovea}});
    }
    fj["sent_us"] = now_us();
    fj["nodes"] = std::move(nj);
    frames_json.push_back(std::move(fj));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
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
