#pragma once
// Messages from the wall to the server (UDP datagrams, big-endian, docs/PROTOCOL.md):
// the foveal regions of the tracked users, key-frame requests (also a node's "hello" at
// start-up) and a node's goodbye. Parsing checks every length.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "gazecast/foveation/maps.hpp"

namespace gazecast::client {

inline constexpr std::uint32_t kBackChannelMagic = 0x475A4243;  // "GZBC"
inline constexpr std::uint8_t kBackChannelVersion = 1;
inline constexpr std::size_t kMaxRegions = 64;

struct FovealRegionsMsg {
  std::uint32_t seq = 0;           // increases with every new set
  std::uint64_t sent_us = 0;       // sender's steady clock, microseconds
  std::vector<foveation::PixelRect> regions;  // wall pixels
};

struct KeyframeRequestMsg {
  std::uint16_t node = 0;
  std::uint32_t seq = 0;
  std::uint64_t sent_us = 0;
  bool hello = false;  // first request of a starting node
};

struct ByeMsg {
  std::uint16_t node = 0;
  std::uint64_t sent_us = 0;
};

using BackChannelMsg = std::variant<FovealRegionsMsg, KeyframeRequestMsg, ByeMsg>;

std::vector<std::uint8_t> encode(const BackChannelMsg& msg);
std::optional<BackChannelMsg> decode_back_channel(std::span<const std::uint8_t> datagram, std::string* error = nullptr);

}  // namespace gazecast::client
