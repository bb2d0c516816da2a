#pragma once
// Waiting for a non-blocking MPI operation without taking a core from the processes that share
// it (the wall's ranks, the server's ranks and their renderers on one machine): a few MPI_Test
// calls, then sleeps that grow from `first_sleep` to `longest_sleep`. A short wait stays short
// (the first sleeps are 50 us), a long one (a rank waiting milliseconds for the slower rank's
// strip, a node for its peers' frames) wakes a few times instead of every 50-200 us, and ends
// at most `longest_sleep` after its peer arrived.
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <thread>

namespace gazecast::client {

struct MpiPoll {
  int spins = 4;  // MPI_Test calls before the first sleep
  std::chrono::microseconds first_sleep{50};
  std::chrono::microseconds longest_sleep{400};
};

// True once `req` completed; false when `timeout` passed first (the request is left pending).
inline bool mpi_poll(MPI_Request& req, const MpiPoll& p, std::chrono::milliseconds timeout) {
  const auto start = std::chrono::steady_clock::now();
  auto sleep = p.first_sleep;
  for (int spins = 0;; ++spins) {
    int flag = 0;
    MPI_Test(&req, &flag, MPI_STATUS_IGNORE);
    if (flag) return true;
    if (spins >= p.spins) {
      std::this_thread::sleep_for(sleep);
      sleep = std::min(p.longest_sleep, sleep * 2);
    }
    if (std::chrono::steady_clock::now() - start > timeout) return false;
  }
}

}  // namespace gazecast::client
