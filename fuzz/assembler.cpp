// The reorder/reassembly buffer on an arbitrary datagram sequence. Input: records of
// [u16 big-endian length][u8 arrival step in 0.25 ms units][length bytes], the last record
// taking what is left. Checks the buffer's accounting: every frame it releases is serially later
// than the one before, between restarts of the stream, no more packets are accepted than were
// pushed, and NACKs are only asked for a bounded number of times.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include <nlohmann/json.hpp>

#include "fuzz_util.hpp"
#include "gazecast/client/assembler.hpp"

using namespace gazecast::client;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  AssemblerConfig config;
  if (size > 0) {
    // A few configurations: small limits reach the overflow and SSRC-switch paths.
    const std::uint8_t c = data[0];
    config.max_pending_frames = 1 + (c & 0x0f);
    config.max_frame_bytes = (c & 0x10) ? 4096 : (8u << 20);
    config.reorder_window_us = (c & 0x20) ? 0 : 5000;
    config.ssrc_switch_packets = (c & 0x40) ? 2 : 16;
    config.probe_after_us = (c & 0x80) ? 20000 : 0;  // NACK probes for a frame lost whole
    ++data;
    --size;
  }
  FrameAssembler assembler(config);
  std::int64_t now_us = 1'000'000;
  std::optional<std::uint32_t> last_released;
  std::uint64_t pushed = 0;
  std::uint64_t restarts = 0;
  std::uint64_t nacks = 0;
  auto check_frames = [&] {
    // Frame order holds within one stream; a resync or an SSRC switch starts a new one.
    const auto& st = assembler.stats();
    if (st.resyncs + st.ssrc_switches != restarts) {
      restarts = st.resyncs + st.ssrc_switches;
      last_released.reset();
    }
    for (const auto& f : assembler.take_frames()) {
      // Each frame serially later than the one before (RFC 1982 on 32 bits): a forged index
      // 2^31 or more ahead is old, not new (docs/RELIABILITY.md, assembler finding).
      if (last_released) GAZECAST_FUZZ_CHECK(static_cast<std::int32_t>(f.frame_index - *last_released) > 0);
      last_released = f.frame_index;
      GAZECAST_FUZZ_CHECK(f.packets > 0);
    }
    (void)assembler.take_drops();
  };
  std::size_t at = 0;
  while (at < size) {
    std::size_t len = size - at;
    std::uint8_t step = 0;
    if (size - at >= 3) {
      len = (static_cast<std::size_t>(data[at]) << 8) | data[at + 1];
      step = data[at + 2];
      at += 3;
      len = std::min(len, size - at);
    }
    now_us += static_cast<std::int64_t>(step) * 250;
    assembler.push(std::span<const std::uint8_t>(data + at, len), now_us);
    ++pushed;
    at += len;
    check_frames();
    nacks += assembler.take_nacks(now_us).size();
    if (auto d = assembler.next_deadline_us()) GAZECAST_FUZZ_CHECK(*d > now_us - 10'000'000'000LL);
  }
  assembler.poll(now_us + 1'000'000);
  check_frames();
  const auto& s = assembler.stats();
  GAZECAST_FUZZ_CHECK(s.datagrams == pushed);
  GAZECAST_FUZZ_CHECK(s.packets_accepted <= s.datagrams);
  GAZECAST_FUZZ_CHECK(s.nack_requests == nacks);
  GAZECAST_FUZZ_CHECK(s.nack_recovered <= s.nacked_packets && s.nacked_packets + s.nack_probes <= s.nack_requests);
  GAZECAST_FUZZ_CHECK(s.corrupt <= s.garbage);
  GAZECAST_FUZZ_CHECK(s.frames_dropped == s.dropped_incomplete + s.dropped_missing + s.dropped_malformed + s.dropped_overflow);
  (void)to_json(s);
  return 0;
}
