#pragma once
// What the server obeys on its back channel, past authentication (docs/PROTOCOL.md,
// Authentication): who may speak for a node (source checks), how much a node may make it send
// (retransmission budget, key-frame interval) and which foveal regions make sense (region
// sanity). Plain logic without sockets or clocks of its own, so each rule is unit-tested.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "gazecast/foveation/acuity_qp.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::client {

// Registered addresses ("ip:port"), one per sender id (node index, or kTrackerSender). A node
// registers with its hello (authenticated in secure mode; a restarted node's hello moves the
// registration); messages about node k are taken only from node k's or the tracker's address.
class SourceRegistry {
 public:
  void register_sender(std::uint16_t sender, const std::string& address) { senders_[sender] = address; }
  std::optional<std::string> address_of(std::uint16_t sender) const;
  // Whether a message about `node` (a NACK, a key-frame request) from `address` is obeyed.
  bool may_speak_for_node(std::uint16_t node, const std::string& address) const;
  // Whether foveal regions from `address` are obeyed: the tracker's registered address only.
  bool may_send_regions(const std::string& address) const;

 private:
  std::map<std::uint16_t, std::string> senders_;
};

// Retransmission budget of one node's stream: credit grows by `share` of every media byte sent
// to the node, up to `depth_bytes` (starting full, so the first frames can be repaired), and a
// retransmission spends its size. So what NACKs can make the server send is at most
// share x (the node's own media bytes) + depth: a NACK flood raises the output by a bounded
// share, whatever it asks for.
struct RetransmitBudgetConfig {
  double share = 0.5;
  double depth_bytes = 64 * 1024;
};
class RetransmitBudget {
 public:
  explicit RetransmitBudget(const RetransmitBudgetConfig& c = {}) : cfg_(c), credit_(c.depth_bytes) {}
  void media_sent(std::size_t bytes);
  // Spends `bytes` when the credit covers them; false (refused, counted) when not.
  bool try_spend(std::size_t bytes);
  std::uint64_t refused() const { return refused_; }
  std::uint64_t spent_bytes() const { return spent_; }
  double credit() const { return credit_; }

 private:
  RetransmitBudgetConfig cfg_;
  double credit_;
  std::uint64_t refused_ = 0, spent_ = 0;
};

// Key frames at most one per node per `min_interval_us`. A request that comes within the
// interval is not forgotten: it is answered by the first IDR the interval allows (so a node
// that lost a frame still recovers), but it is counted as refused for now.
class KeyframeLimiter {
 public:
  KeyframeLimiter() = default;
  explicit KeyframeLimiter(std::int64_t min_interval_us) : min_interval_us_(min_interval_us) {}
  // May node's encoder be asked for an IDR at `now_us`, given its last IDR left at
  // `last_idr_us`? Counts a refusal when not.
  bool allow(std::int64_t now_us, std::int64_t last_idr_us);
  // The same question without counting (a request still pending from an earlier refusal).
  bool ready(std::int64_t now_us, std::int64_t last_idr_us) const { return now_us - last_idr_us >= min_interval_us_; }
  std::uint64_t refused() const { return refused_; }
  std::int64_t min_interval_us() const { return min_interval_us_; }

 private:
  std::int64_t min_interval_us_ = 50'000;
  std::uint64_t refused_ = 0;
};

// Region sanity: a set of foveal regions is taken only when every region is a real rectangle
// (x0 < x1, y0 < y1, all finite), overlaps the wall, is no larger than the wall, and its
// coordinates lie within one wall size of the wall's edges. Otherwise the whole set is
// rejected (a half-applied set would shape a QP map nobody asked for) with the reason.
struct RegionCheck {
  bool ok = true;
  std::string reason;  // empty when ok
};
RegionCheck check_regions(const std::vector<foveation::PixelRect>& regions, double wall_width_px, double wall_height_px);
// Viewer sanity (metres, wall frame): every eye in front of the wall (0 < z <= 100 m) and at most
// two wall sizes (or 10 m, if more) beyond its edges sideways, every gaze point within one wall size of the wall's edges
// and within 1 m of its plane; otherwise the whole message is rejected, as for regions.
RegionCheck check_viewers(const std::vector<foveation::Viewer>& viewers, double wall_width_m, double wall_height_m);

}  // namespace gazecast::client

#include <memory>
#include <span>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/back_channel_auth.hpp"

namespace gazecast::client {

// Everything the server does with a back-channel datagram before it obeys it: open the seal
// (unless insecure), check the sender may speak for the node the message names and from the
// address registered for it, check region sanity. The caller then applies the budgets.
struct GateConfig {
  bool insecure = false;           // today's plain messages, no authentication, no source checks
  std::optional<SessionKey> key;   // required unless insecure
  int nodes = 1;
  double wall_width_px = 960, wall_height_px = 240;
  double wall_width_m = 6.0, wall_height_m = 2.25;  // viewer sanity
};

struct GateCounters {
  std::uint64_t accepted = 0;          // obeyed (before budgets)
  std::uint64_t forged = 0;            // bad or missing tag
  std::uint64_t replayed = 0;          // index seen or too old
  std::uint64_t garbage = 0;           // tag fine (or insecure) but not a message we know
  std::uint64_t wrong_source = 0;      // a node's message from an address not registered for it
  std::uint64_t regions_rejected = 0;  // region sanity
  std::uint64_t unknown_node = 0;      // names a node the wall does not have
};

class BackChannelGate {
 public:
  explicit BackChannelGate(GateConfig config);
  // `from` is the datagram's source ("ip:port"). The message to obey, or nullopt (counted; the
  // reason, when `why` is given).
  std::optional<BackChannelMsg> admit(std::span<const std::uint8_t> datagram, const std::string& from,
                                      std::string* why = nullptr);
  const GateCounters& counters() const { return counters_; }
  const SourceRegistry& sources() const { return sources_; }

 private:
  bool check_source(std::uint16_t sender, std::uint64_t index, bool hello, std::uint16_t node, const std::string& from);

  GateConfig cfg_;
  std::unique_ptr<MessageOpener> opener_;
  SourceRegistry sources_;
  std::map<std::uint16_t, std::uint64_t> last_index_;
  GateCounters counters_;
};

}  // namespace gazecast::client
