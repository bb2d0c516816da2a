#include "gazecast/client/process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

extern char** environ;

namespace gazecast::client {

Result<ChildProcess> ChildProcess::start(const std::vector<std::string>& argv, const std::filesystem::path& log) {
  if (argv.empty()) return Error{"start: empty command"};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!log.empty()) {
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
  }
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);  // own group: kill() reaches its children
  posix_spawnattr_setpgroup(&attr, 0);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, args[0], &actions, &attr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) return Error{"starting " + argv[0] + ": " + std::strerror(rc)};
  return ChildProcess(pid);
}

namespace {

// utime + stime and cutime + cstime of a process (a zombie's too) from /proc/PID/stat.
std::optional<ChildProcess::CpuTimes> read_cpu_times(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(in, line)) return std::nullopt;
  const auto close = line.rfind(')');  // the command name may hold spaces and parentheses
  if (close == std::string::npos) return std::nullopt;
  std::istringstream fields(line.substr(close + 1));
  std::string f;
  std::vector<std::string> v;
  while (fields >> f && v.size() < 15) v.push_back(f);
  if (v.size() < 15) return std::nullopt;  // v[0] is field 3 (state); utime is field 14
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  try {
    return ChildProcess::CpuTimes{(std::stod(v[11]) + std::stod(v[12])) / tick, (std::stod(v[13]) + std::stod(v[14])) / tick};
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace

ChildProcess::ChildProcess(int pid) : pid_(pid) {
  // Sleeping on a pidfd instead of polling waitpid: the benchmark that waits is on the same
  // cores as the processes it measures.
  // (glibc 2.36's sys/pidfd.h declares pidfd_open without C linkage: the system call itself.)
  pidfd_ = static_cast<int>(syscall(SYS_pidfd_open, pid, 0));
}

ChildProcess::ChildProcess(ChildProcess&& o) noexcept : pid_(o.pid_), pidfd_(o.pidfd_), status_(o.status_), cpu_(o.cpu_) {
  o.pid_ = -1;
  o.pidfd_ = -1;
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && running()) terminate();
  if (pidfd_ >= 0) ::close(pidfd_);
}

// Reaps the child if it has ended (waits for that with `block`); its CPU times are read first,
// while it is a zombie. True while it still runs; false once reaped, or when it is not (or no
// longer) our child.
bool ChildProcess::reap(bool block) {
  siginfo_t si{};
  if (waitid(P_PID, static_cast<id_t>(pid_), &si, WEXITED | WNOWAIT | (block ? 0 : WNOHANG)) != 0) return false;
  if (si.si_pid == 0) return true;
  cpu_ = read_cpu_times(pid_);
  int st = 0;
  if (waitpid(pid_, &st, 0) == pid_) status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return false;
}

bool ChildProcess::running() {
  if (pid_ <= 0 || status_) return false;
  return reap(false);
}

std::optional<int> ChildProcess::wait(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (running()) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() < 0) return std::nullopt;
    if (pidfd_ >= 0) {
      pollfd p{pidfd_, POLLIN, 0};
      ::poll(&p, 1, static_cast<int>(std::min<std::int64_t>(left.count() + 1, 1000)));
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  return status_;
}

void ChildProcess::kill() {
  if (pid_ <= 0 || status_) return;
  ::kill(-pid_, SIGKILL);
  reap(true);
  status_ = 128 + SIGKILL;
}

void ChildProcess::terminate(std::chrono::milliseconds grace) {
  if (pid_ <= 0 || status_) return;
  ::kill(-pid_, SIGTERM);
  if (!wait(grace)) kill();
}

std::filesystem::path executable_dir() {
  std::error_code ec;
  auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::current_path() : p.parent_path();
}

std::vector<std::string> mpirun_prefix(const std::string& mpirun, int ranks, const std::filesystem::path& session_base) {
  std::vector<std::string> cmd = {mpirun, "--allow-run-as-root", "--oversubscribe", "--mca", "btl", "self,vader,tcp",
                                  "--mca", "btl_tcp_if_include", "lo", "--mca", "oob_tcp_if_include", "lo",
                                  "-np", std::to_string(ranks)};
  if (!session_base.empty()) {
    std::error_code ec;  // a folder that cannot be made shows as mpirun's own clear error
    std::filesystem::create_directories(session_base, ec);
    cmd.insert(cmd.end(), {"--mca", "orte_tmpdir_base", session_base.string()});
  }
  return cmd;
}

}  // namespace gazecast::client
