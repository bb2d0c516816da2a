#pragma once
// Running a built executable from a test, and scratch folders for its output: the one copy the
// CLI-level tests share (they used to carry their own).
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace gazecast::test {

struct CommandResult {
  int code = -1;       // exit status; -1 when it could not start or did not exit normally
  std::string output;  // stdout and stderr together
};

// Runs a shell command line with stderr folded into stdout.
inline CommandResult run_command(const std::string& command_line) {
  std::string cmd = command_line + " 2>&1";
  CommandResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 512> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.output += buf.data();
  int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// Folders removed when the test process exits, unless a test in it failed: then they stay, so
// what the tool under test wrote can still be read. Without this every CLI test run left its
// scratch folders in /tmp (hundreds after a day of CI runs).
class ScratchFolders {
 public:
  static ScratchFolders& instance() {
    static ScratchFolders folders;
    return folders;
  }
  void remove_at_exit(const std::filesystem::path& dir) { dirs_.push_back(dir); }
  ScratchFolders(const ScratchFolders&) = delete;
  ScratchFolders& operator=(const ScratchFolders&) = delete;
  ~ScratchFolders() {
    if (unit_test_->Failed()) return;
    std::error_code ec;  // a folder already gone, or one a test still holds, is not an error here
    for (const auto& d : dirs_) std::filesystem::remove_all(d, ec);
  }

 private:
  // GoogleTest's singleton is created first, so it is destroyed after this one.
  ScratchFolders() : unit_test_(::testing::UnitTest::GetInstance()) {}
  ::testing::UnitTest* unit_test_;
  std::vector<std::filesystem::path> dirs_;
};

// An empty folder under the temp directory, unique per process: <prefix>-<pid>-<name>; removed
// when the process exits if every test passed.
inline std::filesystem::path scratch_dir(const std::string& prefix, const std::string& name) {
  namespace fs = std::filesystem;
  fs::path d = fs::temp_directory_path() / (prefix + "-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  ScratchFolders::instance().remove_at_exit(d);
  return d;
}

}  // namespace gazecast::test
