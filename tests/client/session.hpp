#pragma once
// Helpers of the process tests: gazecast-server and `mpirun -np N gazecast-wall` on loopback.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <fstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "gazecast/client/process.hpp"

namespace fs = std::filesystem;
using gazecast::client::ChildProcess;
using nlohmann::json;
using namespace std::chrono_literals;

namespace wall_test {

inline const std::string kBin = GAZECAST_BIN_DIR;

// Ports from the test process id, so tests running side by side do not collide.
// Below Linux's ephemeral range (32768-60999), where other sockets' automatic ports would
// collide; 16 ports per test process.
inline int back_port() { return 20000 + static_cast<int>((getpid() * 16) % 12000); }

// The session folders (logs, reports, keys) stay for a look when a test of the binary failed,
// and are removed when every test passed, so passing runs leave nothing in /tmp.
class RemoveScratchWhenAllPassed : public ::testing::EmptyTestEventListener {
 public:
  void add(const fs::path& d) { dirs_.push_back(d); }
  void OnTestProgramEnd(const ::testing::UnitTest& unit) override {
    if (!unit.Passed()) return;
    std::error_code ec;
    for (const auto& d : dirs_) fs::remove_all(d, ec);
  }

 private:
  std::vector<fs::path> dirs_;
};

inline RemoveScratchWhenAllPassed& scratch_cleanup() {
  // gtest owns the listener once appended; it lives until the program ends.
  static RemoveScratchWhenAllPassed* l = [] {
    auto* listener = new RemoveScratchWhenAllPassed;
    ::testing::UnitTest::GetInstance()->listeners().Append(listener);
    return listener;
  }();
  return *l;
}

inline fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("gazecast-" + name + "-" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  scratch_cleanup().add(d);
  return d;
}

inline json load(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("missing " + p.string());
  return json::parse(in);
}

inline std::string read_all(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// The end of a log, for failure messages.
inline std::string tail(const fs::path& p) {
  std::string s = read_all(p);
  return s.size() > 3000 ? s.substr(s.size() - 3000) : s;
}

struct Session {
  json server;
  std::vector<json> ranks;
};

// Runs a wall of `nodes` ranks against a server for `frames` frames; fails the test on any
// non-zero exit.
inline Session run_session(const fs::path& dir, int nodes, int frames, std::vector<std::string> wall_extra = {},
                    std::vector<std::string> server_extra = {}) {
  const int bp = back_port();
  std::vector<std::string> wall = gazecast::client::mpirun_prefix(GAZECAST_MPIRUN, nodes, dir / "ompi-wall");
  for (std::string a : {kBin + "/gazecast-wall", std::string("--base-port"), std::to_string(bp + 4),
                        std::string("--back-port"), std::to_string(bp), std::string("--frames"), std::to_string(frames),
                        std::string("--json-dir"), dir.string(),
                        // The server writes the session key beside the SDP files at start.
                        std::string("--key-file"), (dir / "session.key").string()})
    wall.push_back(a);
  wall.insert(wall.end(), wall_extra.begin(), wall_extra.end());
  std::vector<std::string> server = {kBin + "/gazecast-server", "--nodes", std::to_string(nodes), "--frames",
                                     std::to_string(frames), "--base-port", std::to_string(bp + 4), "--back-port",
                                     std::to_string(bp), "--wait-nodes", std::to_string(nodes), "--sdp-dir",
                                     dir.string(), "--report", (dir / "server.json").string()};
  server.insert(server.end(), server_extra.begin(), server_extra.end());
  auto w = ChildProcess::start(wall, dir / "wall.log");
  EXPECT_TRUE(w) << (w ? "" : w.error().message);
  auto s = ChildProcess::start(server, dir / "server.log");
  EXPECT_TRUE(s) << (s ? "" : s.error().message);
  Session out;
  if (!w || !s) return out;
  auto src = s->wait(std::chrono::milliseconds(30000 + frames * 50));
  auto wrc = w->wait(30s);
  EXPECT_EQ(src, 0) << "server:\n" << tail(dir / "server.log");
  EXPECT_EQ(wrc, 0) << "wall:\n" << tail(dir / "wall.log");
  if (src != 0 || wrc != 0) return out;
  out.server = load(dir / "server.json");
  for (int r = 0; r < nodes; ++r) out.ranks.push_back(load(dir / ("wall_rank" + std::to_string(r) + ".json")));
  return out;
}

}  // namespace wall_test

