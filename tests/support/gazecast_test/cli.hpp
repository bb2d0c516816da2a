#pragma once
// Running a built executable from a test, and scratch folders for its output: the one copy the
// CLI-level tests share (they used to carry their own).
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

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

// An empty folder under the temp directory, unique per process: <prefix>-<pid>-<name>.
inline std::filesystem::path scratch_dir(const std::string& prefix, const std::string& name) {
  namespace fs = std::filesystem;
  fs::path d = fs::temp_directory_path() / (prefix + "-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace gazecast::test
