// Opt-in real-time scheduling for the frame-time adaption (gazecast-bench adapt --realtime,
// gazecast-view --realtime; renderer/realtime.hpp). Each test changes the policy of a thread of
// its own (or of a forked child), never of the test process's main thread.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <string>
#include <thread>

#include "gazecast/renderer/realtime.hpp"

namespace gr = gazecast::renderer;

namespace {

bool names_the_fix(const std::string& m) {
  return m.find("--realtime") != std::string::npos && m.find("SCHED_FIFO") != std::string::npos &&
         m.find("CAP_SYS_NICE") != std::string::npos;
}

}  // namespace

TEST(AdaptRealtime, ThreadsCreatedAfterTheRequestInheritThePolicy) {
  // What --realtime relies on: lavapipe's workers, created with the Vulkan device after the
  // request, run under the same policy as the thread that created the device.
  std::string error, own_policy, child_policy;
  int child_priority = -1;
  std::thread t([&] {
    auto s = gr::request_realtime_scheduling(1);
    if (!s) {
      error = s.error().message;
      return;
    }
    own_policy = gr::current_scheduling().policy;
    std::thread u([&] {
      child_policy = gr::current_scheduling().policy;
      child_priority = gr::current_scheduling().priority;
    });
    u.join();
  });
  t.join();
  if (!error.empty()) {
    // A container without CAP_SYS_NICE: the one clear message, and nothing to inherit.
    EXPECT_TRUE(names_the_fix(error)) << error;
    GTEST_SKIP() << "real-time scheduling not permitted here: " << error;
  }
  EXPECT_EQ(own_policy, "SCHED_FIFO");
  EXPECT_EQ(child_policy, "SCHED_FIFO");
  EXPECT_EQ(child_priority, 1);
  EXPECT_EQ(gr::current_scheduling().policy, "SCHED_OTHER") << "the main thread must be untouched";
}

TEST(AdaptRealtime, APriorityOutOfRangeIsRefusedAndChangesNothing) {
  std::string error, policy;
  std::thread t([&] {
    auto s = gr::request_realtime_scheduling(0);
    if (!s) error = s.error().message;
    policy = gr::current_scheduling().policy;
  });
  t.join();
  EXPECT_NE(error.find("priority 0 is outside 1..99"), std::string::npos) << error;
  EXPECT_EQ(policy, "SCHED_OTHER");
}

TEST(AdaptRealtime, NotPermittedSaysWhyAndWhatWouldPermitIt) {
  // A child without the privilege: as root, drop to nobody; either way no RLIMIT_RTPRIO.
  int pipe_fd[2];
  ASSERT_EQ(pipe(pipe_fd), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(pipe_fd[0]);
    rlimit none{0, 0};
    if (setrlimit(RLIMIT_RTPRIO, &none) != 0) _exit(3);
    if (geteuid() == 0 && (setgid(65534) != 0 || setuid(65534) != 0)) _exit(4);
    auto s = gr::request_realtime_scheduling(1);
    if (s) _exit(5);  // permitted after all: nothing to check
    const std::string m = s.error().message;
    (void)!write(pipe_fd[1], m.data(), m.size());
    close(pipe_fd[1]);
    _exit(gr::current_scheduling().policy == "SCHED_OTHER" ? 0 : 6);
  }
  close(pipe_fd[1]);
  std::string message;
  char buf[512];
  for (ssize_t n; (n = read(pipe_fd[0], buf, sizeof buf)) > 0;) message.append(buf, static_cast<std::size_t>(n));
  close(pipe_fd[0]);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 5) GTEST_SKIP() << "an unprivileged child was still permitted (CAP_SYS_NICE kept)";
  ASSERT_EQ(WEXITSTATUS(status), 0) << "child stage " << WEXITSTATUS(status) << ": " << message;
  EXPECT_TRUE(names_the_fix(message)) << message;
  EXPECT_NE(message.find("Operation not permitted"), std::string::npos) << message;
  EXPECT_NE(message.find("ulimit -r` is 0"), std::string::npos) << message;
}
