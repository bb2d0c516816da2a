// The remote session as real processes on loopback (issue 16): gazecast-server --remote renders
// a small volume for gazecast-client's gaze and sends the samples; the headless client
// reconstructs and saves every shown frame. Also through gazecast-relay at 5% loss (NACK
// repairs, missing rays from the previous picture: >= 95% of the frames shown), and a client
// holding another mask stops with one clear error.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "gazecast/client/process.hpp"
#include "gazecast/client/remote.hpp"
#include "gazecast/foveation/geometry.hpp"
#include "gazecast/stippling/mask.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace fs = std::filesystem;
using gazecast::client::ChildProcess;

namespace {

const fs::path kBin = GAZECAST_BIN_DIR;

fs::path test_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("gazecast_remote_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A 128x128 mask on the stippling tests' small display, saved as a file.
fs::path make_mask(const fs::path& dir, std::uint64_t seed) {
  gazecast::stippling::StippleConfig c;
  c.screen_width = 128;
  c.screen_height = 128;
  c.display = gazecast::foveation::Display::from_diagonal(256, 256, 28.0, 0.60);
  c.seed = seed;
  c.progress = false;
  c.threads = 2;
  auto built = gazecast::stippling::build_sampling_mask(c);
  EXPECT_TRUE(built);
  const fs::path p = dir / ("mask" + std::to_string(seed) + ".mask");
  EXPECT_TRUE(gazecast::stippling::save_sampling_mask(p, built->mask));
  return p;
}

int free_port() {
  auto s = gazecast::client::UdpSocket::bind("127.0.0.1", 0);
  return s ? s->port() : 0;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(read_text(p)); }

// No frame limit: a gaze the client sent again while it waited for the server to come up may be
// served too. The server stops once the client has gone quiet for a while (long enough for a
// client's first reconstruction, shader compiles included, on a loaded machine).
std::vector<std::string> server_cmd(const fs::path& mask, int port, const fs::path& report, const std::string& send_to = "") {
  std::vector<std::string> v = {(kBin / "gazecast-server").string(), "--remote", "--volume", "synthetic:mandelbulb:48",
                                "--mask", mask.string(), "--port", std::to_string(port), "--idle-exit-s", "10",
                                "--orbit-deg-per-frame", "1", "--report", report.string()};
  if (!send_to.empty()) v.insert(v.end(), {"--send-to", send_to});
  return v;
}

std::vector<std::string> client_cmd(const fs::path& mask, int server_port, int frames, const fs::path& dir, int port = 0) {
  return {(kBin / "gazecast-client").string(), "--server", "127.0.0.1:" + std::to_string(server_port), "--mask",
          mask.string(), "--gaze", "simulate", "--headless", "--frames", std::to_string(frames), "--save-frames",
          (dir / "frames").string(), "--port", std::to_string(port), "--timeout-s", "20", "--report",
          (dir / "client.json").string()};
}

std::size_t pngs_in(const fs::path& d) {
  std::size_t n = 0;
  if (!fs::exists(d)) return 0;
  for (const auto& e : fs::directory_iterator(d)) n += e.path().extension() == ".png" ? 1 : 0;
  return n;
}

}  // namespace

TEST(remote_cli, ServerAndHeadlessClientShowEveryFrame) {
  const fs::path dir = test_dir("clean");
  const fs::path mask = make_mask(dir, 3);
  const int port = free_port();
  constexpr int kFrames = 12;
  auto server = ChildProcess::start(server_cmd(mask, port, dir / "server.json"), dir / "server.log");
  ASSERT_TRUE(server) << server.error().message;
  auto client = ChildProcess::start(client_cmd(mask, port, kFrames, dir), dir / "client.log");
  ASSERT_TRUE(client) << client.error().message;
  auto rc = client->wait(std::chrono::seconds(90));
  ASSERT_TRUE(rc.has_value()) << "client hung; log:\n" << read_text(dir / "client.log");
  EXPECT_EQ(*rc, 0) << read_text(dir / "client.log");
  auto src = server->wait(std::chrono::seconds(30));
  ASSERT_TRUE(src.has_value()) << read_text(dir / "server.log");
  EXPECT_EQ(*src, 0) << read_text(dir / "server.log");
  auto c = read_json(dir / "client.json");
  EXPECT_EQ(c["frames_shown"].get<int>(), kFrames);
  EXPECT_EQ(c["frames_complete"].get<int>(), kFrames);
  EXPECT_EQ(pngs_in(dir / "frames"), static_cast<std::size_t>(kFrames));
  auto s = read_json(dir / "server.json");
  EXPECT_GE(s["frames"].get<int>(), kFrames);
  EXPECT_EQ(s["mask_mismatches"].get<int>(), 0);
  EXPECT_GT(s["bytes_per_frame"]["min"].get<double>(), 0);
  // The default coder is x264 on the level-packed picture; nothing lost, nothing damaged.
  EXPECT_EQ(s["coder"], "x264-levels");
  EXPECT_EQ(c["frames_damaged"].get<int>(), 0);
  EXPECT_EQ(s["keyframe_requests"].get<int>(), 0);
  fs::remove_all(dir);
}

TEST(remote_cli, FivePercentLossThroughTheRelayStillShowsTheFrames) {
  const fs::path dir = test_dir("loss");
  const fs::path mask = make_mask(dir, 3);
  const int port = free_port(), relay_port = free_port(), client_port = free_port();
  ASSERT_TRUE(port && relay_port && client_port);
  constexpr int kFrames = 40;
  auto relay = ChildProcess::start({(kBin / "gazecast-relay").string(), "--listen-base", std::to_string(relay_port),
                                    "--forward-base", std::to_string(client_port), "--drop", "0.05", "--seed", "5",
                                    "--idle-exit-ms", "30000", "--json", (dir / "relay.json").string()},
                                   dir / "relay.log");
  ASSERT_TRUE(relay);
  auto server = ChildProcess::start(
      server_cmd(mask, port, dir / "server.json", "127.0.0.1:" + std::to_string(relay_port)), dir / "server.log");
  ASSERT_TRUE(server);
  auto client = ChildProcess::start(client_cmd(mask, port, kFrames, dir, client_port), dir / "client.log");
  ASSERT_TRUE(client);
  auto rc = client->wait(std::chrono::seconds(120));
  ASSERT_TRUE(rc.has_value()) << read_text(dir / "client.log");
  EXPECT_EQ(*rc, 0) << read_text(dir / "client.log");
  ASSERT_TRUE(server->wait(std::chrono::seconds(30)).has_value());
  relay->terminate();
  auto c = read_json(dir / "client.json");
  const int shown = c["frames_shown"].get<int>();
  EXPECT_GE(shown, kFrames * 95 / 100) << read_text(dir / "client.log");
  EXPECT_EQ(static_cast<int>(pngs_in(dir / "frames")), shown);
  auto r = read_json(dir / "relay.json");
  const auto dropped = r["counters"].contains("dropped_random") ? r["counters"]["dropped_random"].get<int>() : -1;
  EXPECT_GT(dropped, 0) << "the relay dropped nothing: " << r.dump();
  EXPECT_GT(c["nack_requests"].get<int>(), 0) << "lost datagrams were not asked for again";
  auto s = read_json(dir / "server.json");
  EXPECT_GT(s["retransmitted"].get<int>(), 0);
  fs::remove_all(dir);
}

TEST(remote_cli, AClientWithAnotherMaskGetsOneClearError) {
  const fs::path dir = test_dir("mask");
  const fs::path mask_a = make_mask(dir, 3), mask_b = make_mask(dir, 4);
  const int port = free_port();
  auto server = ChildProcess::start(server_cmd(mask_a, port, dir / "server.json"), dir / "server.log");
  ASSERT_TRUE(server);
  auto client = ChildProcess::start(client_cmd(mask_b, port, 5, dir), dir / "client.log");
  ASSERT_TRUE(client);
  auto rc = client->wait(std::chrono::seconds(60));
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 1);
  const std::string log = read_text(dir / "client.log");
  EXPECT_NE(log.find("the server's sampling mask (hash "), std::string::npos) << log;
  EXPECT_NE(log.find("is not this client's --mask file"), std::string::npos) << log;
  EXPECT_EQ(pngs_in(dir / "frames"), 0u);
  server->terminate();
  const std::string slog = read_text(dir / "server.log");
  EXPECT_NE(slog.find("rendering nothing for it"), std::string::npos) << slog;
  fs::remove_all(dir);
}
