#pragma once
// The sender's memory for retransmission (docs/PROTOCOL.md, NACK): the last `capacity` datagrams
// of one RTP stream, found by their 16-bit sequence number. A ring, so memory is fixed and old
// datagrams fall out on their own: a NACK for one of them is answered with nothing (counted by
// the caller), the receiver's deadline has passed by then anyway.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace gazecast::client {

class RetransmitHistory {
 public:
  explicit RetransmitHistory(std::size_t capacity = 2048) : slots_(capacity) {}

  // Keeps a copy of the datagram sent with this sequence number.
  void remember(std::uint16_t sequence, std::span<const std::uint8_t> datagram) {
    Slot& s = slots_[sequence % slots_.size()];
    s.sequence = sequence;
    s.used = true;
    s.bytes.assign(datagram.begin(), datagram.end());
  }
  // The datagram of that sequence number, or empty when it is no longer (or never was) held.
  std::span<const std::uint8_t> find(std::uint16_t sequence) const {
    const Slot& s = slots_[sequence % slots_.size()];
    if (!s.used || s.sequence != sequence) return {};
    return s.bytes;
  }

 private:
  struct Slot {
    std::uint16_t sequence = 0;
    bool used = false;
    std::vector<std::uint8_t> bytes;
  };
  std::vector<Slot> slots_;
};

}  // namespace gazecast::client
