#pragma once
// A lossy UDP relay for fault tests (gazecast-relay, tests/client/test_wall_faults.cpp): it
// sits between gazecast-server and the wall on real sockets, node k's stream arriving on
// listen_base + 2k and leaving for forward_base + 2k, and impairs what passes: random loss,
// Gilbert-Elliott loss bursts, reordering, duplicates, delay with jitter, truncation, and
// garbage datagrams of its own. Every decision is counted. Impairments can be limited to a
// window of time, so a test can ask how quickly the picture comes back after they stop.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "gazecast/common/result.hpp"

namespace gazecast::client {

struct RelayImpairments {
  double drop = 0;            // each datagram lost with this probability
  // Gilbert-Elliott bursts: from the good state into a burst with probability burst_enter per
  // datagram, out of it with burst_leave; inside a burst every datagram is lost. Mean burst
  // length is 1 / burst_leave datagrams.
  double burst_enter = 0;
  double burst_leave = 0.25;
  double reorder = 0;         // held back by reorder_delay, so the next ones overtake it
  std::chrono::microseconds reorder_delay{3000};
  double duplicate = 0;       // sent twice
  std::chrono::microseconds delay{0};   // every datagram, plus a uniform jitter in [0, jitter]
  std::chrono::microseconds jitter{0};
  double truncate = 0;        // cut to a random shorter length (at least 1 byte)
  double garbage = 0;         // after a datagram, a garbage datagram of random bytes (half of
                              // them behind a copy of the real RTP header, the worse kind)
  bool any() const;
};

struct RelayConfig {
  std::string address = "127.0.0.1";
  int nodes = 1;
  int listen_base = 0;   // node k's stream arrives on listen_base + 2k...
  int forward_base = 0;  // ...and is sent on to forward_base + 2k
  RelayImpairments impair;
  // Impaired from this long after the first datagram, for this long (0: to the end).
  std::chrono::milliseconds impair_after{0};
  std::chrono::milliseconds impair_for{0};
  std::uint64_t seed = 1;
};

struct RelayCounters {
  std::uint64_t received = 0;          // datagrams that reached the relay
  std::uint64_t sent = 0;              // datagrams it sent on (duplicates and garbage included)
  std::uint64_t passed_clean = 0;      // sent unchanged, in order, on time
  std::uint64_t dropped_random = 0;
  std::uint64_t dropped_burst = 0;
  std::uint64_t bursts = 0;
  std::uint64_t reordered = 0;
  std::uint64_t duplicated = 0;
  std::uint64_t delayed = 0;
  std::uint64_t truncated = 0;
  std::uint64_t garbage_injected = 0;
};
nlohmann::json to_json(const RelayCounters& c);

class LossyRelay {
 public:
  // Binds every listening port and starts relaying on a thread of its own.
  static Result<std::unique_ptr<LossyRelay>> start(const RelayConfig& config);
  virtual ~LossyRelay() = default;
  virtual void stop() = 0;  // idempotent; what is still held back is sent first
  virtual RelayCounters counters() const = 0;
  // Counters, configuration and the impairment window on the steady clock (microseconds,
  // CLOCK_MONOTONIC like every other gazecast stamp): null until it began / ended.
  virtual nlohmann::json report() const = 0;
  // Microseconds since the last datagram arrived (nullopt: none yet).
  virtual std::optional<std::int64_t> idle_us() const = 0;
};

}  // namespace gazecast::client
