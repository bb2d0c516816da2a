#pragma once
// Child processes for tests and the wall benchmark (server, mpirun ... gazecast-wall, ffmpeg):
// started with posix_spawn, output to a file, waited for with a timeout, killed (process group)
// if they overrun. RAII: a ChildProcess still running on destruction is terminated.
#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast::client {

class ChildProcess {
 public:
  // argv[0] is the program (a path, or a name looked up in PATH). stdout and stderr go to `log`
  // (appended; empty: inherited).
  static Result<ChildProcess> start(const std::vector<std::string>& argv, const std::filesystem::path& log = {});
  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&&) = delete;
  ChildProcess(const ChildProcess&) = delete;
  ~ChildProcess();

  // Exit code once it ended (a signal N reads as 128 + N); nullopt if still running at timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout);
  bool running();
  void kill();  // SIGKILL to its process group, then reaps it
  // SIGTERM to its process group, up to `grace` for it to exit, then kill(). mpirun forwards
  // SIGTERM to its ranks, which sit in process groups of their own: a SIGKILL to mpirun's
  // group alone left hung ranks running with parent 1.
  void terminate(std::chrono::milliseconds grace = std::chrono::milliseconds(3000));
  int pid() const { return pid_; }

  // CPU time (user + system, all threads) once it ended and was reaped by wait() or running():
  // its own, and that of its descendants it reaped (mpirun's ranks). Read from /proc while it
  // was a zombie, so a launcher's own share is known apart from its children's.
  struct CpuTimes {
    double own_s = 0;
    double children_s = 0;
  };
  std::optional<CpuTimes> cpu_times() const { return cpu_; }

 private:
  explicit ChildProcess(int pid);
  bool reap(bool block);  // true: still running
  int pid_ = -1;
  int pidfd_ = -1;  // -1: no pidfd (old kernel); wait() polls instead of sleeping on it
  std::optional<int> status_;
  std::optional<CpuTimes> cpu_;
};

// The directory of the running executable (to find sibling tools in build/bin).
std::filesystem::path executable_dir();
// The mpirun command line prefix gazecast uses on one host: loopback only, root allowed,
// oversubscription allowed (more ranks than cores). session_base (created if missing): where
// Open MPI puts this job's session directory instead of the shared /tmp/ompi.<host>.<uid>, which
// two mpiruns starting at the same moment race to create ("mkdir ... File exists", orte_init
// fails) and one removes when it ends while the other may be creating its own part.
std::vector<std::string> mpirun_prefix(const std::string& mpirun, int ranks,
                                       const std::filesystem::path& session_base = {});

}  // namespace gazecast::client
