// The back channel under attack, against a real gazecast-server on loopback (3 small nodes).
// This test process plays the wall's legitimate senders (node 0 and the tracking rank, sealed
// with the server's session key) and, from other sockets, an attacker: forged, replayed and
// altered messages, plain ones, and genuine seals from the wrong address. Nothing the attacker
// sends may change the QP maps or the key-frame count; the same attack on an --insecure server
// does (so the check can fail). A node that floods NACKs gets no more than its budget.
#include <gtest/gtest.h>

#include <random>
#include <thread>

#include <boost/asio.hpp>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/back_channel_auth.hpp"
#include "gazecast/client/clock.hpp"
#include "session.hpp"

using namespace wall_test;
using namespace gazecast::client;
namespace asio = boost::asio;
using udp = asio::ip::udp;
using Bytes = std::vector<std::uint8_t>;

namespace {

constexpr int kNodes = 3, kWidth = 160, kHeight = 96;  // a 480 x 96 wall
// The legitimate user looks at node 0; the attacker wants the fovea on node 2.
const gazecast::foveation::PixelRect kGood{20, 20, 60, 60}, kBad{420, 20, 460, 60};

struct Server {
  std::optional<ChildProcess> process;
  int back = 0, base = 0;
  fs::path dir;
};

Server start_server(const fs::path& dir, int frames, std::vector<std::string> extra) {
  Server s;
  s.dir = dir;
  s.back = back_port();
  s.base = s.back + 4;
  std::vector<std::string> cmd = {kBin + "/gazecast-server", "--nodes", std::to_string(kNodes), "--frames",
                                  std::to_string(frames), "--node-width", std::to_string(kWidth), "--node-height",
                                  std::to_string(kHeight), "--base-port", std::to_string(s.base), "--back-port",
                                  std::to_string(s.back), "--wait-nodes", "1", "--sdp-dir", dir.string(), "--report",
                                  (dir / "server.json").string()};
  cmd.insert(cmd.end(), extra.begin(), extra.end());
  auto p = ChildProcess::start(cmd, dir / "server.log");
  EXPECT_TRUE(p) << (p ? "" : p.error().message);
  if (p) s.process.emplace(std::move(p.value()));
  return s;
}

Bytes regions(std::uint32_t seq, const gazecast::foveation::PixelRect& r) {
  FovealRegionsMsg m;
  m.seq = seq;
  m.sent_us = 1;
  m.regions = {r};
  return encode(BackChannelMsg{m});
}
Bytes key_request(std::uint16_t node, std::uint32_t seq, bool hello) {
  return encode(BackChannelMsg{KeyframeRequestMsg{node, seq, static_cast<std::uint64_t>(gazecast::client::now_us()), hello}});
}

// What the server did: the fovea of every frame on nodes 0 and 2, the IDRs, the gate's counts.
struct Outcome {
  int frames_with_fovea_on_node2 = 0, frames_with_fovea_on_node0 = 0;
  std::int64_t idr_frames = 0;
  std::vector<int> idr_per_node = std::vector<int>(kNodes, 0);
  json back_channel;
};
Outcome outcome(const json& report) {
  Outcome o;
  for (const auto& f : report["frames"]) {
    if (!f["nodes"][2]["fovea"].is_null()) ++o.frames_with_fovea_on_node2;
    if (!f["nodes"][0]["fovea"].is_null()) ++o.frames_with_fovea_on_node0;
    for (int k = 0; k < kNodes; ++k) o.idr_per_node[static_cast<std::size_t>(k)] += f["nodes"][k]["idr"].get<bool>() ? 1 : 0;
  }
  o.idr_frames = report["idr_frames"].get<std::int64_t>();
  o.back_channel = report["back_channel"];
  return o;
}

// Runs the legitimate senders and the attacker against a server until it ends. `secure`:
// sealed legitimate messages (insecure: plain, as stock senders would).
struct AttackCounts {
  std::uint64_t forged = 0, replayed = 0, plain = 0, wrong_source = 0;
  std::uint64_t total() const { return forged + replayed + plain + wrong_source; }
};
AttackCounts attack(Server& srv, bool secure, int attack_messages) {
  asio::io_context io;
  const udp::endpoint server(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(srv.back));
  udp::socket node0(io), tracker(io), attacker(io);
  for (auto* s : {&node0, &tracker, &attacker}) {
    s->open(udp::v4());
    s->bind(udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  }
  std::unique_ptr<KeyFileSealer> sealer;
  if (secure) {
    auto k = KeyFileSealer::open(srv.dir / "session.key", std::chrono::seconds(15));
    EXPECT_TRUE(k) << (k ? "" : k.error().message);
    if (!k) return {};
    sealer = std::move(k.value());
  }
  auto send = [&](udp::socket& s, std::uint16_t sender, const Bytes& plain) {
    const Bytes d = sealer ? sealer->seal(sender, plain) : plain;
    boost::system::error_code ec;
    s.send_to(asio::buffer(d), server, 0, ec);
    return d;
  };
  // Node 0 says hello until its stream arrives (the server binds its back channel after it
  // wrote the key, and waits for one hello before its first frame).
  udp::socket media(io, udp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(srv.base)));
  media.non_blocking(true);
  std::array<std::uint8_t, 65536> buf{};
  for (int i = 0;; ++i) {
    boost::system::error_code ec;
    if (media.receive(asio::buffer(buf), 0, ec) > 0 && !ec) break;
    if (srv.process->wait(std::chrono::milliseconds(0))) return {};
    if (i % 10 == 0) send(node0, 0, key_request(0, static_cast<std::uint32_t>(i), true));
    std::this_thread::sleep_for(5ms);
  }
  // Genuine datagrams the attacker "sniffed" (the server has seen every one of them).
  std::vector<Bytes> captured;
  std::uint32_t seq = 1;
  for (int i = 0; i < 5; ++i) captured.push_back(send(tracker, kTrackerSender, regions(seq++, kGood)));

  AttackCounts sent;
  std::mt19937 rng(42);
  const SessionKey wrong_key = SessionKey::generate();
  MessageSealer wrong(wrong_key, kTrackerSender);
  auto next_attack = [&](int i) -> Bytes {
    // A high seq: obeyed, it would win over the tracker's regions at once, and over the altered
    // copies of genuine messages below (on an --insecure server those are obeyed too, and one
    // with a bit flipped in the seq's top byte carries 2^24 + a few: the control below failed
    // whenever the rng's byte landed there).
    const std::uint32_t evil_seq = (1u << 30) + static_cast<std::uint32_t>(i);
    switch (i % 6) {
      case 0: ++sent.forged; return wrong.seal(regions(evil_seq, kBad));                    // another key
      case 1: ++sent.forged; return wrong.seal(key_request(static_cast<std::uint16_t>(i % kNodes), 0, false));
      case 2: {                                                                             // altered genuine seal
        ++sent.forged;
        Bytes d = captured[rng() % captured.size()];
        d[rng() % (sealer ? d.size() - kAuthTrailerBytes : d.size())] ^= 0x01;
        return d;
      }
      case 3: ++sent.replayed; return captured[rng() % captured.size()];                  // replay
      case 4: ++sent.plain; return (i / 6) % 2 ? regions(evil_seq, kBad) : key_request(static_cast<std::uint16_t>(i % kNodes), 0, false);
      default:  // node 0's genuine seal of a fresh index, but sent from another socket, or
                // naming another node, or regions (only the tracker's)
        ++sent.wrong_source;
        switch ((i / 6) % 3) {
          case 0: return sealer ? sealer->seal(0, key_request(0, 0, false)) : key_request(0, 0, false);
          case 1: return sealer ? sealer->seal(0, key_request(2, 0, false)) : key_request(2, 0, false);
          default: return sealer ? sealer->seal(0, regions(evil_seq, kBad)) : regions(evil_seq, kBad);
        }
    }
  };
  const auto start = std::chrono::steady_clock::now();
  int attacked = 0;
  while (true) {
    if (auto rc = srv.process->wait(std::chrono::milliseconds(0)); rc) break;
    // The tracker keeps sending the good region, as the tracking rank does every half period.
    captured.push_back(send(tracker, kTrackerSender, regions(seq++, kGood)));
    // ...and the attacker sends its share, spread over the first 3 s of the stream.
    const auto elapsed = std::chrono::steady_clock::now() - start;
    const int due = std::min<int>(attack_messages, static_cast<int>(attack_messages * (elapsed / 3000.0ms)));
    for (; attacked < due; ++attacked) {
      boost::system::error_code ec;
      // Node 0's own socket sends the seals that name another node; the attacker's all else.
      const bool own = attacked % 6 == 5 && (attacked / 6) % 3 == 1;
      (own ? node0 : attacker).send_to(asio::buffer(next_attack(attacked)), server, 0, ec);
    }
    std::this_thread::sleep_for(8ms);
  }
  return sent;
}

}  // namespace

TEST(BackChannelSecurity, ForgedReplayedAndAlteredMessagesChangeNothingAndAreCounted) {
  const auto dir = fresh_dir("bc-secure");
  // Long enough for the attack's 3 s; the server's first frame waits for node 0's hello.
  auto srv = start_server(dir, 300, {});
  ASSERT_TRUE(srv.process);
  const AttackCounts sent = attack(srv, true, 10000);
  ASSERT_EQ(srv.process->wait(30s), 0) << tail(dir / "server.log");
  ASSERT_EQ(sent.total(), 10000u);
  const Outcome o = outcome(load(dir / "server.json"));
  // Obeyed: none. The attacker's region never shaped a QP map; no attacker key request made an
  // IDR: nodes 1 and 2, which nobody legitimate asked for, have only their first frame's.
  // (Node 0's hellos, repeated until its stream came, are genuine requests.)
  EXPECT_EQ(o.frames_with_fovea_on_node2, 0);
  EXPECT_GT(o.frames_with_fovea_on_node0, 250);
  EXPECT_EQ(o.idr_per_node[1], 1);
  EXPECT_EQ(o.idr_per_node[2], 1);
  for (const auto& l : load(dir / "server.json")["regions_log"]) EXPECT_LT(l["seq"].get<std::uint32_t>(), 1'000'000u);
  // Counted: each kind where it belongs. A datagram lost in the socket buffer cannot be
  // counted, so the sums are checked against what was sent, not equal to it, and the totals
  // must account for nearly all of it.
  const json& b = o.back_channel;
  EXPECT_TRUE(b["authenticated"].get<bool>());
  EXPECT_LE(b["forged"].get<std::uint64_t>(), sent.forged + sent.plain);
  EXPECT_GE(b["forged"].get<std::uint64_t>(), (sent.forged + sent.plain) * 99 / 100);
  // The legitimate tracker's own messages are never replayed; the captured copies are.
  EXPECT_GE(b["replayed"].get<std::uint64_t>(), sent.replayed * 99 / 100);
  EXPECT_GE(b["wrong_source"].get<std::uint64_t>(), sent.wrong_source * 99 / 100);
  EXPECT_EQ(b["regions_rejected"].get<std::uint64_t>(), 0u);
}

TEST(BackChannelSecurity, TheSameAttackSteersAnInsecureServer) {
  // The control: without authentication the attacker's plain messages are obeyed, so the
  // checks above can fail. Shorter: 1 s of attack is plenty.
  const auto dir = fresh_dir("bc-insecure");
  auto srv = start_server(dir, 120, {"--insecure"});
  ASSERT_TRUE(srv.process);
  attack(srv, false, 1200);
  ASSERT_EQ(srv.process->wait(30s), 0) << tail(dir / "server.log");
  const std::string log = read_all(dir / "server.log");
  EXPECT_NE(log.find("--insecure: messages are not authenticated"), std::string::npos) << log;
  const Outcome o = outcome(load(dir / "server.json"));
  EXPECT_GT(o.frames_with_fovea_on_node2, 0);
  EXPECT_GT(o.idr_per_node[1] + o.idr_per_node[2], 2);
  EXPECT_FALSE(o.back_channel["authenticated"].get<bool>());
}

TEST(BackChannelSecurity, ANackFloodRaisesTheOutputByNoMoreThanTheBudget) {
  const auto dir = fresh_dir("bc-flood");
  const double share = 0.25;
  auto srv = start_server(dir, 180, {"--retransmit-share", "0.25"});
  ASSERT_TRUE(srv.process);
  asio::io_context io;
  const udp::endpoint server(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(srv.back));
  // This process is node 0: its stream's port, its back-channel socket, its key.
  udp::socket media(io, udp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(srv.base)));
  media.non_blocking(true);
  udp::socket back(io, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  auto sealer = KeyFileSealer::open(dir / "session.key", std::chrono::seconds(15));
  ASSERT_TRUE(sealer) << sealer.error().message;
  auto send = [&](const Bytes& plain) {
    boost::system::error_code ec;
    back.send_to(asio::buffer((*sealer)->seal(0, plain)), server, 0, ec);
  };
  // The key file appears once the server's back channel listens: one hello is enough.
  send(key_request(0, 0, true));
  std::uint32_t ssrc = 0;
  std::vector<std::uint16_t> seen;
  std::array<std::uint8_t, 65536> buf{};
  std::uint64_t nack_messages = 0;
  while (!srv.process->wait(std::chrono::milliseconds(0))) {
    boost::system::error_code ec;
    for (std::size_t n; (n = media.receive(asio::buffer(buf), 0, ec)) > 0 && !ec;) {
      if (n < 12) continue;
      ssrc = (std::uint32_t{buf[8]} << 24) | (std::uint32_t{buf[9]} << 16) | (std::uint32_t{buf[10]} << 8) | buf[11];
      seen.push_back(static_cast<std::uint16_t>((buf[2] << 8) | buf[3]));
    }
    // Every 2 ms, ask again for everything received so far (up to 64 x 17 sequence numbers).
    if (!seen.empty()) {
      std::vector<std::uint16_t> all(seen.size() > 1000 ? seen.end() - 1000 : seen.begin(), seen.end());
      send(encode(BackChannelMsg{NackMsg{0, ssrc, 1, pack_nacks(all)}}));
      ++nack_messages;
    }
    std::this_thread::sleep_for(2ms);
  }
  ASSERT_EQ(srv.process->wait(30s), 0) << tail(dir / "server.log");
  const json report = load(dir / "server.json");
  const json& node0 = report["back_channel"]["nodes"][0];
  const double media_bytes = node0["media_bytes"].get<double>();
  const double resent = node0["retransmitted_bytes"].get<double>();
  const double depth = report["back_channel"]["retransmit_depth_bytes"].get<double>();
  EXPECT_GT(nack_messages, 100u);
  // The flood asked for far more than the budget...
  EXPECT_GT(report["retransmission"]["sequences_asked"].get<double>() * 1000, 4 * (share * media_bytes + depth));
  // ...and got at most the budget: the share of the node's own media bytes plus the depth.
  EXPECT_LE(resent, share * media_bytes + depth);
  EXPECT_GT(resent, 0.5 * share * media_bytes);  // not starved either
  EXPECT_GT(node0["retransmit_refused"].get<std::uint64_t>(), 0u);
  EXPECT_GT(report["back_channel"]["refused_budget"].get<std::uint64_t>(), 0u);
  // The other nodes' budgets are untouched.
  EXPECT_EQ(report["back_channel"]["nodes"][1]["retransmitted_bytes"].get<double>(), 0.0);
}
