// gazecast-relay: a lossy UDP relay between gazecast-server and the wall for fault tests
// (client/relay.hpp). Point the server's --base-port at --listen-base and the wall's at
// --forward-base. Runs until SIGINT/SIGTERM, --duration-ms, or --idle-exit-ms without a
// datagram; then writes the counters (--json) and prints a one-line summary.
#include <atomic>
#include <csignal>
#include <filesystem>
#include <thread>

#include "gazecast/client/relay.hpp"
#include "gazecast/common/app.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/log.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop = true; }
}  // namespace

int main(int argc, char** argv) {
  using namespace gazecast;
  client::RelayConfig c;
  auto& i = c.impair;
  int reorder_delay_us = 3000, delay_us = 0, jitter_us = 0, after_ms = 0, for_ms = 0, duration_ms = 0, idle_exit_ms = 0;
  std::filesystem::path json;
  CLI::App app{"gazecast-relay: lossy UDP relay for fault tests (drop, bursts, reorder, duplicate, delay, truncate, garbage)",
               "gazecast-relay"};
  add_log_level_option(app);
  const auto probability = CLI::Range(0.0, 1.0);
  app.add_option("--address", c.address, "listen and forward address (loopback in tests)");
  app.add_option("--nodes", c.nodes, "streams: node k arrives on listen-base + 2k")->check(CLI::Range(1, 64));
  app.add_option("--listen-base", c.listen_base, "where the server sends (its --base-port)")->required()->check(CLI::Range(1024, 65000));
  app.add_option("--forward-base", c.forward_base, "where the wall listens (its --base-port)")->required()->check(CLI::Range(1024, 65000));
  app.add_option("--drop", i.drop, "random loss probability per datagram")->check(probability);
  app.add_option("--burst-enter", i.burst_enter, "Gilbert-Elliott: probability to enter a loss burst per datagram")->check(probability);
  app.add_option("--burst-leave", i.burst_leave, "Gilbert-Elliott: probability to leave it (mean burst 1/p datagrams)")
      ->check(CLI::Range(0.001, 1.0));
  app.add_option("--reorder", i.reorder, "probability to hold a datagram back so later ones overtake it")->check(probability);
  app.add_option("--reorder-delay-us", reorder_delay_us, "how long it is held back")->check(CLI::Range(1, 1000000));
  app.add_option("--duplicate", i.duplicate, "probability to send a datagram twice")->check(probability);
  app.add_option("--delay-us", delay_us, "extra delay of every datagram")->check(CLI::Range(0, 10000000));
  app.add_option("--jitter-us", jitter_us, "plus a uniform random delay up to this")->check(CLI::Range(0, 10000000));
  app.add_option("--truncate", i.truncate, "probability to cut a datagram short")->check(probability);
  app.add_option("--garbage", i.garbage, "probability to inject a garbage datagram after one")->check(probability);
  app.add_option("--impair-after-ms", after_ms, "impair from this long after the first datagram")->check(CLI::Range(0, 86400000));
  app.add_option("--impair-for-ms", for_ms, "for this long (0: to the end)")->check(CLI::Range(0, 86400000));
  app.add_option("--seed", c.seed, "random seed");
  app.add_option("--duration-ms", duration_ms, "stop after this long (0: until a signal)")->check(CLI::Range(0, 86400000));
  app.add_option("--idle-exit-ms", idle_exit_ms, "stop this long after the last datagram (0: never)")->check(CLI::Range(0, 86400000));
  app.add_option("--json", json, "write the counters here at exit");
  return run_app(app, argc, argv, [&] {
    i.reorder_delay = std::chrono::microseconds(reorder_delay_us);
    i.delay = std::chrono::microseconds(delay_us);
    i.jitter = std::chrono::microseconds(jitter_us);
    c.impair_after = std::chrono::milliseconds(after_ms);
    c.impair_for = std::chrono::milliseconds(for_ms);
    log::set_prefix("relay");
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    auto relay = client::LossyRelay::start(c);
    if (!relay) throw ErrorException(relay.error());
    const auto start = std::chrono::steady_clock::now();
    while (!g_stop) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (duration_ms > 0 && std::chrono::steady_clock::now() - start >= std::chrono::milliseconds(duration_ms)) break;
      const auto idle = (*relay)->idle_us();
      if (idle_exit_ms > 0 && idle && *idle >= idle_exit_ms * 1000LL) break;
    }
    (*relay)->stop();
    const auto report = (*relay)->report();
    if (!json.empty()) {
      auto st = write_json_atomic(json, report);
      if (!st) throw ErrorException(st.error());
    }
    log::info("counters ", report["counters"].dump());
    return kExitOk;
  });
}
