// The wall's parts without processes: the local swap barrier and the lockstep rule, and the
// tile codec end to end through the wire protocol (encode, packetise, reorder, reassemble,
// decode), including the foveal QP map reaching the bitstream.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <arpa/inet.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <random>
#include <set>
#include <thread>

#include "gazecast/client/assembler.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/relay.hpp"
#include "gazecast/client/scene.hpp"
#include "gazecast/client/swap_barrier.hpp"
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/synthetic.hpp"

using namespace gazecast;
using namespace gazecast::client;

TEST(LocalSwapBarrier, ReductionsAgreeAcrossThreads) {
  constexpr int kRanks = 4;
  LocalSwapGroup group(kRanks);
  std::vector<std::vector<std::int64_t>> mins(kRanks);
  std::vector<std::uint64_t> ands(kRanks);
  std::vector<std::thread> threads;
  for (int r = 0; r < kRanks; ++r) {
    threads.emplace_back([&, r] {
      SwapBarrier& b = group.member(r);
      EXPECT_EQ(b.rank(), r);
      EXPECT_EQ(b.size(), kRanks);
      const std::int64_t v[2] = {10 + r, 100 - r};
      mins[r] = b.all_min(v);
      ands[r] = b.all_and(0xff00ull | (1ull << r) | 1ull);
      b.barrier();
    });
  }
  for (auto& t : threads) t.join();
  for (int r = 0; r < kRanks; ++r) {
    EXPECT_EQ(mins[r], (std::vector<std::int64_t>{10, 97}));
    EXPECT_EQ(ands[r], 0xff01ull);
  }
}

TEST(SwapRule, NewestCommonFrameWithinLagOrNone) {
  LocalSwapGroup group(3);
  auto run = [&](std::vector<std::vector<std::int64_t>> held, std::int64_t last_shown, int max_lag) {
    std::vector<SwapDecision> out(3);
    std::vector<std::thread> t;
    for (int r = 0; r < 3; ++r)
      t.emplace_back([&, r] { out[r] = agree_on_frame(group.member(r), last_shown, held[r], false, max_lag); });
    for (auto& th : t) th.join();
    for (int r = 1; r < 3; ++r) EXPECT_EQ(out[r].frame, out[0].frame);
    return out[0].frame;
  };
  EXPECT_EQ(run({{5, 6, 7}, {6, 7}, {7, 8}}, 4, 0), 7);
  EXPECT_EQ(run({{5, 6, 7}, {5, 6, 7}, {5, 6, 7}}, 4, 2), 5);   // short backlog: in order
  EXPECT_EQ(run({{5, 6, 7, 8, 9}, {5, 6, 7, 8, 9}, {5, 6, 7, 8, 9}}, 4, 2), 7);  // longer: skip
  EXPECT_EQ(run({{5}, {6}, {5, 6}}, 4, 2), std::nullopt);         // nothing common: no swap
  EXPECT_EQ(run({{}, {6}, {6}}, 4, 2), std::nullopt);
  EXPECT_EQ(run({{3, 4}, {4}, {4}}, 4, 2), std::nullopt);          // already shown
  // A node far ahead: the window follows the newest frame every node has reached.
  EXPECT_EQ(run({{200, 201}, {201}, {150, 201}}, 10, 2), 201);
}

TEST(SwapRule, StopsOnlyWhenEveryNodeIsDone) {
  LocalSwapGroup group(2);
  std::vector<SwapDecision> out(2);
  std::vector<std::int64_t> h0 = {3}, h1 = {3};
  std::thread a([&] { out[0] = agree_on_frame(group.member(0), 2, h0, true); });
  std::thread b([&] { out[1] = agree_on_frame(group.member(1), 2, h1, true); });
  a.join();
  b.join();
  EXPECT_EQ(out[0].frame, 3);
  EXPECT_FALSE(out[0].stop);  // a common frame is still to be shown
  std::vector<std::int64_t> none;
  std::thread c([&] { out[0] = agree_on_frame(group.member(0), 3, none, true); });
  std::thread d([&] { out[1] = agree_on_frame(group.member(1), 3, none, false); });
  c.join();
  d.join();
  EXPECT_FALSE(out[0].stop);
  EXPECT_FALSE(out[1].stop);
}

TEST(SwapRule, RandomisedRoundsAlwaysAgreeOnAHeldFrame) {
  constexpr int kRanks = 4, kRounds = 400;
  LocalSwapGroup group(kRanks);
  std::vector<std::vector<std::int64_t>> shown(kRanks);
  std::vector<std::thread> threads;
  for (int r = 0; r < kRanks; ++r) {
    threads.emplace_back([&, r] {
      std::mt19937 rng(static_cast<unsigned>(r) + 1);
      std::int64_t last = -1;
      std::set<std::int64_t> held;
      for (int round = 0; round < kRounds; ++round) {
        // Frames arrive in order; each node loses some (10%) and gets 0..2 per round.
        const int n = static_cast<int>(rng() % 3);
        for (int k = 0; k < n; ++k) {
          const std::int64_t f = (held.empty() ? last : *held.rbegin()) + 1;
          if (rng() % 10) held.insert(f);
          else held.insert(f + 1);
        }
        std::vector<std::int64_t> offer(held.begin(), held.end());
        auto d = agree_on_frame(group.member(r), last, offer, false);
        if (d.frame) {
          EXPECT_TRUE(held.count(*d.frame)) << "rank " << r << " was told to show a frame it lacks";
          EXPECT_GT(*d.frame, last);
          last = *d.frame;
          shown[r].push_back(last);
          held.erase(held.begin(), held.upper_bound(last));
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  for (int r = 1; r < kRanks; ++r) EXPECT_EQ(shown[r], shown[0]);
  EXPECT_GT(shown[0].size(), 10u);
}

// The wall's H.264 path: gazecast::encoder's encoder on the server, its decoder on the node,
// the RTP packetiser and the reassembly buffer in between.
namespace {
encoder::EncoderConfig node_encoder(int w, int h) {
  encoder::EncoderConfig ec;
  ec.width = w;
  ec.height = h;
  ec.base_qp = 30;
  ec.threads = 1;
  return ec;
}
}  // namespace

TEST(WallCodec, StreamsThroughTheProtocolAndDecodes) {
  auto enc = encoder::H264Encoder::create(node_encoder(320, 240));
  ASSERT_TRUE(enc) << enc.error().message;
  encoder::DecoderOptions dopt;
  dopt.export_qp = false;
  auto dec = encoder::H264Decoder::create(dopt);
  ASSERT_TRUE(dec) << dec.error().message;
  H264Packetizer pack(PacketizerConfig{0x51, 65500, 1200});
  FrameAssembler as;
  encoder::SyntheticScene scene(256, 1);
  ImageRGBA8 rgba;
  std::mt19937 rng(1);
  int decoded = 0;
  std::int64_t t = 0;
  for (int f = 0; f < 30; ++f) {
    scene.render(f, 60, 320, 240, rgba);
    auto e = enc->encode(encoder::RgbaView::of(rgba));
    ASSERT_TRUE(e) << e.error().message;
    EXPECT_EQ(e->idr, f == 0);
    auto packets = pack.packetize(split_annex_b(e->data), static_cast<std::uint32_t>(f * 1500), 0, static_cast<std::uint32_t>(f));
    for (const auto& p : packets) EXPECT_LE(p.size(), 1200u + 40u);
    std::shuffle(packets.begin(), packets.end(), rng);  // reordered on the way
    for (auto& p : packets) as.push(p, t += 10);
    auto source = encoder::rgba_to_yuv420(encoder::RgbaView::of(rgba));
    ASSERT_TRUE(source);
    for (auto& fr : as.take_frames()) {
      auto pics = dec->decode(fr.data.annex_b.data(), fr.data.annex_b.size());
      ASSERT_TRUE(pics) << pics.error().message;
      for (auto& p : *pics) {
        ++decoded;
        EXPECT_FALSE(p.damaged);
        EXPECT_TRUE(p.mb_qp.empty()) << "QP export was not asked for";
        EXPECT_EQ(p.picture.width, 320);
        // Lossy but close: mean absolute luma error of a QP 30 picture stays small.
        double err = 0;
        for (std::size_t i = 0; i < source->y.size(); ++i) err += std::abs(int(p.picture.y[i]) - int(source->y[i]));
        EXPECT_LT(err / static_cast<double>(source->y.size()), 6.0);
      }
    }
  }
  EXPECT_EQ(decoded, 30);  // low delay: one picture per access unit, none held back
  EXPECT_EQ(as.stats().frames_dropped, 0u);
}

TEST(WallCodec, APictureMissingSlicesIsFlaggedDamaged) {
  auto enc = encoder::H264Encoder::create(node_encoder(320, 240));
  ASSERT_TRUE(enc);
  auto dec = encoder::H264Decoder::create();
  ASSERT_TRUE(dec);
  encoder::SyntheticScene scene(256, 1);
  ImageRGBA8 rgba;
  int damaged = 0, clean = 0;
  for (int f = 0; f < 6; ++f) {
    scene.render(f, 60, 320, 240, rgba);
    auto e = enc->encode(encoder::RgbaView::of(rgba));
    ASSERT_TRUE(e);
    std::vector<std::uint8_t> au = e->data;
    if (f == 3) {
      // Frame 3 loses every other slice, as a node sees it after packet loss.
      au.clear();
      int slice = 0;
      for (const auto& nal : e->nals) {
        const bool is_slice = nal.type == 1 || nal.type == 5;
        if (is_slice && slice++ % 2 == 1) continue;
        static const std::uint8_t start[] = {0, 0, 0, 1};
        au.insert(au.end(), start, start + 4);
        au.insert(au.end(), e->data.begin() + static_cast<std::ptrdiff_t>(nal.offset),
                  e->data.begin() + static_cast<std::ptrdiff_t>(nal.offset + nal.size));
      }
      ASSERT_GT(slice, 1) << "the test needs a frame of several slices";
    }
    auto pics = dec->decode(au.data(), au.size());
    if (!pics) continue;  // a decoder error is a loss the node handles too
    for (const auto& p : *pics) {
      if (f < 3) {
        EXPECT_FALSE(p.damaged) << "frame " << f;
        ++clean;
      }
      if (f == 3 && p.damaged) ++damaged;
    }
  }
  EXPECT_EQ(clean, 3);
  EXPECT_EQ(damaged, 1) << "the picture with missing slices was not flagged";
}

// The fault relay on real loopback sockets, with impairments at probability 0 or 1 so the
// counts are exact: what it sends on, and what it says it did.
namespace {

class UdpPeer {
 public:
  explicit UdpPeer(int port = 0) : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~UdpPeer() { ::close(fd_); }
  bool bound() const { return bound_; }
  void send(int port, const std::vector<std::uint8_t>& d) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&a), sizeof a);
  }
  // Everything that arrives until `quiet` passes without a datagram.
  std::vector<std::vector<std::uint8_t>> receive_all(std::chrono::milliseconds quiet = std::chrono::milliseconds(300)) {
    std::vector<std::vector<std::uint8_t>> out;
    pollfd p{fd_, POLLIN, 0};
    while (::poll(&p, 1, static_cast<int>(quiet.count())) > 0) {
      std::vector<std::uint8_t> b(65536);
      const auto n = ::recv(fd_, b.data(), b.size(), 0);
      if (n < 0) break;
      b.resize(static_cast<std::size_t>(n));
      out.push_back(std::move(b));
    }
    return out;
  }

 private:
  int fd_;
  bool bound_ = false;
};

struct RelayCase {
  RelayCounters counters;
  std::vector<std::vector<std::uint8_t>> received;
};

// 50 datagrams of 100 bytes (byte 0 = their number) through a relay with `impair` from the start.
RelayCase relay_case(const RelayImpairments& impair) {
  // The 16 ports this test process owns in the process tests' scheme (session.hpp).
  const int base = 20000 + static_cast<int>((getpid() * 16) % 12000);
  RelayConfig cfg;
  cfg.nodes = 1;
  cfg.listen_base = base;
  cfg.forward_base = base + 2;
  cfg.impair = impair;
  RelayCase out;
  UdpPeer sink(base + 2), source;
  EXPECT_TRUE(sink.bound());
  auto relay = LossyRelay::start(cfg);
  EXPECT_TRUE(relay) << (relay ? "" : relay.error().message);
  if (!relay) return out;
  for (int i = 0; i < 50; ++i) source.send(base, std::vector<std::uint8_t>(100, static_cast<std::uint8_t>(i)));
  out.received = sink.receive_all();
  (*relay)->stop();
  out.counters = (*relay)->counters();
  return out;
}

}  // namespace

TEST(LossyRelay, PassesEverythingUntouchedWithoutImpairments) {
  auto r = relay_case({});
  EXPECT_EQ(r.counters.received, 50u);
  EXPECT_EQ(r.counters.passed_clean, 50u);
  EXPECT_EQ(r.counters.sent, 50u);
  ASSERT_EQ(r.received.size(), 50u);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(r.received[static_cast<std::size_t>(i)], std::vector<std::uint8_t>(100, static_cast<std::uint8_t>(i)));
}

TEST(LossyRelay, CountsEachKindOfImpairment) {
  RelayImpairments drop;
  drop.drop = 1;
  auto d = relay_case(drop);
  EXPECT_EQ(d.counters.dropped_random, 50u);
  EXPECT_TRUE(d.received.empty());

  RelayImpairments burst;
  burst.burst_enter = 1;
  burst.burst_leave = 0.001;
  auto b = relay_case(burst);
  EXPECT_EQ(b.counters.dropped_burst + b.counters.passed_clean, 50u);
  EXPECT_GE(b.counters.bursts, 1u);
  EXPECT_EQ(b.received.size(), b.counters.passed_clean);

  RelayImpairments cut;
  cut.truncate = 1;
  cut.duplicate = 1;
  auto c = relay_case(cut);
  EXPECT_EQ(c.counters.truncated, 50u);
  EXPECT_EQ(c.counters.duplicated, 50u);
  ASSERT_EQ(c.received.size(), 100u);
  for (const auto& x : c.received) {
    EXPECT_GE(x.size(), 1u);
    EXPECT_LT(x.size(), 100u);
  }

  RelayImpairments junk;
  junk.garbage = 1;
  auto g = relay_case(junk);
  EXPECT_EQ(g.counters.garbage_injected, 50u);
  EXPECT_EQ(g.received.size(), 100u);
  EXPECT_EQ(g.counters.sent, 100u);

  // Every datagram held back 20 ms: all of them arrive, in order, none early.
  RelayImpairments late;
  late.reorder = 1;
  late.reorder_delay = std::chrono::microseconds(20000);
  auto l = relay_case(late);
  EXPECT_EQ(l.counters.reordered, 50u);
  ASSERT_EQ(l.received.size(), 50u);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(l.received[static_cast<std::size_t>(i)][0], i);
}
