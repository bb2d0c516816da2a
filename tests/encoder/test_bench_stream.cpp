// gazecast-bench stream as the checks call it (label integration), on tiny walls: the rendered
// volume content path (renderer readback on whatever Vulkan device there is, lavapipe included)
// and the default synthetic content, each reporting which content it used, the contract's
// fields per mode, and DIR/<mode>/node<k>.264.
#include <gtest/gtest.h>

#include "gazecast_test/cli.hpp"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace {

using gazecast::test::CommandResult;

CommandResult run(const std::string& args) {
  return gazecast::test::run_command(std::string(GAZECAST_BIN_DIR) + "/gazecast-bench --log-level warn stream " + args);
}

fs::path temp_dir(const std::string& name) { return gazecast::test::scratch_dir("gazecast-bench-stream", name); }

// A 256x96 wall of two 128x96 nodes, the thesis wall's physical size.
fs::path tiny_layout(const fs::path& dir) {
  fs::path p = dir / "wall.json";
  std::ofstream(p) << R"({"width": 256, "height": 96, "width_m": 6.0, "height_m": 2.25, "columns": 2, "rows": 1})";
  return p;
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

void expect_contract(const nlohmann::json& j, const fs::path& dump, const std::vector<std::string>& modes) {
  ASSERT_TRUE(j.contains("wall"));
  EXPECT_EQ(j["wall"]["nodes"], 2);
  EXPECT_EQ(j["wall"]["width"], 256);
  EXPECT_EQ(j["wall"]["height"], 96);
  ASSERT_EQ(j["modes"].size(), modes.size());
  for (std::size_t m = 0; m < modes.size(); ++m) {
    const auto& e = j["modes"][m];
    EXPECT_EQ(e["mode"], modes[m]);
    for (const char* key : {"avg_mbps", "max_mbps", "encode_ms_median"}) {
      ASSERT_TRUE(e[key].is_number()) << modes[m] << " " << key;
      EXPECT_GT(e[key].get<double>(), 0) << modes[m] << " " << key;
    }
    for (const char* key : {"foveal_psnr_db", "peripheral_psnr_db"}) EXPECT_TRUE(e.contains(key)) << key;
    for (int k = 0; k < 2; ++k) {
      fs::path f = dump / modes[m] / ("node" + std::to_string(k) + ".264");
      ASSERT_TRUE(fs::exists(f)) << f;
      EXPECT_GT(fs::file_size(f), 0u) << f;
    }
  }
}

TEST(BenchStream, RenderedVolumeContent) {
  fs::path d = temp_dir("volume");
  fs::path json = d / "stream.json", dump = d / "dump";
  CommandResult r = run("--wall " + tiny_layout(d).string() +
              " --content volume --content-volume synthetic:sphere:32 --frames 4 --volume-frames 3"
              " --modes low,foveated --speed-frames 0 --json " + json.string() + " --dump " + dump.string());
  ASSERT_EQ(r.code, 0) << r.output;
  nlohmann::json j = read_json(json);
  expect_contract(j, dump, {"low", "foveated"});
  ASSERT_TRUE(j.contains("content"));
  EXPECT_EQ(j["content"]["kind"], "volume");
  EXPECT_EQ(j["content"]["volume"], "synthetic:sphere:32");
  EXPECT_EQ(j["content"]["distinct_frames"], 3);
  EXPECT_EQ(j["content"]["dims"], nlohmann::json::array({32, 32, 32}));
  EXPECT_TRUE(j["content"]["vulkan_device"].is_string());
  fs::remove_all(d);
}

TEST(BenchStream, SyntheticContentIsTheDefault) {
  fs::path d = temp_dir("synthetic");
  fs::path json = d / "stream.json", dump = d / "dump";
  CommandResult r = run("--wall " + tiny_layout(d).string() + " --frames 2 --modes medium --speed-frames 0 --json " +
              json.string() + " --dump " + dump.string());
  ASSERT_EQ(r.code, 0) << r.output;
  nlohmann::json j = read_json(json);
  expect_contract(j, dump, {"medium"});
  EXPECT_EQ(j["content"]["kind"], "synthetic");
  fs::remove_all(d);
}

// The PPS's entropy_coding_mode_flag of a dumped stream. x264 writes one PPS with
// pic_parameter_set_id = seq_parameter_set_id = 0: ue(v) "1", "1", then the flag (H.264 7.3.2.2).
int dumped_entropy_flag(const fs::path& stream) {
  std::ifstream in(stream, std::ios::binary);
  const std::string b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = b.find(std::string("\0\0\1\x68", 4));
  if (at == std::string::npos || at + 4 >= b.size()) return -1;
  const auto first = static_cast<unsigned char>(b[at + 4]);
  if ((first & 0xC0) != 0xC0) return -2;  // ids other than 0: not the layout read here
  return (first >> 5) & 1;
}

TEST(BenchStream, CabacSwitchReachesEveryStream) {
  for (const char* cabac : {"on", "off"}) {
    fs::path d = temp_dir(std::string("cabac-") + cabac);
    fs::path json = d / "stream.json", dump = d / "dump";
    CommandResult r = run("--wall " + tiny_layout(d).string() + " --frames 2 --modes low,foveated-acuity --cabac " + cabac +
                          " --speed-frames 0 --json " + json.string() + " --dump " + dump.string());
    ASSERT_EQ(r.code, 0) << r.output;
    nlohmann::json j = read_json(json);
    expect_contract(j, dump, {"low", "foveated-acuity"});
    EXPECT_EQ(j["config"]["cabac"], std::string(cabac) == "on");
    for (const char* mode : {"low", "foveated-acuity"}) {
      EXPECT_TRUE(j["modes"][mode == std::string("low") ? 0 : 1]["decode_ms_per_node"]["median"].is_number()) << mode;
      for (int k = 0; k < 2; ++k)
        EXPECT_EQ(dumped_entropy_flag(dump / mode / ("node" + std::to_string(k) + ".264")), std::string(cabac) == "on" ? 1 : 0)
            << cabac << " " << mode << " node " << k;
    }
    fs::remove_all(d);
  }
  CommandResult bad = run("--wall thesis --cabac maybe --frames 1 --speed-frames 0 --json /dev/null");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("--cabac"), std::string::npos) << bad.output;
}

// --x264-params reaches every encoder, --acuity-x264-params only the foveated-acuity rows' (seen in
// the dumped streams' PPS: cabac=0 given last overrides the default CABAC); a bad option fails.
TEST(BenchStream, X264ParamsReachTheirRows) {
  fs::path d = temp_dir("x264-params");
  fs::path json = d / "stream.json", dump = d / "dump";
  CommandResult r = run("--wall " + tiny_layout(d).string() + " --frames 2 --modes low,foveated-acuity --acuity-x264-params cabac=0" +
                        " --speed-frames 0 --json " + json.string() + " --dump " + dump.string());
  ASSERT_EQ(r.code, 0) << r.output;
  nlohmann::json j = read_json(json);
  EXPECT_EQ(j["config"]["acuity_x264_params"], "cabac=0");
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(dumped_entropy_flag(dump / "low" / ("node" + std::to_string(k) + ".264")), 1) << k;
    EXPECT_EQ(dumped_entropy_flag(dump / "foveated-acuity" / ("node" + std::to_string(k) + ".264")), 0) << k;
  }
  fs::remove_all(dump);
  r = run("--wall " + tiny_layout(d).string() + " --frames 2 --modes low,foveated-acuity --x264-params cabac=0" +
          " --speed-frames 0 --json " + json.string() + " --dump " + dump.string());
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* mode : {"low", "foveated-acuity"})
    EXPECT_EQ(dumped_entropy_flag(dump / mode / "node0.264"), 0) << mode;
  CommandResult bad = run("--wall " + tiny_layout(d).string() + " --frames 1 --modes low --x264-params no-such-knob=1 --speed-frames 0 --json " +
                          json.string());
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("no-such-knob"), std::string::npos) << bad.output;
  fs::remove_all(d);
}

TEST(BenchStream, StillScenarioWithAcuityMapsAndRefinement) {
  fs::path d = temp_dir("still");
  fs::path json = d / "stream.json", csv = d / "stream.csv", dump = d / "dump";
  // 10 fps: the camera stops at frame 2 for 8 frames (0.8 s); 2 s after the stop reach past the end.
  CommandResult r = run("--wall " + tiny_layout(d).string() +
                        " --scenario still --refine --fps 10 --frames 12 --still-at 0.2 --still-for 0.8"
                        " --modes low,medium,foveated,foveated-acuity --speed-frames 0 --json " + json.string() +
                        " --csv " + csv.string() + " --dump " + dump.string());
  ASSERT_EQ(r.code, 0) << r.output;
  nlohmann::json j = read_json(json);
  expect_contract(j, dump, {"low", "medium", "foveated", "foveated-acuity"});
  EXPECT_EQ(j["scenario"]["name"], "still");
  // Bits per frame and mode from the CSV, to recompute the refinement's bit ratio to fixed low.
  std::map<std::string, std::vector<double>> bits;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::stringstream row(line);
    std::string frame, t, mode, b;
    std::getline(row, frame, ',');
    std::getline(row, t, ',');
    std::getline(row, mode, ',');
    std::getline(row, b, ',');
    bits[mode].push_back(std::stod(b));
  }
  ASSERT_EQ(bits["low"].size(), 12u);
  double low = 0;
  for (int i = 2; i < 10; ++i) low += bits["low"][static_cast<std::size_t>(i)];
  for (const auto& m : j["modes"]) {
    const std::string name = m["mode"];
    for (const char* key : {"viewer_foveal_psnr_db", "viewer_fwqi", "refine_bits_ratio_to_low", "refine_max_psnr_jump_db"})
      EXPECT_TRUE(m[key].is_number()) << name << " " << key;
    EXPECT_TRUE(m.contains("refine_seconds_to_medium")) << name;
    double own = 0;
    for (int i = 2; i < 10; ++i) own += bits[name][static_cast<std::size_t>(i)];
    EXPECT_NEAR(m["refine_bits_ratio_to_low"].get<double>(), own / low, 1e-9 * own / low) << name;
    // Without frame 0 (every node's IDR): the mean of frames 1..11, and the best 1-s (10-frame)
    // window among frames 1..11.
    const auto& fb = bits[name];
    double after = 0, best = 0;
    for (std::size_t i = 1; i < fb.size(); ++i) after += fb[i];
    for (std::size_t i = 1; i + 10 <= fb.size(); ++i) {
      double w = 0;
      for (std::size_t k = i; k < i + 10; ++k) w += fb[k];
      best = std::max(best, w);
    }
    EXPECT_NEAR(m["avg_mbps_after_first_frame"].get<double>(), after / 11 * 10 / 1e6, 1e-9 * after) << name;
    EXPECT_NEAR(m["max_mbps_after_first_frame"].get<double>(), best / 1e6, 1e-9 * best) << name;
    EXPECT_LT(m["avg_mbps_after_first_frame"].get<double>(), m["avg_mbps"].get<double>()) << name;
    EXPECT_GE(m["viewer_fwqi"].get<double>(), -1.0);
    EXPECT_LE(m["viewer_fwqi"].get<double>(), 1.0);
  }
  EXPECT_EQ(j["modes"][1]["refine_seconds_to_medium"], 0.0);  // medium against itself
  EXPECT_EQ(j["modes"][3]["regions"], "acuity");
  EXPECT_TRUE(j["modes"][3]["refine"].is_object());
  EXPECT_TRUE(j["targets"].contains("acuity_over_thesis_bits"));
  fs::remove_all(d);
}

TEST(BenchStream, WalkAwayWithOneFoveatedRow) {
  fs::path d = temp_dir("walkaway");
  fs::path json = d / "stream.json", dump = d / "dump";
  CommandResult r = run("--wall " + tiny_layout(d).string() + " --scenario walk-away --regions acuity --frames 3"
                        " --modes low,foveated,foveated-acuity --speed-frames 0 --thesis-region gaze --json " + json.string() +
                        " --dump " + dump.string());
  ASSERT_EQ(r.code, 0) << r.output;
  nlohmann::json j = read_json(json);
  expect_contract(j, dump, {"low", "foveated-acuity"});  // --regions acuity drops the thesis row
  EXPECT_EQ(j["users"]["count"], 1);
  EXPECT_EQ(j["scenario"]["thesis_region"], "gaze");
  EXPECT_EQ(j["modes"][1]["acuity_params"]["threshold"], "eccentric");
  EXPECT_EQ(j["modes"][1]["acuity_params"]["floor_qp"], 29);
  fs::remove_all(d);
}

TEST(BenchStream, UnknownContentFails) {
  fs::path d = temp_dir("bad");
  CommandResult r = run("--wall " + tiny_layout(d).string() + " --content nonsense --frames 1 --speed-frames 0 --json " +
              (d / "s.json").string());
  EXPECT_NE(r.code, 0) << r.output;
  EXPECT_FALSE(fs::exists(d / "s.json"));
  CommandResult missing = run("--wall " + tiny_layout(d).string() + " --content volume --content-volume " +
                    (d / "missing.nii").string() + " --frames 1 --speed-frames 0 --json " + (d / "s.json").string());
  EXPECT_NE(missing.code, 0) << missing.output;
  EXPECT_FALSE(fs::exists(d / "s.json"));
  fs::remove_all(d);
}

}  // namespace
