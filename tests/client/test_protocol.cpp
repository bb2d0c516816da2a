// The wire protocol without sockets: RTP header + extension, H.264 packetisation (single NAL
// unit and FU-A), the reorder/jitter buffer with wrap-around and deadline drops, back-channel
// messages, SDP, and garbage input of every kind.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <numeric>
#include <random>

#include "gazecast/client/assembler.hpp"
#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/retransmit.hpp"
#include "gazecast/client/rtp.hpp"
#include "gazecast/client/sdp.hpp"

using namespace gazecast::client;
using Bytes = std::vector<std::uint8_t>;

namespace {

// A fake access unit: NAL units of given sizes, a recognisable byte pattern in each.
std::vector<Bytes> make_nals(const std::vector<std::size_t>& sizes, std::uint8_t first_type = 5, int seed = 0) {
  std::vector<Bytes> nals;
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    Bytes n(sizes[i]);
    n[0] = static_cast<std::uint8_t>(0x60 | (i == 0 ? first_type : 1));  // NRI 3, type
    for (std::size_t k = 1; k < n.size(); ++k) n[k] = static_cast<std::uint8_t>((k * 7 + i * 13 + seed) | 1);  // no 00 00 runs
    nals.push_back(std::move(n));
  }
  return nals;
}

Bytes annex_b_of(const std::vector<Bytes>& nals) {
  Bytes out;
  for (const auto& n : nals) {
    out.insert(out.end(), {0, 0, 0, 1});
    out.insert(out.end(), n.begin(), n.end());
  }
  return out;
}

std::vector<std::span<const std::uint8_t>> spans(const std::vector<Bytes>& v) {
  return {v.begin(), v.end()};
}

struct Stream {
  H264Packetizer packetizer;
  std::vector<Bytes> frame_annex_b;  // what each frame should decode to
  explicit Stream(std::uint16_t first_seq = 1000, std::size_t max_payload = 1200)
      : packetizer(PacketizerConfig{0x1234abcd, first_seq, max_payload}) {}
  std::vector<Bytes> frame(std::uint32_t index, const std::vector<std::size_t>& sizes) {
    auto nals = make_nals(sizes, index == 0 ? 5 : 1, static_cast<int>(index));
    frame_annex_b.push_back(annex_b_of(nals));
    return packetizer.packetize(spans(nals), 3000u * index + 17, 1'000'000u + index, index);
  }
};

}  // namespace

TEST(Rtp, HeaderAndExtensionRoundTrip) {
  RtpHeader h;
  h.marker = true;
  h.sequence = 65535;
  h.timestamp = 0xfffffff0u;
  h.ssrc = 0xdeadbeef;
  h.capture_time_us = 0x0123456789abcdefULL;
  h.frame_info = FrameInfo{77, 3, 9};
  Bytes payload = {1, 2, 3, 4, 5};
  Bytes d;
  write_rtp(h, payload, d);
  EXPECT_EQ(d.size(), rtp_header_size(h) + payload.size());
  EXPECT_EQ(rtp_header_size(h) % 4, 0u);
  auto p = parse_rtp(d);
  ASSERT_TRUE(p);
  EXPECT_TRUE(p->header.marker);
  EXPECT_EQ(p->header.payload_type, kPayloadTypeH264);
  EXPECT_EQ(p->header.sequence, 65535);
  EXPECT_EQ(p->header.timestamp, 0xfffffff0u);
  EXPECT_EQ(p->header.ssrc, 0xdeadbeefu);
  ASSERT_TRUE(p->header.capture_time_us);
  EXPECT_EQ(*p->header.capture_time_us, 0x0123456789abcdefULL);
  ASSERT_TRUE(p->header.frame_info);
  EXPECT_EQ(p->header.frame_info->frame_index, 77u);
  EXPECT_EQ(p->header.frame_info->packet_index, 3);
  EXPECT_EQ(p->header.frame_info->packet_count, 9);
  EXPECT_EQ(Bytes(p->payload.begin(), p->payload.end()), payload);
}

TEST(Rtp, PlainHeaderWithoutExtension) {
  RtpHeader h;
  h.sequence = 5;
  Bytes d;
  write_rtp(h, Bytes{9}, d);
  EXPECT_EQ(d.size(), 13u);
  auto p = parse_rtp(d);
  ASSERT_TRUE(p);
  EXPECT_FALSE(p->header.frame_info);
  EXPECT_FALSE(p->header.capture_time_us);
}

TEST(Rtp, RejectsMalformedHeaders) {
  std::string why;
  EXPECT_FALSE(parse_rtp(Bytes{0x80, 96, 0}, &why));
  EXPECT_NE(why.find("shorter"), std::string::npos);
  Bytes v1(20, 0);
  v1[0] = 0x40;
  EXPECT_FALSE(parse_rtp(v1, &why));
  Bytes csrc(12, 0);
  csrc[0] = 0x8f;  // 15 CSRCs announced, none present
  EXPECT_FALSE(parse_rtp(csrc, &why));
  Bytes pad(13, 0);
  pad[0] = 0xa0;
  pad[12] = 200;  // padding longer than the packet
  EXPECT_FALSE(parse_rtp(pad, &why));
  Bytes ext(16, 0);
  ext[0] = 0x90;
  ext[12] = 0xbe;
  ext[13] = 0xde;
  ext[15] = 50;  // 50 words of extension, none present
  EXPECT_FALSE(parse_rtp(ext, &why));
  Bytes elem(20, 0);
  elem[0] = 0x90;
  elem[12] = 0xbe;
  elem[13] = 0xde;
  elem[15] = 1;
  elem[16] = 0x1f;  // id 1, 16 bytes, inside a 4-byte body
  EXPECT_FALSE(parse_rtp(elem, &why));
  EXPECT_NE(why.find("element"), std::string::npos);
}

TEST(Rtp, SequenceUnwrapAcrossWrapAndReorder) {
  SequenceUnwrapper u;
  EXPECT_EQ(u.unwrap(65534), 65534);
  EXPECT_EQ(u.unwrap(65535), 65535);
  EXPECT_EQ(u.unwrap(1), 65537);      // wrapped, skipped 0
  EXPECT_EQ(u.unwrap(0), 65536);      // reordered across the wrap
  EXPECT_EQ(u.unwrap(65533), 65533);  // old packet from before the wrap
  EXPECT_EQ(u.unwrap(2), 65538);
  TimestampUnwrapper t;
  EXPECT_EQ(t.unwrap(0xfffff000u), 0xfffff000LL);
  EXPECT_EQ(t.unwrap(0x00000400u), 0x100000400LL);
  EXPECT_EQ(t.unwrap(0xffffff00u), 0xffffff00LL);
}

TEST(H264Rtp, SplitAnnexB) {
  Bytes s = {0xff, 0, 0, 1, 0x67, 1, 2, 0, 0, 0, 1, 0x68, 3, 0, 0, 1, 0x65, 4, 5};
  auto nals = split_annex_b(s);
  ASSERT_EQ(nals.size(), 3u);
  EXPECT_EQ(Bytes(nals[0].begin(), nals[0].end()), (Bytes{0x67, 1, 2}));
  EXPECT_EQ(Bytes(nals[1].begin(), nals[1].end()), (Bytes{0x68, 3}));
  EXPECT_EQ(Bytes(nals[2].begin(), nals[2].end()), (Bytes{0x65, 4, 5}));
  EXPECT_TRUE(split_annex_b(Bytes{}).empty());
  EXPECT_TRUE(split_annex_b(Bytes{0, 0}).empty());
}

TEST(H264Rtp, SingleNalPacketsWhenSlicesFit) {
  H264Packetizer p(PacketizerConfig{7, 100, 1200});
  auto nals = make_nals({20, 8, 1200, 900});
  auto packets = p.packetize(spans(nals), 90000, 5, 0);
  ASSERT_EQ(packets.size(), 4u);
  std::vector<Bytes> payloads;
  for (std::size_t i = 0; i < packets.size(); ++i) {
    auto v = parse_rtp(packets[i]);
    ASSERT_TRUE(v);
    EXPECT_EQ(v->header.sequence, 100 + i);
    EXPECT_EQ(v->header.marker, i == 3);
    EXPECT_EQ(v->header.timestamp, 90000u);
    EXPECT_EQ(v->payload.size(), nals[i].size());  // a single NAL unit packet is the NAL itself
    payloads.emplace_back(v->payload.begin(), v->payload.end());
  }
  auto f = depacketize(spans(payloads));
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->annex_b, annex_b_of(nals));
  EXPECT_TRUE(f->idr);
  EXPECT_EQ(p.next_sequence(), 104);
}

TEST(H264Rtp, FuAFragmentsLargeNals) {
  H264Packetizer p(PacketizerConfig{7, 65530, 500});
  auto nals = make_nals({100, 2000, 499, 501});
  auto packets = p.packetize(spans(nals), 1, 2, 3);
  // 100 -> 1, 2000 -> ceil(1999/498) = 5 FU-A, 499 -> 1, 501 -> 2 FU-A (500 bytes of budget: 498 data + 2)
  ASSERT_EQ(packets.size(), 9u);
  std::vector<Bytes> payloads;
  int fu = 0;
  for (const auto& d : packets) {
    auto v = parse_rtp(d);
    ASSERT_TRUE(v);
    EXPECT_LE(v->payload.size(), 500u);
    if ((v->payload[0] & 0x1f) == kNalFuA) ++fu;
    payloads.emplace_back(v->payload.begin(), v->payload.end());
  }
  EXPECT_EQ(fu, 7);
  auto first_fu = payloads[1];
  EXPECT_EQ(first_fu[1] & 0x80, 0x80);  // start
  EXPECT_EQ(first_fu[1] & 0x1f, 1);     // original type
  EXPECT_EQ(payloads[5][1] & 0x40, 0x40);  // end
  auto f = depacketize(spans(payloads));
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->annex_b, annex_b_of(nals));
  EXPECT_EQ(p.next_sequence(), static_cast<std::uint16_t>(65530 + 9));  // wrapped
}

TEST(H264Rtp, DepacketizeStapA) {
  Bytes stap = {24, 0, 3, 0x67, 1, 2, 0, 2, 0x68, 3};
  std::vector<Bytes> payloads = {stap, Bytes{0x65, 9}};
  auto f = depacketize(spans(payloads));
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->parameter_sets);
  EXPECT_TRUE(f->idr);
  EXPECT_EQ(f->annex_b, (Bytes{0, 0, 0, 1, 0x67, 1, 2, 0, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 9}));
}

TEST(H264Rtp, DepacketizeRejectsBrokenPayloads) {
  auto bad = [](std::vector<Bytes> p) { return !depacketize(spans(p)); };
  EXPECT_TRUE(bad({Bytes{}}));
  EXPECT_TRUE(bad({Bytes{0x7c, 0x01, 1}}));                       // FU-A middle without start
  EXPECT_TRUE(bad({Bytes{0x7c, 0x81, 1}}));                       // FU-A start, never ends
  EXPECT_TRUE(bad({Bytes{0x7c, 0x81, 1}, Bytes{0x61, 2}}));       // run cut by a single NAL
  EXPECT_TRUE(bad({Bytes{0x7c, 0x81, 1}, Bytes{0x7c, 0x45, 2}})); // end of another type
  EXPECT_TRUE(bad({Bytes{0x7c, 0xc1, 1}}));                       // start and end together
  EXPECT_TRUE(bad({Bytes{24, 0, 9, 1}}));                         // STAP-A size past the end
  EXPECT_TRUE(bad({Bytes{24, 0}}));                               // STAP-A size field cut
  EXPECT_TRUE(bad({Bytes{25, 1, 2}}));                            // STAP-B: not mode 1
  EXPECT_TRUE(bad({Bytes{0x80 | 1, 2}}));                         // forbidden bit
  EXPECT_TRUE(bad({}));
}

TEST(Assembler, InOrderFramesComeOutWhole) {
  Stream s;
  FrameAssembler a;
  std::int64_t t = 0;
  for (std::uint32_t i = 0; i < 5; ++i)
    for (auto& d : s.frame(i, {30, 1500, 700})) a.push(d, t += 100);
  auto frames = a.take_frames();
  ASSERT_EQ(frames.size(), 5u);
  for (std::uint32_t i = 0; i < 5; ++i) {
    EXPECT_EQ(frames[i].frame_index, i);
    EXPECT_EQ(frames[i].rtp_timestamp, 3000u * i + 17);
    EXPECT_EQ(frames[i].capture_us, 1'000'000u + i);
    EXPECT_EQ(frames[i].data.annex_b, s.frame_annex_b[i]);
    EXPECT_LE(frames[i].first_packet_us, frames[i].complete_us);
  }
  EXPECT_TRUE(frames[0].data.idr);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  EXPECT_EQ(a.stats().garbage, 0u);
}

TEST(Assembler, ReordersAcrossFramesAndSequenceWrap) {
  Stream s(65500);  // sequence numbers wrap inside the run
  std::vector<Bytes> all;
  for (std::uint32_t i = 0; i < 12; ++i)
    for (auto& d : s.frame(i, {40, 2600, 900})) all.push_back(std::move(d));
  // Reorder within a window of 6 datagrams (frames interleave) but keep the first packet first.
  std::mt19937 rng(42);
  for (std::size_t i = 1; i + 6 <= all.size(); i += 6) std::shuffle(all.begin() + i, all.begin() + i + 6, rng);
  FrameAssembler a;
  std::int64_t t = 0;
  for (auto& d : all) a.push(d, t += 50);
  auto frames = a.take_frames();
  ASSERT_EQ(frames.size(), 12u);
  for (std::uint32_t i = 0; i < 12; ++i) {
    EXPECT_EQ(frames[i].frame_index, i);
    EXPECT_EQ(frames[i].data.annex_b, s.frame_annex_b[i]) << "frame " << i;
  }
  EXPECT_EQ(a.stats().frames_dropped, 0u);
}

TEST(Assembler, DuplicatesAreIgnoredAndCounted) {
  Stream s;
  auto f0 = s.frame(0, {100, 100});
  FrameAssembler a;
  a.push(f0[0], 1);
  a.push(f0[0], 2);
  a.push(f0[1], 3);
  a.push(f0[1], 4);  // after release: late
  EXPECT_EQ(a.take_frames().size(), 1u);
  EXPECT_EQ(a.stats().duplicates, 1u);
  EXPECT_EQ(a.stats().late_packets, 1u);
}

TEST(Assembler, IncompleteFrameDroppedAtDeadlineAndCounted) {
  AssemblerConfig cfg;
  cfg.deadline_us = 10000;
  cfg.reorder_window_us = 0;  // the deadline alone
  FrameAssembler a(cfg);
  Stream s;
  auto f0 = s.frame(0, {100});
  auto f1 = s.frame(1, {100, 3000});  // 4 packets with max_payload 1200
  auto f2 = s.frame(2, {100});
  a.push(f0[0], 0);
  ASSERT_GE(f1.size(), 3u);
  a.push(f1[0], 1000);
  a.push(f1[2], 1100);  // f1[1] lost
  a.push(f2[0], 2000);  // complete, waits behind frame 1
  auto out = a.take_frames();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame_index, 0u);
  ASSERT_TRUE(a.next_deadline_us());
  EXPECT_EQ(*a.next_deadline_us(), 11000);
  a.poll(10999);
  EXPECT_TRUE(a.take_frames().empty());
  a.poll(11000);
  auto drops = a.take_drops();
  ASSERT_EQ(drops.size(), 1u);
  EXPECT_EQ(drops[0].frame_index, 1u);
  EXPECT_EQ(drops[0].reason, DropReason::incomplete);
  EXPECT_EQ(drops[0].packets_received, 2u);
  EXPECT_EQ(drops[0].packets_expected, f1.size());
  out = a.take_frames();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame_index, 2u);
  // The lost packet arrives too late: counted, no effect.
  a.push(f1[1], 20000);
  EXPECT_EQ(a.stats().late_packets, 1u);
  EXPECT_EQ(a.stats().frames_dropped, 1u);
  EXPECT_EQ(a.stats().dropped_incomplete, 1u);
}

TEST(Assembler, OvertakenIncompleteFrameDroppedAfterTheReorderWindow) {
  AssemblerConfig cfg;
  cfg.deadline_us = 40000;
  cfg.reorder_window_us = 3000;
  cfg.nack_max_requests = 0;  // without retransmission (with it: the next test)
  FrameAssembler a(cfg);
  Stream s;
  auto f0 = s.frame(0, {100, 100});
  auto f1 = s.frame(1, {100});
  a.push(f0[0], 0);  // f0[1] lost
  a.push(f1[0], 1000);
  ASSERT_TRUE(a.next_deadline_us());
  EXPECT_EQ(*a.next_deadline_us(), 4000);  // frame 1 complete at 1000 + window
  a.poll(3999);
  EXPECT_TRUE(a.take_frames().empty());
  a.push(f0[1], 2500);  // a straggler within the window still completes frame 0
  auto out = a.take_frames();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  // Now really lost: frame 2 incomplete, frame 3 complete; dropped 3 ms later, not 40.
  auto f2 = s.frame(2, {100, 100});
  auto f3 = s.frame(3, {100});
  a.push(f2[0], 10000);
  a.push(f3[0], 11000);
  a.poll(13999);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  a.poll(14000);
  EXPECT_EQ(a.stats().dropped_incomplete, 1u);
  out = a.take_frames();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame_index, 3u);
}

TEST(Assembler, WholeFrameMissingIsCountedAfterTheDeadline) {
  AssemblerConfig cfg;
  cfg.deadline_us = 5000;
  FrameAssembler a(cfg);
  Stream s;
  auto f0 = s.frame(0, {100});
  s.frame(1, {100});
  s.frame(2, {100});
  auto f3 = s.frame(3, {100});
  a.push(f0[0], 0);
  a.push(f3[0], 100);
  EXPECT_EQ(a.take_frames().size(), 1u);
  a.poll(5100);
  auto out = a.take_frames();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame_index, 3u);
  EXPECT_EQ(a.stats().dropped_missing, 2u);
  EXPECT_EQ(a.take_drops().size(), 2u);
}

TEST(Assembler, LostMarkerPacketStillDropsByDeadline) {
  AssemblerConfig cfg;
  cfg.deadline_us = 1000;
  FrameAssembler a(cfg);
  Stream s;
  auto f0 = s.frame(0, {100, 100});
  a.push(f0[0], 0);
  a.poll(999);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  a.poll(1000);
  EXPECT_EQ(a.stats().dropped_incomplete, 1u);
}

TEST(Assembler, GarbageNeverCrashesAndIsCounted) {
  FrameAssembler a;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  std::int64_t t = 0;
  // Random datagrams of every size, some with a valid-looking RTP first byte.
  for (int i = 0; i < 3000; ++i) {
    Bytes d(static_cast<std::size_t>(i % 70));
    for (auto& b : d) b = static_cast<std::uint8_t>(byte(rng));
    if (!d.empty() && i % 2) d[0] = static_cast<std::uint8_t>(0x80 | (d[0] & 0x3f));
    a.push(d, t += 10);
  }
  // Valid packets with every single byte flipped and every truncation.
  Stream s;
  auto f = s.frame(0, {50, 2000});
  for (const auto& d : f) {
    for (std::size_t len = 0; len <= d.size(); ++len) a.push(std::span<const std::uint8_t>(d.data(), len), t += 10);
    for (std::size_t k = 0; k < d.size(); ++k) {
      Bytes m = d;
      m[k] ^= static_cast<std::uint8_t>(1 + byte(rng) % 255);
      a.push(m, t += 10);
    }
  }
  a.poll(t + 10'000'000);
  EXPECT_GT(a.stats().garbage, 0u);
  EXPECT_EQ(a.stats().datagrams, a.stats().garbage + a.stats().foreign_ssrc + a.stats().duplicates +
                                     a.stats().late_packets + a.stats().packets_accepted);
}

TEST(Assembler, ValidStreamSurvivesInterleavedGarbage) {
  Stream s;
  FrameAssembler a;
  std::mt19937 rng(3);
  std::int64_t t = 0;
  for (std::uint32_t i = 0; i < 20; ++i) {
    for (auto& d : s.frame(i, {60, 1300})) {
      Bytes junk(static_cast<std::size_t>(rng() % 40));
      for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
      a.push(junk, t += 5);
      a.push(d, t += 5);
    }
  }
  auto frames = a.take_frames();
  ASSERT_EQ(frames.size(), 20u);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
}

TEST(Assembler, NewSsrcAfterARunIsAdopted) {
  FrameAssembler a;
  Stream s1;
  for (std::uint32_t i = 0; i < 3; ++i)
    for (auto& d : s1.frame(i, {100})) a.push(d, i);
  EXPECT_EQ(a.take_frames().size(), 3u);
  H264Packetizer other(PacketizerConfig{0x99, 5, 1200});
  auto nals = make_nals({100});
  std::int64_t t = 100;
  for (std::uint32_t i = 0; i < 20; ++i)
    for (auto& d : other.packetize(spans(nals), i * 3000, 0, i)) a.push(d, t++);
  EXPECT_EQ(a.stats().ssrc_switches, 1u);
  auto frames = a.take_frames();
  ASSERT_FALSE(frames.empty());
  EXPECT_EQ(frames.back().frame_index, 19u);
}

TEST(BackChannel, RoundTripAndRejects) {
  FovealRegionsMsg r;
  r.seq = 42;
  r.sent_us = 123456789;
  r.regions = {{10, 20, 110, 220}, {-5, 0, 5.5, 7}};
  auto bytes = encode(BackChannelMsg{r});
  auto back = decode_back_channel(bytes);
  ASSERT_TRUE(back);
  auto* rr = std::get_if<FovealRegionsMsg>(&*back);
  ASSERT_TRUE(rr);
  EXPECT_EQ(rr->seq, 42u);
  EXPECT_EQ(rr->sent_us, 123456789u);
  ASSERT_EQ(rr->regions.size(), 2u);
  EXPECT_DOUBLE_EQ(rr->regions[1].x1, 5.5);
  KeyframeRequestMsg k{3, 9, 77, true};
  auto kb = encode(BackChannelMsg{k});
  auto kback = decode_back_channel(kb);
  ASSERT_TRUE(kback);
  auto* kk = std::get_if<KeyframeRequestMsg>(&*kback);
  ASSERT_TRUE(kk);
  EXPECT_EQ(kk->node, 3);
  EXPECT_TRUE(kk->hello);
  for (std::size_t len = 0; len < bytes.size(); ++len)
    EXPECT_FALSE(decode_back_channel(std::span<const std::uint8_t>(bytes.data(), len))) << len;
  Bytes extra = kb;
  extra.push_back(0);
  EXPECT_FALSE(decode_back_channel(extra));
  Bytes wrong = kb;
  wrong[5] = 99;
  EXPECT_FALSE(decode_back_channel(wrong));
  Bytes nan = bytes;
  nan[4 + 2 + 4 + 8 + 2] = 0x7f;  // x0 of region 0 -> 0x7f.. = NaN/huge
  nan[4 + 2 + 4 + 8 + 3] = 0xc0;
  EXPECT_FALSE(decode_back_channel(nan));
}

// The regions message carries every tracked viewer's eye and gaze point (wall frame, metres) for
// the server's acuity maps; float32 on the wire.
TEST(BackChannel, ViewersRoundTripAndMalformedViewersAreRejected) {
  FovealRegionsMsg r;
  r.seq = 7;
  r.sent_us = 99;
  r.regions = {{10, 20, 110, 220}};
  r.viewers = {{{3.0, 1.7, 1.0}, {3.0, 1.125, 0}}, {{0.5, 1.6, 2.25}, {-0.75, 2.0, 0}}};
  const Bytes bytes = encode(BackChannelMsg{r});
  // header 6, seq 4, sent 8, region count 2 + 16, viewer count 2 + 2 x 24
  ASSERT_EQ(bytes.size(), 6u + 4 + 8 + 2 + 16 + 2 + 48);
  auto back = decode_back_channel(bytes);
  ASSERT_TRUE(back);
  const auto* rr = std::get_if<FovealRegionsMsg>(&*back);
  ASSERT_TRUE(rr);
  ASSERT_EQ(rr->regions.size(), 1u);
  ASSERT_EQ(rr->viewers.size(), 2u);
  EXPECT_DOUBLE_EQ(rr->viewers[0].eye.z, 1.0);
  EXPECT_DOUBLE_EQ(rr->viewers[0].gaze.y, 1.125);
  EXPECT_DOUBLE_EQ(rr->viewers[1].eye.z, 2.25);
  EXPECT_DOUBLE_EQ(rr->viewers[1].gaze.x, -0.75);
  EXPECT_FLOAT_EQ(static_cast<float>(rr->viewers[1].eye.y), 1.6f);
  // No viewers (nobody tracked) is a count of 0, not a missing field.
  FovealRegionsMsg none;
  none.regions = r.regions;
  const Bytes nb = encode(BackChannelMsg{none});
  ASSERT_EQ(nb.size(), 6u + 4 + 8 + 2 + 16 + 2);
  auto nback = decode_back_channel(nb);
  ASSERT_TRUE(nback);
  EXPECT_TRUE(std::get<FovealRegionsMsg>(*nback).viewers.empty());
  // Every truncation fails, the cut after the regions (the old message's end) included.
  std::string why;
  for (std::size_t len = 0; len < bytes.size(); ++len)
    EXPECT_FALSE(decode_back_channel(std::span<const std::uint8_t>(bytes.data(), len))) << len;
  EXPECT_FALSE(decode_back_channel(std::span<const std::uint8_t>(bytes.data(), 6 + 4 + 8 + 2 + 16), &why));
  EXPECT_EQ(why, "truncated regions message (no viewer count)");
  Bytes extra = bytes;
  extra.push_back(0);
  EXPECT_FALSE(decode_back_channel(extra, &why));
  EXPECT_EQ(why, "bad viewers length");
  const std::size_t count_at = 6 + 4 + 8 + 2 + 16;
  Bytes more = bytes;
  more[count_at + 1] = 3;  // says 3 viewers, carries 2
  EXPECT_FALSE(decode_back_channel(more, &why));
  EXPECT_EQ(why, "bad viewers length");
  Bytes many = bytes;
  many[count_at] = 0x01;  // 258 viewers
  many[count_at + 1] = 0x02;
  EXPECT_FALSE(decode_back_channel(many, &why));
  EXPECT_EQ(why, "too many viewers");
  for (std::size_t field = 0; field < 12; ++field) {
    Bytes nan = bytes;
    nan[count_at + 2 + 4 * field] = 0x7f;  // exponent all ones: NaN or infinity
    nan[count_at + 2 + 4 * field + 1] = 0xc0;
    EXPECT_FALSE(decode_back_channel(nan, &why)) << field;
    EXPECT_EQ(why, "viewer coordinate not finite") << field;
  }
}

TEST(Sdp, NamesPortCodecAndParameterSets) {
  SdpParams p;
  p.port = 6000;
  p.ssrc = 5;
  p.sps = {0x67, 0x42, 0xc0, 0x1e, 0x11};
  p.pps = {0x68, 0xce};
  auto sdp = make_sdp(p);
  EXPECT_NE(sdp.find("m=video 6000 RTP/AVP 96"), std::string::npos);
  EXPECT_NE(sdp.find("a=rtpmap:96 H264/90000"), std::string::npos);
  EXPECT_NE(sdp.find("packetization-mode=1"), std::string::npos);
  EXPECT_NE(sdp.find("profile-level-id=42C01E"), std::string::npos);
  EXPECT_NE(sdp.find("sprop-parameter-sets=Z0LAHhE=,aM4="), std::string::npos);
  EXPECT_EQ(base64(Bytes{'M', 'a', 'n'}), "TWFu");
  EXPECT_EQ(base64(Bytes{'M', 'a'}), "TWE=");
}

// --- Hardening (issue 6): payload CRC, serial frame indices, NACK bookkeeping, history ---

TEST(Rtp, PayloadCrcCatchesCutAndRewrittenPayloads) {
  Stream s;
  auto f = s.frame(0, {300});
  ASSERT_EQ(f.size(), 1u);
  auto v = parse_rtp(f[0]);
  ASSERT_TRUE(v);
  ASSERT_TRUE(v->header.payload_crc);
  EXPECT_TRUE(payload_intact(*v));
  EXPECT_EQ(crc32(Bytes{'1', '2', '3', '4', '5', '6', '7', '8', '9'}), 0xCBF43926u);  // the standard check value
  Bytes cut(f[0].begin(), f[0].end() - 100);
  auto vc = parse_rtp(cut);
  ASSERT_TRUE(vc);  // still parses as RTP: only the CRC tells
  EXPECT_FALSE(payload_intact(*vc));
  FrameAssembler a;
  a.push(cut, 1);
  Bytes flipped = f[0];
  flipped.back() ^= 0x40;
  a.push(flipped, 2);
  EXPECT_EQ(a.stats().corrupt, 2u);
  EXPECT_EQ(a.stats().garbage, 2u);
  EXPECT_TRUE(a.take_frames().empty());
  a.push(f[0], 3);  // the intact datagram (a retransmission) completes the frame
  EXPECT_EQ(a.take_frames().size(), 1u);
}

TEST(Assembler, FrameIndexMoreThanHalfTheSpaceAheadIsOldNotNew) {
  // fuzz/corpus/assembler/finding-serial-jump in short: frame 5 released, then a frame claiming
  // index 5 + 2^31 + 1 must not be released after it (as a serial number it lies behind).
  Stream s;
  FrameAssembler a;
  for (std::uint32_t i = 0; i <= 5; ++i)
    for (auto& d : s.frame(i, {50})) a.push(d, 100 * i);
  ASSERT_EQ(a.take_frames().size(), 6u);
  H264Packetizer forged(PacketizerConfig{0x1234abcd, s.packetizer.next_sequence(), 1200});
  auto nals = make_nals({50}, 1);
  auto bad = forged.packetize(spans(nals), 1, 1, 5u + 0x80000001u);
  for (auto& d : bad) a.push(d, 1000);
  a.poll(1'000'000);
  EXPECT_TRUE(a.take_frames().empty());
  EXPECT_EQ(a.stats().late_packets, bad.size());
  // And the real stream goes on.
  for (auto& d : s.frame(6, {50})) a.push(d, 2'000'000);
  auto out = a.take_frames();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame_index, 6u);
}

namespace {

// Replays an input of fuzz/assembler.cpp (a config byte, then records of [u16 length][u8
// arrival step, 0.25 ms][bytes]) the way the harness does, checking that released frames are
// serially increasing between stream restarts. Returns the frames released and the stats.
struct Replay {
  std::vector<std::uint32_t> frames;
  AssemblerStats stats;
};
Replay replay_fuzz_input(const std::string& name) {
  Replay out;
  std::ifstream in(std::string(GAZECAST_SOURCE_DIR "/fuzz/corpus/assembler/") + name, std::ios::binary);
  EXPECT_TRUE(in) << name;
  Bytes data((std::istreambuf_iterator<char>(in)), {});
  if (data.size() < 2) return out;
  AssemblerConfig cfg;
  const std::uint8_t c = data[0];
  cfg.max_pending_frames = 1 + (c & 0x0f);
  cfg.max_frame_bytes = (c & 0x10) ? 4096 : (8u << 20);
  cfg.reorder_window_us = (c & 0x20) ? 0 : 5000;
  cfg.ssrc_switch_packets = (c & 0x40) ? 2 : 16;
  cfg.probe_after_us = (c & 0x80) ? 20000 : 0;
  FrameAssembler a(cfg);
  std::int64_t now = 1'000'000;
  std::optional<std::uint32_t> last;
  std::uint64_t restarts = 0;
  std::size_t at = 1;
  auto check = [&] {
    if (a.stats().resyncs + a.stats().ssrc_switches != restarts) {
      restarts = a.stats().resyncs + a.stats().ssrc_switches;
      last.reset();
    }
    for (const auto& f : a.take_frames()) {
      if (last) {
        EXPECT_GT(static_cast<std::int32_t>(f.frame_index - *last), 0) << f.frame_index << " after " << *last;
      }
      last = f.frame_index;
      out.frames.push_back(f.frame_index);
    }
  };
  while (at < data.size()) {
    std::size_t len = data.size() - at;
    std::uint8_t step = 0;
    if (data.size() - at >= 3) {
      len = std::min<std::size_t>((static_cast<std::size_t>(data[at]) << 8) | data[at + 1], data.size() - at - 3);
      step = data[at + 2];
      at += 3;
    }
    now += step * 250;
    a.push(std::span<const std::uint8_t>(data.data() + at, len), now);
    at += len;
    check();
    (void)a.take_nacks(now);
  }
  a.poll(now + 1'000'000);
  check();
  out.stats = a.stats();
  return out;
}

}  // namespace

TEST(Assembler, ReplaysTheSerialJumpFuzzFindingInOrder) {
  EXPECT_GT(replay_fuzz_input("finding-serial-jump").frames.size(), 0u);
}

TEST(Assembler, ReplaysTheSerialJumpAfterDropsFuzzFindingInOrder) {
  // fuzz/corpus/assembler/finding-serial-jump-after-drops (the 1M-run fuzz finding of session 2):
  // frames dropped since the last release moved the index window on, so a frame 2^31 or more
  // past the last released one was accepted and released, as a serial number behind it.
  const Replay r = replay_fuzz_input("finding-serial-jump-after-drops");
  EXPECT_GT(r.stats.garbage, 0u);
}

TEST(Assembler, CrcRetransmitSeedRepairsEveryFrame) {
  // fuzz/corpus/assembler/gen-crc-retransmit: a lost packet that comes again 8 ms later (after
  // the next frame completed: the reorder window waits, a NACK would be due), a truncated and a
  // rewritten copy (corrupt), across the sequence-number wrap.
  const Replay r = replay_fuzz_input("gen-crc-retransmit");
  EXPECT_EQ(r.frames, (std::vector<std::uint32_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(r.stats.corrupt, 2u);
  EXPECT_EQ(r.stats.frames_dropped, 0u);
}

TEST(Assembler, AsksForAMissingPacketAfterTheDelayThenRetriesAndStops) {
  AssemblerConfig cfg;
  cfg.nack_delay_us = 2000;
  cfg.nack_retry_us = 8000;
  cfg.nack_max_requests = 3;
  cfg.deadline_us = 40000;
  cfg.reorder_window_us = 0;
  FrameAssembler a(cfg);
  Stream s(65534);  // the missing packet's number wraps
  auto f0 = s.frame(0, {100, 100, 100});
  a.push(f0[0], 0);
  a.push(f0[2], 100);  // f0[1] (sequence 65535) missing
  EXPECT_TRUE(a.take_nacks(1000).empty());  // could still be reordering
  EXPECT_EQ(a.take_nacks(2100), (std::vector<std::uint16_t>{65535}));
  EXPECT_TRUE(a.take_nacks(5000).empty());  // asked; wait for the retry interval
  EXPECT_EQ(a.take_nacks(10100), (std::vector<std::uint16_t>{65535}));
  EXPECT_EQ(a.take_nacks(18100), (std::vector<std::uint16_t>{65535}));
  EXPECT_TRUE(a.take_nacks(26100).empty());  // three requests was the limit
  EXPECT_EQ(a.stats().nack_requests, 3u);
  EXPECT_EQ(a.stats().nacked_packets, 1u);
  a.push(f0[1], 27000);  // the retransmission
  EXPECT_EQ(a.stats().nack_recovered, 1u);
  auto out = a.take_frames();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].data.annex_b, s.frame_annex_b[0]);
}

// Trains the assembler's NACK round trip: `n` frames of three packets, each missing its middle
// packet, which arrives `rtt_us` after the request. Returns the time after the last frame.
static std::int64_t train_round_trip(FrameAssembler& a, Stream& s, int n, std::int64_t rtt_us, std::int64_t t) {
  for (int i = 0; i < n; ++i) {
    auto f = s.frame(static_cast<std::uint32_t>(i), {100, 100, 100});
    a.push(f[0], t);
    a.push(f[2], t + 100);
    const auto asked = a.take_nacks(t + 2100);
    EXPECT_EQ(asked.size(), 1u) << i;
    a.push(f[1], t + 2100 + rtt_us);
    EXPECT_EQ(a.take_frames().size(), 1u) << i;
    t += 2100 + rtt_us + 1000;
  }
  return t;
}

// Twenty round trips of `rtt_us` trained, then frame 20 with its middle packet missing, asked for
// once; returns the time the frame arrived (the request went 2.1 ms later).
static std::int64_t ask_for_a_packet_after_training(FrameAssembler& a, Stream& s, std::int64_t rtt_us) {
  const std::int64_t t = train_round_trip(a, s, 20, rtt_us, 0);
  auto f = s.frame(20, {100, 100, 100});
  a.push(f[0], t);
  a.push(f[2], t + 100);  // noticed: f[1] missing
  EXPECT_EQ(a.take_nacks(t + 2100).size(), 1u);
  return t;
}

TEST(Assembler, RetriesWaitForTheMeasuredRoundTripWhereTheDeadlineLeavesRoom) {
  // 40 ms of round trip, a 100 ms deadline: a retry sent once the answer to the first request
  // is overdue (srtt + 4 rttvar, about 40-48 ms here) can still be answered in time, so the
  // wall waits for it instead of asking every 8 ms (each of those retries would have the server
  // send another copy of the datagram).
  AssemblerConfig cfg;
  cfg.deadline_us = 100000;
  cfg.reorder_window_us = 0;
  FrameAssembler a(cfg);
  Stream s(1000);
  const std::int64_t t = ask_for_a_packet_after_training(a, s, 40000);
  ASSERT_FALSE(HasFailure()) << "the first request was not sent";
  ASSERT_EQ(a.stats().nack_rtt_us, 40000);  // every training sample was exactly 40 ms
  EXPECT_TRUE(a.take_nacks(t + 2100 + 8000).empty());   // the short spacing would have asked here
  EXPECT_TRUE(a.take_nacks(t + 2100 + 39000).empty());  // the answer may still be on its way
  const auto retry = a.take_nacks(t + 2100 + 49000);    // overdue: ask again, still in time
  EXPECT_EQ(retry.size(), 1u);
  EXPECT_EQ(a.stats().nack_requests, 22u);  // 20 training requests, the first request, one retry
}

TEST(Assembler, RetriesKeepTheShortSpacingWhereOnlyEarlyRequestsCanBeAnswered) {
  // 20 ms of round trip, the default 40 ms deadline: a retry after waiting for the first answer
  // (about 20 ms) would itself be answered after the deadline, so retries go every 8 ms as
  // insurance against a lost retransmission.
  AssemblerConfig cfg;
  cfg.deadline_us = 40000;
  cfg.reorder_window_us = 0;
  FrameAssembler a(cfg);
  Stream s(1000);
  const std::int64_t t = ask_for_a_packet_after_training(a, s, 20000);
  ASSERT_FALSE(HasFailure()) << "the first request was not sent";
  EXPECT_EQ(a.take_nacks(t + 2100 + 8000).size(), 1u);
  EXPECT_EQ(a.take_nacks(t + 2100 + 16000).size(), 1u);
}

TEST(Assembler, AsksForALostTailAndForAWholeLostFrame) {
  AssemblerConfig cfg;
  cfg.reorder_window_us = 0;
  FrameAssembler a(cfg);
  Stream s(100);
  auto f0 = s.frame(0, {100, 100});  // 100, 101
  auto f1 = s.frame(1, {100, 100});  // 102, 103: all lost
  auto f2 = s.frame(2, {100});       // 104
  a.push(f0[0], 0);  // 101 (the marker packet) never comes: the packet count says it is due
  auto n = a.take_nacks(3000);
  EXPECT_EQ(n, (std::vector<std::uint16_t>{101}));
  a.push(f2[0], 16000);  // the gap 102-103 shows when frame 2 arrives
  EXPECT_EQ(a.take_nacks(17000), (std::vector<std::uint16_t>{101}));  // 101's retry; 102-103 just noticed
  n = a.take_nacks(18000);
  EXPECT_EQ(n, (std::vector<std::uint16_t>{102, 103}));
  for (auto& d : f1) a.push(d, 18500);
  a.push(f0[1], 18600);
  EXPECT_EQ(a.take_frames().size(), 3u);
  EXPECT_EQ(a.stats().nack_recovered, 3u);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
}

TEST(Assembler, NoNacksWhenTurnedOffOrPastTheDeadline) {
  AssemblerConfig off;
  off.nack_max_requests = 0;
  FrameAssembler a(off);
  Stream s;
  auto f0 = s.frame(0, {100, 100, 100});
  a.push(f0[0], 0);
  a.push(f0[2], 10);
  EXPECT_TRUE(a.take_nacks(5000).empty());
  AssemblerConfig on;
  on.deadline_us = 10000;
  FrameAssembler b(on);
  b.push(f0[0], 0);
  b.push(f0[2], 10);
  EXPECT_TRUE(b.take_nacks(20000).empty());  // its frame is past saving: not asked for
  EXPECT_EQ(b.stats().nack_requests, 0u);
}

TEST(BackChannel, NackRoundTripPacksRunsAcrossTheWrap) {
  const std::vector<std::uint16_t> seqs = {65530, 65535, 0, 3, 40, 41, 7};
  auto entries = pack_nacks(seqs);
  // 65530 covers 65535 (+5), 0 (+6), 3 (+9), 7 (+13); 40 covers 41.
  ASSERT_EQ(entries.size(), 2u);
  EXPECT_EQ(entries[0], (NackEntry{65530, static_cast<std::uint16_t>((1u << 4) | (1u << 5) | (1u << 8) | (1u << 12))}));
  EXPECT_EQ(entries[1], (NackEntry{40, 1}));
  auto back = unpack_nacks(entries);
  std::vector<std::uint16_t> want = seqs, got = back;
  std::sort(want.begin(), want.end());
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, want);
  NackMsg m{2, 0xdeadbeef, 99, entries};
  auto bytes = encode(BackChannelMsg{m});
  auto d = decode_back_channel(bytes);
  ASSERT_TRUE(d);
  auto* n = std::get_if<NackMsg>(&*d);
  ASSERT_TRUE(n);
  EXPECT_EQ(n->node, 2);
  EXPECT_EQ(n->ssrc, 0xdeadbeefu);
  EXPECT_EQ(n->entries, entries);
  for (std::size_t len = 0; len < bytes.size(); ++len)
    EXPECT_FALSE(decode_back_channel(std::span<const std::uint8_t>(bytes.data(), len))) << len;
  Bytes extra = bytes;
  extra.push_back(0);
  EXPECT_FALSE(decode_back_channel(extra));
  NackMsg empty{2, 1, 1, {}};
  EXPECT_FALSE(decode_back_channel(encode(BackChannelMsg{empty})));  // zero entries: rejected
  // More than fit in one message: the first kMaxNackEntries entries, the caller sends the rest.
  std::vector<std::uint16_t> many;
  for (int i = 0; i < 200; ++i) many.push_back(static_cast<std::uint16_t>(i * 100));
  EXPECT_EQ(pack_nacks(many).size(), kMaxNackEntries);
}

TEST(RetransmitHistory, FindsRecentDatagramsAcrossTheWrapAndForgetsOldOnes) {
  RetransmitHistory h(8);
  for (int i = 0; i < 20; ++i) {
    const auto seq = static_cast<std::uint16_t>(65530 + i);
    h.remember(seq, Bytes{static_cast<std::uint8_t>(i)});
  }
  // The last 8 remembered: i = 12..19, sequence numbers 6..13 after the wrap.
  for (int i = 12; i < 20; ++i) {
    auto d = h.find(static_cast<std::uint16_t>(65530 + i));
    ASSERT_EQ(d.size(), 1u) << i;
    EXPECT_EQ(d[0], i);
  }
  EXPECT_TRUE(h.find(static_cast<std::uint16_t>(65530 + 11)).empty());
  EXPECT_TRUE(h.find(500).empty());
}

TEST(Assembler, ReorderWindowWaitsWhileARetransmissionIsStillDue) {
  AssemblerConfig cfg;
  cfg.deadline_us = 40000;
  cfg.reorder_window_us = 3000;
  cfg.nack_delay_us = 2000;
  cfg.nack_retry_us = 8000;
  cfg.nack_max_requests = 2;
  FrameAssembler a(cfg);
  Stream s;
  auto f0 = s.frame(0, {100});
  auto f1 = s.frame(1, {100});  // lost whole: a single-packet frame
  auto f2 = s.frame(2, {100});
  auto f3 = s.frame(3, {100});
  a.push(f0[0], 0);
  a.push(f2[0], 16000);  // the gap shows; frame 2 complete, frame 1 missing
  a.poll(19000);         // past the reorder window, but the NACK is not even sent yet
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  EXPECT_EQ(a.take_nacks(19000).size(), 1u);
  a.poll(21000);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  a.push(f1[0], 21500);  // the retransmission
  auto out = a.take_frames();
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[1].frame_index, 1u);
  EXPECT_EQ(a.stats().nack_recovered, 1u);
  // A retransmission that never comes: a retry interval after the last request, the window
  // applies again.
  auto f4 = s.frame(4, {100});  // lost
  auto f5 = s.frame(5, {100});
  a.push(f3[0], 30000);
  a.push(f5[0], 60000);
  EXPECT_EQ(a.take_nacks(62000).size(), 1u);
  EXPECT_EQ(a.take_nacks(70000).size(), 1u);  // second and last request
  a.poll(77000);  // the answer to the last request may still come
  EXPECT_EQ(a.stats().frames_dropped, 0u);
  a.poll(78000);  // a retry interval after the last request, nothing left to ask: frame 4 is lost
  EXPECT_EQ(a.stats().dropped_missing, 1u);
  out = a.take_frames();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].frame_index, 5u);
  (void)f4;
}

TEST(Assembler, AProbedPacketThatTurnsOutMissingCountsAsAskedForAtTheProbe) {
  // Frame 1 is lost whole: the probe asks for its sequence number at 20 ms, the gap shows only
  // when frame 2 arrives at 33 ms, and the answer to the probe comes at 60 ms (a 40 ms round
  // trip). The round trip is timed from the probe, not from the gap.
  AssemblerConfig cfg;
  cfg.probe_after_us = 20000;
  cfg.reorder_window_us = 0;
  cfg.deadline_us = 100000;
  FrameAssembler a(cfg);
  Stream s(500);
  auto f0 = s.frame(0, {100});  // 500
  auto f1 = s.frame(1, {100});  // 501: lost
  auto f2 = s.frame(2, {100});  // 502
  a.push(f0[0], 0);
  EXPECT_EQ(a.take_nacks(20000), (std::vector<std::uint16_t>{501}));  // the probe
  a.push(f2[0], 33000);                                                // the gap shows
  EXPECT_EQ(a.take_nacks(33000), (std::vector<std::uint16_t>{501}));   // its retry, 13 ms after the probe
  EXPECT_EQ(a.stats().nacked_packets, 1u);
  a.push(f1[0], 60000);  // the answer to the probe
  EXPECT_EQ(a.stats().nack_recovered, 1u);
  EXPECT_EQ(a.stats().nack_rtt_us, 40000);
  EXPECT_EQ(a.take_frames().size(), 3u);
}

TEST(Assembler, ProbesOnceForTheNextPacketWhenTheStreamPauses) {
  AssemblerConfig cfg;
  cfg.probe_after_us = 20000;
  cfg.reorder_window_us = 0;
  FrameAssembler a(cfg);
  Stream s(65535);
  auto f0 = s.frame(0, {100});  // 65535
  auto f1 = s.frame(1, {100});  // 0: lost whole
  auto f2 = s.frame(2, {100});  // 1
  a.push(f0[0], 0);
  EXPECT_TRUE(a.take_nacks(19000).empty());
  EXPECT_EQ(a.take_nacks(20000), (std::vector<std::uint16_t>{0}));  // the next number, across the wrap
  EXPECT_TRUE(a.take_nacks(30000).empty());                          // once
  a.push(f1[0], 20500);  // the server had sent it: its retransmission
  EXPECT_EQ(a.take_frames().size(), 2u);
  EXPECT_EQ(a.stats().nack_probes, 1u);
  EXPECT_EQ(a.stats().nack_requests, 1u);
  a.push(f2[0], 33000);
  EXPECT_EQ(a.take_frames().size(), 1u);
  EXPECT_EQ(a.stats().frames_dropped, 0u);
}
