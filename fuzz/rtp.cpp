// RTP header + extension parsing, the H.264 depacketiser and the back-channel decoder on
// arbitrary datagrams. A datagram that parses must survive write_rtp -> parse_rtp unchanged.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "fuzz_util.hpp"
#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/rtp.hpp"

using namespace gazecast::client;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  std::string error;
  if (auto packet = parse_rtp(in, &error)) {
    GAZECAST_FUZZ_CHECK(packet->payload.data() >= data && packet->payload.data() + packet->payload.size() <= data + size);
    const std::span<const std::uint8_t> one[] = {packet->payload};
    (void)depacketize(one);

    std::vector<std::uint8_t> again;
    write_rtp(packet->header, packet->payload, again);
    GAZECAST_FUZZ_CHECK(again.size() == rtp_header_size(packet->header) + packet->payload.size());
    auto reparsed = parse_rtp(again);
    GAZECAST_FUZZ_CHECK(reparsed.has_value());
    const RtpHeader& a = packet->header;
    const RtpHeader& b = reparsed->header;
    GAZECAST_FUZZ_CHECK(a.marker == b.marker && a.payload_type == b.payload_type && a.sequence == b.sequence &&
                        a.timestamp == b.timestamp && a.ssrc == b.ssrc && a.capture_time_us == b.capture_time_us);
    GAZECAST_FUZZ_CHECK(a.frame_info.has_value() == b.frame_info.has_value());
    if (a.frame_info) {
      GAZECAST_FUZZ_CHECK(a.frame_info->frame_index == b.frame_info->frame_index &&
                          a.frame_info->packet_index == b.frame_info->packet_index &&
                          a.frame_info->packet_count == b.frame_info->packet_count);
    }
    GAZECAST_FUZZ_CHECK(reparsed->payload.size() == packet->payload.size());
  } else {
    GAZECAST_FUZZ_CHECK(!error.empty());
  }

  // The same bytes as a frame: Annex B start codes split them into payloads (one per packet).
  const auto units = split_annex_b(in);
  for (auto u : units) GAZECAST_FUZZ_CHECK(u.data() >= data && u.data() + u.size() <= data + size);
  auto frame = depacketize(units);
  if (!frame.ok()) GAZECAST_FUZZ_CHECK(!frame.error().message.empty());

  std::string bc_error;
  if (auto msg = decode_back_channel(in, &bc_error)) {
    (void)encode(*msg);
  }
  return 0;
}
