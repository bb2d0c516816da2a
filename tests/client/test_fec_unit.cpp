// FEC without sockets: XOR parity in rows and columns over real RTP/H.264 datagrams, repair of
// single losses, bursts and (iteratively) both, the datagrams it rebuilds byte for byte, what it
// cannot repair, garbage parity, its bit cost, and the SDP lines that offer it.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "gazecast/client/assembler.hpp"
#include "gazecast/client/fec.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/sdp.hpp"

using namespace gazecast::client;
using Bytes = std::vector<std::uint8_t>;

namespace {

// One frame of `packets` datagrams from the real packetizer (NAL units of about 1000 bytes,
// the last one shorter).
std::vector<Bytes> frame_packets(H264Packetizer& p, std::uint32_t index, int packets, int seed = 0) {
  std::vector<Bytes> nals;
  for (int i = 0; i < packets; ++i) {
    Bytes n(i + 1 == packets ? 300 + static_cast<std::size_t>(seed % 200) : 1000);
    n[0] = static_cast<std::uint8_t>(0x60 | (index == 0 ? 5 : 1));
    for (std::size_t k = 1; k < n.size(); ++k) n[k] = static_cast<std::uint8_t>((k * 7 + index * 13 + i + seed) | 1);
    nals.push_back(std::move(n));
  }
  std::vector<std::span<const std::uint8_t>> views(nals.begin(), nals.end());
  return p.packetize(views, index * 1500, 1000 + index, index);
}

H264Packetizer packetizer(std::uint16_t first_seq = 65530) {
  PacketizerConfig pc;
  pc.ssrc = 0x1234;
  pc.first_sequence = first_seq;  // across the wrap: masks count from SN base modulo 2^16
  pc.max_payload = 1200;
  return H264Packetizer(pc);
}

struct Sent {
  std::vector<Bytes> media, parity;
};

Sent send(const FecConfig& fc, int frames, int packets_per_frame) {
  auto p = packetizer();
  FecEncoder enc(fc, 0x9999, 100);
  Sent s;
  for (int f = 0; f < frames; ++f) {
    for (auto& d : frame_packets(p, static_cast<std::uint32_t>(f), packets_per_frame, f)) {
      enc.add_media(d);
      s.media.push_back(std::move(d));
    }
    for (auto& q : enc.end_frame(static_cast<std::uint32_t>(f * 1500))) s.parity.push_back(std::move(q));
  }
  return s;
}

// Delivers everything except the media packets in `lost`, parity last; returns what FEC rebuilt.
std::vector<Bytes> deliver(const Sent& s, const std::set<std::size_t>& lost, FecDecoder& dec) {
  std::vector<Bytes> rebuilt;
  for (std::size_t i = 0; i < s.media.size(); ++i)
    if (!lost.count(i))
      for (auto& r : dec.push(s.media[i])) rebuilt.push_back(std::move(r));
  for (const auto& q : s.parity)
    for (auto& r : dec.push(q)) rebuilt.push_back(std::move(r));
  return rebuilt;
}

}  // namespace

TEST(Fec, RowParityRepairsOneLossPerRowByteForByte) {
  FecConfig fc;
  fc.columns = 6;
  fc.rows = 1;
  fc.block_frames = 3;
  const Sent s = send(fc, 3, 2);  // one block: 6 packets, one row
  ASSERT_EQ(s.media.size(), 6u);
  ASSERT_EQ(s.parity.size(), 1u);
  for (std::size_t lost = 0; lost < s.media.size(); ++lost) {
    FecDecoder dec;
    auto rebuilt = deliver(s, {lost}, dec);
    ASSERT_EQ(rebuilt.size(), 1u) << lost;
    EXPECT_EQ(rebuilt[0], s.media[lost]) << lost;  // the original datagram, header and all
    auto view = parse_rtp(rebuilt[0]);
    ASSERT_TRUE(view);
    EXPECT_TRUE(payload_intact(*view));
    EXPECT_EQ(dec.stats().recovered, 1u);
  }
  // Two losses in one row: beyond a single XOR, nothing is made up.
  FecDecoder dec;
  EXPECT_TRUE(deliver(s, {1, 4}, dec).empty());
  EXPECT_EQ(dec.stats().recovered, 0u);
}

TEST(Fec, ColumnsRepairABurstAndRowsAndColumnsTogetherRepairMore) {
  FecConfig fc;
  fc.columns = 4;
  fc.rows = 3;
  fc.block_frames = 1;
  const Sent s = send(fc, 1, 12);  // one frame of 12 packets: 3 rows of 4, 4 columns of 3
  ASSERT_EQ(s.media.size(), 12u);
  ASSERT_EQ(s.parity.size(), 3u + 4u);
  {
    FecDecoder dec;  // a burst of 4 (a whole row): one per column
    auto rebuilt = deliver(s, {4, 5, 6, 7}, dec);
    ASSERT_EQ(rebuilt.size(), 4u);
    for (const auto& r : rebuilt) EXPECT_NE(std::find(s.media.begin(), s.media.end(), r), s.media.end());
  }
  {
    FecDecoder dec;  // 0 and 1 share row 0, 1 and 5 share column 1: rows and columns in turn
    auto rebuilt = deliver(s, {0, 1, 5}, dec);
    EXPECT_EQ(rebuilt.size(), 3u);
    EXPECT_EQ(dec.stats().recovered, 3u);
  }
  {
    FecDecoder dec;  // a 2x2 square is XOR's blind spot: two per row and two per column
    EXPECT_TRUE(deliver(s, {0, 1, 4, 5}, dec).empty());
  }
}

TEST(Fec, RandomLossThroughTheAssemblerShowsMoreFramesAndCostsItsParity) {
  FecConfig fc;
  fc.columns = 6;
  fc.rows = 1;
  fc.block_frames = 3;
  const int frames = 600;
  auto p = packetizer(100);
  FecEncoder enc(fc, 0x9999, 7);
  std::vector<std::pair<Bytes, bool>> wire;  // datagram, is parity
  std::size_t media_bytes = 0;
  for (int f = 0; f < frames; ++f) {
    for (auto& d : frame_packets(p, static_cast<std::uint32_t>(f), 2, f)) {
      enc.add_media(d);
      media_bytes += d.size();
      wire.emplace_back(std::move(d), false);
    }
    for (auto& q : enc.end_frame(static_cast<std::uint32_t>(f * 1500))) wire.emplace_back(std::move(q), true);
  }
  // A block of 3 frames of one 1040 B and one 340..540 B datagram (~4440 B) costs one parity
  // of the longest datagram plus 28 B of header (~1068 B): about 24 %.
  const double overhead = static_cast<double>(enc.parity_bytes()) / static_cast<double>(media_bytes);
  EXPECT_GT(overhead, 0.22);
  EXPECT_LT(overhead, 0.26);

  auto run = [&](bool use_fec) {
    AssemblerConfig ac;
    ac.nack_max_requests = 0;
    FrameAssembler a(ac);
    FecDecoder dec;
    std::mt19937 rng(5);
    std::bernoulli_distribution lose(0.05);
    std::int64_t t = 0;
    for (const auto& [d, parity] : wire) {
      t += 100;
      if (lose(rng)) continue;  // parity is lost like any datagram
      if (parity) {
        if (use_fec)
          for (auto& r : dec.push(d)) a.push(r, t);
        continue;
      }
      a.push(d, t);
      if (use_fec)
        for (auto& r : dec.push(d)) a.push(r, t);
    }
    a.poll(t + 1'000'000);
    return std::make_pair(a.stats().frames_complete, dec.stats().recovered);
  };
  const auto [without, none] = run(false);
  const auto [with, recovered] = run(true);
  EXPECT_EQ(none, 0u);
  EXPECT_GT(recovered, 30u);
  EXPECT_LT(without, 560u);  // ~ 0.95^2 of 600
  // A loss is repaired unless its row of 7 datagrams lost another one (4.4 % of blocks, ~1.7
  // frames each: about 15 of 600 frames).
  EXPECT_GT(with, 575u);
}

TEST(Fec, ABlockLongerThanAMaskClosesEarlyAndStillRepairs) {
  FecConfig fc;
  fc.columns = 64;
  fc.rows = 1;
  fc.block_frames = 1;
  const Sent s = send(fc, 1, 100);  // a 100-packet IDR: two blocks (64 + 36)
  ASSERT_EQ(s.media.size(), 100u);
  ASSERT_EQ(s.parity.size(), 2u);
  FecDecoder dec;
  auto rebuilt = deliver(s, {10, 80}, dec);
  ASSERT_EQ(rebuilt.size(), 2u);
}

TEST(Fec, GarbageParityIsCountedAndMakesNothingUp) {
  const Sent s = send(FecConfig{6, 1, 3}, 3, 2);
  ASSERT_EQ(s.parity.size(), 1u);
  FecDecoder dec;
  Bytes short_parity(s.parity[0].begin(), s.parity[0].begin() + 20);
  EXPECT_TRUE(dec.push(short_parity).empty());
  Bytes no_mask = s.parity[0];
  for (int i = 18; i < 26; ++i) no_mask[static_cast<std::size_t>(i)] = 0;
  EXPECT_TRUE(dec.push(no_mask).empty());
  EXPECT_EQ(dec.stats().parity_garbage, 2u);
  // A parity whose bits were damaged: the "repair" is not a datagram of this stream, dropped.
  Bytes damaged = s.parity[0];
  for (std::size_t i = 12 + kFecHeaderBytes; i < 12 + kFecHeaderBytes + 12; ++i) damaged[i] ^= 0x5a;
  std::set<std::size_t> lost{2};
  for (std::size_t i = 0; i < s.media.size(); ++i)
    if (!lost.count(i)) dec.push(s.media[i]);
  EXPECT_TRUE(dec.push(damaged).empty());
  EXPECT_EQ(dec.stats().recovered, 0u);
  // Random bytes with the parity payload type: no crash, nothing out.
  std::mt19937 rng(3);
  for (int i = 0; i < 2000; ++i) {
    Bytes junk(rng() % 200);
    for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
    if (junk.size() > 1) junk[1] = kPayloadTypeFec;
    if (!junk.empty()) junk[0] = 0x80;
    for (const auto& r : dec.push(junk)) EXPECT_EQ(parse_rtp(r).has_value(), true);
  }
}

TEST(Fec, SdpOffersItAndReadsItBack) {
  SdpParams p;
  p.ssrc = 1111;
  p.fec = SdpFec{2222, 5, 2, 3, 60000};
  const std::string sdp = make_sdp(p);
  EXPECT_NE(sdp.find("m=video 5004 RTP/AVP 96 97\r\n"), std::string::npos) << sdp;
  EXPECT_NE(sdp.find("a=rtpmap:97 flexfec/90000\r\n"), std::string::npos);
  EXPECT_NE(sdp.find("a=ssrc-group:FEC-FR 1111 2222\r\n"), std::string::npos);
  auto back = parse_sdp_fec(sdp);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->ssrc, 2222u);
  EXPECT_EQ(back->columns, 5);
  EXPECT_EQ(back->rows, 2);
  EXPECT_EQ(back->block_frames, 3);
  EXPECT_EQ(back->repair_window_us, 60000);
  SdpParams plain;
  EXPECT_FALSE(parse_sdp_fec(make_sdp(plain)));
  std::string broken = sdp;
  broken.replace(broken.find("L=5"), 3, "L=x");
  EXPECT_FALSE(parse_sdp_fec(broken));
}
