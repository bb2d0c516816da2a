// gazecast-view as a user runs it (label integration): headless sessions driven by the simulator
// and by a recording write one PNG per frame and a frames.csv; a window session presents frames
// under a private Xvfb; wrong command lines fail with a message.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

namespace fs = std::filesystem;

namespace {

struct Run {
  int code = -1;
  std::string output;
};

Run run(const std::string& args, const std::string& env = "") {
  fs::path out = fs::temp_directory_path() / ("gazecast-view-test-" + std::to_string(::getpid()) + ".log");
  std::string cmd = env + " " + std::string(GAZECAST_BIN_DIR) + "/gazecast-view " + args + " > " + out.string() + " 2>&1";
  int status = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  r.output.assign(std::istreambuf_iterator<char>(in), {});
  fs::remove(out);
  return r;
}

fs::path scratch(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("gazecast-view-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int csv_rows(const fs::path& p) {
  std::ifstream in(p);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += !line.empty();
  return n - 1;  // header
}

const std::string kSmall = "--width 128 --height 128 --volume synthetic:mandelbulb:32 ";

}  // namespace

TEST(foveated_view, HeadlessSimulatorSessionRecordsFramesAndTimes) {
  auto dir = scratch("sim");
  auto r = run(kSmall + "--headless --simulate --gaze-clock frames --frames 6 --record " + dir.string() +
               " --mask-cache " + (dir / "cache").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(csv_rows(dir / "frames.csv"), 6);
  for (int i = 0; i < 6; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%05d.png", i);
    EXPECT_TRUE(fs::exists(dir / name)) << name;
  }
  EXPECT_NE(r.output.find("6 frames"), std::string::npos) << r.output;
  // The second run finds the mask in the cache.
  auto again = run(kSmall + "--headless --regular --frames 2 --no-png --record " + dir.string() + " --mask-cache " +
                   (dir / "cache").string());
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("mask: loaded"), std::string::npos) << again.output;
  std::ifstream csv(dir / "frames.csv");
  std::string header, row;
  std::getline(csv, header);
  std::getline(csv, row);
  EXPECT_NE(row.find("regular"), std::string::npos) << row;
  fs::remove_all(dir);
}

TEST(foveated_view, HeadlessRecordingSession) {
  auto dir = scratch("rec");
  auto r = run(kSmall + "--headless --gaze " + std::string(GAZECAST_TEST_DATA_DIR) +
               "/gaze/plain.csv --gaze-clock frames --frames 4 --no-png --record " + dir.string() + " --mask-cache " +
               (dir / "cache").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(csv_rows(dir / "frames.csv"), 4);
  EXPECT_FALSE(fs::exists(dir / "frame_00000.png"));
  fs::remove_all(dir);
}

TEST(foveated_view, BadCommandLinesFailWithAMessage) {
  auto a = run(kSmall + "--headless --frames 2 --mouse");
  EXPECT_NE(a.code, 0);
  EXPECT_NE(a.output.find("--mouse needs a window"), std::string::npos) << a.output;
  auto b = run(kSmall + "--headless");
  EXPECT_NE(b.code, 0);
  EXPECT_NE(b.output.find("--frames"), std::string::npos) << b.output;
  // A missing recording fails before any mask is built: the (empty) cache stays empty.
  auto cache = scratch("bad-gaze-cache");
  auto c = run(kSmall + "--headless --frames 2 --gaze /nonexistent/gaze.tsv --mask-cache " + cache.string());
  EXPECT_NE(c.code, 0);
  EXPECT_NE(c.output.find("nonexistent"), std::string::npos) << c.output;
  EXPECT_TRUE(fs::is_empty(cache)) << "a mask was built before the recording was read";
  fs::remove_all(cache);
}

TEST(foveated_view, WindowSessionPresentsUnderXvfb) {
  auto dir = scratch("win");
  int display = -1;
  pid_t pid = -1;
  for (int n = 150 + static_cast<int>(::getpid() % 50); n < 450 && pid < 0; n += 11) {
    if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n)) || fs::exists("/tmp/.X" + std::to_string(n) + "-lock")) continue;
    pid_t p = ::fork();
    if (p == 0) {
      std::string d = ":" + std::to_string(n);
      ::execl(GAZECAST_XVFB, "Xvfb", d.c_str(), "-screen", "0", "320x240x24", "-nolisten", "tcp", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    for (int i = 0; i < 100 && p > 0; ++i) {
      int status = 0;
      if (::waitpid(p, &status, WNOHANG) == p) {
        p = -1;
        break;
      }
      if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n))) {
        pid = p;
        display = n;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (pid < 0 && p > 0) {
      ::kill(p, SIGKILL);
      ::waitpid(p, nullptr, 0);
    }
  }
  ASSERT_GT(pid, 0) << "could not start Xvfb (" << GAZECAST_XVFB << ")";
  auto r = run(kSmall + "--frames 3 --simulate --mask-cache " + (dir / "cache").string(),
               "DISPLAY=:" + std::to_string(display));
  auto r2 = run(kSmall + "--frames 2 --mouse --sparse --mask-cache " + (dir / "cache").string(),
                "DISPLAY=:" + std::to_string(display));
  ::kill(pid, SIGTERM);
  ::waitpid(pid, nullptr, 0);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("3 frames"), std::string::npos) << r.output;
  EXPECT_EQ(r2.code, 0) << r2.output;
  fs::remove_all(dir);
}
