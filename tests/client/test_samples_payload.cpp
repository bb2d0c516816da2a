// The remote session's samples payload without sockets: round trips through both coders, chunk
// sizes, truncated and garbage datagrams, a lost chunk leaving exactly its ray range missing,
// the gaze message of the back channel and the mask identity.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/samples_payload.hpp"

using namespace gazecast::client;
using Bytes = std::vector<std::uint8_t>;

namespace {

// Colours like a Morton-ordered cast list: smooth gradients with noise and a few edges.
std::vector<std::uint32_t> coherent_colours(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-3, 3);
  std::vector<std::uint32_t> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    double t = static_cast<double>(i) / 997.0;
    int r = static_cast<int>(128 + 100 * std::sin(t)) + noise(rng);
    int g = static_cast<int>(128 + 90 * std::cos(0.7 * t)) + noise(rng);
    int b = (i / 5000) % 2 ? 30 : 220;
    int a = (i % 7000) < 300 ? 0 : 255;
    auto c8 = [](int v) { return static_cast<std::uint32_t>(std::clamp(v, 0, 255)); };
    out[i] = c8(r) | (c8(g) << 8) | (c8(b) << 16) | (c8(a) << 24);
  }
  return out;
}

SamplesFrameInfo frame_info() {
  SamplesFrameInfo f;
  f.frame_index = 42;
  f.gaze_x = 517;
  f.gaze_y = -3;  // signed on the wire
  f.mask_hash = 0x0123456789abcdefull;
  f.gaze_capture_us = 987654321ull;
  f.restart_history = true;
  return f;
}

std::vector<SamplesChunk> decode_all(const std::vector<Bytes>& payloads) {
  std::vector<SamplesChunk> out;
  for (const auto& p : payloads) {
    auto c = decode_samples_chunk(p);
    EXPECT_TRUE(c) << (c ? "" : c.error().message);
    if (c) out.push_back(std::move(c).value());
  }
  return out;
}

}  // namespace

TEST(SamplesPayload, RoundTripBothCoders) {
  const auto colours = coherent_colours(60000, 1);
  for (SamplesCoder coder : {SamplesCoder::raw, SamplesCoder::zstd_delta}) {
    SamplesCodecOptions o;
    o.coder = coder;
    auto payloads = encode_samples(frame_info(), colours, o);
    ASSERT_TRUE(payloads) << payloads.error().message;
    std::size_t bytes = 0;
    for (const auto& p : *payloads) {
      EXPECT_LE(p.size(), kSamplesMaxPayload);
      bytes += p.size();
    }
    auto chunks = decode_all(*payloads);
    ASSERT_EQ(chunks.size(), payloads->size());
    SamplesFrameAssembly a(chunks.front().frame);
    std::uint32_t next = 0;
    for (const auto& c : chunks) {
      EXPECT_EQ(c.first_ray, next) << "chunks in ray order, no gap";
      next += static_cast<std::uint32_t>(c.colours.size());
      EXPECT_EQ(c.frame.gaze_x, 517);
      EXPECT_EQ(c.frame.gaze_y, -3);
      EXPECT_EQ(c.frame.mask_hash, 0x0123456789abcdefull);
      EXPECT_EQ(c.frame.gaze_capture_us, 987654321ull);
      EXPECT_EQ(c.frame.rays_cast, 60000u);
      EXPECT_TRUE(c.frame.restart_history);
      EXPECT_EQ(c.frame.coder, coder);
      ASSERT_TRUE(a.add(c));
    }
    EXPECT_TRUE(a.complete());
    EXPECT_EQ(a.colours(), colours);
    if (coder == SamplesCoder::raw) {
      EXPECT_GE(bytes, 4 * colours.size());
    } else {
      // Smooth colours in ray order: the delta planes compress well below the raw 4 bytes per ray.
      EXPECT_LT(bytes, 2 * colours.size()) << "zstd-delta took " << bytes << " bytes";
    }
  }
}

TEST(SamplesPayload, IncompressibleColoursStillFit) {
  std::mt19937 rng(3);
  std::vector<std::uint32_t> colours(5000);
  for (auto& c : colours) c = rng();
  auto payloads = encode_samples(frame_info(), colours);
  ASSERT_TRUE(payloads);
  for (const auto& p : *payloads) EXPECT_LE(p.size(), kSamplesMaxPayload);
  SamplesFrameAssembly a(decode_samples_chunk(payloads->front()).value().frame);
  for (const auto& c : decode_all(*payloads)) ASSERT_TRUE(a.add(c));
  EXPECT_EQ(a.colours(), colours);
}

TEST(SamplesPayload, HeaderOnlyReply) {
  auto payloads = encode_samples(frame_info(), {});
  ASSERT_TRUE(payloads);
  ASSERT_EQ(payloads->size(), 1u);
  auto c = decode_samples_chunk(payloads->front());
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->chunk_count, 0);
  EXPECT_EQ(c->frame.mask_hash, 0x0123456789abcdefull);
  EXPECT_TRUE(c->colours.empty());
}

TEST(SamplesPayload, TruncatedAndGarbageRejected) {
  auto payloads = encode_samples(frame_info(), coherent_colours(4000, 2)).value();
  const Bytes& p = payloads.front();
  for (std::size_t cut : {std::size_t{0}, std::size_t{10}, kSamplesHeaderBytes - 1, kSamplesHeaderBytes, p.size() - 1}) {
    auto c = decode_samples_chunk(std::span<const std::uint8_t>(p.data(), cut));
    ASSERT_FALSE(c) << "cut at " << cut;
    EXPECT_NE(c.error().message.find("samples payload:"), std::string::npos) << c.error().message;
  }
  EXPECT_NE(decode_samples_chunk(std::span<const std::uint8_t>(p.data(), 20)).error().message.find("shorter than"),
            std::string::npos);
  EXPECT_NE(decode_samples_chunk(std::span<const std::uint8_t>(p.data(), p.size() - 1)).error().message.find("truncated"),
            std::string::npos);
  Bytes bad_magic = p;
  bad_magic[0] ^= 0xff;
  EXPECT_NE(decode_samples_chunk(bad_magic).error().message.find("magic"), std::string::npos);
  Bytes bad_range = p;
  bad_range[36] = 0x7f;  // first_ray far past rays_cast
  EXPECT_NE(decode_samples_chunk(bad_range).error().message.find("past the frame"), std::string::npos);
  Bytes bad_zstd = p;
  for (std::size_t k = kSamplesHeaderBytes; k < kSamplesHeaderBytes + 8; ++k) bad_zstd[k] = 0;
  EXPECT_FALSE(decode_samples_chunk(bad_zstd));
  std::mt19937 rng(9);
  for (int t = 0; t < 2000; ++t) {
    Bytes g(rng() % 300);
    for (auto& b : g) b = static_cast<std::uint8_t>(rng());
    if (g.size() >= 4 && t % 2) {  // half of them with the right magic and version
      g[0] = 0x47, g[1] = 0x5A, g[2] = 0x53, g[3] = 0x4D;
      if (g.size() > 4) g[4] = kSamplesVersion;
    }
    (void)decode_samples_chunk(g);  // must not crash; ASan/UBSan builds check the reads
    std::uint16_t seq = 0;
    (void)parse_samples_datagram(g);
    (void)seq;
  }
}

TEST(SamplesPayload, DatagramCrcCatchesAlteredPayload) {
  auto payloads = encode_samples(frame_info(), coherent_colours(3000, 4)).value();
  std::uint16_t seq = 65534;  // wraps within the frame
  auto dgs = packetize_samples(payloads, 0x1234, seq, 9000, 55);
  ASSERT_EQ(dgs.size(), payloads.size());
  RtpHeader h;
  auto c = parse_samples_datagram(dgs.back(), &h);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_TRUE(h.marker);
  EXPECT_EQ(h.payload_type, kPayloadTypeSamples);
  ASSERT_TRUE(h.frame_info);
  EXPECT_EQ(h.frame_info->frame_index, 42u);
  EXPECT_EQ(h.frame_info->packet_count, dgs.size());
  Bytes altered = dgs.front();
  altered.back() ^= 0x01;
  auto bad = parse_samples_datagram(altered);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("CRC"), std::string::npos) << bad.error().message;
  Bytes wrong_pt = dgs.front();
  wrong_pt[1] = static_cast<std::uint8_t>((wrong_pt[1] & 0x80) | 96);
  EXPECT_NE(parse_samples_datagram(wrong_pt).error().message.find("payload type"), std::string::npos);
}

TEST(SamplesPayload, LostChunkLeavesItsRayRangeMissing) {
  const auto colours = coherent_colours(30000, 5);
  auto payloads = encode_samples(frame_info(), colours).value();
  ASSERT_GE(payloads.size(), 4u);
  auto chunks = decode_all(payloads);
  const std::size_t lost = 2;
  SamplesFrameAssembly a(chunks.front().frame);
  // Out of order, one duplicate, one lost.
  for (std::size_t i = chunks.size(); i-- > 0;) {
    if (i == lost) continue;
    ASSERT_TRUE(a.add(chunks[i]));
  }
  ASSERT_TRUE(a.add(chunks[0]));  // duplicate: ignored
  EXPECT_FALSE(a.complete());
  const std::size_t first = chunks[lost].first_ray, n = chunks[lost].colours.size();
  EXPECT_EQ(a.received_rays(), colours.size() - n);
  for (std::size_t k = 0; k < colours.size(); ++k) {
    const bool in_lost = k >= first && k < first + n;
    ASSERT_EQ(a.received()[k], in_lost ? 0 : 1) << "ray " << k;
    if (!in_lost) {
      ASSERT_EQ(a.colours()[k], colours[k]);
    }
  }
  ASSERT_TRUE(a.add(chunks[lost]));  // the repair
  EXPECT_TRUE(a.complete());
  EXPECT_EQ(a.colours(), colours);
  // A chunk of another frame is refused.
  SamplesChunk other = chunks[1];
  other.frame.frame_index = 43;
  EXPECT_FALSE(a.add(other));
}

TEST(SamplesPayload, GazeMessageRoundTrip) {
  GazeSampleMsg g;
  g.seq = 7;
  g.capture_us = 123456789012ull;
  g.x_px = 511.25f;
  g.y_px = 13.5f;
  g.saccade = true;
  g.mask_hash = 0xfeedfacecafebeefull;
  auto bytes = encode(BackChannelMsg{g});
  auto d = decode_back_channel(bytes);
  ASSERT_TRUE(d);
  auto* gg = std::get_if<GazeSampleMsg>(&*d);
  ASSERT_NE(gg, nullptr);
  EXPECT_EQ(gg->seq, 7u);
  EXPECT_EQ(gg->capture_us, 123456789012ull);
  EXPECT_EQ(gg->x_px, 511.25f);
  EXPECT_EQ(gg->y_px, 13.5f);
  EXPECT_TRUE(gg->valid);
  EXPECT_TRUE(gg->saccade);
  EXPECT_EQ(gg->mask_hash, 0xfeedfacecafebeefull);
  std::string err;
  bytes.pop_back();
  EXPECT_FALSE(decode_back_channel(bytes, &err));
  EXPECT_EQ(err, "bad gaze sample length");
  g.x_px = std::nanf("");
  EXPECT_FALSE(decode_back_channel(encode(BackChannelMsg{g}), &err));
  EXPECT_EQ(err, "gaze position not finite");
}

TEST(SamplesPayload, MaskIdentity) {
  const Bytes a = {1, 2, 3, 4}, b = {1, 2, 3, 5};
  EXPECT_NE(mask_content_hash(a), mask_content_hash(b));
  EXPECT_EQ(mask_content_hash({}), 0xcbf29ce484222325ull);  // FNV-1a 64 offset basis
  const auto path = std::filesystem::temp_directory_path() / "gazecast_test_mask_hash.bin";
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(a.data()), static_cast<std::streamsize>(a.size()));
  }
  auto h = mask_file_hash(path);
  ASSERT_TRUE(h);
  EXPECT_EQ(*h, mask_content_hash(a));
  std::filesystem::remove(path);
  auto missing = mask_file_hash(path);
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("cannot open"), std::string::npos);
  EXPECT_EQ(hash_hex(0xabcull), "0000000000000abc");
}

// x264-levels (coder 2): the access unit's bytes in chunks cut at NAL units where they fit.
TEST(SamplesPayload, BitstreamChunksFollowNalUnits) {
  // Four NAL units with 4-byte start codes: bodies of 500, 500, 300 and 1500 bytes (types 7, 8,
  // 5, 1), so 504, 504, 304 and 1504 bytes each. Room per chunk: 1200 - 48 = 1152. Units 1+2
  // (1008) fit, + unit 3 would be 1312: chunk 0 = 1008; unit 3 opens chunk 1, + unit 4 would be
  // 1808: chunk 1 = 304; unit 4 alone is over the room: 1152 + 352.
  Bytes au;
  const int bodies[4] = {500, 500, 300, 1500}, types[4] = {7, 8, 5, 1};
  for (int u = 0; u < 4; ++u) {
    for (std::uint8_t b : {0, 0, 0, 1}) au.push_back(b);
    au.push_back(static_cast<std::uint8_t>(0x60 | types[u]));
    for (int i = 1; i < bodies[u]; ++i) au.push_back(static_cast<std::uint8_t>(0x80 | (i % 100)));  // never 00 00 01
  }
  ASSERT_EQ(au.size(), 504u + 504 + 304 + 1504);
  EXPECT_EQ(annex_b_starts(au), (std::vector<std::size_t>{0, 504, 1008, 1312}));
  EXPECT_TRUE(annex_b_has_idr(au));
  auto payloads = encode_samples_bitstream(frame_info(), au).value();
  ASSERT_EQ(payloads.size(), 4u);
  const std::size_t want_first[4] = {0, 1008, 1312, 2464}, want_size[4] = {1008, 304, 1152, 352};
  Bytes back;
  for (std::size_t i = 0; i < 4; ++i) {
    auto c = decode_samples_chunk(payloads[i]).value();
    EXPECT_EQ(c.frame.coder, SamplesCoder::x264_levels);
    EXPECT_EQ(c.frame.rays_cast, au.size());
    EXPECT_EQ(c.first_ray, want_first[i]) << i;
    EXPECT_EQ(c.bytes.size(), want_size[i]) << i;
    EXPECT_EQ(c.chunk_index, i);
    EXPECT_EQ(c.chunk_count, 4);
    EXPECT_TRUE(c.colours.empty());
    back.insert(back.end(), c.bytes.begin(), c.bytes.end());
  }
  EXPECT_EQ(back, au);
  // The lossless entry point refuses the bitstream coder, and a coder byte past 2 is unknown.
  SamplesCodecOptions o;
  o.coder = SamplesCoder::x264_levels;
  EXPECT_FALSE(encode_samples(frame_info(), std::vector<std::uint32_t>(10, 0u), o));
  Bytes bad = payloads[1];
  bad[5] = 3;
  auto refused = decode_samples_chunk(bad);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("unknown coder 3"), std::string::npos) << refused.error().message;
  // No IDR slice: types 7, 8, 1 only.
  Bytes p_frame(au.begin(), au.begin() + 1008);
  p_frame.insert(p_frame.end(), au.begin() + 1312, au.end());
  EXPECT_FALSE(annex_b_has_idr(p_frame));
}
