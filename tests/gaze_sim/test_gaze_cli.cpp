// Integration: the built gazecast-gaze on the sample recordings, checked through its JSON.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "gazecast_test/cli.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kBin = std::string(GAZECAST_BIN_DIR) + "/gazecast-gaze";
std::string data(const std::string& name) { return std::string(GAZECAST_TEST_DATA_DIR) + "/gaze/" + name; }

gazecast::test::CommandResult run(const std::string& args) { return gazecast::test::run_command(kBin + " " + args); }

// One scratch folder per process, created on first use and removed at exit if every test passed.
fs::path temp_dir() {
  static const fs::path d = gazecast::test::scratch_dir("gazecast-gaze-cli", "out");
  return d;
}

nlohmann::json summary_json(const std::string& file, const std::string& extra = "") {
  auto out = temp_dir() / (fs::path(file).filename().string() + ".json");
  const std::string path = fs::path(file).is_absolute() ? file : data(file);
  auto r = run("summary " + path + " --json " + out.string() + " " + extra);
  EXPECT_EQ(r.code, 0) << r.output;
  std::ifstream in(out);
  return in ? nlohmann::json::parse(in) : nlohmann::json{};
}

}  // namespace

TEST(GazeCli, SummaryOfEachSampleRecording) {
  ASSERT_TRUE(fs::exists(kBin)) << kBin;
  struct Want {
    const char* file;
    std::size_t samples;
    double rate_hz, valid_fraction, duration_s;
    const char* extra;
  };
  // duration_s: first to last sample (tests/data/gaze/README.md gives each file's span).
  for (const auto& w : {Want{"tobii_pro_lab.tsv", 240, 1200.0, 228.0 / 240, 0.199166, ""},
                        Want{"tobii_studio.tsv", 120, 1e6 / (1983000.0 / 119), 108.0 / 120, 1.983, ""},
                        Want{"eyelink_mono.asc", 300, 1000.0, 280.0 / 300, 0.299, ""},
                        Want{"eyelink_bino.asc", 200, 500.0, 190.0 / 200, 1.396, ""},
                        Want{"gaze_positions.csv", 200, 200.0, 184.0 / 200, 0.995, "--width 1920 --height 1080"},
                        Want{"plain.csv", 100, 250.0, 95.0 / 100, 0.396, ""}}) {
    auto j = summary_json(w.file, w.extra);
    ASSERT_TRUE(j.contains("samples")) << w.file;
    EXPECT_EQ(j["samples"].get<std::size_t>(), w.samples) << w.file;
    EXPECT_NEAR(j["rate_hz"].get<double>(), w.rate_hz, 0.002 * w.rate_hz) << w.file;
    EXPECT_NEAR(j["valid_fraction"].get<double>(), w.valid_fraction, 1e-9) << w.file;
    EXPECT_NEAR(j["duration_s"].get<double>(), w.duration_s, 1e-6) << w.file;
    EXPECT_TRUE(j.contains("fixations") && j.contains("saccades")) << w.file;
  }
}

TEST(GazeCli, TobiiNormalisedPositionsAssumeTheDefaultScreen) {
  auto file = temp_dir() / "normalised.tsv";
  {
    std::ofstream f(file);
    f << "Timestamp\tLGazePos2dx\tLGazePos2dy\tLValidity\tRGazePos2dx\tRGazePos2dy\tRValidity\n";
    for (int i = 0; i < 60; ++i) f << (i * 1000 + 30) / 60 << "\t0.5\t0.5\t0\t0.5\t0.5\t0\n";
  }
  auto out = run("summary " + file.string());
  EXPECT_EQ(out.code, 0) << out.output;
  EXPECT_NE(out.output.find("1920x1080 px (assumed"), std::string::npos) << out.output;
  EXPECT_NE(out.output.find("--width/--height change it"), std::string::npos) << out.output;
  auto j = summary_json(file.string());
  EXPECT_EQ(j["screen_width_px"].get<int>(), 1920);
  EXPECT_EQ(j["screen_height_px"].get<int>(), 1080);
  EXPECT_TRUE(j["screen_assumed"].get<bool>());
  auto given = summary_json(file.string(), "--width 1280 --height 1024");
  EXPECT_EQ(given["screen_width_px"].get<int>(), 1280);
  EXPECT_EQ(given["screen_height_px"].get<int>(), 1024);
  EXPECT_FALSE(given["screen_assumed"].get<bool>());
}

TEST(GazeCli, SummaryCountsTheSaccadeInTheEyeLinkFile) {
  // The monocular sample holds one 11 deg saccade (ESACC in the file) and a blink.
  auto j = summary_json("eyelink_mono.asc", "--ppd 40");
  EXPECT_EQ(j["saccades"].get<int>(), 1);
  EXPECT_EQ(j["fixations"].get<int>(), 2);
}

TEST(GazeCli, SimulateThenSummaryRoundTrip) {
  auto out = temp_dir() / "sim.csv";
  auto r = run("simulate --out " + out.string() + " --duration-s 4 --seed 3 --rate-hz 500 --width 1280 --height 720");
  ASSERT_EQ(r.code, 0) << r.output;
  auto json = temp_dir() / "sim.json";
  auto s = run("summary " + out.string() + " --json " + json.string());
  ASSERT_EQ(s.code, 0) << s.output;
  std::ifstream in(json);
  auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["samples"].get<int>(), 2000);
  EXPECT_NEAR(j["rate_hz"].get<double>(), 500.0, 1e-6);
  EXPECT_NEAR(j["duration_s"].get<double>(), 3.998, 1e-6);  // 2000 samples at 2 ms: first to last
  EXPECT_EQ(j["screen_width_px"].get<int>(), 1280);
  EXPECT_GT(j["valid_fraction"].get<double>(), 0.85);
  EXPECT_GT(j["saccades"].get<int>(), 5);
  // The same seed writes the same bytes.
  auto again = temp_dir() / "sim2.csv";
  ASSERT_EQ(run("simulate --out " + again.string() + " --duration-s 4 --seed 3 --rate-hz 500 --width 1280 --height 720").code, 0);
  std::ifstream a(out), b(again);
  std::string sa((std::istreambuf_iterator<char>(a)), {}), sb((std::istreambuf_iterator<char>(b)), {});
  EXPECT_EQ(sa, sb);
  EXPECT_GT(sa.size(), 20000u);
}

TEST(GazeCli, WallModeWritesOneFilePerUser) {
  auto out = temp_dir() / "wall.csv";
  auto r = run("simulate --mode wall --users 2 --duration-s 2 --rate-hz 60 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(temp_dir() / "wall-user1.csv"));
  EXPECT_TRUE(fs::exists(temp_dir() / "wall-user2.csv"));
  std::ifstream in(temp_dir() / "wall-user1.csv");
  std::string first, header;
  std::getline(in, first);
  std::getline(in, header);
  EXPECT_EQ(header, "t_us,x_px,y_px,valid,head_x_m,head_y_m,head_z_m");
}

TEST(GazeCli, BadInputGivesOneClearMessageAndNonZeroExit) {
  auto garbage = temp_dir() / "garbage.tsv";
  std::ofstream(garbage) << "just some words\nand more\n";
  auto r = run("summary " + garbage.string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("garbage.tsv:1: not a gaze recording"), std::string::npos) << r.output;

  auto truncated = temp_dir() / "cut.csv";
  std::ofstream(truncated) << "t_us,x,y,valid\n0,1,2,1\n1000,5\n";
  auto strict = run("summary --strict " + truncated.string());
  EXPECT_EQ(strict.code, 1) << strict.output;
  EXPECT_NE(strict.output.find("cut.csv:3: expected"), std::string::npos) << strict.output;
  auto lenient = run("summary " + truncated.string());
  EXPECT_EQ(lenient.code, 0) << lenient.output;
  EXPECT_NE(lenient.output.find("skipped rows  1"), std::string::npos) << lenient.output;

  auto pupil = run("summary " + data("gaze_positions.csv"));
  EXPECT_EQ(pupil.code, 1);
  EXPECT_NE(pupil.output.find("screen size"), std::string::npos) << pupil.output;

  EXPECT_EQ(run("summary /nonexistent/file.tsv").code, 2);  // CLI11 rejects it as usage
  EXPECT_EQ(run("simulate").code, 2);                         // --out is required
  EXPECT_EQ(run("frobnicate").code, 2);
  auto help = run("--help");
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.output.find("summary"), std::string::npos);
  EXPECT_NE(help.output.find("simulate"), std::string::npos);
}
