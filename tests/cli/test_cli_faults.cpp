// Every CLI, given a missing file, an unknown flag, a corrupted file or an out-of-range value,
// must print one message that names the problem ("gazecast-x: ..." on stderr; log lines in
// [brackets] and CLI11's "Run with --help" hint aside), exit non-zero, and leave no output file.
// Each case runs the real executable from the build's bin/ in a fresh folder.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct RunResult {
  int rc = -1;
  std::string err;
};

class CliFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("gazecast-cli-faults-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A corrupted file of every kind: bytes that are no format at all (not even text).
    std::string junk;
    std::uint32_t x = 12345;
    for (int i = 0; i < 4096; ++i) {
      x = x * 1664525u + 1013904223u;
      junk += static_cast<char>(x >> 24);
    }
    for (const char* name : {"garbage.tsv", "garbage.nii", "garbage.mask", "garbage.json", "garbage.tf"}) write(name, junk);
    write("bad.dat", "ObjectFileName: bad.raw\nResolution: 64 64 64\nFormat: UCHAR\n");
    write("bad.raw", std::string(100, '\0'));  // far fewer bytes than the descriptor promises
  }
  void TearDown() override {
    std::error_code ec;
    if (!HasFailure()) fs::remove_all(dir_, ec);
  }

  void write(const std::string& name, const std::string& bytes) {
    std::ofstream(dir_ / name, std::ios::binary) << bytes;
  }

  // Runs bin/<tool> with `args` in the test folder, stdout discarded, stderr captured.
  RunResult run(const std::string& tool, const std::string& args) {
    const std::string cmd = "cd '" + dir_.string() + "' && timeout 60 '" GAZECAST_BIN_DIR "/" + tool + "' " + args +
                            " >stdout.txt 2>stderr.txt </dev/null";
    const int status = std::system(cmd.c_str());
    RunResult r;
    r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::ifstream f(dir_ / "stderr.txt");
    std::stringstream ss;
    ss << f.rdbuf();
    r.err = ss.str();
    fs::remove(dir_ / "stdout.txt");
    fs::remove(dir_ / "stderr.txt");
    return r;
  }

  // The failure contract; `outputs` are paths (relative to the folder) that must not exist.
  void expect_clean_failure(const std::string& tool, const std::string& args, const std::string& names,
                            const std::vector<std::string>& outputs = {}) {
    SCOPED_TRACE(tool + " " + args);
    const RunResult r = run(tool, args);
    EXPECT_NE(r.rc, 0) << r.err;
    EXPECT_LT(r.rc, 124) << "timed out or killed by a signal: " << r.err;
    std::vector<std::string> messages;
    std::istringstream lines(r.err);
    for (std::string line; std::getline(lines, line);) {
      if (line.empty() || line.front() == '[' || line == "Run with --help for usage.") continue;
      messages.push_back(line);
    }
    ASSERT_EQ(messages.size(), 1u) << "expected one message, stderr was:\n" << r.err;
    EXPECT_EQ(messages[0].rfind(tool + ": ", 0), 0u) << messages[0];
    EXPECT_NE(messages[0].find(names), std::string::npos) << "the message should name '" << names << "': " << messages[0];
    for (const auto& o : outputs) EXPECT_FALSE(fs::exists(dir_ / o)) << o << " was left behind";
  }

  fs::path dir_;
};

TEST_F(CliFaults, Foveation) {
  expect_clean_failure("gazecast-foveation", "--bogus", "--bogus");
  expect_clean_failure("gazecast-foveation", "--width -3 --json f.json", "--width", {"f.json"});
  expect_clean_failure("gazecast-foveation", "--distance 0 --json f.json --png f.png", "--distance", {"f.json", "f.png"});
}

TEST_F(CliFaults, Gaze) {
  expect_clean_failure("gazecast-gaze", "summary missing.tsv --json s.json", "missing.tsv", {"s.json"});
  expect_clean_failure("gazecast-gaze", "summary garbage.tsv --json s.json", "garbage.tsv", {"s.json"});
  expect_clean_failure("gazecast-gaze", "summary garbage.tsv --bogus", "--bogus");
  expect_clean_failure("gazecast-gaze", "simulate --out sim.csv --duration-s -1", "--duration-s", {"sim.csv"});
}

TEST_F(CliFaults, Stipple) {
  expect_clean_failure("gazecast-stipple", "--bogus", "--bogus");
  expect_clean_failure("gazecast-stipple", "--width 2 --height 2 --out m.mask", "--width", {"m.mask"});
  expect_clean_failure("gazecast-stipple", "--height 99999 --out m.mask", "--height", {"m.mask"});
}

TEST_F(CliFaults, Render) {
  expect_clean_failure("gazecast-render", "--bogus", "--bogus");
  expect_clean_failure("gazecast-render", "--width 0 --out r.png", "--width", {"r.png"});
  expect_clean_failure("gazecast-render", "--device cpu --volume missing.dat --out r.png", "missing.dat", {"r.png"});
  expect_clean_failure("gazecast-render", "--device cpu --volume bad.dat --out r.png", "bad.raw", {"r.png"});
  expect_clean_failure("gazecast-render", "--device cpu --volume garbage.nii --out r.png", "garbage.nii", {"r.png"});
  expect_clean_failure("gazecast-render", "--device cpu --tf garbage.tf --out r.png", "garbage.tf", {"r.png"});
}

TEST_F(CliFaults, View) {
  expect_clean_failure("gazecast-view", "--bogus", "--bogus");
  expect_clean_failure("gazecast-view", "--width 3 --headless --record rec", "--width", {"rec"});
  expect_clean_failure("gazecast-view", "--device cpu --headless --frames 2 --mask garbage.mask --record rec",
                       "garbage.mask", {"rec"});
  expect_clean_failure("gazecast-view",
                       "--device cpu --headless --frames 2 --width 128 --height 128 --mask-cache cache "
                       "--gaze missing.tsv --record rec",
                       "missing.tsv", {"rec"});
}

TEST_F(CliFaults, Server) {
  expect_clean_failure("gazecast-server", "--bogus", "--bogus");
  expect_clean_failure("gazecast-server", "--fps 0 --report rep.json", "--fps", {"rep.json"});
  expect_clean_failure("gazecast-server", "--node-width 17 --frames 1 --report rep.json", "--node-width", {"rep.json"});
  // No session key, nowhere to write one, not --insecure: refused before anything is sent.
  expect_clean_failure("gazecast-server", "--frames 1 --report rep.json", "--key-file", {"rep.json"});
}

TEST_F(CliFaults, Wall) {
  expect_clean_failure("gazecast-wall", "--bogus", "--bogus");
  expect_clean_failure("gazecast-wall", "--loss 2 --json-dir jd", "--loss", {"jd"});
  // No server: nothing arrives within the start timeout. An error naming the port, no report.
  std::filesystem::create_directories(dir_ / "jd");
  expect_clean_failure("gazecast-wall", "--base-port 29990 --start-timeout-ms 300 --insecure --json-dir jd", "29990",
                       {"jd/wall_rank0.json"});
  // No key and not --insecure: the back channel cannot be sealed. Named, no report.
  expect_clean_failure("gazecast-wall", "--base-port 29990 --start-timeout-ms 300 --json-dir jd", "--key-file",
                       {"jd/wall_rank0.json"});
  // A key file that never appears (no server wrote it): named after the wait.
  expect_clean_failure("gazecast-wall", "--base-port 29990 --start-timeout-ms 300 --key-file none.key --json-dir jd",
                       "none.key", {"jd/wall_rank0.json"});
}

TEST_F(CliFaults, Relay) {
  expect_clean_failure("gazecast-relay", "--listen-base 30000 --forward-base 30010 --bogus", "--bogus");
  expect_clean_failure("gazecast-relay", "--forward-base 30010 --json r.json", "--listen-base", {"r.json"});
  expect_clean_failure("gazecast-relay", "--listen-base 30000 --forward-base 30010 --drop 2 --json r.json", "--drop",
                       {"r.json"});
  expect_clean_failure("gazecast-relay", "--listen-base 30000 --forward-base 30010 --burst-leave 0 --json r.json",
                       "--burst-leave", {"r.json"});
}

TEST_F(CliFaults, Bench) {
  expect_clean_failure("gazecast-bench", "wall --bogus", "--bogus");
  expect_clean_failure("gazecast-bench", "wall --loss 2 --json w.json", "--loss", {"w.json"});
  expect_clean_failure("gazecast-bench", "stream --wall missing.json --json s.json", "missing.json", {"s.json"});
  expect_clean_failure("gazecast-bench", "stream --wall garbage.json --json s.json", "garbage.json", {"s.json"});
}

}  // namespace
