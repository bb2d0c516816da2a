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

}  // namespace gazecast::client
