#include "gazecast/renderer/realtime.hpp"

#include <sched.h>
#include <sys/resource.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>

namespace gazecast::renderer {
namespace {

const char* policy_name(int policy) {
  switch (policy) {
    case SCHED_OTHER: return "SCHED_OTHER";
    case SCHED_FIFO: return "SCHED_FIFO";
    case SCHED_RR: return "SCHED_RR";
    case SCHED_BATCH: return "SCHED_BATCH";
    case SCHED_IDLE: return "SCHED_IDLE";
    default: return "unknown";
  }
}

long read_long(const char* path) {
  std::ifstream in(path);
  long v = 0;
  return (in >> v) ? v : -2;
}

}  // namespace

SchedulingInfo current_scheduling() {
  SchedulingInfo s;
  const int policy = sched_getscheduler(0);
  s.policy = policy < 0 ? "unknown" : policy_name(policy);
  sched_param p{};
  if (sched_getparam(0, &p) == 0) s.priority = p.sched_priority;
  s.rt_runtime_us = read_long("/proc/sys/kernel/sched_rt_runtime_us");
  s.rt_period_us = read_long("/proc/sys/kernel/sched_rt_period_us");
  return s;
}

Status request_realtime_scheduling(int priority, const std::string& what) {
  const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
  if (priority < lo || priority > hi) {
    return Error{what + ": SCHED_FIFO priority " + std::to_string(priority) + " is outside " + std::to_string(lo) +
                 ".." + std::to_string(hi)};
  }
  sched_param p{};
  p.sched_priority = priority;
  // pid 0 is the calling thread on Linux: the threads it creates afterwards inherit the policy.
  if (sched_setscheduler(0, SCHED_FIFO, &p) != 0) {
    const int err = errno;
    std::string why = std::strerror(err);
    if (err == EPERM) {
      rlimit rl{};
      const bool have = getrlimit(RLIMIT_RTPRIO, &rl) == 0;
      why += " (real-time scheduling needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO of at least " +
             std::to_string(priority) + "; `ulimit -r` is " +
             (have ? (rl.rlim_cur == RLIM_INFINITY ? std::string("unlimited") : std::to_string(rl.rlim_cur))
                   : std::string("unknown")) +
             "; under a container, the runtime may also withhold it)";
    }
    return Error{what + ": cannot run under SCHED_FIFO priority " + std::to_string(priority) +
                 ": sched_setscheduler: " + why};
  }
  return ok_status();
}

RealtimeBreather::RealtimeBreather(double fraction, double min_ms)
    : fraction_(fraction), min_ms_(min_ms), since_(std::chrono::steady_clock::now()) {
  const int policy = sched_getscheduler(0);
  active_ = policy == SCHED_FIFO || policy == SCHED_RR;
}

void RealtimeBreather::pause() {
  if (!active_) return;
  const auto now = std::chrono::steady_clock::now();
  const double busy_ms = std::chrono::duration<double, std::milli>(now - since_).count();
  const double ms = std::max(min_ms_, fraction_ * busy_ms);
  std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(ms));
  slept_ms_ += ms;
  since_ = std::chrono::steady_clock::now();
}

}  // namespace gazecast::renderer
