// The encoder module: layout and splitter geometry, the QP map reaching the bitstream (read
// back with libavcodec's per-macroblock QP export), fixed modes, budgeted cap, bad configs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/layout.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/encoder/wall_encoder.hpp"

using namespace gazecast;
using namespace gazecast::encoder;

namespace {

const SyntheticScene& scene() {
  static SyntheticScene s(512, 3);
  return s;
}

ImageRGBA8 frame(int w, int h, int index) {
  ImageRGBA8 img;
  scene().render(index, 30, w, h, img);
  return img;
}

EncoderConfig small_config(int base_qp) {
  EncoderConfig c;
  c.width = 320;
  c.height = 240;
  c.fps = 30;
  c.base_qp = base_qp;
  c.threads = 1;
  return c;
}

// Every picture of one stream (Annex B), decoded by a fresh decoder and flushed.
std::vector<DecodedFrame> decode_whole(const std::vector<std::uint8_t>& annex_b) {
  auto dec = H264Decoder::create();
  EXPECT_TRUE(dec.ok());
  auto pics = dec->decode(annex_b.data(), annex_b.size());
  EXPECT_TRUE(pics.ok());
  std::vector<DecodedFrame> all = std::move(pics).value();
  // Kept in a local: a range-for over flush().value() would iterate the temporary's member.
  std::vector<DecodedFrame> rest = dec->flush().value();
  for (auto& p : rest) all.push_back(std::move(p));
  return all;
}

// Encodes one picture as the first (IDR) frame and returns the decoder's view of it.
DecodedFrame encode_decode_first(const EncoderConfig& c, const ImageRGBA8& img, const foveation::QpMap* map) {
  auto enc = H264Encoder::create(c);
  EXPECT_TRUE(enc.ok()) << (enc.ok() ? "" : enc.error().message);
  auto f = enc->encode(RgbaView::of(img), map);
  EXPECT_TRUE(f.ok()) << (f.ok() ? "" : f.error().message);
  EXPECT_TRUE(f->idr);
  std::vector<DecodedFrame> all = decode_whole(f->data);
  EXPECT_EQ(all.size(), 1u);
  return std::move(all.at(0));
}

// entropy_coding_mode_flag of the first PPS (nal_unit_type 8) in `f`, read by hand from H.264
// 7.3.2.2: pic_parameter_set_id ue(v), seq_parameter_set_id ue(v), then the flag. -1: no PPS.
int pps_entropy_coding_mode_flag(const EncodedFrame& f) {
  for (const NalUnit& u : f.nals) {
    if (u.type != 8) continue;
    std::vector<std::uint8_t> rbsp;  // without emulation prevention bytes (00 00 03)
    for (std::size_t i = u.offset + 1; i < u.offset + u.size; ++i) {
      const std::size_t n = rbsp.size();
      if (f.data[i] == 3 && n >= 2 && rbsp[n - 1] == 0 && rbsp[n - 2] == 0) continue;
      rbsp.push_back(f.data[i]);
    }
    std::size_t bit = 0;
    auto next = [&] {
      const int b = (rbsp.at(bit / 8) >> (7 - bit % 8)) & 1;
      ++bit;
      return b;
    };
    auto skip_ue = [&] {
      int zeros = 0;
      while (next() == 0) ++zeros;
      for (int k = 0; k < zeros; ++k) next();
    };
    skip_ue();
    skip_ue();
    return next();
  }
  return -1;
}

}  // namespace

TEST(Layout, GridCoversTheWallWithEvenRegions) {
  WallLayout l = WallLayout::grid(1000, 502, 6.0, 2.25, 3, 2);
  ASSERT_TRUE(validate(l).ok()) << validate(l).error().message;
  ASSERT_EQ(l.nodes.size(), 6u);
  long area = 0;
  for (const auto& n : l.nodes) {
    EXPECT_EQ(n.width % 2, 0);
    EXPECT_EQ(n.height % 2, 0);
    area += static_cast<long>(n.width) * n.height;
  }
  EXPECT_EQ(area, 1000L * 502);
}

TEST(Layout, ThesisWallIsNineNodesOf1200x4096) {
  WallLayout l = WallLayout::thesis();
  ASSERT_EQ(l.nodes.size(), 9u);
  EXPECT_EQ(l.width_px, 10800);
  EXPECT_EQ(l.height_px, 4096);
  for (std::size_t k = 0; k < 9; ++k) {
    EXPECT_EQ(l.nodes[k].x, static_cast<int>(k) * 1200);
    EXPECT_EQ(l.nodes[k].width, 1200);
    EXPECT_EQ(l.nodes[k].height, 4096);
  }
}

TEST(Layout, ParsesNodesAndGrid) {
  auto l = parse_layout(R"({"width": 64, "height": 32, "width_m": 2, "height_m": 1,
      "nodes": [{"name": "left", "x": 0, "y": 0, "width": 32, "height": 32},
                {"name": "right", "x": 32, "y": 0, "width": 32, "height": 32}]})");
  ASSERT_TRUE(l.ok()) << l.error().message;
  EXPECT_EQ(l->nodes[1].name, "right");
  EXPECT_EQ(l->nodes[1].x, 32);
  auto g = parse_layout(R"({"width": 64, "height": 32, "width_m": 2, "height_m": 1, "columns": 2, "rows": 1})");
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_EQ(g->nodes.size(), 2u);
}

TEST(Layout, BadConfigsGiveClearErrors) {
  auto expect_error = [](const char* json, const char* needle) {
    auto l = parse_layout(json);
    ASSERT_FALSE(l.ok()) << json;
    EXPECT_NE(l.error().message.find(needle), std::string::npos) << l.error().message;
  };
  expect_error("{not json", "not valid JSON");
  expect_error(R"({"height": 32, "width_m": 2, "height_m": 1, "columns": 1, "rows": 1})", "missing \"width\"");
  expect_error(R"({"width": 64, "height": 32, "width_m": 2, "height_m": 1,
      "nodes": [{"x": 0, "y": 0, "width": 33, "height": 32}]})", "even");
  expect_error(R"({"width": 64, "height": 32, "width_m": 2, "height_m": 1,
      "nodes": [{"x": 40, "y": 0, "width": 32, "height": 32}]})", "leaves the 64x32 wall");
  expect_error(R"({"width": 64, "height": 32, "width_m": 2, "height_m": 1,
      "nodes": [{"x": 0, "y": 0, "width": 32, "height": 32}, {"x": 16, "y": 0, "width": 32, "height": 32}]})",
               "overlaps node 0");
  expect_error(R"({"width": 64, "height": 32, "width_m": 2, "height_m": 1, "nodes": []})", "no nodes");
  auto missing = load_layout("/nonexistent/wall.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("/nonexistent/wall.json"), std::string::npos);
}

TEST(Splitter, ViewsPointAtTheirRegions) {
  WallLayout l = WallLayout::grid(96, 32, 2, 1, 3, 1);
  ImageRGBA8 img(96, 32);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 96; ++x) img.set(x, y, static_cast<std::uint8_t>(x), static_cast<std::uint8_t>(y), 0);
  auto views = split_frame(RgbaView::of(img), l);
  ASSERT_TRUE(views.ok()) << views.error().message;
  ASSERT_EQ(views->size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const RgbaView& v = (*views)[k];
    EXPECT_EQ(v.width, 32);
    EXPECT_EQ(v.height, 32);
    EXPECT_EQ(v.stride, 96 * 4);
    EXPECT_EQ(v.data[0], static_cast<int>(k) * 32);              // x of the first pixel
    EXPECT_EQ(v.data[5 * v.stride + 1], 5);                        // y of row 5
  }
  ImageRGBA8 wrong(90, 32);
  auto bad = split_frame(RgbaView::of(wrong), l);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("90x32"), std::string::npos);
}

TEST(Splitter, FovealRegionTranslatesIntoNodeCoordinates) {
  WallLayout l = WallLayout::grid(96, 32, 2, 1, 3, 1);
  foveation::PixelRect r{20, 4, 50, 20};
  EXPECT_TRUE(intersects(l.nodes[0], r));
  EXPECT_TRUE(intersects(l.nodes[1], r));
  EXPECT_FALSE(intersects(l.nodes[2], r));
  auto local = to_node(l.nodes[1], r);
  EXPECT_DOUBLE_EQ(local.x0, -12);
  EXPECT_DOUBLE_EQ(local.x1, 18);
}

TEST(AnnexB, SplitsNalUnitsAtThreeAndFourByteStartCodes) {
  std::vector<std::uint8_t> d = {0, 0, 0, 1, 0x67, 1, 2, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 4, 5, 6};
  auto nals = parse_annex_b(d.data(), d.size());
  ASSERT_EQ(nals.size(), 3u);
  EXPECT_EQ(nals[0].type, 7);
  EXPECT_EQ(nals[0].offset, 4u);
  EXPECT_EQ(nals[0].size, 3u);
  EXPECT_EQ(nals[1].type, 8);
  EXPECT_EQ(nals[1].size, 2u);
  EXPECT_EQ(nals[2].type, 5);
  EXPECT_EQ(nals[2].size, 4u);
}

TEST(Encoder, QpMapReachesTheBitstream) {
  EncoderConfig c = small_config(51);
  ImageRGBA8 img = frame(c.width, c.height, 0);
  foveation::QpMapParams p;  // best 21, worst 51, hyperbolic fall-off
  p.best_qp = 11;
  foveation::QpMap map = foveation::qp_map(c.width, c.height, {{60, 40, 260, 200}}, p);
  DecodedFrame d = encode_decode_first(c, img, &map);
  ASSERT_EQ(d.mb_width, map.mb_width);
  ASSERT_EQ(d.mb_height, map.mb_height);
  ASSERT_EQ(d.mb_qp.size(), map.qp.size()) << "decoder exported no per-macroblock QP";
  EXPECT_EQ(d.picture_type, 'I');
  // A macroblock without coded residual carries no mb_qp_delta and shows the QP of the one
  // before it (METHOD.md section 7); such an inherited value is the only excuse for a mismatch.
  int inherited = 0;
  for (int i = 0; i < static_cast<int>(map.qp.size()); ++i) {
    int err = std::abs(d.mb_qp[i] - map.qp[i]);
    if (err <= 1) continue;
    bool from_previous = i > 0 && d.mb_qp[i] == d.mb_qp[i - 1];
    ++inherited;
    EXPECT_TRUE(from_previous) << "MB " << i % map.mb_width << "," << i / map.mb_width << ": bitstream "
                               << d.mb_qp[i] << ", map " << map.qp[i];
  }
  EXPECT_LE(inherited, static_cast<int>(map.qp.size()) / 50) << "too many macroblocks without residual";
  // The fovea's centre MB is at the best QP, a corner at the worst.
  EXPECT_LE(std::abs(d.qp_at(10, 7) - 11), 1);
  EXPECT_LE(std::abs(d.qp_at(0, 0) - 51), 1);
}

TEST(Encoder, QpMapAlsoHoldsWithMultipleThreadsAndOnLaterFrames) {
  EncoderConfig c = small_config(51);
  c.threads = 2;
  c.intra_refresh = false;
  c.keyframe_interval = 4;
  foveation::QpMapParams p;
  foveation::QpMap map = foveation::qp_map(c.width, c.height, {{0, 0, 200, 160}}, p);
  auto enc = H264Encoder::create(c);
  ASSERT_TRUE(enc.ok());
  auto dec = H264Decoder::create();
  std::vector<DecodedFrame> pics;
  for (int i = 0; i < 5; ++i) {
    auto f = enc->encode(RgbaView::of(frame(c.width, c.height, i)), &map);
    ASSERT_TRUE(f.ok());
    auto got = dec->decode(f->data.data(), f->data.size()).value();
    for (auto& g : got) pics.push_back(std::move(g));
  }
  auto tail = dec->flush().value();
  for (auto& g : tail) pics.push_back(std::move(g));
  ASSERT_EQ(pics.size(), 5u);
  ASSERT_EQ(pics[4].picture_type, 'I');  // keyint 4: frame 4 is the next IDR
  for (std::size_t i = 0; i < map.qp.size(); ++i) EXPECT_LE(std::abs(pics[4].mb_qp[i] - map.qp[i]), 1) << i;
}

// x264's ultrafast preset turns CABAC off; every other preset keeps it. EncoderConfig::entropy
// overrides either way (CABAC unless told otherwise), and the PPS says what the slices use.
TEST(Encoder, EntropySettingReachesThePps) {
  {
    EncoderConfig c = small_config(31);  // the default entropy with the default (ultrafast) preset
    ASSERT_EQ(c.preset, "ultrafast");
    EXPECT_TRUE(uses_cabac(c));
    auto f = H264Encoder::create(c).value().encode(RgbaView::of(frame(c.width, c.height, 0)));
    ASSERT_TRUE(f.ok());
    EXPECT_EQ(pps_entropy_coding_mode_flag(*f), 1) << "the default is CABAC, whatever ultrafast says";
  }
  struct Case {
    const char* preset;
    Entropy entropy;
    int cabac;
  };
  for (const Case& k : {Case{"ultrafast", Entropy::preset, 0}, Case{"ultrafast", Entropy::cavlc, 0}, Case{"ultrafast", Entropy::cabac, 1},
                        Case{"veryfast", Entropy::preset, 1}, Case{"veryfast", Entropy::cavlc, 0}}) {
    EncoderConfig c = small_config(31);
    c.preset = k.preset;
    c.entropy = k.entropy;
    EXPECT_EQ(uses_cabac(c), k.cabac == 1) << k.preset << " " << to_string(k.entropy);
    auto enc = H264Encoder::create(c);
    ASSERT_TRUE(enc.ok()) << enc.error().message;
    auto f = enc->encode(RgbaView::of(frame(c.width, c.height, 0)));
    ASSERT_TRUE(f.ok());
    EXPECT_EQ(pps_entropy_coding_mode_flag(*f), k.cabac) << k.preset << " " << to_string(k.entropy);
    EXPECT_EQ(decode_whole(f->data).size(), 1u);
  }
}

// The point of CABAC for a foveated map (docs/ENCODER.md "Entropy coding"): the coarse periphery's
// P_Skip and flat intra macroblocks cost a fraction of a bit instead of CAVLC's whole-bit codes.
// The same ultrafast analysis codes the same pictures, so the decoded frames and QPs are equal.
TEST(Encoder, CabacCodesTheSameFoveatedPicturesInFewerBits) {
  foveation::QpMap map = foveation::qp_map(320, 240, {{100, 60, 220, 180}}, foveation::QpMapParams{});
  std::vector<DecodedFrame> pics[2];
  double bits[2][4] = {};
  for (int e = 0; e < 2; ++e) {
    EncoderConfig c = small_config(51);
    c.entropy = e ? Entropy::cabac : Entropy::cavlc;
    c.slice_max_size = 0;  // one slice each: datagram-sized slices would end at other macroblocks
    auto enc = H264Encoder::create(c);
    ASSERT_TRUE(enc.ok());
    auto dec = H264Decoder::create();
    for (int i = 0; i < 4; ++i) {
      auto f = enc->encode(RgbaView::of(frame(c.width, c.height, i)), &map);
      ASSERT_TRUE(f.ok());
      bits[e][i] = static_cast<double>(f->bits());
      auto got = dec->decode(f->data.data(), f->data.size()).value();
      ASSERT_EQ(got.size(), 1u);
      pics[e].push_back(std::move(got[0]));
    }
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT(bits[1][i], bits[0][i]) << "frame " << i;
    EXPECT_EQ(pics[1][i].mb_qp, pics[0][i].mb_qp) << "frame " << i;
    const auto& a = pics[0][i].picture;
    const auto& b = pics[1][i].picture;
    EXPECT_TRUE(a.y == b.y && a.u == b.u && a.v == b.v) << "frame " << i << ": the decoded pictures differ";
  }
}

TEST(Encoder, FixedModesGiveUniformQp) {
  for (int qp : {51, 31, 11}) {
    EncoderConfig c = small_config(qp);
    DecodedFrame d = encode_decode_first(c, frame(c.width, c.height, 0), nullptr);
    ASSERT_FALSE(d.mb_qp.empty());
    for (int q : d.mb_qp) ASSERT_EQ(q, qp) << "fixed QP " << qp;
  }
}

// The server reports colour conversion as its own stage: a part of the encode's time, measured
// only for RGBA input (a YUV picture needs none).
TEST(Encoder, ColourConversionIsTimedAsPartOfTheEncode) {
  auto enc = H264Encoder::create(small_config(30));
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  const ImageRGBA8 img = frame(320, 240, 0);
  auto f = enc->encode(RgbaView::of(img));
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_GT(f->convert_ms, 0.0);
  EXPECT_LE(f->convert_ms, f->encode_ms);
  auto yuv = rgba_to_yuv420(RgbaView::of(img));
  ASSERT_TRUE(yuv.ok()) << yuv.error().message;
  auto g = enc->encode(yuv->view());
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_EQ(g->convert_ms, 0.0);
  EXPECT_GT(g->encode_ms, 0.0);
}

TEST(Encoder, SlicesFitTheDatagramAndNalsCoverTheFrame) {
  EncoderConfig c = small_config(11);  // high quality: many slices per frame
  c.slice_max_size = 600;
  auto enc = H264Encoder::create(c);
  ASSERT_TRUE(enc.ok());
  for (int i = 0; i < 3; ++i) {
    auto f = enc->encode(RgbaView::of(frame(c.width, c.height, i)));
    ASSERT_TRUE(f.ok());
    std::size_t covered = 0;
    int slices = 0;
    for (const NalUnit& u : f->nals) {
      covered += u.size;
      if (u.type == 1 || u.type == 5) {
        ++slices;
        EXPECT_LE(u.size, 600u);
      }
    }
    EXPECT_GT(slices, 1);
    EXPECT_LE(covered, f->data.size());
    EXPECT_GE(covered + 4 * f->nals.size(), f->data.size());
    EXPECT_EQ(f->idr, i == 0);
  }
}

TEST(Encoder, KeyframeRequestGivesAnIdrWithHeaders) {
  EncoderConfig c = small_config(31);
  auto enc = H264Encoder::create(c);
  ASSERT_TRUE(enc.ok());
  for (int i = 0; i < 4; ++i) {
    if (i == 3) enc->request_keyframe();
    auto f = enc->encode(RgbaView::of(frame(c.width, c.height, i)));
    ASSERT_TRUE(f.ok());
    bool sps = std::any_of(f->nals.begin(), f->nals.end(), [](const NalUnit& u) { return u.type == 7; });
    EXPECT_EQ(f->idr, i == 0 || i == 3) << i;
    EXPECT_EQ(sps, i == 0 || i == 3) << i;
  }
}

TEST(Encoder, BadConfigsGiveClearErrors) {
  EncoderConfig c = small_config(31);
  c.width = 321;
  auto e = H264Encoder::create(c);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("even"), std::string::npos);
  c = small_config(60);
  e = H264Encoder::create(c);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("base_qp"), std::string::npos);
  c = small_config(31);
  c.preset = "warpspeed";
  e = H264Encoder::create(c);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("warpspeed"), std::string::npos);

  auto enc = H264Encoder::create(small_config(31));
  ASSERT_TRUE(enc.ok());
  ImageRGBA8 wrong(160, 120);
  auto f = enc->encode(RgbaView::of(wrong));
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().message.find("160x120"), std::string::npos);
  foveation::QpMap small_map = foveation::qp_map(160, 120, {}, {});
  auto g = enc->encode(RgbaView::of(frame(320, 240, 0)), &small_map);
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.error().message.find("QP map"), std::string::npos);

  SessionConfig s;
  s.fovea.best_qp = 52;
  auto w = WallEncoder::create(WallLayout::grid(320, 240, 2, 1, 2, 1), s);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().message.find("foveal QPs"), std::string::npos);
}

TEST(WallEncoder, FoveatedMapFollowsTheRegionAcrossNodes) {
  WallLayout l = WallLayout::grid(320, 240, 2.0, 1.5, 2, 1);
  SessionConfig s;
  s.mode = Mode::foveated;
  s.fps = 30;
  s.encoder.threads = 1;
  auto w = WallEncoder::create(l, s);
  ASSERT_TRUE(w.ok()) << w.error().message;
  std::vector<foveation::PixelRect> regions = {{80, 40, 240, 200}};  // centred on the node border
  auto f = w->encode(RgbaView::of(frame(320, 240, 0)), regions);
  ASSERT_TRUE(f.ok()) << f.error().message;
  ASSERT_EQ(f->nodes.size(), 2u);
  // Expected maps from the region translated by hand into each 160 x 240 node (node 1 starts at
  // x = 160) and the foveation module's qp_map (tested with hand-derived maps in test_foveation),
  // not from the encoder's own map.
  const std::vector<foveation::PixelRect> local[2] = {{{80, 40, 240, 200}}, {{-80, 40, 80, 200}}};
  for (std::size_t k = 0; k < 2; ++k) {
    foveation::QpMap m = foveation::qp_map(160, 240, local[k], s.fovea);
    const std::vector<DecodedFrame> pics = decode_whole(f->nodes[k].data);
    ASSERT_EQ(pics.size(), 1u);
    ASSERT_EQ(pics[0].mb_qp.size(), m.qp.size());
    // A macroblock without coded residual shows the QP of the one before it (METHOD.md section
    // 7): the only excuse for a mismatch, as in QpMapReachesTheBitstream.
    int inherited = 0;
    for (std::size_t i = 0; i < m.qp.size(); ++i) {
      if (std::abs(pics[0].mb_qp[i] - m.qp[i]) <= 1) continue;
      ++inherited;
      EXPECT_TRUE(i > 0 && pics[0].mb_qp[i] == pics[0].mb_qp[i - 1])
          << "node " << k << " MB " << i << ": bitstream " << pics[0].mb_qp[i] << ", map " << int(m.qp[i]);
    }
    EXPECT_LE(inherited, static_cast<int>(m.qp.size()) / 50) << "node " << k;
    // The region centre (160, 120) is the corner of MB row 7's border macroblocks: both nodes'
    // border column holds the best QP there, the far columns (r > 1) the worst.
    const int border = k == 0 ? 9 : 0, far = k == 0 ? 0 : 9;
    EXPECT_LE(std::abs(pics[0].qp_at(border, 7) - s.fovea.best_qp), 1) << "node " << k;
    EXPECT_LE(std::abs(pics[0].qp_at(far, 7) - s.fovea.worst_qp), 1) << "node " << k;
  }
}

// gazecast-server --mode fixed --qp N: every macroblock of every node at N, not the mode's QP.
TEST(WallEncoder, FixedQpOverrideReachesEveryMacroblock) {
  WallLayout l = WallLayout::grid(320, 240, 2.0, 1.5, 2, 1);
  SessionConfig s;
  s.mode = Mode::medium;
  s.fps = 30;
  s.encoder.threads = 1;
  s.fixed_qp_override = 40;
  auto w = WallEncoder::create(l, s);
  ASSERT_TRUE(w.ok()) << w.error().message;
  auto f = w->encode(RgbaView::of(frame(320, 240, 0)), std::vector<foveation::PixelRect>{});
  ASSERT_TRUE(f.ok()) << f.error().message;
  ASSERT_EQ(f->nodes.size(), 2u);
  for (const auto& n : f->nodes) {
    const std::vector<DecodedFrame> pics = decode_whole(n.data);
    ASSERT_EQ(pics.size(), 1u);
    ASSERT_FALSE(pics[0].mb_qp.empty());
    for (int q : pics[0].mb_qp) ASSERT_EQ(q, 40);
  }
  s.fixed_qp_override = 52;
  auto bad = WallEncoder::create(l, s);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("fixed QP"), std::string::npos) << bad.error().message;
}

TEST(WallEncoder, BudgetedStaysUnderTheCapOverEveryOneSecondWindow) {
  WallLayout l = WallLayout::grid(320, 240, 2.0, 1.5, 2, 1);
  const int fps = 30, frames = 75;
  // Reference: what fixed low and high take on this sequence.
  auto run = [&](Mode m, double cap, std::vector<double>* bits, std::vector<int>* best) {
    SessionConfig s;
    s.mode = m;
    s.fps = fps;
    s.encoder.threads = 1;
    s.budget.cap_mbps = cap;
    s.budget.tile_px = 64;
    auto w = WallEncoder::create(l, s);
    ASSERT_TRUE(w.ok()) << w.error().message;
    for (int i = 0; i < frames; ++i) {
      // A user whose region moves across the wall.
      double cx = 60 + 200.0 * i / frames;
      std::vector<foveation::PixelRect> regions = {{cx - 80, 40, cx + 80, 200}};
      auto f = w->encode(RgbaView::of(frame(320, 240, i)), regions);
      ASSERT_TRUE(f.ok()) << f.error().message;
      bits->push_back(static_cast<double>(f->total_bits));
      if (best) best->push_back(f->fovea_best_qp);
    }
  };
  std::vector<double> low, high, budgeted;
  run(Mode::low, 1, &low, nullptr);
  run(Mode::high, 1, &high, nullptr);
  auto mbps = [&](const std::vector<double>& b) { return std::accumulate(b.begin(), b.end(), 0.0) / b.size() * fps / 1e6; };
  double cap = mbps(low) + 0.15 * (mbps(high) - mbps(low));
  std::vector<int> best;
  run(Mode::budgeted, cap, &budgeted, &best);
  double worst_window = 0;
  for (int end = 1; end <= frames; ++end) {
    int begin = std::max(0, end - fps);
    double sum = std::accumulate(budgeted.begin() + begin, budgeted.begin() + end, 0.0);
    worst_window = std::max(worst_window, sum / 1e6);
  }
  EXPECT_LE(worst_window, cap) << "low " << mbps(low) << " high " << mbps(high) << " Mb/s";
  // It spends the budget: clearly above fixed low.
  EXPECT_GT(mbps(budgeted), mbps(low) * 1.5) << "cap " << cap;
}


TEST(WallEncoder, RefinementLowersTheQpOfAStillPictureStepByStep) {
  WallLayout l = WallLayout::grid(160, 96, 1.0, 0.6, 1, 1);
  SessionConfig s;
  s.mode = Mode::foveated;
  s.fps = 30;
  s.encoder.threads = 1;
  s.refine = {.enabled = true, .target_qp = 31, .step = 8};
  auto w = WallEncoder::create(l, s);
  ASSERT_TRUE(w.ok()) << w.error().message;
  const std::vector<foveation::PixelRect> regions = {{0, 0, 80, 96}};
  // The foveated map (foveation::qp_map, tested by hand in test_foveation); refinement step n
  // then asks each macroblock for max(31, its QP - 8 n), never coarser than its own.
  const foveation::QpMap fov = foveation::qp_map(160, 96, regions, s.fovea);
  auto expected = [&](int n, std::size_t i) { return std::min<int>(fov.qp[i], std::max(31, fov.qp[i] - 8 * n)); };
  const ImageRGBA8 still = frame(160, 96, 0), moved = frame(160, 96, 1);
  auto dec = H264Decoder::create(DecoderOptions{.export_qp = true});
  ASSERT_TRUE(dec.ok());
  // Frames 0-3 still (steps 0, 1, 2, 3), frame 4 changed (back to the foveated map), 5 still again.
  const std::vector<const ImageRGBA8*> seq = {&still, &still, &still, &still, &moved, &moved};
  const std::vector<int> steps = {0, 1, 2, 3, 0, 1};
  for (std::size_t f = 0; f < seq.size(); ++f) {
    auto e = w->encode(RgbaView::of(*seq[f]), regions);
    ASSERT_TRUE(e.ok()) << e.error().message;
    ASSERT_EQ(e->refine_steps, std::vector<int>{steps[f]}) << "frame " << f;
    auto pics = dec->decode(e->nodes[0].data.data(), e->nodes[0].data.size()).value();
    ASSERT_EQ(pics.size(), 1u);
    int mismatched = 0;
    for (std::size_t i = 0; i < fov.qp.size(); ++i) {
      const int want = expected(steps[f], i);
      // P frames of a still picture skip many macroblocks (no residual: the QP of the one before).
      if (std::abs(pics[0].mb_qp[i] - want) > 1 && !(i > 0 && pics[0].mb_qp[i] == pics[0].mb_qp[i - 1])) ++mismatched;
    }
    EXPECT_EQ(mismatched, 0) << "frame " << f;
  }
  // After 3 steps of 8 every macroblock of the still picture is at 31 or finer.
  for (std::size_t i = 0; i < fov.qp.size(); ++i) EXPECT_LE(expected(3, i), 31);
}
