// The issue-15 command lines as a user runs them (label integration, small): gazecast-view
// holding a target headless and recording the session as a camera path that loads again;
// gazecast-bench adapt writing the JSON of the issue's "Interface the checks use" for all four
// modes; wrong command lines fail with one message.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gazecast/renderer/camera_path.hpp"

namespace fs = std::filesystem;
namespace gr = gazecast::renderer;

namespace {

struct Run {
  int code = -1;
  std::string output;
};

Run run(const std::string& tool, const std::string& args) {
  fs::path out = fs::temp_directory_path() / ("gazecast-adapt-cli-" + std::to_string(::getpid()) + ".log");
  std::string cmd = std::string(GAZECAST_BIN_DIR) + "/" + tool + " " + args + " > " + out.string() + " 2>&1";
  int status = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  r.output.assign(std::istreambuf_iterator<char>(in), {});
  fs::remove(out);
  return r;
}

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("gazecast-adapt-cli-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST(adapt_cli, ViewHoldsATargetAndRecordsTheSequence) {
  auto dir = scratch("view");
  auto r = run("gazecast-view", "--width 128 --height 128 --volume synthetic:mandelbulb:32 --headless --simulate "
                                "--gaze-clock frames --frames 10 --spin --no-png --record " + dir.string() +
                                    " --mask-cache " + (dir / "cache").string() +
                                    " --target-ms 25 --adapt last-frame --record-sequence " + (dir / "s.seq").string());
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream csv(dir / "frames.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",step_factor,resolution_scale,predicted_ms"), std::string::npos) << header;
  auto path = gr::load_camera_path(dir / "s.seq");
  ASSERT_TRUE(path.ok()) << path.error().message;
  EXPECT_EQ(path->volume, "synthetic:mandelbulb:32");
  ASSERT_GE(path->keys.size(), 2u);  // --spin moves the camera: more than the first key
  EXPECT_EQ(path->keys[0].transfer_function, "default");
  EXPECT_GT(path->duration_s(), 0.0);
  fs::remove_all(dir);
}

TEST(adapt_cli, ViewRejectsAdaptWithoutTarget) {
  auto r = run("gazecast-view", "--headless --frames 2 --adapt predictive");
  EXPECT_EQ(r.code, 1) << r.output;  // like --headless without --frames: a combination, checked after parsing
  EXPECT_NE(r.output.find("--adapt needs --target-ms"), std::string::npos) << r.output;
  r = run("gazecast-view", "--headless --frames 2 --target-ms 30 --adapt fastest");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--adapt"), std::string::npos) << r.output;
}

TEST(adapt_cli, BenchWritesTheIssueJsonForFourModes) {
  auto dir = scratch("bench");
  // A 3 s sequence with a switch, at 4 times a second: 13 frames per mode.
  {
    std::ofstream(dir / "s.seq") << "gazecast-sequence 1\nvolume synthetic:mandelbulb:32\n"
                                    "key 0 0 0.5 2.8 0 0 0 0 1 0 35 default\n"
                                    "key 1.5 2 0.5 1.5 0 0 0 0 1 0 35 constant\n"
                                    "key 3 2.5 0.5 -0.5 0 0 0 0 1 0 35\n";
  }
  fs::path json = dir / "a.json";
  auto r = run("gazecast-bench", "adapt --resolution 64x64 --sequence " + (dir / "s.seq").string() +
                                     " --fps 4 --no-plots --json " + json.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("chose target T ="), std::string::npos) << r.output;
  std::ifstream in(json);
  auto doc = nlohmann::json::parse(in);
  ASSERT_TRUE(doc["target_ms"].is_number());
  EXPECT_GT(doc["target_ms"].get<double>(), 0.0);
  EXPECT_EQ(doc["sequence"].get<std::string>(), (dir / "s.seq").string());
  // The commit the binary was built from (bench/build_commit.cmake, at every build): one of this
  // checkout's commits (HEAD may have moved on since the build), and whether the tree was dirty.
  ASSERT_TRUE(doc["commit"].is_string()) << doc.dump().substr(0, 300);
  ASSERT_TRUE(doc["commit_dirty"].is_boolean());
  if (const std::string commit = doc["commit"].get<std::string>(); commit != "unknown") {
    EXPECT_EQ(commit.size(), 40u) << commit;
    EXPECT_EQ(commit.find_first_not_of("0123456789abcdef"), std::string::npos) << commit;
    const std::string check = std::string("git -C ") + GAZECAST_SOURCE_DIR + " cat-file -e " + commit + "^{commit}";
    EXPECT_EQ(std::system(check.c_str()), 0) << check;
  }
  ASSERT_EQ(doc["modes"].size(), 4u);
  const char* names[] = {"none", "predictive", "last-frame", "two-pass"};
  for (std::size_t i = 0; i < 4; ++i) {
    const auto& m = doc["modes"][i];
    EXPECT_EQ(m["mode"].get<std::string>(), names[i]);
    for (const char* k : {"min", "p5", "median", "p95", "max"}) EXPECT_TRUE(m["frame_ms"][k].is_number()) << k;
    for (const char* k : {"rmse_ms", "max_over_ms", "over_fraction", "mean_step_factor", "psnr_db", "ssim", "predictor_ms"}) {
      EXPECT_TRUE(m[k].is_number()) << names[i] << " " << k;
    }
    EXPECT_TRUE(m["prediction_error"]["median"].is_number());
    EXPECT_TRUE(m["prediction_error"]["p95"].is_number());
    EXPECT_EQ(m["frames"].get<int>(), 13);
    EXPECT_EQ(m["prime_frames"].get<int>(), 3) << names[i] << ": the dense warm start's three knobs, in every mode";
  }
  // The per-frame CSV has the scheduler's view of each frame: lavapipe renders on this
  // process's threads, so every frame ran CPU time; the wait and the machine's idle time are
  // >= 0. With the warm start (the default) every mode's first frame is predicted.
  {
    std::ifstream csv(dir / "a-plots" / "frames.csv");
    std::string line;
    ASSERT_TRUE(std::getline(csv, line));
    EXPECT_NE(line.find(",combined_ms,cpu_run_ms,cpu_wait_ms,geometric_ms,sys_idle_ms,sys_other_ms"), std::string::npos)
        << line;
    auto fields = [](const std::string& l) {
      std::vector<std::string> out;
      std::stringstream ss(l);
      std::string f;
      while (std::getline(ss, f, ',')) out.push_back(f);
      return out;
    };
    const auto header = fields(line);
    auto col = [&](const char* name) {
      return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
    };
    const std::size_t run_c = col("cpu_run_ms"), wait_c = col("cpu_wait_ms"), idle_c = col("sys_idle_ms"),
                      frame_c = col("frame"), pred_c = col("predicted_ms"), geo_c = col("geometric_ms"),
                      faults_c = col("minor_faults"), host_faults_c = col("minor_faults_host");
    ASSERT_LT(std::max({run_c, wait_c, idle_c, frame_c, pred_c, geo_c, faults_c, host_faults_c}), header.size());
    int rows = 0;
    while (std::getline(csv, line)) {
      const auto f = fields(line);
      ASSERT_EQ(f.size(), header.size()) << line;
      EXPECT_GT(std::stod(f[run_c]), 0.0) << line;
      EXPECT_GE(std::stod(f[wait_c]), 0.0) << line;
      EXPECT_GE(std::stod(f[idle_c]), 0.0) << line;
      EXPECT_GT(std::stod(f[geo_c]), 0.0) << line;
      EXPECT_GE(std::stol(f[faults_c]), 0) << "page faults counted: " << line;
      EXPECT_GE(std::stol(f[host_faults_c]), 0) << line;
      if (f[frame_c] == "0") {
        EXPECT_GT(std::stod(f[pred_c]), 0.0) << "primed: the first frame is predicted: " << line;
      }
      ++rows;
    }
    EXPECT_EQ(rows, 4 * 13);
  }
  EXPECT_TRUE(doc["primed"].get<bool>());
  EXPECT_EQ(doc["prime_frames"].get<int>(), 3);
  EXPECT_EQ(doc["predictor"].get<std::string>(), "combined");
  EXPECT_TRUE(doc["modes"][1]["minor_faults"]["steady_state_timed_total"].is_number());
  for (const char* k : {"krls", "linear", "combined", "geometric"}) {
    EXPECT_TRUE(doc["modes"][1]["prediction_error_by_predictor"][k]["median"].is_number()) << k;
  }
  // --no-prime: the cold start, nothing predicted for the first frame.
  {
    fs::path cold = dir / "cold.json";
    auto c = run("gazecast-bench", "adapt --resolution 64x64 --sequence " + (dir / "s.seq").string() +
                                       " --fps 4 --no-plots --no-prime --margin-z 2.5 --margin-window 12 --target-ms " +
                                       std::to_string(doc["target_ms"].get<double>()) + " --json " + cold.string());
    ASSERT_EQ(c.code, 0) << c.output;
    std::ifstream cin(cold);
    auto cd = nlohmann::json::parse(cin);
    EXPECT_FALSE(cd["primed"].get<bool>());
    EXPECT_EQ(cd["margin"]["z"].get<double>(), 2.5) << "--margin-z is recorded";
    EXPECT_EQ(cd["margin"]["window"].get<int>(), 12);
    EXPECT_EQ(cd["prime_frames"].get<int>(), 0);
    std::ifstream csv(dir / "cold-plots" / "frames.csv");
    std::string line;
    std::getline(csv, line);
    ASSERT_TRUE(std::getline(csv, line));
    EXPECT_EQ(line.rfind("none,0,", 0), 0u) << line;
    // mode,frame,t_s,frame_ms,predicted_ms,...
    std::stringstream row(line);
    std::string f;
    for (int i = 0; i < 5; ++i) std::getline(row, f, ',');
    EXPECT_EQ(f, "-1") << "no prediction for a cold first frame: " << line;
  }
  // No adaption uses the fixed step; its quality is the reference itself.
  EXPECT_DOUBLE_EQ(doc["modes"][0]["mean_step_factor"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(doc["modes"][0]["ssim"].get<double>(), 1.0);
  fs::remove_all(dir);

  // A bad sequence: one message with file and line, no JSON.
  auto bad = scratch("bad");
  { std::ofstream(bad / "b.seq") << "gazecast-sequence 1\nkey 0 0 0 3 0 0 0 0 1 0 35 nosuch\n"; }
  r = run("gazecast-bench", "adapt --resolution 64x64 --sequence " + (bad / "b.seq").string() + " --json " +
                                (bad / "b.json").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find((bad / "b.seq").string() + ":2:"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(bad / "b.json"));
  fs::remove_all(bad);
}

// --noise-floor: one fixed frame rendered again and again and no-adaption passes over the
// sequence, written as the JSON docs/benchmarks/adapt.md reads (noise, and model error beside it).
TEST(adapt_cli, BenchMeasuresTheNoiseFloor) {
  auto dir = scratch("noise");
  {
    std::ofstream(dir / "s.seq") << "gazecast-sequence 1\nvolume synthetic:mandelbulb:32\n"
                                    "key 0 0 0.5 2.8 0 0 0 0 1 0 35 default\n"
                                    "key 1.5 2 0.5 1.5 0 0 0 0 1 0 35 constant\n";
  }
  fs::path json = dir / "n.json";
  auto r = run("gazecast-bench", "adapt --noise-floor --resolution 48x48 --sequence " + (dir / "s.seq").string() +
                                     " --fps 2 --noise-frames 5 --noise-passes 2 --noise-gap-ms 3 --json " + json.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("noise floor"), std::string::npos) << r.output;
  std::ifstream in(json);
  auto doc = nlohmann::json::parse(in);
  EXPECT_EQ(doc["benchmark"].get<std::string>(), "adapt-noise-floor");
  EXPECT_TRUE(doc["lp_num_threads"].is_string());
  const auto& fixed = doc["fixed_frame"];
  EXPECT_EQ(fixed["renders"].get<int>(), 5);
  EXPECT_GT(fixed["host_ms"]["median"].get<double>(), 0.0);
  EXPECT_GE(fixed["host_ms"]["sd_log"].get<double>(), 0.0);
  EXPECT_EQ(fixed["gap_ms"].get<double>(), 3.0);
  // Per render: its time and what the scheduler says the process's threads did meanwhile.
  // lavapipe raycasts on threads of this process, so each render ran some CPU time.
  ASSERT_EQ(fixed["per_render_host_ms"].size(), 5u);
  ASSERT_EQ(fixed["per_render_cpu_run_ms"].size(), 5u);
  ASSERT_EQ(fixed["per_render_cpu_wait_ms"].size(), 5u);
  ASSERT_EQ(fixed["per_render_steal_ticks"].size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_GT(fixed["per_render_host_ms"][i].get<double>(), 0.0);
    EXPECT_GT(fixed["per_render_cpu_run_ms"][i].get<double>(), 0.0);
    EXPECT_GE(fixed["per_render_cpu_wait_ms"][i].get<double>(), 0.0);
  }
  const auto& path = doc["path"];
  EXPECT_EQ(path["passes"].get<int>(), 2);
  // 1.5 s at 2 per second: 4 sequence times, each rendered once per pass.
  ASSERT_EQ(path["per_frame_host_ms"].size(), 4u);
  for (const auto& f : path["per_frame_host_ms"]) EXPECT_EQ(f.size(), 2u);
  ASSERT_EQ(path["per_frame_cpu_run_ms"].size(), 4u);
  ASSERT_EQ(path["per_frame_cpu_wait_ms"].size(), 4u);
  for (const auto& f : path["per_frame_cpu_run_ms"]) {
    ASSERT_EQ(f.size(), 2u);
    for (const auto& v : f) EXPECT_GT(v.get<double>(), 0.0);
  }
  EXPECT_GE(path["noise_sd_log"].get<double>(), 0.0);
  ASSERT_EQ(path["predictors"].size(), 4u);  // krls, linear, combined, geometric
  for (const auto& p : path["predictors"]) {
    // Two passes of 4 frames, each pass's first frame unpredicted.
    EXPECT_EQ(p["frames"].get<int>(), 6) << p["predictor"];
    EXPECT_LE(p["model_sd_log"].get<double>(), p["sd_log_error"].get<double>() + 1e-12);
  }
  fs::remove_all(dir);

  r = run("gazecast-bench", "adapt --noise-floor --foveated --resolution 48x48 --json " + (dir / "x.json").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--noise-floor measures dense frames"), std::string::npos) << r.output;
}

// --realtime (session 10): the run under SCHED_FIFO with its breather, recorded in the JSON; where
// the policy is not permitted (a container without CAP_SYS_NICE), one clear error and no JSON.
TEST(adapt_cli, BenchRunsUnderRealtimeSchedulingAndRecordsIt) {
  auto dir = scratch("realtime");
  {
    std::ofstream(dir / "s.seq") << "gazecast-sequence 1\nvolume synthetic:mandelbulb:32\n"
                                    "key 0 0 0.5 2.8 0 0 0 0 1 0 35 default\n"
                                    "key 1 2 0.5 1.5 0 0 0 0 1 0 35 constant\n";
  }
  fs::path json = dir / "n.json";
  auto r = run("gazecast-bench", "adapt --noise-floor --realtime --resolution 48x48 --sequence " + (dir / "s.seq").string() +
                                     " --fps 2 --noise-frames 4 --noise-passes 2 --json " + json.string());
  if (r.code != 0) {
    EXPECT_NE(r.output.find("--realtime: cannot run under SCHED_FIFO"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("CAP_SYS_NICE"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(json));
    fs::remove_all(dir);
    GTEST_SKIP() << "real-time scheduling not permitted here";
  }
  std::ifstream in(json);
  auto doc = nlohmann::json::parse(in);
  const auto& sched = doc["scheduling"];
  EXPECT_TRUE(sched["realtime"].get<bool>());
  EXPECT_EQ(sched["policy"].get<std::string>(), "SCHED_FIFO");
  EXPECT_EQ(sched["priority"].get<int>(), 1);
  EXPECT_EQ(sched["breather_fraction"].get<double>(), 0.10);
  // 4 fixed renders and 2 passes of 3 frames, each after a breather of at least 2 ms.
  EXPECT_GE(sched["breather_slept_ms"].get<double>(), 10 * 2.0);
  fs::remove_all(dir);
}
