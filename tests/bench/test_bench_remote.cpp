// Integration: gazecast-bench remote at 128x128 (issue 16): the JSON contract of the issue
// (modes samples, foveated-h264, medium-h264 and their keys), the numbers sane (fractions in
// 0..1, percentiles ordered, quality finite), the ratio recomputed from its two figures, and
// the samples stream far below fixed medium H.264's bits; zstd-delta below raw.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "gazecast/common/image_quality.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int run(const std::string& args, std::string& out) {
  const std::string cmd = std::string(GAZECAST_BIN_DIR) + "/gazecast-bench " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The per-frame gaze-to-photon segments (bench_remote.cpp timeline_json): one row per shown
// frame, the segments in stamp order and adding up to the frame's latency. The wire segment may
// be a little negative (the client's thread can take the last datagram before the server's
// thread stamps its send's return); every other segment is an interval on one thread or
// between a stamp and a later one.
void expect_timeline(const json& mode) {
  const std::string name = mode["mode"].get<std::string>();
  ASSERT_TRUE(mode.contains("timeline")) << name;
  const json& t = mode["timeline"];
  ASSERT_EQ(t["frames"].size(), mode["latency_ms"]["count"].get<std::size_t>()) << name;
  static const char* kSegments[] = {"gaze_to_server_ms", "server_wait_ms", "render_ms", "encode_ms", "send_ms",
                                    "wire_ms", "client_decode_ms", "reconstruct_ms", "show_ms"};
  for (const auto& f : t["frames"]) {
    double sum = 0;
    for (const char* k : kSegments) {
      ASSERT_TRUE(f.contains(k)) << name << " frame " << f["frame"] << " lacks " << k;
      const double v = f[k].get<double>();
      sum += v;
      if (std::string(k) != "wire_ms") {
        EXPECT_GE(v, 0) << name << " frame " << f["frame"] << " " << k;
      }
    }
    EXPECT_NEAR(sum, f["latency_ms"].get<double>(), 0.011) << name << " frame " << f["frame"];
    EXPECT_GT(f["render_ms"].get<double>(), 0) << name;
    if (name == "samples") {
      EXPECT_GT(f["reconstruct_ms"].get<double>(), 0) << "the client's reconstruction is on the samples path";
    } else {
      EXPECT_EQ(f["reconstruct_ms"].get<double>(), 0) << name << ": the server reconstructs";
    }
    ASSERT_TRUE(t["median"].contains(std::string(kSegments[0])));
  }
  // The server's GPU timestamps are read in every mode (the samples mode's read -1 before).
  const json& sb = mode["server_breakdown"];
  EXPECT_GE(sb["gpu_raycast_ms"]["median"].get<double>(), 0) << name;
  EXPECT_GE(sb["gpu_frame_ms"]["median"].get<double>(), sb["gpu_raycast_ms"]["median"].get<double>()) << name;
}

}  // namespace

TEST(BenchRemote, ContractKeysAndSaneNumbersAtASmallSize) {
  const fs::path dir = fs::temp_directory_path() / ("gazecast-bench-remote-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string out;
  // x264 rows: both layouts at QP 0 everywhere (what the packing loses beyond x264's rounding),
  // and the cast-order layout with the mask following the gaze and held for 2 deg.
  // The samples mode with the lossless coder (its bits are checked against the coder table's).
  const int code = run("remote --width 128 --height 128 --diagonal-in 14 --frames 10 --quality-every 3 --samples-coder zstd-delta "
                       "--mask-cache " + (dir / "masks").string() + " --json " + (dir / "remote.json").string() +
                           " --slots 'hold=0,qp=0,worst=0;order=cast,hold=0,qp=0,worst=0;order=cast,hold=0;order=cast,hold=2;"
                           "order=levels,hold=0,qp=0,worst=0'",
                       out);
  ASSERT_EQ(code, 0) << out;
  std::ifstream in(dir / "remote.json");
  ASSERT_TRUE(in) << out;
  const json doc = json::parse(in);
  ASSERT_TRUE(doc.contains("modes"));
  ASSERT_EQ(doc["modes"].size(), 3u);
  std::map<std::string, json> by;
  for (const auto& m : doc["modes"]) by[m["mode"].get<std::string>()] = m;
  for (const char* name : {"samples", "foveated-h264", "medium-h264"}) {
    ASSERT_TRUE(by.count(name)) << name;
    const json& m = by[name];
    for (const char* key : {"avg_mbps", "max_mbps", "server_ms_median", "client_ms_median", "foveal_psnr_content_db",
                            "peripheral_ssim", "shown_fraction_loss_1", "shown_fraction_loss_5"}) {
      ASSERT_TRUE(m.contains(key)) << name << " lacks " << key;
      ASSERT_TRUE(m[key].is_number()) << name << "." << key << " = " << m[key].dump();
    }
    ASSERT_TRUE(m["latency_ms"].contains("p50") && m["latency_ms"].contains("p95"));
    const double p50 = m["latency_ms"]["p50"].get<double>(), p95 = m["latency_ms"]["p95"].get<double>();
    EXPECT_GT(p50, 0);
    EXPECT_GE(p95, p50);
    EXPECT_GT(m["avg_mbps"].get<double>(), 0);
    EXPECT_GE(m["max_mbps"].get<double>(), m["avg_mbps"].get<double>());
    EXPECT_GT(m["server_ms_median"].get<double>(), 0);
    EXPECT_GT(m["client_ms_median"].get<double>(), 0);
    const double psnr = m["foveal_psnr_content_db"].get<double>(), ssim = m["peripheral_ssim"].get<double>();
    EXPECT_GT(psnr, 10) << name;
    EXPECT_LE(psnr, 99) << name;
    EXPECT_GT(ssim, 0) << name;
    EXPECT_LE(ssim, 1) << name;
    for (const char* key : {"shown_fraction_loss_1", "shown_fraction_loss_5"}) {
      EXPECT_GE(m[key].get<double>(), 0);
      EXPECT_LE(m[key].get<double>(), 1);
    }
    EXPECT_EQ(m["shown_fraction_loss_0"].get<double>(), 1.0) << name << ": a frame was lost without loss";
    expect_timeline(m);
  }
  // Samples: lossless, so at least the foveal quality of the coded pixels; frames shown at 5% loss.
  const double s = by["samples"]["avg_mbps"].get<double>(), med = by["medium-h264"]["avg_mbps"].get<double>();
  EXPECT_NEAR(doc["ratios"]["samples_bits_over_medium-h264"].get<double>(), s / med, 1e-9 * s / med);
  EXPECT_GE(by["samples"]["foveal_psnr_content_db"].get<double>(), by["foveated-h264"]["foveal_psnr_content_db"].get<double>());
  // 9 of this run's 10 frames: a check of the loss path on a short run, not the issue's 95%
  // target, which the 1024^2 benchmark (100%) and test_remote_cli (>= 95% through gazecast-relay)
  // measure on longer sessions.
  EXPECT_GE(by["samples"]["shown_fraction_loss_5"].get<double>(), 0.9);
  // Coders: raw, zstd-delta, x264-packed, the five x264 rows asked for; zstd-delta is smaller
  // than raw and as exact.
  ASSERT_EQ(doc["coders"].size(), 8u);
  const json& raw = doc["coders"][0];
  const json& zstd = doc["coders"][1];
  EXPECT_EQ(raw["coder"], "raw");
  EXPECT_EQ(zstd["coder"], "zstd-delta");
  EXPECT_LT(zstd["avg_mbps"].get<double>(), raw["avg_mbps"].get<double>());
  EXPECT_EQ(zstd["foveal_psnr_content_db"], raw["foveal_psnr_content_db"]);
  // The session's wire bytes are those of the same frames coded offline (payloads plus 40 bytes
  // of RTP header and extensions per datagram), counted on the other side of the socket code.
  EXPECT_NEAR(zstd["avg_mbps"].get<double>(), s, 0.02 * s);
  // x264 at QP 0 in both layouts: the client reconstructs what the lossless coder gives, within
  // the Y/Cb/Cr rounding (a ray unpacked from another ray's slot would cost far more than 1 dB).
  const double exact = zstd["foveal_psnr_content_db"].get<double>();
  // Since 970c5a5 the fovea's rays step as the dense render does, so the lossless coder's foveal
  // pictures can equal the reference (99 dB, the metric's cap for identical pixels): then the
  // Y/Cb/Cr rounding alone sets the QP-0 rows' PSNR (about 55 dB for the 4:4:4 planes, 45 for
  // the 4:2:0 level picture), and 40 dB still fails a ray unpacked from another ray's slot.
  // Since session 12 the fovea's rays from 1 deg stop at 0.98 (FoveatedOptions::
  // mid_termination_alpha), so the lossless pictures are not exact there (44.3 dB on this run):
  // the QP-0 rows then carry the lossless pictures' error and the rounding's, which add as
  // squared errors, so the bound is that error plus what 40 dB allows the rounding (38.6 dB
  // here; the level picture gave 39.4), or exact - 1 where that is lower (rounding negligible
  // beside a far lower lossless PSNR). At the cap it is 40 dB as before.
  const double lossless_and_rounding = -10.0 * std::log10(std::pow(10.0, -exact / 10.0) + std::pow(10.0, -4.0));
  const double bound = exact >= gazecast::quality::kPsnrCapDb ? 40.0 : std::min(exact - 1.0, lossless_and_rounding);
  // The level packing too (its foveal rays are in 1x1 cells; PSNR is luma's, which 4:2:0 keeps).
  for (int i : {3, 4, 7}) {
    const json& c = doc["coders"][i];
    EXPECT_EQ(c["best_qp"], 0) << c.dump();
    EXPECT_GE(c["foveal_psnr_content_db"].get<double>(), bound) << c["coder"];
    // Against the same casts reconstructed losslessly (whatever they lose against the dense
    // reference): the rounding alone, so 40 dB as at exact pictures, which a ray unpacked from
    // another ray's slot fails.
    EXPECT_GE(c["foveal_psnr_vs_lossless_db"].get<double>(), 40.0) << c["coder"];
    EXPECT_EQ(c["idr_frames"], 1) << c["coder"] << ": P-frames after the first";
  }
  EXPECT_EQ(doc["coders"][3]["coder"].get<std::string>().rfind("x264-slots", 0), 0u);
  EXPECT_EQ(doc["coders"][4]["coder"].get<std::string>().rfind("x264-cast", 0), 0u);
  const json& levels = doc["coders"][7];
  EXPECT_EQ(levels["coder"].get<std::string>().rfind("x264-levels", 0), 0u);
  ASSERT_GE(levels["level_windows"].size(), 1u) << levels.dump();
  EXPECT_EQ(levels["level_windows"][0]["level"], 0) << "the fovea's rays in 1x1 cells: " << levels.dump();
  // The held mask moves at most as often as the one following the gaze, and at least once
  // (the first frame places it).
  const int follow = doc["coders"][5]["mask_offset_changes"].get<int>(), held = doc["coders"][6]["mask_offset_changes"].get<int>();
  EXPECT_GE(held, 1);
  EXPECT_LE(held, follow);
  EXPECT_EQ(doc["coders"][6]["hold_deg"].get<double>(), 2.0);
  fs::remove_all(dir);
}

// The session's default coder over the wire: x264 on the level-packed picture, through real UDP
// with 1% and 5% loss and NACK; far fewer bits than the lossless coder's at this size (which
// the test above measures at 1.8 Mb/s), every frame shown without loss.
TEST(BenchRemote, SamplesOverX264LevelsThroughLossyUdp) {
  const fs::path dir = fs::temp_directory_path() / ("gazecast-bench-remote-x264-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string out;
  const int code = run("remote --width 128 --height 128 --diagonal-in 14 --frames 10 --quality-every 3 --modes samples "
                       "--no-coders --mask-cache " + (dir / "masks").string() + " --json " + (dir / "remote.json").string(),
                       out);
  ASSERT_EQ(code, 0) << out;
  std::ifstream in(dir / "remote.json");
  ASSERT_TRUE(in) << out;
  const json doc = json::parse(in);
  EXPECT_EQ(doc["config"]["samples_coder"], "x264-levels");
  ASSERT_EQ(doc["modes"].size(), 1u);
  const json& m = doc["modes"][0];
  EXPECT_EQ(m["shown_fraction_loss_0"].get<double>(), 1.0);
  EXPECT_EQ(m["client_counters_loss_0"]["damaged_frames"].get<int>(), 0) << m.dump();
  EXPECT_GT(m["avg_mbps"].get<double>(), 0);
  EXPECT_LT(m["avg_mbps"].get<double>(), 1.0) << "x264-levels should code far below zstd-delta's 1.8 Mb/s";
  EXPECT_GT(m["foveal_psnr_content_db"].get<double>(), 15);
  EXPECT_GE(m["shown_fraction_loss_5"].get<double>(), 0.9) << m.dump();
  expect_timeline(m);
  EXPECT_EQ(doc["config"]["warm_up"], 2);
  fs::remove_all(dir);
}

TEST(BenchRemote, ABadSlotsRowIsRefusedAtOnceNamingTheKey) {
  std::string out;
  const int code = run("remote --frames 2 --json /dev/null --slots 'hold=1;blur=3'", out);
  EXPECT_NE(code, 0) << out;
  EXPECT_NE(out.find("unknown key 'blur'"), std::string::npos) << out;
  EXPECT_EQ(out.find("dense reference"), std::string::npos) << "refused only after the slow part: " << out;
}

// The clean runs' rounds (bench_remote.cpp RemoteConfig::rounds): round r runs the modes in the
// order rotated by r, each timed session after an untimed lead-in of its mode; latency, the
// timeline and bits pool the rounds' frames, and each round's own figures are listed.
TEST(BenchRemote, RoundsRotateTheModeOrderAndPoolTheirFrames) {
  const fs::path dir = fs::temp_directory_path() / ("gazecast-bench-remote-rounds-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string out;
  const int code = run("remote --width 128 --height 128 --diagonal-in 14 --frames 6 --quality-every 0 --modes samples,foveated-h264 "
                       "--rounds 2 --lead-in 2 --losses 0.05 --no-coders --mask-cache " + (dir / "masks").string() +
                           " --json " + (dir / "remote.json").string(),
                       out);
  ASSERT_EQ(code, 0) << out;
  std::ifstream in(dir / "remote.json");
  ASSERT_TRUE(in) << out;
  const json doc = json::parse(in);
  EXPECT_EQ(doc["config"]["rounds"], 2);
  EXPECT_EQ(doc["config"]["lead_in"], 2);
  EXPECT_EQ(doc["config"]["mode_order_by_round"], json::parse(R"([["samples","foveated-h264"],["foveated-h264","samples"]])"));
  ASSERT_EQ(doc["modes"].size(), 2u);
  for (const auto& m : doc["modes"]) {
    const std::string name = m["mode"].get<std::string>();
    // The lead-in's frames are not counted: two rounds of six.
    EXPECT_EQ(m["latency_ms"]["count"].get<int>(), 12) << name;
    EXPECT_EQ(m["frames_timed"].get<int>(), 12) << name;
    expect_timeline(m);
    ASSERT_EQ(m["rounds"].size(), 2u) << name;
    const int first = name == "samples" ? 0 : 1;
    double mbps = 0;
    for (int r = 0; r < 2; ++r) {
      const json& rr = m["rounds"][r];
      EXPECT_EQ(rr["position"].get<int>(), r == 0 ? first : 1 - first) << name << " round " << r;
      EXPECT_EQ(rr["count"].get<int>(), 6) << name << " round " << r;
      EXPECT_LE(rr["p95"].get<double>(), m["latency_ms"]["max"].get<double>()) << name;
      mbps += rr["avg_mbps"].get<double>() / 2;
      int in_round = 0;
      for (const auto& f : m["timeline"]["frames"]) in_round += f["round"].get<int>() == r ? 1 : 0;
      EXPECT_EQ(in_round, 6) << name << " round " << r;
    }
    // Same frames, same coders, no loss: both rounds send the same bytes, and the pooled mean is theirs.
    EXPECT_EQ(m["rounds"][0]["avg_mbps"], m["rounds"][1]["avg_mbps"]) << name;
    EXPECT_NEAR(m["avg_mbps"].get<double>(), mbps, 1e-9 * mbps) << name;
  }
  const json& by_round = doc["ratios"]["samples_minus_foveated-h264_latency_p95_ms_by_round"];
  ASSERT_EQ(by_round.size(), 2u);
  for (int r = 0; r < 2; ++r)
    EXPECT_NEAR(by_round[r].get<double>(),
                doc["modes"][0]["rounds"][r]["p95"].get<double>() - doc["modes"][1]["rounds"][r]["p95"].get<double>(), 1e-9);
  fs::remove_all(dir);
}
