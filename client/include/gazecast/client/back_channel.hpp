#pragma once
// Messages from the wall to the server (UDP datagrams, big-endian, docs/PROTOCOL.md):
// the foveal regions and the eyes and gaze points of the tracked users, key-frame requests (also a node's "hello" at
// start-up) and a node's goodbye. Parsing checks every length.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "gazecast/foveation/acuity_qp.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::client {

inline constexpr std::uint32_t kBackChannelMagic = 0x475A4243;  // "GZBC"
inline constexpr std::uint8_t kBackChannelVersion = 1;
inline constexpr std::size_t kMaxRegions = 64;
inline constexpr std::size_t kMaxViewers = 64;

// One tracking sample of all users: the thesis' foveal regions (one per user whose region meets
// the wall) and every tracked viewer's eye and gaze point (the acuity maps need both; a user's
// region and viewer need not share an index, since empty regions are left out).
struct FovealRegionsMsg {
  std::uint32_t seq = 0;           // increases with every new set
  std::uint64_t sent_us = 0;       // sender's steady clock, microseconds
  std::vector<foveation::PixelRect> regions;  // wall pixels
  std::vector<foveation::Viewer> viewers;     // wall frame, metres (foveation::Viewer)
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

// Generic NACK (RFC 4585 6.2.1 semantics, in our framing): each entry names a lost packet `pid`
// and, in the bitmask `blp`, which of the 16 packets after it are lost too (bit i: pid + i + 1).
inline constexpr std::size_t kMaxNackEntries = 64;
struct NackEntry {
  std::uint16_t pid = 0;
  std::uint16_t blp = 0;
  bool operator==(const NackEntry&) const = default;
};
struct NackMsg {
  std::uint16_t node = 0;
  std::uint32_t ssrc = 0;  // the stream the sequence numbers belong to
  std::uint64_t sent_us = 0;
  std::vector<NackEntry> entries;
};
// Packs sequence numbers into as few entries as RFC 4585 allows (at most kMaxNackEntries; the
// rest is left for the next message) and unpacks them again.
std::vector<NackEntry> pack_nacks(std::vector<std::uint16_t> sequences);
std::vector<std::uint16_t> unpack_nacks(const std::vector<NackEntry>& entries);

// A remote viewer's gaze (issue 16): sent every client frame; the server renders its next frame
// for the newest one and echoes capture_us in that frame's samples (gaze-to-photon latency on the
// client's own clock). mask_hash names the client's mask (a server with another mask answers
// with its own identity and renders nothing for it).
struct GazeSampleMsg {
  std::uint32_t seq = 0;
  std::uint64_t capture_us = 0;  // the client's steady clock when the gaze was captured
  float x_px = 0, y_px = 0;      // screen pixels, top-left origin
  bool valid = true;
  bool saccade = false;          // the client's saccade detector fired since its last message
  std::uint64_t mask_hash = 0;
};

using BackChannelMsg = std::variant<FovealRegionsMsg, KeyframeRequestMsg, ByeMsg, NackMsg, GazeSampleMsg>;

std::vector<std::uint8_t> encode(const BackChannelMsg& msg);
std::optional<BackChannelMsg> decode_back_channel(std::span<const std::uint8_t> datagram, std::string* error = nullptr);

}  // namespace gazecast::client
