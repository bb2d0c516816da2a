#pragma once
// One clock for every latency stamp: std::chrono::steady_clock is CLOCK_MONOTONIC on Linux,
// shared by all processes of one host, so server and node stamps compare directly.
#include <chrono>
#include <cstdint>

namespace gazecast::client {

inline std::int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace gazecast::client
