#include "gazecast/client/server.hpp"

#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include <sys/resource.h>
#include <time.h>

#include <boost/asio.hpp>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/back_channel_auth.hpp"
#include "gazecast/client/back_channel_guard.hpp"
#include "gazecast/client/fec.hpp"
#include "gazecast/client/clock.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/retransmit.hpp"
#include "gazecast/client/sdp.hpp"
#include "gazecast/client/server_group.hpp"
#include "gazecast/client/strips.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/encoder/wall_encoder.hpp"

namespace gazecast::client {
namespace {

namespace asio = boost::asio;
using udp = asio::ip::udp;

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop = true; }

double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) / 1e9;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// ---- Back channel -----------------------------------------------------------------------------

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
  std::uint64_t nack_forwarded = 0;      // rank 0: NACK messages passed to the rank owning the node
  std::uint64_t retransmit_refused = 0;  // sequence numbers the node's budget did not cover
};

// One node's stream as the retransmitter sees it: where it goes and what was sent on it. The
// frame loop writes the history, the back-channel thread reads it.
struct StreamMemory {
  udp::endpoint dest;
  std::uint32_t ssrc = 0;
  std::mutex mutex;
  RetransmitHistory history;
  RetransmitBudget budget;  // credit from the frame loop's media bytes, spent by retransmissions
};

// The back-channel socket and its thread. Rank 0's listens on the server's back-channel port
// and takes every message through the gate (seal, source, region sanity: back_channel_guard.hpp);
// a NACK for a node of another rank is passed on, plain and already checked, to that rank's
// receiver (`forward`), which listens on a port of its own, takes datagrams from rank 0's
// back-channel address only and answers from its history.
class BackChannelReceiver {
 public:
  // `streams`: per node (global index), this rank's memory of it or null; `forward`: per node,
  // where its NACKs go when another rank owns it. `gate`: rank 0's; the others get `trusted`,
  // rank 0's back-channel address.
  BackChannelReceiver(const udp::endpoint& bind_to, BackChannelState& state, std::vector<StreamMemory*> streams,
                      std::vector<std::optional<udp::endpoint>> forward, std::optional<GateConfig> gate,
                      std::optional<udp::endpoint> trusted)
      : state_(state), socket_(io_), streams_(std::move(streams)), forward_(std::move(forward)), trusted_(trusted) {
    if (gate) gate_.emplace(std::move(*gate));
    socket_.open(bind_to.protocol());
    // A wall's NACKs and requests (or a flood of forged ones) come in bursts while this thread
    // may wait for a core: 1 MiB holds about a thousand of them. Root may exceed rmem_max.
    int want = 1 << 20;
    if (setsockopt(socket_.native_handle(), SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0)
      socket_.set_option(asio::socket_base::receive_buffer_size(want));
    socket_.bind(bind_to);  // no SO_REUSEADDR: a second server on this port must fail, not share it
    receive();
    thread_ = std::thread([this] { io_.run(); });
  }
  ~BackChannelReceiver() {
    asio::post(io_, [this] { socket_.close(); });
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }
  unsigned short port() const { return socket_.local_endpoint().port(); }
  void set_forward(std::vector<std::optional<udp::endpoint>> forward) {
    std::lock_guard lock(state_.mutex);
    forward_ = std::move(forward);
  }
  // What the gate let through and refused (rank 0; zeros elsewhere).
  GateCounters gate_counters() {
    std::lock_guard lock(state_.mutex);
    return gate_ ? gate_->counters() : GateCounters{};
  }

 private:
  int nodes() const { return static_cast<int>(streams_.size()); }
  void receive() {
    socket_.async_receive_from(asio::buffer(buffer_), from_, [this](boost::system::error_code ec, std::size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) handle(std::span<const std::uint8_t>(buffer_.data(), n));
      receive();
    });
  }
  void handle(std::span<const std::uint8_t> d) {
    std::lock_guard lock(state_.mutex);
    std::optional<BackChannelMsg> msg;
    if (gate_) msg = gate_->admit(d, from_.address().to_string() + ":" + std::to_string(from_.port()));
    else if (trusted_ && from_ == *trusted_) msg = decode_back_channel(d);  // forwarded by rank 0
    if (!msg) {
      ++state_.garbage;  // every datagram not obeyed; the gate's counters say why
      return;
    }
    if (auto* r = std::get_if<FovealRegionsMsg>(&*msg)) {
      if (!state_.regions || r->seq > state_.regions->seq) {
        state_.regions = *r;
        state_.region_log.push_back({r->seq, r->sent_us, now_us(), -1});
      }
    } else if (auto* k = std::get_if<KeyframeRequestMsg>(&*msg)) {
      if (k->node < nodes()) {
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
      if (n->node < nodes() && !streams_[n->node] && forward_[n->node]) {
        boost::system::error_code ec;
        socket_.send_to(asio::buffer(encode(BackChannelMsg{*n})), *forward_[n->node], 0, ec);
        ++state_.nack_forwarded;
        return;
      }
      retransmit(*n);
    }
  }

  // Answers a NACK at once from the history, on this socket (this thread owns it); the frame
  // loop's pacing is not waited for: a retransmission is a few datagrams, and late is useless.
  // Called with state_.mutex held.
  void retransmit(const NackMsg& n) {
    ++state_.nack_messages;
    if (n.node >= nodes() || !streams_[n.node]) return;
    StreamMemory& m = *streams_[n.node];
    if (n.ssrc != m.ssrc) {
      ++state_.nack_other_ssrc;  // a node still asking about a previous server's stream
      return;
    }
    std::lock_guard lock(m.mutex);
    for (std::uint16_t seq : unpack_nacks(n.entries)) {
      ++state_.nack_sequences;
      auto dg = m.history.find(seq);
      if (dg.empty()) {
        ++state_.retransmit_unknown;
        continue;
      }
      if (!m.budget.try_spend(dg.size())) {
        ++state_.retransmit_refused;  // a NACK flood costs the node's share, not the link
        continue;
      }
      boost::system::error_code ec;
      socket_.send_to(asio::buffer(dg.data(), dg.size()), m.dest, 0, ec);
      ++state_.retransmitted;
    }
  }

  BackChannelState& state_;
  asio::io_context io_;
  udp::socket socket_;
  udp::endpoint from_;
  std::array<std::uint8_t, 2048> buffer_{};
  std::vector<StreamMemory*> streams_;
  std::vector<std::optional<udp::endpoint>> forward_;
  std::optional<BackChannelGate> gate_;
  std::optional<udp::endpoint> trusted_;
  std::thread thread_;
};

// ---- Frame orders: what rank 0 tells every rank before each frame ------------------------------

struct FrameOrder {
  std::int64_t frame = 0;
  bool stop = false;
  std::uint32_t ts0 = 0;          // RTP timestamp of frame 0, the same on every rank's streams
  std::int64_t regions_seq = -1;
  std::vector<foveation::PixelRect> regions;
  std::vector<foveation::Viewer> viewers;     // the same message's eyes and gaze points
  std::vector<std::int64_t> keyframe_wanted;  // per node: newest request's sent_us, -1: none
};

template <typename T>
void put(std::vector<std::uint8_t>& out, const T& v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  out.insert(out.end(), p, p + sizeof v);
}
template <typename T>
T take(const std::vector<std::uint8_t>& in, std::size_t& at) {
  T v{};
  if (at + sizeof v <= in.size()) std::memcpy(&v, in.data() + at, sizeof v);
  at += sizeof v;
  return v;
}

// Between ranks of one job (same program, same byte order): plain copies of the fields.
std::vector<std::uint8_t> encode(const FrameOrder& o) {
  std::vector<std::uint8_t> out;
  put(out, o.frame);
  put(out, static_cast<std::uint8_t>(o.stop));
  put(out, o.ts0);
  put(out, o.regions_seq);
  put(out, static_cast<std::uint32_t>(o.regions.size()));
  for (const auto& r : o.regions) put(out, r);
  put(out, static_cast<std::uint32_t>(o.viewers.size()));
  for (const auto& v : o.viewers) put(out, v);
  put(out, static_cast<std::uint32_t>(o.keyframe_wanted.size()));
  for (auto k : o.keyframe_wanted) put(out, k);
  return out;
}
FrameOrder decode_order(const std::vector<std::uint8_t>& in) {
  FrameOrder o;
  std::size_t at = 0;
  o.frame = take<std::int64_t>(in, at);
  o.stop = take<std::uint8_t>(in, at) != 0;
  o.ts0 = take<std::uint32_t>(in, at);
  o.regions_seq = take<std::int64_t>(in, at);
  o.regions.resize(take<std::uint32_t>(in, at));
  for (auto& r : o.regions) r = take<foveation::PixelRect>(in, at);
  o.viewers.resize(take<std::uint32_t>(in, at));
  for (auto& v : o.viewers) v = take<foveation::Viewer>(in, at);
  o.keyframe_wanted.resize(take<std::uint32_t>(in, at));
  for (auto& k : o.keyframe_wanted) k = take<std::int64_t>(in, at);
  return o;
}

// Rank 0, as frame `frame` starts: whether to stop, and the key-frame requests (taken: each is
// passed once). The regions come later, with take_regions.
FrameOrder take_order(BackChannelState& state, std::int64_t frame, bool stop, std::uint32_t ts0) {
  FrameOrder o;
  o.frame = frame;
  o.stop = stop;
  o.ts0 = ts0;
  std::lock_guard lock(state.mutex);
  o.keyframe_wanted = state.keyframe_wanted;
  std::fill(state.keyframe_wanted.begin(), state.keyframe_wanted.end(), -1);
  return o;
}

// Rank 0, once frame `frame` is rendered and about to be encoded: the newest regions and viewers.
// Taken here rather than at the frame's start so that a change that arrives while the frame
// renders shapes that frame's QP map (the map is the encoder's, not the renderer's): under load a
// render takes several frame periods, and regions taken before it were that much older.
void take_regions(BackChannelState& state, std::int64_t frame, FrameOrder& o) {
  std::lock_guard lock(state.mutex);
  if (!state.regions) return;
  o.regions = state.regions->regions;
  o.viewers = state.regions->viewers;
  o.regions_seq = state.regions->seq;
  for (auto& l : state.region_log)
    if (l.first_frame < 0 && l.seq <= static_cast<std::uint32_t>(o.regions_seq)) l.first_frame = frame;
}

// ---- Encoding ---------------------------------------------------------------------------------

struct NodeEncoded {
  int node = 0;  // global index
  std::vector<std::uint8_t> annex_b;
  bool idr = false;
  double encode_ms = 0;   // colour conversion included (H264Encoder::encode)
  double convert_ms = 0;  // its RGBA -> YUV part
  std::optional<foveation::QpMap> qp;  // the foveal map the node was encoded with (foveated modes, before refinement)
  int refine_step = -1;                // --refine: still frames so far (0: the picture changed); -1: not refining
};

// gazecast::encoder's WallEncoder over this rank's nodes only: the layout keeps the wall's size
// and the nodes' places in it (so foveal regions need no translation), but lists only ours.
class RankEncoder {
 public:
  static Result<RankEncoder> create(const ServerConfig& c, const encoder::WallLayout& wall, const std::vector<int>& nodes) {
    const ServerEncoding& e = c.encoding;
    encoder::Mode mode;
    if (e.mode == "fixed") mode = encoder::Mode::medium;
    else if (!encoder::parse_mode(e.mode, mode)) return Error{"server: unknown mode '" + e.mode + "'"};
    encoder::WallLayout mine = wall;
    mine.nodes.clear();
    for (int k : nodes) mine.nodes.push_back(wall.nodes[static_cast<std::size_t>(k)]);
    encoder::SessionConfig sc;
    sc.mode = mode;
    sc.fps = c.fps;
    sc.fovea.best_qp = e.best_qp;
    sc.fovea.worst_qp = e.worst_qp;
    if (!encoder::parse_regions(e.regions, sc.regions)) return Error{"server: unknown regions '" + e.regions + "'"};
    // The acuity map keeps within the same bounds as the thesis regions' QPs.
    sc.acuity.best_qp = e.best_qp;
    sc.acuity.worst_qp = e.worst_qp;
    sc.acuity.threshold = e.acuity_threshold == "eccentric" ? foveation::AcuityQpParams::Threshold::eccentric
                                                            : foveation::AcuityQpParams::Threshold::foveal;
    sc.acuity.floor_deg = e.acuity_floor_deg;
    sc.acuity.floor_qp = e.acuity_floor_qp;
    sc.prefilter.enabled = e.prefilter;
    sc.refine.enabled = e.refine;
    sc.refine.target_qp = e.refine_qp;
    sc.refine.step = e.refine_step;
    // Each rank budgets its share of the cap (nodes are equal in size).
    sc.budget.cap_mbps = e.budget_mbps * static_cast<double>(nodes.size()) / static_cast<double>(wall.nodes.size());
    sc.encoder.slice_max_size = static_cast<int>(c.max_payload);
    sc.encoder.intra_refresh = e.intra_refresh;
    sc.encoder.keyframe_interval = e.keyframe_interval;
    sc.encoder.preset = "ultrafast";
    sc.encoder.threads = 1;  // one process encodes all its nodes; frame threads would add latency
    if (e.mode == "fixed") sc.fixed_qp_override = e.fixed_qp;
    auto we = encoder::WallEncoder::create(mine, sc);
    if (!we) return we.error().wrap("encoder library");
    return RankEncoder(std::move(we).value(), nodes, mode == encoder::Mode::foveated || mode == encoder::Mode::budgeted);
  }

  Result<std::vector<NodeEncoded>> encode(const ImageRGBA8& wall_frame, const encoder::Gaze& gaze) {
    auto wf = wall_.encode(encoder::RgbaView::of(wall_frame), gaze);
    if (!wf) return wf.error();
    std::vector<NodeEncoded> out;
    for (std::size_t i = 0; i < wf->nodes.size(); ++i) {
      auto& e = wf->nodes[i];
      NodeEncoded n;
      n.node = nodes_[i];
      n.annex_b = std::move(e.data);
      n.idr = e.idr;
      n.encode_ms = e.encode_ms;
      n.convert_ms = e.convert_ms;
      if (foveal_) n.qp = wall_.foveal_qp_map(i, gaze);
      if (i < wf->refine_steps.size()) n.refine_step = wf->refine_steps[i];
      out.push_back(std::move(n));
    }
    return out;
  }
  void request_keyframe(int node) {
    for (std::size_t i = 0; i < nodes_.size(); ++i)
      if (nodes_[i] == node) wall_.request_keyframe(i);
  }

 private:
  RankEncoder(encoder::WallEncoder we, std::vector<int> nodes, bool foveal)
      : wall_(std::move(we)), nodes_(std::move(nodes)), foveal_(foveal) {}
  encoder::WallEncoder wall_;
  std::vector<int> nodes_;
  bool foveal_;
};

// ---- Streaming --------------------------------------------------------------------------------

struct NodeStream {
  int node = 0;
  H264Packetizer packetizer;
  udp::endpoint dest;
  std::uint32_t ssrc = 0;
  bool sdp_written = false;
  std::int64_t last_idr_us = -1'000'000'000;
  std::uint64_t bytes = 0, packets = 0;
  std::unique_ptr<StreamMemory> memory;
  KeyframeLimiter idr_limit;
  std::int64_t pending_keyframe = -1;  // a request the interval refused, answered when it allows
  std::optional<FecEncoder> fec;
  std::uint32_t fec_ssrc = 0;
};

// The bounding box (in macroblocks) of the QP map's macroblocks better than `worst`.
nlohmann::json fovea_summary(const foveation::QpMap& qp, int worst) {
  int x0 = qp.mb_width, y0 = qp.mb_height, x1 = -1, y1 = -1, qmin = 99, qmax = -1;
  for (int my = 0; my < qp.mb_height; ++my)
    for (int mx = 0; mx < qp.mb_width; ++mx) {
      const int q = qp.at(mx, my);
      qmin = std::min(qmin, q);
      qmax = std::max(qmax, q);
      if (q < worst) {
        x0 = std::min(x0, mx); y0 = std::min(y0, my); x1 = std::max(x1, mx); y1 = std::max(y1, my);
      }
    }
  if (x1 < 0) return nullptr;
  return {{"mb", {x0, y0, x1 + 1, y1 + 1}}, {"min_qp", qmin}, {"max_qp", qmax}};
}

// This rank's node streams: RTP packetising, the retransmission history, paced UDP sending and
// the SDP files.
class Streamer {
 public:
  Streamer(const ServerConfig& cfg, const std::vector<int>& nodes, std::mt19937& rng)
      : cfg_(cfg), socket_(io_),
        pacer_(cfg.rate_mbps * 1e6 / 8.0, static_cast<double>(cfg.burst_packets) * (cfg.max_payload + 40)) {
    socket_.open(udp::v4());
    socket_.bind(udp::endpoint(asio::ip::make_address(cfg.address), 0));
    socket_.set_option(asio::socket_base::send_buffer_size(4 << 20));
    for (int k : nodes) {
      PacketizerConfig pc;
      pc.ssrc = rng();
      pc.first_sequence = static_cast<std::uint16_t>(rng());
      pc.max_payload = cfg.max_payload;
      NodeStream n{k, H264Packetizer(pc),
                   udp::endpoint(asio::ip::make_address(cfg.address), static_cast<unsigned short>(cfg.base_port + 2 * k)),
                   pc.ssrc};
      n.memory = std::make_unique<StreamMemory>();
      n.memory->dest = n.dest;
      n.memory->ssrc = n.ssrc;
      n.memory->budget = RetransmitBudget({cfg.retransmit_share, cfg.retransmit_depth_bytes});
      n.idr_limit = KeyframeLimiter(cfg.min_idr_interval.count() * 1000);
      if (cfg.fec) {
        n.fec_ssrc = rng();
        n.fec.emplace(FecConfig{cfg.fec_columns, cfg.fec_rows, cfg.fec_block_frames}, n.fec_ssrc,
                      static_cast<std::uint16_t>(rng()));
      }
      streams_.push_back(std::move(n));
    }
  }

  // Per node (global index): its memory, or null for another rank's node.
  std::vector<StreamMemory*> memories(int all_nodes) {
    std::vector<StreamMemory*> out(static_cast<std::size_t>(all_nodes), nullptr);
    for (auto& n : streams_) out[static_cast<std::size_t>(n.node)] = n.memory.get();
    return out;
  }

  // Whether node `node`'s key-frame request (sent at `asked`, -1: none) must be answered now.
  bool wants_keyframe(int node, std::int64_t asked, std::int64_t frame, std::int64_t capture_us) {
    NodeStream* n = find(node);
    if (!n) return false;
    const bool fresh = asked >= 0;
    asked = std::max(asked, n->pending_keyframe);
    n->pending_keyframe = -1;
    // A request sent before this node's last IDR was sent is answered by that IDR (all stamps
    // are one host's steady clock); after max_idr_wait any request is honoured, so a node whose
    // clock differs still recovers. Frame 0 is an IDR anyway (requests before it are hellos).
    if (!(frame > 0 && asked >= 0 &&
          (asked > n->last_idr_us || capture_us - n->last_idr_us >= cfg_.max_idr_wait.count() * 1000)))
      return false;
    // And never more than one IDR per min_idr_interval (a request flood is a bit-rate flood): a
    // request refused now stays pending and is answered once the interval allows. Counted once
    // per request, not once per frame it waits.
    if (fresh ? n->idr_limit.allow(capture_us, n->last_idr_us) : n->idr_limit.ready(capture_us, n->last_idr_us))
      return true;
    n->pending_keyframe = asked;
    return false;
  }

  // Per node of this rank, for the report: media and retransmitted bytes, refusals, parity.
  nlohmann::json node_report() const {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& n : streams_) {
      std::lock_guard lock(n.memory->mutex);
      out.push_back({{"node", n.node}, {"media_bytes", n.bytes}, {"retransmitted_bytes", n.memory->budget.spent_bytes()},
                     {"retransmit_refused", n.memory->budget.refused()}, {"keyframe_refused", n.idr_limit.refused()},
                     {"parity_packets", n.fec ? n.fec->parity_packets() : 0}, {"parity_bytes", n.fec ? n.fec->parity_bytes() : 0}});
    }
    return out;
  }

  // Packetises and sends one encoded node frame; returns its record for the report.
  Result<nlohmann::json> send(NodeEncoded& e, std::uint32_t ts, std::int64_t capture_us, std::int64_t frame) {
    NodeStream& n = *find(e.node);
    const auto nals = split_annex_b(e.annex_b);
    if (auto st = write_sdp(n, nals); !st) return st.error();
    auto packets = n.packetizer.packetize(nals, ts, static_cast<std::uint64_t>(capture_us), static_cast<std::uint32_t>(frame));
    {
      std::lock_guard lock(n.memory->mutex);
      for (const auto& p : packets) {
        n.memory->history.remember(static_cast<std::uint16_t>((p[2] << 8) | p[3]), p);
        n.memory->budget.media_sent(p.size());
      }
    }
    std::size_t bytes = 0, parity_bytes = 0;
    for (const auto& p : packets) {
      pacer_.wait_for(p.size() + 28);
      boost::system::error_code ec;
      socket_.send_to(asio::buffer(p), n.dest, 0, ec);  // a node not listening is not our error
      bytes += p.size();
      if (n.fec) n.fec->add_media(p);
    }
    if (n.fec) {
      // Parity right after the block's last frame: it repairs without a round trip.
      for (const auto& q : n.fec->end_frame(ts)) {
        pacer_.wait_for(q.size() + 28);
        boost::system::error_code ec;
        socket_.send_to(asio::buffer(q), n.dest, 0, ec);
        parity_bytes += q.size();
      }
    }
    // A node cannot have reacted to an IDR before its last packet left: requests sent until
    // then are answered by it.
    if (e.idr) n.last_idr_us = now_us();
    n.bytes += bytes;
    n.packets += packets.size();
    return nlohmann::json{{"node", e.node}, {"bytes", bytes}, {"parity_bytes", parity_bytes}, {"packets", packets.size()}, {"encode_ms", e.encode_ms}, {"convert_ms", e.convert_ms},
                          {"idr", e.idr}, {"crc", access_unit_crc(e.annex_b)},
                          {"fovea", e.qp ? fovea_summary(*e.qp, cfg_.encoding.worst_qp) : nlohmann::json(nullptr)},
                          {"refine_step", e.refine_step >= 0 ? nlohmann::json(e.refine_step) : nlohmann::json(nullptr)}};
  }

 private:
  const NodeStream* find(int node) const {
    for (const auto& n : streams_)
      if (n.node == node) return &n;
    return nullptr;
  }
  NodeStream* find(int node) { return const_cast<NodeStream*>(std::as_const(*this).find(node)); }

  // The SDP names SPS and PPS, which the first (IDR) frame carries in-band.
  Status write_sdp(NodeStream& n, const std::vector<std::span<const std::uint8_t>>& nals) {
    if (cfg_.sdp_dir.empty() || n.sdp_written) return ok_status();
    SdpParams sp;
    sp.session_name = "gazecast node " + std::to_string(n.node);
    sp.address = cfg_.address;
    sp.port = cfg_.base_port + 2 * n.node;
    sp.ssrc = n.ssrc;
    if (n.fec)
      sp.fec = SdpFec{n.fec_ssrc, cfg_.fec_columns, cfg_.fec_rows, cfg_.fec_block_frames,
                      static_cast<std::int64_t>(cfg_.fec_block_frames) * 1'000'000 / cfg_.fps};
    for (const auto& nal : nals) {
      if ((nal[0] & 0x1f) == 7 && sp.sps.empty()) sp.sps.assign(nal.begin(), nal.end());
      if ((nal[0] & 0x1f) == 8 && sp.pps.empty()) sp.pps.assign(nal.begin(), nal.end());
    }
    if (sp.sps.empty() || sp.pps.empty()) return ok_status();  // try again with the next IDR
    n.sdp_written = true;
    return write_text_atomic(cfg_.sdp_dir / ("node" + std::to_string(n.node) + ".sdp"), make_sdp(sp));
  }

  const ServerConfig& cfg_;
  asio::io_context io_;
  udp::socket socket_;
  Pacer pacer_;
  std::vector<NodeStream> streams_;
};

// ---- The session key ----------------------------------------------------------------------------

// --key-file, or a fresh one (rank 0 writes it beside the SDP files once its back channel
// listens); nullopt with --insecure, which says so in the log.
Result<std::optional<SessionKey>> session_key(const ServerConfig& cfg) {
  if (cfg.insecure) {
    log::warn("back channel: --insecure: messages are not authenticated and not checked for their source; anyone "
              "who can reach port ", cfg.back_port, " can steer this server");
    return std::optional<SessionKey>{};
  }
  if (auto st = init_crypto(); !st) return st.error();
  if (!cfg.key_file.empty()) {
    auto k = SessionKey::load(cfg.key_file);
    if (!k) return k.error().wrap("server: --key-file");
    log::info("back channel: authenticated with the key in ", cfg.key_file.string());
    return std::optional<SessionKey>{*k};
  }
  if (cfg.sdp_dir.empty())
    return Error{"server: the back channel needs a session key: give --key-file, or --sdp-dir (session.key is written "
                 "there), or --insecure"};
  return std::optional<SessionKey>{SessionKey::generate()};
}

// ---- One rank's session -----------------------------------------------------------------------

struct StageSamples {
  std::vector<double> render, readback, exchange, convert, encode, send;
};

nlohmann::json stage_summary(const std::vector<double>& v) {
  if (v.empty()) return nullptr;
  const Distribution d = summarize(v);
  return {{"p50", d.median}, {"p95", d.p95}, {"max", d.max}};
}

class RankSession {
 public:
  RankSession(const ServerConfig& cfg, ServerGroup& group)
      : cfg_(cfg), group_(group), nodes_n_(cfg.columns * cfg.rows),
        layout_(encoder::WallLayout::grid(cfg.columns * cfg.node_width, cfg.rows * cfg.node_height, cfg.wall_width_m,
                                          cfg.wall_height_m, cfg.columns, cfg.rows)),
        own_(nodes_of_rank(nodes_n_, group.size(), group.rank())), rng_(std::random_device{}()) {}

  // Everything that can fail before the first frame: content (volume, camera path, Vulkan),
  // encoders, sockets.
  Status start() {
    ContentConfig cc = cfg_.content;
    cc.fps = cfg_.fps;
    auto content = make_wall_content(cc, layout_, own_);
    if (!content) return content.error();
    content_ = std::move(content).value();
    if (cfg_.balance != "strips" && cfg_.balance != "nodes")
      return Error{"server: unknown balance '" + cfg_.balance + "' (strips | nodes)"};
    use_strips_ = cfg_.balance == "strips" && content_->supports_strips();
    if (use_strips_) strips_ = equal_strips(layout_.width_px, group_.size(), kStripQuantum);
    auto enc = RankEncoder::create(cfg_, layout_, own_);
    if (!enc) return enc.error();
    encoder_.emplace(std::move(enc).value());
    frame_ = ImageRGBA8(layout_.width_px, layout_.height_px);
    streamer_.emplace(cfg_, own_, rng_);
    state_.keyframe_wanted.assign(static_cast<std::size_t>(nodes_n_), -1);
    state_.hello.assign(static_cast<std::size_t>(nodes_n_), false);
    const bool root = group_.rank() == 0;
    const udp::endpoint ep(asio::ip::make_address(cfg_.address), static_cast<unsigned short>(root ? cfg_.back_port : 0));
    std::optional<GateConfig> gate;
    std::optional<udp::endpoint> trusted;
    std::optional<SessionKey> key;
    if (root) {
      auto k = session_key(cfg_);
      if (!k) return k.error();
      key = *k;
      gate.emplace();
      gate->insecure = cfg_.insecure;
      gate->key = key;
      gate->nodes = nodes_n_;
      gate->wall_width_px = layout_.width_px;
      gate->wall_height_px = layout_.height_px;
      gate->wall_width_m = cfg_.wall_width_m;
      gate->wall_height_m = cfg_.wall_height_m;
    } else {
      trusted = udp::endpoint(asio::ip::make_address(cfg_.address), static_cast<unsigned short>(cfg_.back_port));
    }
    try {
      back_.emplace(ep, state_, streamer_->memories(nodes_n_), std::vector<std::optional<udp::endpoint>>(static_cast<std::size_t>(nodes_n_)),
                    std::move(gate), trusted);
    } catch (const std::exception& e) {
      return Error{"server: back channel on " + cfg_.address + ":" + std::to_string(ep.port()) + ": " + e.what()};
    }
    // A key of our own goes beside the SDP files once the back channel listens: the file
    // appearing tells the wall it may speak.
    if (key && cfg_.key_file.empty()) {
      const auto path = cfg_.sdp_dir / "session.key";
      if (auto st = key->save(path); !st) return st.error();
      log::info("back channel: authenticated; new session key in ", path.string(), " (mode 0600; the wall's --key-file)");
    }
    return ok_status();
  }

  // Collective: rank 0 learns where every other rank takes its forwarded NACKs.
  void exchange_nack_ports() {
    const std::uint16_t port = back_->port();
    std::vector<std::uint8_t> mine(sizeof port);
    std::memcpy(mine.data(), &port, sizeof port);
    auto all = group_.gather(mine);
    if (group_.rank() != 0) return;
    std::vector<std::optional<udp::endpoint>> forward(static_cast<std::size_t>(nodes_n_));
    for (int k = 0; k < nodes_n_; ++k) {
      const int r = rank_of_node(nodes_n_, group_.size(), k);
      if (r == 0) continue;
      std::uint16_t p = 0;
      std::memcpy(&p, all[static_cast<std::size_t>(r)].data(), sizeof p);
      forward[static_cast<std::size_t>(k)] = udp::endpoint(asio::ip::make_address(cfg_.address), p);
    }
    back_->set_forward(std::move(forward));
  }

  // Rank 0: waits for the nodes' hellos (--wait-nodes).
  Status wait_for_nodes() {
    if (group_.rank() != 0 || cfg_.wait_nodes <= 0) return ok_status();
    const auto deadline = std::chrono::steady_clock::now() + cfg_.wait_timeout;
    while (!g_stop) {
      int said = 0;
      {
        std::lock_guard lock(state_.mutex);
        for (bool h : state_.hello) said += h ? 1 : 0;
      }
      if (said >= cfg_.wait_nodes) break;
      if (std::chrono::steady_clock::now() > deadline)
        return Error{"server: only " + std::to_string(said) + " of " + std::to_string(cfg_.wait_nodes) +
                     " nodes said hello within " + std::to_string(cfg_.wait_timeout.count()) + " ms"};
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return ok_status();
  }

  // The frame loop: rank 0 paces and orders each frame, every rank makes, encodes and sends its
  // nodes of it.
  Status stream() {
    const bool root = group_.rank() == 0;
    const std::uint32_t ts0 = rng_();
    const auto period = std::chrono::duration<double>(1.0 / cfg_.fps);
    start_ = std::chrono::steady_clock::now();
    loop_cpu_s_ = process_cpu_s();
    for (std::int64_t frame = 0;; ++frame) {
      FrameOrder order;
      if (root) {
        std::this_thread::sleep_until(start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * frame));
        const bool stop = g_stop || (cfg_.frames > 0 && frame >= cfg_.frames);
        order = take_order(state_, frame, stop, ts0);
      }
      order = decode_order(group_.broadcast(root ? encode(order) : std::vector<std::uint8_t>{}));
      if (order.stop) break;
      if (auto st = one_frame(order); !st)
        return st.error().message.empty() ? st.error() : st.error().wrap("frame " + std::to_string(frame));
      frames_sent_ = frame + 1;
    }
    seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    loop_cpu_s_ = process_cpu_s() - loop_cpu_s_;
    std::this_thread::sleep_for(cfg_.linger);
    gate_counts_ = back_->gate_counters();
    back_.reset();
    return ok_status();
  }

  // Whether the last error is known to every rank (they all left the frame loop together).
  bool failure_shared() const { return failure_shared_; }

  // This rank's report; on rank 0 merged with every other rank's into the session's.
  Result<nlohmann::json> report() {
    nlohmann::json mine = rank_report();
    auto all = group_.gather(nlohmann::json::to_msgpack(mine));
    if (group_.rank() != 0) return nlohmann::json::object();
    std::vector<nlohmann::json> ranks;
    for (const auto& b : all) ranks.push_back(nlohmann::json::from_msgpack(b));
    return merge(ranks);
  }

 private:
  Status one_frame(const FrameOrder& order) {
    const std::int64_t frame = order.frame;
    const std::int64_t render_start = now_us();
    const std::vector<int> strips = strips_;
    const auto t_render = std::chrono::steady_clock::now();
    auto times = use_strips_ ? content_->render_strip(frame, strips[group_.rank()], strips[group_.rank() + 1], frame_)
                             : content_->render(frame, frame_);
    const double strip_ms = ms_since(t_render);
    // Every rank has rendered its part (or one failed, and all stop): the distributed frame is
    // captured now, as a single rank's is once all its nodes are rendered. A rank done early
    // waits here instead of sending its nodes ahead of the others' (the wall shows a frame only
    // when every node has it). With strips the same collective brings every rank's strip time
    // and work profile for the next borders.
    const FrameCensus census = take_census(times ? &*times : nullptr, strips, strip_ms);
    if (census.failed >= 0) {
      failure_shared_ = true;
      return census.failed == group_.rank() ? times.error().wrap("rank " + std::to_string(census.failed)) : Error{""};
    }
    const auto t_exchange = std::chrono::steady_clock::now();
    if (use_strips_) {
      // Every rank's strip is rendered: pixels go to their nodes' ranks, and the borders move for
      // the next frame (every rank computes the same ones from the same times).
      if (auto st = exchange_strip_pixels(strips); !st) return st.error();
      strips_ = next_strips(strips, census.strip_ms, census.bin_work);
    }
    const double exchange_ms = ms_since(t_exchange);
    const std::int64_t capture = now_us();  // the frame is ready: latency starts here
    for (int k : own_) {
      const std::int64_t asked = order.keyframe_wanted.empty() ? -1 : order.keyframe_wanted[static_cast<std::size_t>(k)];
      if (streamer_->wants_keyframe(k, asked, frame, capture)) encoder_->request_keyframe(k);
    }
    const auto t_enc = std::chrono::steady_clock::now();
    const FrameOrder gaze = newest_regions(frame);
    auto encoded = encoder_->encode(frame_, encoder::Gaze{gaze.regions, gaze.viewers});
    if (!encoded) return encoded.error();
    const double encode_ms = ms_since(t_enc);
    double convert_ms = 0;  // of all this rank's nodes, part of encode_ms
    for (const auto& e : *encoded) convert_ms += e.convert_ms;
    const std::uint32_t ts = order.ts0 + static_cast<std::uint32_t>(frame * kRtpClock / cfg_.fps);
    const auto t_send = std::chrono::steady_clock::now();
    nlohmann::json nj = nlohmann::json::array();
    for (auto& e : *encoded) {
      auto rec = streamer_->send(e, ts, capture, frame);
      if (!rec) return rec.error();
      if (e.idr) ++idr_frames_;
      // Every RTP byte sent, parity included (its share is reported as fec overhead).
      total_bytes_ += (*rec)["bytes"].get<std::uint64_t>() + (*rec)["parity_bytes"].get<std::uint64_t>();
      nj.push_back(std::move(*rec));
    }
    const double send_ms = ms_since(t_send);
    stages_.render.push_back(times->render_ms);
    stages_.readback.push_back(times->readback_ms);
    stages_.exchange.push_back(exchange_ms);
    stages_.convert.push_back(convert_ms);
    stages_.encode.push_back(encode_ms);
    stages_.send.push_back(send_ms);
    frames_json_.push_back({{"index", frame}, {"capture_us", capture}, {"render_ms", (capture - render_start) / 1000.0},
                            {"raycast_ms", times->render_ms}, {"readback_ms", times->readback_ms},
                            {"strip", use_strips_ ? nlohmann::json::array({strips[group_.rank()], strips[group_.rank() + 1]}) : nlohmann::json()},
                            {"strip_ms", strip_ms}, {"exchange_ms", exchange_ms},
                            {"convert_ms", convert_ms}, {"encode_ms", encode_ms}, {"send_ms", send_ms}, {"rtp_timestamp", ts},
                            {"regions_seq", gaze.regions_seq}, {"sent_us", now_us()}, {"nodes", std::move(nj)}});
    return ok_status();
  }

  struct FrameCensus {
    int failed = -1;                // the lowest rank whose render failed, -1: none
    std::vector<double> strip_ms;   // strips: per rank, its strip's time
    std::vector<double> bin_work;   // strips: the wall's work profile (strip_bin_work summed)
  };

  // Collective, once per frame after the render: one all-sum of [failed flag per rank | strip ms
  // per rank | work bins], where a failure check, an all-gather and an all-sum were three
  // collectives, each a wait for the slower rank (and each sleep-polled: src/mpi_wait.hpp).
  FrameCensus take_census(const ContentTimes* times, const std::vector<int>& strips, double strip_ms) {
    const int ranks = group_.size(), me = group_.rank();
    const std::size_t r = static_cast<std::size_t>(ranks);
    std::vector<double> mine(use_strips_ ? 2 * r : r, 0.0);
    if (!times) mine[static_cast<std::size_t>(me)] = 1;
    if (use_strips_) {
      mine[r + static_cast<std::size_t>(me)] = strip_ms;
      const std::vector<double> bins = strip_bin_work(strips, times ? times->column_work : std::vector<double>{});
      mine.insert(mine.end(), bins.begin(), bins.end());
    }
    const std::vector<double> all = group_.all_sum(std::move(mine));
    FrameCensus c;
    for (int q = 0; q < ranks && c.failed < 0; ++q)
      if (all[static_cast<std::size_t>(q)] > 0) c.failed = q;
    if (use_strips_) {
      c.strip_ms.assign(all.begin() + static_cast<std::ptrdiff_t>(r), all.begin() + static_cast<std::ptrdiff_t>(2 * r));
      c.bin_work.assign(all.begin() + static_cast<std::ptrdiff_t>(2 * r), all.end());
    }
    return c;
  }

  // Collective: rank 0 takes the newest regions for frame `frame`'s encoding and every rank gets
  // the same ones (one small broadcast after the census, so every node of a frame shares them).
  FrameOrder newest_regions(std::int64_t frame) {
    FrameOrder o;
    o.frame = frame;
    if (group_.rank() == 0) take_regions(state_, frame, o);
    return decode_order(group_.broadcast(group_.rank() == 0 ? encode(o) : std::vector<std::uint8_t>{}));
  }

  // This rank's strip's work per column, binned by kStripQuantum columns across the whole wall
  // (zeros outside the strip), for the all-sum that gives every rank the wall's profile.
  std::vector<double> strip_bin_work(const std::vector<int>& strips, const std::vector<double>& column_work) const {
    std::vector<double> bins(static_cast<std::size_t>((layout_.width_px + kStripQuantum - 1) / kStripQuantum), 0.0);
    const int x0 = strips[group_.rank()];
    for (std::size_t i = 0; i < column_work.size(); ++i)
      bins[static_cast<std::size_t>((x0 + static_cast<int>(i)) / kStripQuantum)] += column_work[i];
    return bins;
  }

  // Balanced by the counted work (samples and rays) times each rank's speed (ms per unit of work,
  // a slow average over frames), not by the ranks' times alone: a strip's time jitters by 10-30%
  // from frame to frame here (other processes), which moved the borders back and forth by more
  // than the imbalance they corrected; but a rank can be slower for as long as a session (its
  // core shared with the wall's processes: 58 vs 76 ms per strip at equal work), which the
  // average follows. The times decide alone where no work was counted.
  std::vector<int> next_strips(const std::vector<int>& strips, const std::vector<double>& ms,
                               const std::vector<double>& bin_work) {
    std::vector<double> work(ms.size(), 0.0);
    for (std::size_t r = 0; r + 1 < strips.size(); ++r)
      for (int x = strips[r]; x < strips[r + 1]; x += kStripQuantum)
        work[r] += bin_work[static_cast<std::size_t>(x / kStripQuantum)];
    for (std::size_t r = 0; r < work.size(); ++r)
      if (!(work[r] > 0) || !(ms[r] > 0)) return rebalance_strips(strips, ms, kStripQuantum, kStripDamping);
    if (rank_speed_.size() != work.size()) rank_speed_.assign(work.size(), 0.0);
    std::vector<double> cost(work.size());
    for (std::size_t r = 0; r < work.size(); ++r) {
      const double speed = ms[r] / work[r];
      rank_speed_[r] = rank_speed_[r] > 0 ? (1 - kSpeedWeight) * rank_speed_[r] + kSpeedWeight * speed : speed;
      cost[r] = work[r] * rank_speed_[r];
    }
    return rebalance_strips(strips, cost, kStripQuantum, kStripDamping, bin_work);
  }

  encoder::NodeRegion node_region(int k) const { return layout_.nodes[static_cast<std::size_t>(k)]; }
  static WallRect rect_of(const encoder::NodeRegion& n) { return {n.x, n.y, n.width, n.height}; }

  // Collective (balanced strips): the parts of other ranks' nodes inside this rank's strip go to
  // those ranks, the parts of ours inside theirs come here. Both sides walk the same nodes and
  // strips in the same order, so only pixel rows travel.
  Status exchange_strip_pixels(const std::vector<int>& strips) {
    const int me = group_.rank(), ranks = group_.size();
    if (ranks == 1) return ok_status();
    std::vector<std::vector<std::uint8_t>> out(static_cast<std::size_t>(ranks));
    for (int q = 0; q < ranks; ++q) {
      if (q == me) continue;
      for (int k : nodes_of_rank(nodes_n_, ranks, q)) {
        const WallRect p = strip_part(rect_of(node_region(k)), strips[me], strips[me + 1]);
        if (p.empty()) continue;
        auto& o = out[static_cast<std::size_t>(q)];
        const std::size_t row = static_cast<std::size_t>(p.width) * 4;
        for (int y = p.y; y < p.y + p.height; ++y) {
          const std::uint8_t* src = frame_.at(p.x, y);
          o.insert(o.end(), src, src + row);
        }
      }
    }
    // What each rank sends here: the parts of our nodes inside its strip (both sides compute
    // the same parts from the same strips, so no collective has to say it).
    std::vector<std::size_t> expect(static_cast<std::size_t>(ranks), 0);
    for (int from = 0; from < ranks; ++from) {
      if (from == me) continue;
      for (int k : own_) {
        const WallRect p = strip_part(rect_of(node_region(k)), strips[from], strips[from + 1]);
        if (!p.empty()) expect[static_cast<std::size_t>(from)] += static_cast<std::size_t>(p.width) * 4 * static_cast<std::size_t>(p.height);
      }
    }
    auto in = group_.all_to_all(std::move(out), &expect);
    for (int from = 0; from < ranks; ++from) {
      if (from == me) continue;
      const auto& b = in[static_cast<std::size_t>(from)];
      std::size_t at = 0;
      for (int k : own_) {
        const WallRect p = strip_part(rect_of(node_region(k)), strips[from], strips[from + 1]);
        if (p.empty()) continue;
        const std::size_t row = static_cast<std::size_t>(p.width) * 4;
        if (at + row * static_cast<std::size_t>(p.height) > b.size())
          return Error{"server: rank " + std::to_string(from) + " sent " + std::to_string(b.size()) +
                       " bytes of strip pixels, fewer than node " + std::to_string(k) + " needs"};
        for (int y = p.y; y < p.y + p.height; ++y, at += row) std::memcpy(frame_.at(p.x, y), b.data() + at, row);
      }
      if (at != b.size())
        return Error{"server: rank " + std::to_string(from) + " sent " + std::to_string(b.size() - at) + " bytes of strip pixels too many"};
    }
    return ok_status();
  }

  nlohmann::json rank_report() {
    nlohmann::json r;
    r["rank"] = group_.rank();
    r["nodes"] = own_;
    r["frames_sent"] = frames_sent_;
    r["seconds"] = seconds_;
    r["bytes"] = total_bytes_;
    r["idr_frames"] = idr_frames_;
    r["content"] = content_->describe();
    // This process's CPU time over the whole session (all its threads): with K ranks the work
    // is divided when the ranks' sum stays at one rank's.
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    r["cpu_seconds"] = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                       static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / 1e6;
    // The frame loop's share (what the frame rate is measured over), without the start-up.
    r["cpu_seconds_frame_loop"] = loop_cpu_s_;
    // Sleeps (voluntary) and preemptions (involuntary): how often the rank gave up its core.
    r["context_switches"] = {{"voluntary", ru.ru_nvcsw}, {"involuntary", ru.ru_nivcsw}};
    r["stages_ms"] = {{"render", stage_summary(stages_.render)}, {"readback", stage_summary(stages_.readback)},
                      {"exchange", stage_summary(stages_.exchange)},
                      {"convert", stage_summary(stages_.convert)}, {"encode", stage_summary(stages_.encode)},
                      {"send", stage_summary(stages_.send)}};
    std::lock_guard lock(state_.mutex);
    r["keyframe_requests"] = state_.keyframe_requests;
    r["back_channel_garbage"] = state_.garbage;
    r["retransmission"] = {{"nack_messages", state_.nack_messages}, {"sequences_asked", state_.nack_sequences},
                           {"retransmitted", state_.retransmitted}, {"not_in_history", state_.retransmit_unknown},
                           {"other_ssrc", state_.nack_other_ssrc}, {"forwarded", state_.nack_forwarded},
                           {"refused_budget", state_.retransmit_refused}};
    r["back_channel_nodes"] = streamer_->node_report();
    r["gate"] = {{"accepted", gate_counts_.accepted}, {"forged", gate_counts_.forged}, {"replayed", gate_counts_.replayed},
                 {"garbage", gate_counts_.garbage}, {"wrong_source", gate_counts_.wrong_source},
                 {"regions_rejected", gate_counts_.regions_rejected}, {"unknown_node", gate_counts_.unknown_node}};
    nlohmann::json rl = nlohmann::json::array();
    for (const auto& l : state_.region_log)
      rl.push_back({{"seq", l.seq}, {"sent_us", l.sent_us}, {"recv_us", l.recv_us}, {"first_frame", l.first_frame}});
    r["regions_log"] = std::move(rl);
    r["frames"] = std::move(frames_json_);
    return r;
  }

  // One report for the session: rank 0's frame records with every rank's nodes in wall order,
  // counters summed, each rank's stage timings kept.
  nlohmann::json merge(std::vector<nlohmann::json>& ranks) const {
    nlohmann::json& r0 = ranks[0];
    nlohmann::json report;
    const ServerEncoding& e = cfg_.encoding;
    report["config"] = {{"columns", cfg_.columns}, {"rows", cfg_.rows}, {"node_width", cfg_.node_width},
                        {"node_height", cfg_.node_height}, {"fps", cfg_.fps}, {"frames", cfg_.frames},
                        {"mode", e.mode}, {"best_qp", e.best_qp}, {"worst_qp", e.worst_qp}, {"regions", e.regions},
                        {"acuity_threshold", e.acuity_threshold}, {"acuity_floor_deg", e.acuity_floor_deg},
                        {"acuity_floor_qp", e.acuity_floor_qp}, {"prefilter", e.regions == "acuity" && e.prefilter},
                        {"refine", e.refine}, {"refine_qp", e.refine_qp}, {"refine_step", e.refine_step},
                        {"fixed_qp", e.fixed_qp}, {"intra_refresh", e.intra_refresh},
                        {"keyframe_interval", e.keyframe_interval}, {"max_payload", cfg_.max_payload},
                        {"rate_mbps", cfg_.rate_mbps}, {"base_port", cfg_.base_port}, {"back_port", cfg_.back_port},
                        {"content", cfg_.content.kind}, {"volume", cfg_.content.volume},
                        {"transfer_function", cfg_.content.transfer_function}, {"camera", cfg_.content.camera},
                        {"balance", use_strips_ ? "strips" : "nodes"}};
    report["server_ranks"] = group_.size();
    report["content"] = r0["content"];
    report["frames_sent"] = r0["frames_sent"];
    report["seconds"] = r0["seconds"];
    const double seconds = r0["seconds"].get<double>();
    report["server_fps"] = seconds > 0 ? r0["frames_sent"].get<double>() / seconds : 0.0;
    std::uint64_t bytes = 0, idr = 0;
    double cpu = 0;
    nlohmann::json rt = r0["retransmission"];
    for (auto& [k, v] : rt.items()) v = 0;
    nlohmann::json per_rank = nlohmann::json::array();
    for (auto& r : ranks) {
      bytes += r["bytes"].get<std::uint64_t>();
      idr += r["idr_frames"].get<std::uint64_t>();
      for (auto& [k, v] : rt.items()) v = v.get<std::uint64_t>() + r["retransmission"][k].get<std::uint64_t>();
      cpu += r["cpu_seconds"].get<double>();
      per_rank.push_back({{"rank", r["rank"]}, {"nodes", r["nodes"]}, {"frames_sent", r["frames_sent"]}, {"cpu_seconds", r["cpu_seconds"]},
                          {"context_switches", r["context_switches"]}, {"cpu_seconds_frame_loop", r["cpu_seconds_frame_loop"]},
                          {"seconds", r["seconds"]},
                          {"stages_ms", r["stages_ms"]}, {"retransmission", r["retransmission"]}});
    }
    report["cpu_seconds"] = cpu;  // all ranks, start-up (Vulkan, volume upload, shaders) included
    report["bytes"] = bytes;
    report["avg_mbps"] = seconds > 0 ? bytes * 8.0 / seconds / 1e6 : 0.0;
    report["idr_frames"] = idr;
    report["keyframe_requests"] = r0["keyframe_requests"];
    report["back_channel_garbage"] = r0["back_channel_garbage"];
    report["retransmission"] = rt;
    report["regions_log"] = r0["regions_log"];
    // The back channel: rank 0's gate, every rank's budgets, the nodes in wall order.
    std::vector<nlohmann::json> per_node(static_cast<std::size_t>(nodes_n_));
    std::uint64_t keyframe_refused = 0, retransmit_refused = 0, parity_bytes = 0, parity_packets = 0, media_bytes = 0;
    for (auto& r : ranks)
      for (auto& n : r["back_channel_nodes"]) {
        keyframe_refused += n["keyframe_refused"].get<std::uint64_t>();
        retransmit_refused += n["retransmit_refused"].get<std::uint64_t>();
        parity_bytes += n["parity_bytes"].get<std::uint64_t>();
        parity_packets += n["parity_packets"].get<std::uint64_t>();
        media_bytes += n["media_bytes"].get<std::uint64_t>();
        per_node[n["node"].get<std::size_t>()] = n;
      }
    nlohmann::json bc = r0["gate"];
    bc["authenticated"] = !cfg_.insecure;
    bc["refused_budget"] = retransmit_refused + keyframe_refused;
    bc["retransmit_refused"] = retransmit_refused;
    bc["keyframe_refused"] = keyframe_refused;
    bc["min_idr_interval_ms"] = cfg_.min_idr_interval.count();
    bc["retransmit_share"] = cfg_.retransmit_share;
    bc["retransmit_depth_bytes"] = cfg_.retransmit_depth_bytes;
    bc["nodes"] = per_node;
    report["back_channel"] = std::move(bc);
    report["fec"] = {{"enabled", cfg_.fec}, {"columns", cfg_.fec_columns}, {"rows", cfg_.fec_rows},
                     {"block_frames", cfg_.fec_block_frames}, {"parity_packets", parity_packets},
                     {"parity_bytes", parity_bytes}, {"media_bytes", media_bytes},
                     {"overhead", media_bytes ? static_cast<double>(parity_bytes) / static_cast<double>(media_bytes) : 0.0}};
    // Stages over every rank and frame.
    std::map<std::string, std::vector<double>> all;
    for (auto& r : ranks)
      for (const auto& f : r["frames"]) {
        all["render"].push_back(f["raycast_ms"].get<double>());
        all["readback"].push_back(f["readback_ms"].get<double>());
        all["exchange"].push_back(f["exchange_ms"].get<double>());
        all["convert"].push_back(f["convert_ms"].get<double>());
        all["encode"].push_back(f["encode_ms"].get<double>());
        all["send"].push_back(f["send_ms"].get<double>());
      }
    report["stages_ms"] = nlohmann::json::object();
    for (const auto& [k, v] : all) report["stages_ms"][k] = stage_summary(v);
    report["ranks"] = std::move(per_rank);
    // Frames: rank 0's record, the nodes of all ranks in wall order, the stages per rank.
    std::vector<std::map<std::int64_t, const nlohmann::json*>> by_index(ranks.size());
    for (std::size_t r = 0; r < ranks.size(); ++r)
      for (const auto& f : ranks[r]["frames"]) by_index[r][f["index"].get<std::int64_t>()] = &f;
    nlohmann::json frames = nlohmann::json::array();
    for (auto& f : r0["frames"]) {
      const std::int64_t idx = f["index"].get<std::int64_t>();
      nlohmann::json nodes = nlohmann::json::array();
      nlohmann::json stages = nlohmann::json::array();
      for (std::size_t r = 0; r < ranks.size(); ++r) {
        auto it = by_index[r].find(idx);
        if (it == by_index[r].end()) continue;
        const nlohmann::json& rf = *it->second;
        for (const auto& n : rf["nodes"]) nodes.push_back(n);
        stages.push_back({{"rank", r}, {"capture_us", rf["capture_us"]}, {"raycast_ms", rf["raycast_ms"]},
                          {"readback_ms", rf["readback_ms"]}, {"strip", rf["strip"]}, {"strip_ms", rf["strip_ms"]},
                          {"exchange_ms", rf["exchange_ms"]}, {"convert_ms", rf["convert_ms"]}, {"encode_ms", rf["encode_ms"]}, {"send_ms", rf["send_ms"]}});
      }
      f["nodes"] = std::move(nodes);
      if (ranks.size() > 1) f["ranks"] = std::move(stages);
      frames.push_back(std::move(f));
    }
    report["frames"] = std::move(frames);
    return report;
  }

  const ServerConfig& cfg_;
  ServerGroup& group_;
  int nodes_n_;
  encoder::WallLayout layout_;
  std::vector<int> own_;
  std::mt19937 rng_;
  std::unique_ptr<WallContent> content_;
  // Balanced strips: this frame's column borders (group size + 1), the same on every rank.
  static constexpr int kStripQuantum = 8;
  // All the way: the work shape is measured, so the target is close; rounding to the quantum with
  // a damping below 1 left a 12% imbalance standing (the half step rounded back to the border).
  static constexpr double kStripDamping = 1.0;
  bool use_strips_ = false;
  std::vector<int> strips_;
  static constexpr double kSpeedWeight = 0.1;  // the newest frame's share of a rank's speed average
  std::vector<double> rank_speed_;             // per rank, ms per unit of counted work
  std::optional<RankEncoder> encoder_;
  ImageRGBA8 frame_;
  std::optional<Streamer> streamer_;
  BackChannelState state_;
  std::optional<BackChannelReceiver> back_;
  GateCounters gate_counts_;
  std::chrono::steady_clock::time_point start_;
  std::int64_t frames_sent_ = 0;
  double seconds_ = 0;
  double loop_cpu_s_ = 0;  // CPU time of this process during the frame loop (start: at the loop's start)
  std::uint64_t total_bytes_ = 0, idr_frames_ = 0;
  StageSamples stages_;
  bool failure_shared_ = false;
  nlohmann::json frames_json_ = nlohmann::json::array();
};

Status validate(const ServerConfig& cfg, int ranks) {
  const int nodes_n = cfg.columns * cfg.rows;
  if (nodes_n <= 0 || cfg.node_width <= 0 || cfg.node_height <= 0 || cfg.node_width % 2 || cfg.node_height % 2)
    return Error{"server: need at least one node of positive even size"};
  if (cfg.fps <= 0) return Error{"server: fps must be positive"};
  if (ranks > nodes_n)
    return Error{"server: " + std::to_string(ranks) + " ranks for " + std::to_string(nodes_n) +
                 " nodes (each rank needs at least one node)"};
  return ok_status();
}

}  // namespace

Result<nlohmann::json> run_server(const ServerConfig& cfg, ServerGroup& group) {
  g_stop = false;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  RankSession session(cfg, group);
  // Every rank starts; if one cannot, all stop, and only that one says why.
  Status started = validate(cfg, group.size());
  if (started) started = session.start();
  // (All ranks usually fail alike, a missing volume say: the lowest one speaks for them.)
  if (const int failed = group.first_failed(!started); failed >= 0)
    return failed == group.rank() ? started.error() : Error{""};
  session.exchange_nack_ports();
  // Rank 0 waits for the nodes; the others wait for its first frame order.
  Status ready = session.wait_for_nodes();
  if (const int failed = group.first_failed(!ready); failed >= 0)
    return failed == group.rank() ? ready.error() : Error{""};
  if (group.rank() == 0)
    log::info("streaming ", cfg.columns * cfg.rows, " nodes of ", cfg.node_width, "x", cfg.node_height, " at ", cfg.fps,
              " fps, mode ", cfg.encoding.mode, ", content ", cfg.content.kind, ", ", group.size(), " server rank(s)");
  if (auto st = session.stream(); !st) {
    // A failure every rank knows of (rendering) ends every rank; the failing one says why.
    if (group.size() == 1 || session.failure_shared()) return st.error();
    // Otherwise the other ranks wait for this one in a collective: say why once, end the job.
    log::error(st.error().message);
    group.abort_job(1);
    return Error{""};
  }
  auto report = session.report();
  if (!report) return report.error();
  if (group.rank() == 0) {
    if (!cfg.report.empty()) {
      auto st = write_json_atomic(cfg.report, *report);
      if (!st) return st.error();
    }
    log::info("sent ", (*report)["frames_sent"], " frames, ", (*report)["bytes"], " bytes, ",
              (*report)["avg_mbps"].get<double>(), " Mb/s, ", (*report)["server_fps"].get<double>(), " frames/s");
  }
  return report;
}

Result<nlohmann::json> run_server(const ServerConfig& cfg) {
  auto group = solo_server_group();
  return run_server(cfg, *group);
}

}  // namespace gazecast::client
