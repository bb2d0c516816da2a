// Stock ffmpeg receives node 0's live stream from nothing but the SDP file the server wrote.
#include "session.hpp"

using namespace wall_test;

TEST(Interop, StockFfmpegDecodesNodeZerosLiveStream) {
  const std::string ffmpeg = GAZECAST_FFMPEG_CLI;
  ASSERT_FALSE(ffmpeg.empty()) << "ffmpeg was not found at configure time (apt-get install ffmpeg)";
  auto dir = fresh_dir("interop");
  const int bp = back_port();
  auto server = ChildProcess::start({kBin + "/gazecast-server", "--nodes", "2", "--frames", "1200", "--base-port",
                                     std::to_string(bp + 4), "--back-port", std::to_string(bp), "--sdp-dir",
                                     dir.string(), "--periodic-idr", "--keyframe-interval", "30"},
                                    dir / "server.log");
  ASSERT_TRUE(server) << server.error().message;
  const fs::path sdp = dir / "node0.sdp";
  // Up to 10 s: a sanitized server on a loaded machine takes more than 2 s to write it.
  for (int i = 0; i < 1000 && !fs::exists(sdp); ++i) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(fs::exists(sdp)) << tail(dir / "server.log");
  const fs::path out = dir / "node0.gray";
  auto ff = ChildProcess::start({ffmpeg, "-hide_banner", "-nostdin", "-loglevel", "warning", "-protocol_whitelist",
                                 "file,udp,rtp", "-i", sdp.string(), "-frames:v", "60", "-f", "rawvideo", "-pix_fmt",
                                 "gray", "-y", out.string()},
                                dir / "ffmpeg.log");
  ASSERT_TRUE(ff) << ff.error().message;
  auto rc = ff->wait(20s);
  server->kill();
  ASSERT_TRUE(rc.has_value()) << "ffmpeg did not finish in 20 s:\n" << tail(dir / "ffmpeg.log");
  EXPECT_EQ(*rc, 0) << tail(dir / "ffmpeg.log");
  ASSERT_TRUE(fs::exists(out));
  EXPECT_EQ(fs::file_size(out), 60u * 320u * 240u) << tail(dir / "ffmpeg.log");
}
