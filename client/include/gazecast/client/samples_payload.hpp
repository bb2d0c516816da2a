#pragma once
// The remote session's samples payload (issue 16, docs/PROTOCOL.md "Samples payload"): the
// colours of the rays a foveated frame cast for one viewer's gaze, in the mask's (Morton) order,
// split into chunks that each fit one RTP datagram and decode on their own, so a lost datagram
// loses exactly its range of rays. Both ends hold the same sampling mask (checked by a content
// hash); from the mask and the integer gaze offset in every chunk the client knows which mask
// rays the colours belong to (stippling::rays_on_screen). No sockets here: cheap to test and fuzz.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "gazecast/client/rtp.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

inline constexpr std::uint8_t kPayloadTypeSamples = 97;      // dynamic PT of the samples stream
inline constexpr std::uint32_t kSamplesMagic = 0x475A534D;   // "GZSM"
inline constexpr std::uint8_t kSamplesVersion = 1;
inline constexpr std::size_t kSamplesHeaderBytes = 48;
// Largest payload a chunk may have (RTP header and extensions come on top: ~1240 bytes per
// datagram, below every Ethernet path MTU).
inline constexpr std::size_t kSamplesMaxPayload = 1200;

enum class SamplesCoder : std::uint8_t {
  raw = 0,         // 4 bytes per ray (R, G, B, A)
  zstd_delta = 1,  // per channel: byte difference to the previous ray of the chunk, planar, zstd
  // The H.264 access unit of the frame's level-packed picture (remote_levels.hpp): the frame's
  // "rays" are the access unit's bytes (rays_cast = its length, first_ray = a chunk's offset),
  // chunks cut at NAL unit boundaries where they fit.
  x264_levels = 2,
};
const char* to_string(SamplesCoder coder);

// What every chunk of a frame repeats, so any chunk that arrives can be placed on its own.
struct SamplesFrameInfo {
  std::uint32_t frame_index = 0;
  std::int16_t gaze_x = 0;  // the integer gaze the mask was centred on (renderer::mask_gaze)
  std::int16_t gaze_y = 0;
  std::uint64_t mask_hash = 0;        // mask_content_hash of the server's mask file
  std::uint64_t gaze_capture_us = 0;  // the client's capture time of the gaze used (its clock, echoed)
  std::uint32_t rays_cast = 0;        // rays of the whole frame
  bool restart_history = false;       // camera / transfer function change or saccade: temporal restarts
  SamplesCoder coder = SamplesCoder::zstd_delta;
  bool operator==(const SamplesFrameInfo&) const = default;
};

struct SamplesChunk {
  SamplesFrameInfo frame;
  std::uint32_t first_ray = 0;   // index into the frame's cast list
  std::uint16_t chunk_index = 0;
  std::uint16_t chunk_count = 0;  // 0: a header-only reply (the server's mask identity, nothing cast)
  std::vector<std::uint32_t> colours;  // packed RGBA8 (r | g << 8 | b << 16 | a << 24)
  std::vector<std::uint8_t> bytes;     // x264_levels: the access unit's bytes first_ray.. of this chunk
};

struct SamplesCodecOptions {
  SamplesCoder coder = SamplesCoder::zstd_delta;
  int zstd_level = 3;
  std::size_t max_payload = kSamplesMaxPayload;
};

// The payloads (without RTP header) of one frame: every ray of `colours` (the cast list, frame
// .rays_cast of them) in exactly one chunk, chunks in ray order, each at most max_payload bytes.
// An empty `colours` gives one header-only chunk (chunk_count 0).
Result<std::vector<std::vector<std::uint8_t>>> encode_samples(const SamplesFrameInfo& frame,
                                                              std::span<const std::uint32_t> colours,
                                                              const SamplesCodecOptions& options = {});
// x264_levels: the payloads of one frame's access unit (Annex B): every byte in exactly one
// chunk, in order; a chunk ends at a NAL unit's start code when the next NAL unit does not fit
// (one larger than a chunk is cut), so a lost datagram mostly costs whole slices.
Result<std::vector<std::vector<std::uint8_t>>> encode_samples_bitstream(const SamplesFrameInfo& frame,
                                                                        std::span<const std::uint8_t> annex_b,
                                                                        std::size_t max_payload = kSamplesMaxPayload);
// Where Annex B start codes (00 00 01, or 00 00 00 01) begin.
std::vector<std::size_t> annex_b_starts(std::span<const std::uint8_t> annex_b);
// Whether an access unit holds an IDR slice (NAL unit type 5): a decoder can start there.
bool annex_b_has_idr(std::span<const std::uint8_t> annex_b);

// Parses and decodes one payload; every length and range is checked against the datagram and
// the header ("samples payload: ..." says what was wrong).
Result<SamplesChunk> decode_samples_chunk(std::span<const std::uint8_t> payload);

// One frame's cast list as it arrives: chunks in any order, duplicates ignored; which rays are
// still missing. A chunk of another frame, or one whose header disagrees with the first chunk's,
// is refused.
class SamplesFrameAssembly {
 public:
  explicit SamplesFrameAssembly(const SamplesFrameInfo& frame);
  Status add(const SamplesChunk& chunk);
  const SamplesFrameInfo& frame() const { return frame_; }
  bool complete() const { return received_rays_ == frame_.rays_cast && chunks_seen_ > 0; }
  std::size_t received_rays() const { return received_rays_; }
  std::size_t chunks_received() const { return chunks_seen_; }
  int chunk_count() const { return chunk_count_; }  // -1 until a chunk said
  const std::vector<std::uint32_t>& colours() const { return colours_; }
  const std::vector<std::uint8_t>& bytes() const { return bytes_; }  // x264_levels
  // 1 for every cast ray whose colour arrived (x264_levels: every byte).
  const std::vector<std::uint8_t>& received() const { return received_; }

 private:
  SamplesFrameInfo frame_;
  std::vector<std::uint32_t> colours_;
  std::vector<std::uint8_t> bytes_;
  std::vector<std::uint8_t> received_;
  std::vector<std::uint8_t> chunk_seen_;
  std::size_t received_rays_ = 0;
  std::size_t chunks_seen_ = 0;
  int chunk_count_ = -1;
};

// The RTP datagrams of one frame's payloads: sequence numbers from `sequence` on (advanced),
// frame-info and capture-time extensions, payload CRC, marker on the last.
std::vector<std::vector<std::uint8_t>> packetize_samples(const std::vector<std::vector<std::uint8_t>>& payloads,
                                                         std::uint32_t ssrc, std::uint16_t& sequence,
                                                         std::uint32_t rtp_timestamp, std::uint64_t capture_us);
// A received datagram: RTP checked (version, payload type, CRC), then the payload decoded.
Result<SamplesChunk> parse_samples_datagram(std::span<const std::uint8_t> datagram, RtpHeader* header = nullptr);

// The mask's identity: 64-bit FNV-1a over the bytes of its file, the same on both ends.
std::uint64_t mask_content_hash(std::span<const std::uint8_t> bytes);
Result<std::uint64_t> mask_file_hash(const std::filesystem::path& file);
std::string hash_hex(std::uint64_t hash);

}  // namespace gazecast::client
