#pragma once
// Authenticated back-channel messages (docs/PROTOCOL.md, Authentication). SRTCP (RFC 3711
// section 3.4) is the model: every message carries the sender's id, a 64-bit index that only
// grows, and an HMAC tag (libsodium's crypto_auth, HMAC-SHA-512-256) over the message, the id
// and the index, keyed with a session key the server makes at start. The receiver checks the
// tag first, then a per-sender replay window (RFC 3711 3.3.2), so a forged, altered or
// replayed datagram is dropped and counted, never parsed as a command.
#include <array>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast::client {

inline constexpr std::size_t kSessionKeyBytes = 32;
inline constexpr std::size_t kAuthTagBytes = 32;
// sender u16 + index u64 + tag, appended to the plain message.
inline constexpr std::size_t kAuthTrailerBytes = 2 + 8 + kAuthTagBytes;
// The sender id of the head-tracking socket (regions); nodes use their node index.
inline constexpr std::uint16_t kTrackerSender = 0xFFFF;
inline constexpr std::size_t kReplayWindow = 64;

struct SessionKey {
  std::array<std::uint8_t, kSessionKeyBytes> bytes{};

  // A fresh random key (libsodium's randombytes).
  static SessionKey generate();
  // The key file format: 64 hex digits and a newline. Errors name the file and what is wrong
  // (missing, wrong length, not hex, readable by others).
  static Result<SessionKey> load(const std::filesystem::path& path);
  // Written atomically with mode 0600 (created so, never widened after the fact).
  Status save(const std::filesystem::path& path) const;
  std::string hex() const;
};

// libsodium must be initialised once per process before any key or tag is made; idempotent.
Status init_crypto();

// The sending side: appends id, index and tag. The index starts at the wall-clock time in
// microseconds and grows by one per message, so a restarted sender is ahead of every index it
// used before (it sent fewer messages than microseconds went by) without state on disk.
class MessageSealer {
 public:
  MessageSealer(const SessionKey& key, std::uint16_t sender);
  std::vector<std::uint8_t> seal(std::span<const std::uint8_t> message);
  std::uint64_t last_index() const { return index_; }

 private:
  SessionKey key_;
  std::uint16_t sender_;
  std::uint64_t index_ = 0;
};

// RFC 3711 3.3.2: the highest index seen and a bitmask of the kReplayWindow indices below it.
class ReplayWindow {
 public:
  // True when `index` is new (above the window, or inside it and not seen); false when it was
  // seen or is older than the window. Does not record it.
  bool fresh(std::uint64_t index) const;
  // Records an index that passed fresh() and the tag check.
  void accept(std::uint64_t index);

 private:
  bool any_ = false;
  std::uint64_t highest_ = 0;
  std::uint64_t seen_ = 0;  // bit i: highest_ - i was seen (bit 0: highest_ itself)
};

enum class OpenResult { accepted, forged, replayed };
const char* to_string(OpenResult r);

struct OpenedMessage {
  OpenResult result = OpenResult::forged;
  std::uint16_t sender = 0;
  std::uint64_t index = 0;
  std::span<const std::uint8_t> message;  // the plain message, inside the caller's datagram
};

struct AuthCounters {
  std::uint64_t accepted = 0;
  std::uint64_t forged = 0;    // too short, bad tag (altered, wrong key, unsealed)
  std::uint64_t replayed = 0;  // valid tag, index seen before or older than the window
};

// The receiving side: checks the tag, then the sender's replay window. Windows exist only for
// senders whose tag was valid, so forged datagrams cannot grow its memory.
class MessageOpener {
 public:
  explicit MessageOpener(const SessionKey& key) : key_(key) {}
  OpenedMessage open(std::span<const std::uint8_t> datagram);
  const AuthCounters& counters() const { return counters_; }

 private:
  SessionKey key_;
  std::map<std::uint16_t, ReplayWindow> windows_;
  AuthCounters counters_;
};

}  // namespace gazecast::client

#include <memory>
#include <mutex>

namespace gazecast::client {

// The wall's side of the key: the key file (written by the server at its start, so the wall may
// have to wait for it), re-read when it is replaced (a restarted server makes a new key), and
// one sealer per sender id. Thread-safe: the receive thread and the tracking loop share it.
class KeyFileSealer {
 public:
  // Waits up to `wait` for the file to appear; then loads it (errors as SessionKey::load).
  static Result<std::unique_ptr<KeyFileSealer>> open(const std::filesystem::path& path, std::chrono::milliseconds wait);
  std::vector<std::uint8_t> seal(std::uint16_t sender, std::span<const std::uint8_t> message);
  std::uint64_t reloads() const;

 private:
  explicit KeyFileSealer(std::filesystem::path path) : path_(std::move(path)) {}
  Status load_locked();
  void refresh_locked();

  std::filesystem::path path_;
  mutable std::mutex mutex_;
  SessionKey key_;
  std::uint64_t inode_ = 0;
  std::int64_t mtime_ns_ = 0;
  std::int64_t checked_us_ = 0;
  std::uint64_t reloads_ = 0;
  std::map<std::uint16_t, MessageSealer> sealers_;
};

}  // namespace gazecast::client
