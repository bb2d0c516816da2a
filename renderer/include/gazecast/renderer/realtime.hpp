#pragma once
// Opt-in real-time scheduling for a frame-time-holding renderer (issue 15). On lavapipe the
// raycast runs on this process's threads, so a frame that loses a core to another process for
// 100 ms is 100 ms late whatever the predictor said (docs/benchmarks/adapt.md). A renderer that
// holds a frame time may ask the kernel for a real-time policy, as VR compositors do: SCHED_FIFO
// threads run before every normal one, and the kernel's RT throttling
// (kernel.sched_rt_runtime_us, 950000 of 1000000 here) keeps a share of each period for the rest.
//
// The policy is set on the calling thread; threads created after it inherit it (the pthread
// default, PTHREAD_INHERIT_SCHED), so it must be set before the Vulkan device is created, whose
// lavapipe worker threads then run under it too.
#include <chrono>
#include <string>

#include "gazecast/common/result.hpp"

namespace gazecast::renderer {

struct SchedulingInfo {
  std::string policy;     // "SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", ... of the calling thread
  int priority = 0;       // its static priority (0 for normal policies)
  long rt_runtime_us = -2;  // kernel.sched_rt_runtime_us (-1: RT tasks unthrottled; -2: unreadable)
  long rt_period_us = -2;   // kernel.sched_rt_period_us
};

// The calling thread's policy and the kernel's RT throttling settings.
SchedulingInfo current_scheduling();

// Puts the calling thread under SCHED_FIFO at `priority` (1..99). Fails with one message saying
// why (not permitted: needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO of at least `priority`; a
// priority out of range) and changes nothing then. `what` names the option in the message.
Status request_realtime_scheduling(int priority, const std::string& what = "--realtime");

// The kernel throttles real-time threads that run more than sched_rt_runtime_us of each
// sched_rt_period_us on a CPU: on this machine, a process rendering frames back to back on both
// cores under SCHED_FIFO was stopped for ~50 ms once a second (the fixed frame's 52 ms renders
// went to ~100 ms now and then; docs/benchmarks/adapt.md "Session 10"), a spike worse than
// the preemption it was to prevent. A loop of frames under a real-time policy calls pause()
// between frames (outside the timed part): it sleeps `fraction` of the time since the last pause
// (at least `min_ms`), so the process stays below the kernel's share and is never throttled
// inside a frame (a single frame longer than about 0.9 s still can be). Does nothing when the
// calling thread is not under SCHED_FIFO or SCHED_RR (checked at construction).
class RealtimeBreather {
 public:
  explicit RealtimeBreather(double fraction = 0.10, double min_ms = 2.0);
  void pause();
  bool active() const { return active_; }
  double slept_ms() const { return slept_ms_; }  // in total, for the report

 private:
  bool active_ = false;
  double fraction_, min_ms_;
  double slept_ms_ = 0;
  std::chrono::steady_clock::time_point since_;
};

}  // namespace gazecast::renderer
