#include "gazecast/client/relay.hpp"

#include <array>
#include <limits>
#include <optional>
#include <atomic>
#include <mutex>
#include <queue>
#include <random>
#include <thread>
#include <vector>

#include <boost/asio.hpp>

#include "gazecast/client/clock.hpp"

namespace gazecast::client {
namespace {

namespace asio = boost::asio;
using udp = asio::ip::udp;

// A datagram held back (delay, reordering) until `due_us`.
struct Held {
  std::int64_t due_us = 0;
  std::uint64_t order = 0;  // ties keep arrival order
  int node = 0;
  std::vector<std::uint8_t> bytes;
  bool operator>(const Held& o) const { return due_us != o.due_us ? due_us > o.due_us : order > o.order; }
};

class Relay final : public LossyRelay {
 public:
  explicit Relay(const RelayConfig& cfg) : cfg_(cfg), timer_(io_), rng_(cfg.seed) {}
  ~Relay() override { stop(); }

  Status open() {
    try {
      const auto addr = asio::ip::make_address(cfg_.address);
      for (int k = 0; k < cfg_.nodes; ++k) {
        auto s = std::make_unique<udp::socket>(io_);
        const udp::endpoint ep(addr, static_cast<unsigned short>(cfg_.listen_base + 2 * k));
        s->open(ep.protocol());
        s->set_option(asio::socket_base::receive_buffer_size(4 << 20));
        s->bind(ep);
        sockets_.push_back(std::move(s));
        dests_.emplace_back(addr, static_cast<unsigned short>(cfg_.forward_base + 2 * k));
        buffers_.emplace_back();
      }
      out_.open(udp::v4());
      out_.set_option(asio::socket_base::send_buffer_size(4 << 20));
    } catch (const std::exception& e) {
      return Error{"relay: port " + std::to_string(cfg_.listen_base + 2 * static_cast<int>(sockets_.size())) + ": " +
                   e.what()};
    }
    for (int k = 0; k < cfg_.nodes; ++k) receive(k);
    thread_ = std::thread([this] { io_.run(); });
    return ok_status();
  }

  void stop() override {
    if (stopped_.exchange(true)) return;
    asio::post(io_, [this] {
      flush_all();
      boost::system::error_code ec;
      for (auto& s : sockets_) s->close(ec);
      timer_.cancel();
    });
    if (thread_.joinable()) thread_.join();
  }

  RelayCounters counters() const override {
    std::lock_guard lock(mutex_);
    return counters_;
  }

  std::optional<std::int64_t> idle_us() const override {
    const std::int64_t last = last_arrival_us_.load();
    if (last == 0) return std::nullopt;
    return now_us() - last;
  }

  nlohmann::json report() const override {
    std::lock_guard lock(mutex_);
    const auto& i = cfg_.impair;
    auto stamp = [](std::int64_t t) { return t > 0 ? nlohmann::json(t) : nlohmann::json(nullptr); };
    return {{"counters", to_json(counters_)},
            {"impairments", {{"drop", i.drop}, {"burst_enter", i.burst_enter}, {"burst_leave", i.burst_leave},
                             {"reorder", i.reorder}, {"reorder_delay_us", i.reorder_delay.count()},
                             {"duplicate", i.duplicate}, {"delay_us", i.delay.count()}, {"jitter_us", i.jitter.count()},
                             {"truncate", i.truncate}, {"garbage", i.garbage}}},
            {"impair_after_ms", cfg_.impair_after.count()},
            {"impair_for_ms", cfg_.impair_for.count()},
            {"first_datagram_us", stamp(first_arrival_us_)},
            {"impaired_from_us", stamp(impaired_from_us_)},
            {"impaired_until_us", stamp(impaired_until_us_)},
            {"nodes", cfg_.nodes},
            {"listen_base", cfg_.listen_base},
            {"forward_base", cfg_.forward_base}};
  }

 private:
  void receive(int k) {
    sockets_[static_cast<std::size_t>(k)]->async_receive(
        asio::buffer(buffers_[static_cast<std::size_t>(k)]), [this, k](boost::system::error_code ec, std::size_t n) {
          if (ec == asio::error::operation_aborted || stopped_) return;
          if (!ec) on_datagram(k, std::span<const std::uint8_t>(buffers_[static_cast<std::size_t>(k)].data(), n));
          receive(k);
        });
  }

  // Whether the impairments apply at `now`; stamps the window's start and end.
  bool impaired(std::int64_t now) {
    if (!cfg_.impair.any()) return false;
    const std::int64_t from = first_arrival_us_ + cfg_.impair_after.count() * 1000;
    const bool bounded = cfg_.impair_for.count() > 0;
    const std::int64_t until = from + cfg_.impair_for.count() * 1000;
    if (now < from) return false;
    if (impaired_from_us_ == 0) impaired_from_us_ = now;
    if (bounded && now >= until) {
      if (impaired_until_us_ == 0) impaired_until_us_ = now;
      return false;
    }
    return true;
  }

  bool chance(double p) { return p > 0 && std::uniform_real_distribution<double>(0, 1)(rng_) < p; }

  void on_datagram(int k, std::span<const std::uint8_t> d) {
    const std::int64_t now = now_us();
    std::lock_guard lock(mutex_);
    if (first_arrival_us_ == 0) first_arrival_us_ = now;
    last_arrival_us_ = now;
    ++counters_.received;
    if (!impaired(now)) {
      in_burst_ = false;
      ++counters_.passed_clean;
      send(k, d);
      return;
    }
    const auto& i = cfg_.impair;
    // Gilbert-Elliott: two states, every datagram of the bad one lost.
    if (in_burst_) {
      if (chance(i.burst_leave)) in_burst_ = false;
    } else if (chance(i.burst_enter)) {
      in_burst_ = true;
      ++counters_.bursts;
    }
    if (in_burst_) {
      ++counters_.dropped_burst;
      return;
    }
    if (chance(i.drop)) {
      ++counters_.dropped_random;
      return;
    }
    std::vector<std::uint8_t> bytes(d.begin(), d.end());
    bool changed = false;
    if (bytes.size() > 1 && chance(i.truncate)) {
      bytes.resize(std::uniform_int_distribution<std::size_t>(1, bytes.size() - 1)(rng_));
      ++counters_.truncated;
      changed = true;
    }
    std::int64_t hold = i.delay.count();
    if (i.jitter.count() > 0) hold += std::uniform_int_distribution<std::int64_t>(0, i.jitter.count())(rng_);
    if (hold > 0) ++counters_.delayed;
    if (chance(i.reorder)) {
      hold += i.reorder_delay.count();
      ++counters_.reordered;
    }
    const int copies = chance(i.duplicate) ? 2 : 1;
    if (copies == 2) ++counters_.duplicated;
    if (!changed && hold == 0 && copies == 1) ++counters_.passed_clean;
    for (int c = 0; c < copies; ++c) {
      if (hold > 0) hold_back(k, bytes, now + hold);
      else send(k, bytes);
    }
    if (chance(i.garbage)) inject_garbage(k, d);
  }

  // Random bytes; half of them behind the real datagram's RTP header and extension, so they
  // get past the parser and only the payload check can reject them.
  void inject_garbage(int k, std::span<const std::uint8_t> real) {
    std::vector<std::uint8_t> g(std::uniform_int_distribution<std::size_t>(1, 1400)(rng_));
    for (auto& b : g) b = static_cast<std::uint8_t>(rng_());
    if (chance(0.5) && real.size() > 36) {
      g.resize(std::max<std::size_t>(g.size(), 40));
      std::copy(real.begin(), real.begin() + 36, g.begin());
    }
    ++counters_.garbage_injected;
    send(k, g);
  }

  void send(int k, std::span<const std::uint8_t> bytes) {
    boost::system::error_code ec;
    out_.send_to(asio::buffer(bytes.data(), bytes.size()), dests_[static_cast<std::size_t>(k)], 0, ec);
    ++counters_.sent;
  }

  void hold_back(int k, std::vector<std::uint8_t> bytes, std::int64_t due) {
    held_.push(Held{due, order_++, k, std::move(bytes)});
    arm_timer();
  }

  void arm_timer() {
    if (held_.empty()) return;
    const std::int64_t wait = std::max<std::int64_t>(0, held_.top().due_us - now_us());
    timer_.expires_after(std::chrono::microseconds(wait));
    timer_.async_wait([this](boost::system::error_code ec) {
      if (ec) return;
      std::lock_guard lock(mutex_);
      release_due(now_us());
      arm_timer();
    });
  }

  void release_due(std::int64_t now) {
    while (!held_.empty() && held_.top().due_us <= now) {
      Held h = held_.top();
      held_.pop();
      send(h.node, h.bytes);
    }
  }

  void flush_all() {
    std::lock_guard lock(mutex_);
    release_due(std::numeric_limits<std::int64_t>::max());
  }

  RelayConfig cfg_;
  asio::io_context io_;
  std::vector<std::unique_ptr<udp::socket>> sockets_;
  std::vector<udp::endpoint> dests_;
  std::vector<std::array<std::uint8_t, 65536>> buffers_;
  udp::socket out_{io_};
  asio::steady_timer timer_;
  std::thread thread_;
  std::atomic<bool> stopped_{false};
  mutable std::mutex mutex_;  // counters and stamps, read by other threads
  RelayCounters counters_;
  std::mt19937_64 rng_;
  bool in_burst_ = false;
  std::int64_t first_arrival_us_ = 0, impaired_from_us_ = 0, impaired_until_us_ = 0;
  std::atomic<std::int64_t> last_arrival_us_{0};
  std::priority_queue<Held, std::vector<Held>, std::greater<>> held_;
  std::uint64_t order_ = 0;
};

}  // namespace

bool RelayImpairments::any() const {
  return drop > 0 || burst_enter > 0 || reorder > 0 || duplicate > 0 || delay.count() > 0 || jitter.count() > 0 ||
         truncate > 0 || garbage > 0;
}

nlohmann::json to_json(const RelayCounters& c) {
  return {{"received", c.received},       {"sent", c.sent},
          {"passed_clean", c.passed_clean}, {"dropped_random", c.dropped_random},
          {"dropped_burst", c.dropped_burst}, {"bursts", c.bursts},
          {"reordered", c.reordered},     {"duplicated", c.duplicated},
          {"delayed", c.delayed},         {"truncated", c.truncated},
          {"garbage_injected", c.garbage_injected}};
}

Result<std::unique_ptr<LossyRelay>> LossyRelay::start(const RelayConfig& config) {
  if (config.nodes <= 0) return Error{"relay: need at least one node"};
  auto r = std::make_unique<Relay>(config);
  if (auto st = r->open(); !st) return st.error();
  return std::unique_ptr<LossyRelay>(std::move(r));
}

}  // namespace gazecast::client
