// The back channel's defences without sockets: session keys (file mode, format errors),
// sealed messages (tag, sender, index), the replay window, and the server's rules past
// authentication (source checks, retransmission budget, key-frame interval, region sanity).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/back_channel_auth.hpp"
#include "gazecast/client/back_channel_guard.hpp"
#include "gazecast/foveation/maps.hpp"

using namespace gazecast::client;
using Bytes = std::vector<std::uint8_t>;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("gazecast-auth-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Bytes key_request(std::uint16_t node, std::uint32_t seq) {
  return encode(BackChannelMsg{KeyframeRequestMsg{node, seq, 1234, false}});
}

}  // namespace

TEST(SessionKey, SavedWithMode0600AndLoadedBack) {
  const fs::path dir = temp_dir("save");
  const SessionKey k = SessionKey::generate();
  ASSERT_TRUE(k.save(dir / "session.key"));
  struct stat st {};
  ASSERT_EQ(::stat((dir / "session.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  auto back = SessionKey::load(dir / "session.key");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->bytes, k.bytes);
  // Two keys of one generator differ (random, not a constant).
  EXPECT_NE(SessionKey::generate().bytes, k.bytes);
  // No temporary file is left beside it.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1);
  fs::remove_all(dir);
}

TEST(SessionKey, BadKeyFilesGiveOneClearMessage) {
  const fs::path dir = temp_dir("bad");
  auto write = [&](const std::string& name, const std::string& text, fs::perms mode) {
    { std::ofstream(dir / name) << text; }
    fs::permissions(dir / name, mode, fs::perm_options::replace);
    return dir / name;
  };
  const auto owner = fs::perms::owner_read | fs::perms::owner_write;
  auto missing = SessionKey::load(dir / "none.key");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("none.key"), std::string::npos);

  auto open_to_all = SessionKey::load(write("wide.key", std::string(64, 'a') + "\n", owner | fs::perms::others_read));
  ASSERT_FALSE(open_to_all);
  EXPECT_NE(open_to_all.error().message.find("mode 604"), std::string::npos) << open_to_all.error().message;

  auto short_key = SessionKey::load(write("short.key", "abcd\n", owner));
  ASSERT_FALSE(short_key);
  EXPECT_NE(short_key.error().message.find("short.key:1: expected 64 hex digits"), std::string::npos)
      << short_key.error().message;

  auto not_hex = SessionKey::load(write("nothex.key", std::string(10, 'a') + "zz" + std::string(52, 'a') + "\n", owner));
  ASSERT_FALSE(not_hex);
  EXPECT_NE(not_hex.error().message.find("character 11 is not a hex digit"), std::string::npos) << not_hex.error().message;
  fs::remove_all(dir);
}

TEST(SealedMessage, RoundTripAndEveryAlteredByteIsForged) {
  const SessionKey key = SessionKey::generate();
  MessageSealer sealer(key, 2);
  MessageOpener opener(key);
  const Bytes plain = key_request(2, 7);
  const Bytes sealed = sealer.seal(plain);
  ASSERT_EQ(sealed.size(), plain.size() + kAuthTrailerBytes);
  {
    MessageOpener fresh(key);
    auto m = fresh.open(sealed);
    ASSERT_EQ(m.result, OpenResult::accepted);
    EXPECT_EQ(m.sender, 2);
    EXPECT_EQ(Bytes(m.message.begin(), m.message.end()), plain);
    auto decoded = decode_back_channel(m.message);
    ASSERT_TRUE(decoded);
    EXPECT_EQ(std::get<KeyframeRequestMsg>(*decoded).seq, 7u);
  }
  // Flip one bit anywhere (message, sender, index or tag): forged, and nothing is accepted.
  for (std::size_t i = 0; i < sealed.size(); ++i) {
    Bytes bad = sealed;
    bad[i] ^= 0x10;
    EXPECT_EQ(opener.open(bad).result, OpenResult::forged) << "byte " << i;
  }
  // Cut short, or the plain message alone: forged.
  EXPECT_EQ(opener.open(std::span(sealed).first(sealed.size() - 1)).result, OpenResult::forged);
  EXPECT_EQ(opener.open(plain).result, OpenResult::forged);
  // Another key's tag: forged.
  MessageSealer other(SessionKey::generate(), 2);
  EXPECT_EQ(opener.open(other.seal(plain)).result, OpenResult::forged);
  EXPECT_EQ(opener.counters().accepted, 0u);
  EXPECT_EQ(opener.counters().forged, sealed.size() + 3);
}

TEST(SealedMessage, ReplaysAreDroppedReorderingWithinTheWindowIsNot) {
  const SessionKey key = SessionKey::generate();
  MessageSealer sealer(key, 0);
  MessageOpener opener(key);
  std::vector<Bytes> sent;
  for (std::uint32_t i = 0; i < 100; ++i) sent.push_back(sealer.seal(key_request(0, i)));
  // Delivered out of order inside the window (each 10 in reverse): all accepted.
  for (std::size_t block = 0; block < 100; block += 10)
    for (std::size_t i = block + 10; i-- > block;) EXPECT_EQ(opener.open(sent[i]).result, OpenResult::accepted) << i;
  // Every one again: replayed.
  for (const auto& s : sent) EXPECT_EQ(opener.open(s).result, OpenResult::replayed);
  // A message older than the window that never arrived is refused too (RFC 3711 3.3.2).
  MessageOpener late(key);
  EXPECT_EQ(late.open(sent[99]).result, OpenResult::accepted);
  EXPECT_EQ(late.open(sent[99 - kReplayWindow]).result, OpenResult::replayed);
  EXPECT_EQ(late.open(sent[99 - kReplayWindow + 1]).result, OpenResult::accepted);
  EXPECT_EQ(opener.counters().accepted, 100u);
  EXPECT_EQ(opener.counters().replayed, 100u);
}

TEST(SealedMessage, ARestartedSenderIsAheadOfItsOldIndices) {
  const SessionKey key = SessionKey::generate();
  MessageOpener opener(key);
  std::uint64_t last = 0;
  {
    MessageSealer first(key, 1);
    for (int i = 0; i < 1000; ++i) ASSERT_EQ(opener.open(first.seal(key_request(1, 0))).result, OpenResult::accepted);
    last = first.last_index();
  }
  MessageSealer restarted(key, 1);
  auto m = opener.open(restarted.seal(key_request(1, 0)));
  EXPECT_EQ(m.result, OpenResult::accepted);
  EXPECT_GT(m.index, last);
}

TEST(SealedMessage, TenThousandForgedAndReplayedMessagesObeyNone) {
  const SessionKey key = SessionKey::generate();
  MessageSealer sealer(key, 3);
  MessageOpener opener(key);
  std::mt19937 rng(17);
  std::vector<Bytes> genuine;
  for (int i = 0; i < 50; ++i) {
    genuine.push_back(sealer.seal(key_request(3, static_cast<std::uint32_t>(i))));
    ASSERT_EQ(opener.open(genuine.back()).result, OpenResult::accepted);
  }
  std::uint64_t obeyed = 0;
  for (int i = 0; i < 10000; ++i) {
    Bytes d;
    switch (i % 4) {
      case 0: d = genuine[rng() % genuine.size()]; break;  // replay
      case 1: {                                             // altered genuine message
        d = genuine[rng() % genuine.size()];
        d[rng() % d.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
        break;
      }
      case 2: {  // random bytes of a plausible length
        d.resize(20 + rng() % 300);
        for (auto& b : d) b = static_cast<std::uint8_t>(rng());
        break;
      }
      default: {  // a well-formed message with a made-up trailer (a guessed tag, a future index)
        d = key_request(3, 99);
        for (std::size_t k = 0; k < kAuthTrailerBytes; ++k) d.push_back(static_cast<std::uint8_t>(rng()));
      }
    }
    if (opener.open(d).result == OpenResult::accepted) ++obeyed;
  }
  EXPECT_EQ(obeyed, 0u);
  EXPECT_EQ(opener.counters().accepted, 50u);
  EXPECT_EQ(opener.counters().replayed + opener.counters().forged, 10000u);
  EXPECT_EQ(opener.counters().replayed, 2500u);
}

TEST(SourceRegistry, NodeMessagesOnlyFromTheNodeOrTheTracker) {
  SourceRegistry r;
  EXPECT_FALSE(r.may_speak_for_node(0, "127.0.0.1:4000"));  // nobody registered yet
  r.register_sender(0, "127.0.0.1:4000");
  r.register_sender(1, "127.0.0.1:4001");
  r.register_sender(kTrackerSender, "127.0.0.1:4100");
  EXPECT_TRUE(r.may_speak_for_node(0, "127.0.0.1:4000"));
  EXPECT_FALSE(r.may_speak_for_node(0, "127.0.0.1:4001"));  // node 1 speaking for node 0
  EXPECT_TRUE(r.may_speak_for_node(0, "127.0.0.1:4100"));   // the tracking rank may
  EXPECT_FALSE(r.may_speak_for_node(2, "127.0.0.1:4002"));
  EXPECT_TRUE(r.may_send_regions("127.0.0.1:4100"));
  EXPECT_FALSE(r.may_send_regions("127.0.0.1:4000"));
  r.register_sender(0, "127.0.0.1:5000");  // a restarted node's hello moves it
  EXPECT_FALSE(r.may_speak_for_node(0, "127.0.0.1:4000"));
  EXPECT_TRUE(r.may_speak_for_node(0, "127.0.0.1:5000"));
}

TEST(RetransmitBudget, AFloodGetsAtMostTheShareOfTheMediaPlusTheDepth) {
  RetransmitBudgetConfig c;
  c.share = 0.25;
  c.depth_bytes = 10000;
  RetransmitBudget b(c);
  std::uint64_t media = 0, resent = 0;
  for (int frame = 0; frame < 600; ++frame) {
    b.media_sent(3000);
    media += 3000;
    for (int ask = 0; ask < 50; ++ask)  // every frame, a NACK storm of 50 full datagrams
      if (b.try_spend(1240)) resent += 1240;
  }
  EXPECT_LE(static_cast<double>(resent), c.share * static_cast<double>(media) + c.depth_bytes);
  // ...and it is not starved either: nearly the whole share is used.
  EXPECT_GE(static_cast<double>(resent), c.share * static_cast<double>(media) - 1240);
  EXPECT_EQ(b.spent_bytes(), resent);
  EXPECT_EQ(b.refused(), 600u * 50u - resent / 1240);
}

TEST(KeyframeLimiter, AtMostOneIdrPerInterval) {
  KeyframeLimiter l(50'000);
  std::int64_t last_idr = -1'000'000;
  int idrs = 0;
  for (std::int64_t t = 0; t < 1'000'000; t += 1000) {  // a request every millisecond for 1 s
    if (l.allow(t, last_idr)) {
      last_idr = t;
      ++idrs;
    }
  }
  EXPECT_EQ(idrs, 20);
  EXPECT_EQ(l.refused(), 1000u - 20u);
}

TEST(RegionSanity, AbsurdRegionsAreRejectedAndTheMapSurvivesTheRest) {
  using gazecast::foveation::PixelRect;
  const double w = 960, h = 240;
  EXPECT_TRUE(check_regions({{100, 50, 200, 150}}, w, h).ok);
  EXPECT_TRUE(check_regions({{-40, -20, 60, 80}}, w, h).ok);  // over the edge: fine
  EXPECT_TRUE(check_regions({}, w, h).ok);                    // nobody looking
  const std::vector<std::pair<PixelRect, std::string>> bad = {
      {{1000, 50, 1100, 150}, "outside the wall"},
      {{100, -200, 200, -100}, "outside the wall"},
      {{0, 0, 961, 100}, "larger than the wall"},
      {{-1e30, 0, 1e30, 100}, "more than a wall size off the wall"},
      {{200, 50, 100, 150}, "empty or inverted"},
      {{100, 50, 100, 150}, "empty or inverted"},
      {{std::numeric_limits<double>::quiet_NaN(), 0, 10, 10}, "coordinate not finite"},
      {{0, 0, std::numeric_limits<double>::infinity(), 10}, "coordinate not finite"}};
  for (const auto& [r, why] : bad) {
    auto c = check_regions({{10, 10, 50, 50}, r}, w, h);
    EXPECT_FALSE(c.ok) << why;
    EXPECT_EQ(c.reason, "region 1: " + why);
  }
  // What passes the check makes a QP map (the server's next step) without trouble.
  gazecast::foveation::QpMapParams qp;
  auto map = gazecast::foveation::qp_map(320, 240, {{-40, -20, 60, 80}}, qp);
  EXPECT_EQ(map.mb_width, 20);
}

TEST(ViewerSanity, ViewersBehindOrFarOffTheWallAreRejected) {
  using gazecast::foveation::Viewer;
  const double w = 6.0, h = 2.25;
  EXPECT_TRUE(check_viewers({{{3, 1.7, 1}, {3, 1.1, 0}}}, w, h).ok);
  EXPECT_TRUE(check_viewers({{{-1, 1.7, 6}, {-0.5, 2.5, 0}}}, w, h).ok);  // standing beside it, looking just off it
  EXPECT_TRUE(check_viewers({}, w, h).ok);
  EXPECT_TRUE(check_viewers({{{0.3, 1.7, 0.6}, {0.3, 0.2, 0}}}, 0.6, 0.34).ok);  // at a monitor, eye above it
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::pair<Viewer, std::string>> bad = {
      {{{3, 1.7, 0}, {3, 1, 0}}, "eye not in front of the wall (0 < z <= 100 m)"},
      {{{3, 1.7, -1}, {3, 1, 0}}, "eye not in front of the wall (0 < z <= 100 m)"},
      {{{3, 1.7, 101}, {3, 1, 0}}, "eye not in front of the wall (0 < z <= 100 m)"},
      {{{18.5, 1.7, 2}, {3, 1, 0}}, "eye too far off the wall (more than two wall sizes or 10 m)"},
      {{{3, -10.5, 2}, {3, 1, 0}}, "eye too far off the wall (more than two wall sizes or 10 m)"},
      {{{3, 1.7, 2}, {12.5, 1, 0}}, "gaze point more than a wall size off the wall"},
      {{{3, 1.7, 2}, {3, 1, 2}}, "gaze point more than a wall size off the wall"},
      {{{3, nan, 2}, {3, 1, 0}}, "coordinate not finite"}};
  for (const auto& [v, why] : bad) {
    auto c = check_viewers({{{3, 1.7, 1}, {3, 1.1, 0}}, v}, w, h);
    EXPECT_FALSE(c.ok) << why;
    EXPECT_EQ(c.reason, "viewer 1: " + why);
  }
  // The server's gate applies it to the regions message: one bad viewer, and the whole sample
  // (regions too) is refused and counted with the regions.
  GateConfig g;
  g.insecure = true;
  g.wall_width_px = 960;
  g.wall_height_px = 360;
  g.wall_width_m = w;
  g.wall_height_m = h;
  BackChannelGate gate(g);
  FovealRegionsMsg m;
  m.seq = 1;
  m.regions = {{100, 50, 200, 150}};
  m.viewers = {{{3, 1.7, 1}, {3, 1.1, 0}}};
  EXPECT_TRUE(gate.admit(encode(BackChannelMsg{m}), "127.0.0.1:9"));
  m.seq = 2;
  m.viewers.push_back({{3, 1.7, -0.5}, {3, 1.1, 0}});
  std::string why;
  EXPECT_FALSE(gate.admit(encode(BackChannelMsg{m}), "127.0.0.1:9", &why));
  EXPECT_EQ(why, "viewer 1: eye not in front of the wall (0 < z <= 100 m)");
  EXPECT_EQ(gate.counters().accepted, 1u);
  EXPECT_EQ(gate.counters().regions_rejected, 1u);
}
