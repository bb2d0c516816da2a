#include "gazecast/client/back_channel_guard.hpp"

#include <algorithm>
#include <cmath>

#include "gazecast/client/back_channel_auth.hpp"

namespace gazecast::client {

std::optional<std::string> SourceRegistry::address_of(std::uint16_t sender) const {
  auto it = senders_.find(sender);
  if (it == senders_.end()) return std::nullopt;
  return it->second;
}

bool SourceRegistry::may_speak_for_node(std::uint16_t node, const std::string& address) const {
  const auto own = address_of(node);
  if (own && *own == address) return true;
  const auto tracker = address_of(kTrackerSender);
  return tracker && *tracker == address;
}

bool SourceRegistry::may_send_regions(const std::string& address) const {
  const auto tracker = address_of(kTrackerSender);
  return tracker && *tracker == address;
}

void RetransmitBudget::media_sent(std::size_t bytes) {
  credit_ = std::min(cfg_.depth_bytes, credit_ + cfg_.share * static_cast<double>(bytes));
}

bool RetransmitBudget::try_spend(std::size_t bytes) {
  if (credit_ < static_cast<double>(bytes)) {
    ++refused_;
    return false;
  }
  credit_ -= static_cast<double>(bytes);
  spent_ += bytes;
  return true;
}

bool KeyframeLimiter::allow(std::int64_t now_us, std::int64_t last_idr_us) {
  if (now_us - last_idr_us >= min_interval_us_) return true;
  ++refused_;
  return false;
}

RegionCheck check_regions(const std::vector<foveation::PixelRect>& regions, double w, double h) {
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const auto& r = regions[i];
    const std::string which = "region " + std::to_string(i) + ": ";
    if (!std::isfinite(r.x0) || !std::isfinite(r.y0) || !std::isfinite(r.x1) || !std::isfinite(r.y1))
      return {false, which + "coordinate not finite"};
    if (!(r.x1 > r.x0) || !(r.y1 > r.y0)) return {false, which + "empty or inverted"};
    if (r.x0 < -w || r.x1 > 2 * w || r.y0 < -h || r.y1 > 2 * h) return {false, which + "more than a wall size off the wall"};
    if (r.x1 - r.x0 > w || r.y1 - r.y0 > h) return {false, which + "larger than the wall"};
    if (r.x1 <= 0 || r.x0 >= w || r.y1 <= 0 || r.y0 >= h) return {false, which + "outside the wall"};
  }
  return {};
}

RegionCheck check_viewers(const std::vector<foveation::Viewer>& viewers, double w, double h) {
  for (std::size_t i = 0; i < viewers.size(); ++i) {
    const auto& [eye, gaze] = viewers[i];
    const std::string which = "viewer " + std::to_string(i) + ": ";
    // decode_back_channel already refuses non-finite values; this holds for any caller.
    for (double c : {eye.x, eye.y, eye.z, gaze.x, gaze.y, gaze.z})
      if (!std::isfinite(c)) return {false, which + "coordinate not finite"};
    if (!(eye.z > 0) || eye.z > 100) return {false, which + "eye not in front of the wall (0 < z <= 100 m)"};
    // A person stands beside or far below a small wall (a monitor): at least 10 m either way.
    const double mx = std::max(2 * w, 10.0), my = std::max(2 * h, 10.0);
    if (eye.x < -mx || eye.x > w + mx || eye.y < -my || eye.y > h + my)
      return {false, which + "eye too far off the wall (more than two wall sizes or 10 m)"};
    if (gaze.x < -w || gaze.x > 2 * w || gaze.y < -h || gaze.y > 2 * h || std::abs(gaze.z) > 1)
      return {false, which + "gaze point more than a wall size off the wall"};
  }
  return {};
}

}  // namespace gazecast::client

namespace gazecast::client {
namespace {

// A sender restarted (a new process, a new socket) starts its index at the wall clock, far
// ahead of the one-per-message steps of a running sender: that moves its registration.
constexpr std::uint64_t kRestartJump = 1'000'000;

std::optional<std::uint16_t> node_of(const BackChannelMsg& m) {
  if (const auto* k = std::get_if<KeyframeRequestMsg>(&m)) return k->node;
  if (const auto* n = std::get_if<NackMsg>(&m)) return n->node;
  if (const auto* b = std::get_if<ByeMsg>(&m)) return b->node;
  return std::nullopt;
}

}  // namespace

BackChannelGate::BackChannelGate(GateConfig c) : cfg_(std::move(c)) {
  if (!cfg_.insecure && cfg_.key) opener_ = std::make_unique<MessageOpener>(*cfg_.key);
}

bool BackChannelGate::check_source(std::uint16_t sender, std::uint64_t index, bool hello, std::uint16_t node,
                                   const std::string& from) {
  const auto registered = sources_.address_of(sender);
  const auto last = last_index_.find(sender);
  const bool restarted = last != last_index_.end() && index > last->second + kRestartJump;
  if (!registered || hello || restarted) sources_.register_sender(sender, from);
  last_index_[sender] = index;
  if (sources_.address_of(sender) != from) return false;  // the sender's own address, registered
  if (sender == kTrackerSender) return true;               // the tracking rank may speak for any node
  return sender == node;
}

std::optional<BackChannelMsg> BackChannelGate::admit(std::span<const std::uint8_t> d, const std::string& from,
                                                     std::string* why) {
  auto refuse = [&](std::uint64_t& counter, const char* reason) -> std::optional<BackChannelMsg> {
    ++counter;
    if (why) *why = reason;
    return std::nullopt;
  };
  std::span<const std::uint8_t> plain = d;
  OpenedMessage opened;
  if (!cfg_.insecure) {
    if (!opener_) return refuse(counters_.forged, "no session key");
    opened = opener_->open(d);
    if (opened.result == OpenResult::forged) return refuse(counters_.forged, "bad tag");
    if (opened.result == OpenResult::replayed) return refuse(counters_.replayed, "replayed");
    plain = opened.message;
  }
  std::string error;
  auto msg = decode_back_channel(plain, &error);
  if (!msg) {
    ++counters_.garbage;
    if (why) *why = error;
    return std::nullopt;
  }
  const auto node = node_of(*msg);
  if (node && *node >= cfg_.nodes) return refuse(counters_.unknown_node, "no such node");
  if (!cfg_.insecure) {
    const auto* key_request = std::get_if<KeyframeRequestMsg>(&*msg);
    const bool hello = key_request && key_request->hello;
    if (node) {
      if (!check_source(opened.sender, opened.index, hello, *node, from))
        return refuse(counters_.wrong_source, "not from the node's registered address");
    } else if (opened.sender != kTrackerSender || !check_source(opened.sender, opened.index, false, 0, from)) {
      return refuse(counters_.wrong_source, "regions not from the tracking rank's registered address");
    }
  }
  if (const auto* r = std::get_if<FovealRegionsMsg>(&*msg)) {
    RegionCheck c = check_regions(r->regions, cfg_.wall_width_px, cfg_.wall_height_px);
    if (c.ok) c = check_viewers(r->viewers, cfg_.wall_width_m, cfg_.wall_height_m);
    if (!c.ok) {
      ++counters_.regions_rejected;
      if (why) *why = c.reason;
      return std::nullopt;
    }
  }
  ++counters_.accepted;
  return msg;
}

}  // namespace gazecast::client
