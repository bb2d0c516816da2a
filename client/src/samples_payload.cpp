#include "gazecast/client/samples_payload.hpp"
#include "byte_order.hpp"

#include <zstd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <memory>

namespace gazecast::client {
namespace {

using wire::get16, wire::get32, wire::get64, wire::put16, wire::put32, wire::put64;

Error bad(const std::string& what) { return Error{"samples payload: " + what}; }

void write_header(std::vector<std::uint8_t>& o, const SamplesFrameInfo& f, std::uint32_t first, std::uint16_t count,
                  std::uint16_t index, std::uint16_t chunks, std::uint16_t coded) {
  put32(o, kSamplesMagic);
  o.push_back(kSamplesVersion);
  o.push_back(static_cast<std::uint8_t>(f.coder));
  o.push_back(f.restart_history ? 1 : 0);
  o.push_back(0);
  put32(o, f.frame_index);
  put16(o, static_cast<std::uint16_t>(f.gaze_x));
  put16(o, static_cast<std::uint16_t>(f.gaze_y));
  put64(o, f.mask_hash);
  put64(o, f.gaze_capture_us);
  put32(o, f.rays_cast);
  put32(o, first);
  put16(o, count);
  put16(o, index);
  put16(o, chunks);
  put16(o, coded);
}

// Planar byte deltas: channel c of ray k minus channel c of ray k - 1 (ray -1 is all zero).
// Neighbouring rays in Morton order lie close on screen, so most deltas are near zero.
std::vector<std::uint8_t> delta_planes(std::span<const std::uint32_t> colours) {
  const std::size_t n = colours.size();
  std::vector<std::uint8_t> out(4 * n);
  std::uint32_t prev = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t c = colours[k];
    for (int ch = 0; ch < 4; ++ch) {
      auto a = static_cast<std::uint8_t>(c >> (8 * ch)), b = static_cast<std::uint8_t>(prev >> (8 * ch));
      out[static_cast<std::size_t>(ch) * n + k] = static_cast<std::uint8_t>(a - b);
    }
    prev = c;
  }
  return out;
}

std::vector<std::uint32_t> undelta_planes(const std::uint8_t* planes, std::size_t n) {
  std::vector<std::uint32_t> out(n);
  std::uint8_t prev[4] = {0, 0, 0, 0};
  for (std::size_t k = 0; k < n; ++k) {
    std::uint32_t c = 0;
    for (int ch = 0; ch < 4; ++ch) {
      prev[ch] = static_cast<std::uint8_t>(prev[ch] + planes[static_cast<std::size_t>(ch) * n + k]);
      c |= static_cast<std::uint32_t>(prev[ch]) << (8 * ch);
    }
    out[k] = c;
  }
  return out;
}

Result<std::vector<std::uint8_t>> code_chunk(std::span<const std::uint32_t> colours, const SamplesCodecOptions& o,
                                             ZSTD_CCtx* cctx) {
  if (o.coder == SamplesCoder::raw) {
    std::vector<std::uint8_t> out;
    out.reserve(4 * colours.size());
    for (std::uint32_t c : colours)
      for (int ch = 0; ch < 4; ++ch) out.push_back(static_cast<std::uint8_t>(c >> (8 * ch)));
    return out;
  }
  std::vector<std::uint8_t> planes = delta_planes(colours);
  std::vector<std::uint8_t> out(ZSTD_compressBound(planes.size()));
  const std::size_t n = ZSTD_compressCCtx(cctx, out.data(), out.size(), planes.data(), planes.size(), o.zstd_level);
  if (ZSTD_isError(n)) return bad(std::string("zstd: ") + ZSTD_getErrorName(n));
  out.resize(n);
  return out;
}

}  // namespace

const char* to_string(SamplesCoder coder) {
  switch (coder) {
    case SamplesCoder::raw: return "raw";
    case SamplesCoder::zstd_delta: return "zstd-delta";
    case SamplesCoder::x264_levels: return "x264-levels";
  }
  return "unknown";
}

Result<std::vector<std::vector<std::uint8_t>>> encode_samples(const SamplesFrameInfo& frame_in,
                                                              std::span<const std::uint32_t> colours,
                                                              const SamplesCodecOptions& o) {
  if (o.max_payload < kSamplesHeaderBytes + 64 || o.max_payload > 65000) return bad("max_payload out of range");
  if (o.coder == SamplesCoder::x264_levels) return bad("x264-levels frames are coded by encode_samples_bitstream");
  SamplesFrameInfo frame = frame_in;
  frame.coder = o.coder;
  frame.rays_cast = static_cast<std::uint32_t>(colours.size());
  std::vector<std::vector<std::uint8_t>> out;
  if (colours.empty()) {
    out.emplace_back();
    write_header(out.back(), frame, 0, 0, 0, 0, 0);
    return out;
  }
  const std::size_t room = o.max_payload - kSamplesHeaderBytes;
  std::unique_ptr<ZSTD_CCtx, decltype(&ZSTD_freeCCtx)> cctx(ZSTD_createCCtx(), ZSTD_freeCCtx);
  if (!cctx) return bad("zstd: no compression context");
  struct Coded {
    std::uint32_t first;
    std::uint16_t count;
    std::vector<std::uint8_t> bytes;
  };
  std::vector<Coded> chunks;
  // Rays per chunk: the raw coder's fixed count, or for zstd a guess from the previous chunk's
  // ratio, shrunk until the chunk fits. Chunks are coded independently: one lost datagram costs
  // only its rays.
  std::size_t guess = o.coder == SamplesCoder::raw ? room / 4 : room;  // zstd: start at 1 byte per ray
  std::size_t at = 0;
  while (at < colours.size()) {
    std::size_t n = std::min({guess, colours.size() - at, std::size_t{65535}});
    for (;;) {
      auto coded = code_chunk(colours.subspan(at, n), o, cctx.get());
      if (!coded) return coded.error();
      if (coded->size() <= room) {
        chunks.push_back({static_cast<std::uint32_t>(at), static_cast<std::uint16_t>(n), std::move(coded).value()});
        break;
      }
      if (n == 1) return bad("one ray does not fit max_payload");
      // Scale by how far over it was, with a margin: compressed size grows about linearly.
      n = std::max<std::size_t>(1, std::min(n - 1, n * room * 15 / (coded->size() * 16)));
    }
    const Coded& last = chunks.back();
    at += last.count;
    if (o.coder != SamplesCoder::raw) {
      // Next guess: fill the room at this chunk's bytes per ray (slightly optimistic; a miss costs a retry).
      guess = std::max<std::size_t>(16, last.count * room / std::max<std::size_t>(1, last.bytes.size()));
    }
  }
  if (chunks.size() > 65535) return bad("frame needs more than 65535 chunks");
  for (std::size_t i = 0; i < chunks.size(); ++i) {
    std::vector<std::uint8_t> p;
    p.reserve(kSamplesHeaderBytes + chunks[i].bytes.size());
    write_header(p, frame, chunks[i].first, chunks[i].count, static_cast<std::uint16_t>(i),
                 static_cast<std::uint16_t>(chunks.size()), static_cast<std::uint16_t>(chunks[i].bytes.size()));
    p.insert(p.end(), chunks[i].bytes.begin(), chunks[i].bytes.end());
    out.push_back(std::move(p));
  }
  return out;
}

std::vector<std::size_t> annex_b_starts(std::span<const std::uint8_t> b) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i + 2 < b.size(); ++i) {
    if (b[i] != 0 || b[i + 1] != 0) continue;
    if (b[i + 2] == 1) {
      out.push_back(i > 0 && b[i - 1] == 0 ? i - 1 : i);
      i += 2;
    }
  }
  return out;
}

bool annex_b_has_idr(std::span<const std::uint8_t> b) {
  for (std::size_t s : annex_b_starts(b)) {
    const std::size_t at = s + (b[s + 2] == 1 ? 3 : 4);
    if (at < b.size() && (b[at] & 0x1f) == 5) return true;
  }
  return false;
}

Result<std::vector<std::vector<std::uint8_t>>> encode_samples_bitstream(const SamplesFrameInfo& frame_in,
                                                                        std::span<const std::uint8_t> au,
                                                                        std::size_t max_payload) {
  if (max_payload < kSamplesHeaderBytes + 64 || max_payload > 65000) return bad("max_payload out of range");
  if (au.empty()) return bad("an empty access unit");
  if (au.size() > 0xffffffffu) return bad("access unit too large");
  SamplesFrameInfo frame = frame_in;
  frame.coder = SamplesCoder::x264_levels;
  frame.rays_cast = static_cast<std::uint32_t>(au.size());
  const std::size_t room = max_payload - kSamplesHeaderBytes;
  auto starts = annex_b_starts(au);
  starts.push_back(au.size());
  std::vector<std::pair<std::size_t, std::size_t>> cuts;  // [begin, end)
  // NAL units (bytes before the first start code count as one) join the open chunk while they
  // fit; one that does not closes it, and one longer than a chunk is cut into full chunks.
  std::size_t begin = 0, end = 0, nal_begin = 0;
  for (std::size_t k = 0; k < starts.size(); ++k) {
    const std::size_t nal_end = starts[k];
    if (nal_end <= nal_begin) continue;
    if (nal_end - begin > room && end > begin) {
      cuts.push_back({begin, end});
      begin = end;
    }
    while (nal_end - begin > room) {
      cuts.push_back({begin, begin + room});
      begin += room;
    }
    end = nal_end;
    nal_begin = nal_end;
  }
  if (end > begin) cuts.push_back({begin, end});
  if (cuts.size() > 65535) return bad("frame needs more than 65535 chunks");
  std::vector<std::vector<std::uint8_t>> out;
  for (std::size_t i = 0; i < cuts.size(); ++i) {
    const auto [b, e] = cuts[i];
    std::vector<std::uint8_t> p;
    p.reserve(kSamplesHeaderBytes + (e - b));
    write_header(p, frame, static_cast<std::uint32_t>(b), static_cast<std::uint16_t>(e - b), static_cast<std::uint16_t>(i),
                 static_cast<std::uint16_t>(cuts.size()), static_cast<std::uint16_t>(e - b));
    p.insert(p.end(), au.begin() + static_cast<std::ptrdiff_t>(b), au.begin() + static_cast<std::ptrdiff_t>(e));
    out.push_back(std::move(p));
  }
  return out;
}

Result<SamplesChunk> decode_samples_chunk(std::span<const std::uint8_t> d) {
  if (d.size() < kSamplesHeaderBytes)
    return bad("datagram of " + std::to_string(d.size()) + " bytes is shorter than the 48-byte header");
  const std::uint8_t* p = d.data();
  if (get32(p) != kSamplesMagic) return bad("not a samples payload (magic)");
  if (p[4] != kSamplesVersion) return bad("unknown version " + std::to_string(p[4]));
  if (p[5] > 2) return bad("unknown coder " + std::to_string(p[5]));
  if (p[6] > 1 || p[7] != 0) return bad("reserved flag bits set");
  SamplesChunk c;
  c.frame.coder = static_cast<SamplesCoder>(p[5]);
  c.frame.restart_history = p[6] != 0;
  c.frame.frame_index = get32(p + 8);
  c.frame.gaze_x = static_cast<std::int16_t>(get16(p + 12));
  c.frame.gaze_y = static_cast<std::int16_t>(get16(p + 14));
  c.frame.mask_hash = get64(p + 16);
  c.frame.gaze_capture_us = get64(p + 24);
  c.frame.rays_cast = get32(p + 32);
  c.first_ray = get32(p + 36);
  const std::uint16_t count = get16(p + 40);
  c.chunk_index = get16(p + 42);
  c.chunk_count = get16(p + 44);
  const std::size_t coded = get16(p + 46);
  if (d.size() - kSamplesHeaderBytes != coded)
    return bad("coded length " + std::to_string(coded) + " but " + std::to_string(d.size() - kSamplesHeaderBytes) +
               " bytes follow the header (truncated or padded)");
  if (c.chunk_count == 0) {
    if (count != 0 || coded != 0 || c.frame.rays_cast != 0) return bad("header-only chunk carries rays");
    return c;
  }
  if (c.chunk_index >= c.chunk_count) return bad("chunk index past the chunk count");
  if (count == 0) return bad("chunk of zero rays");
  if (static_cast<std::uint64_t>(c.first_ray) + count > c.frame.rays_cast)
    return bad("rays " + std::to_string(c.first_ray) + "+" + std::to_string(count) + " past the frame's " +
               std::to_string(c.frame.rays_cast));
  const std::uint8_t* body = p + kSamplesHeaderBytes;
  if (c.frame.coder == SamplesCoder::x264_levels) {
    if (coded != count) return bad("x264-levels chunk of " + std::to_string(count) + " bytes carries " + std::to_string(coded));
    c.bytes.assign(body, body + coded);
    return c;
  }
  if (c.frame.coder == SamplesCoder::raw) {
    if (coded != 4u * count) return bad("raw chunk of " + std::to_string(count) + " rays is not 4 bytes per ray");
    c.colours.resize(count);
    for (std::size_t k = 0; k < count; ++k) {
      const std::uint8_t* q = body + 4 * k;
      c.colours[k] = q[0] | (q[1] << 8) | (q[2] << 16) | (static_cast<std::uint32_t>(q[3]) << 24);
    }
    return c;
  }
  const unsigned long long size = ZSTD_getFrameContentSize(body, coded);
  if (size == ZSTD_CONTENTSIZE_ERROR || size == ZSTD_CONTENTSIZE_UNKNOWN) return bad("zstd frame header invalid");
  if (size != 4ull * count)
    return bad("zstd frame holds " + std::to_string(size) + " bytes, the header says " + std::to_string(count) + " rays");
  std::vector<std::uint8_t> planes(4u * count);
  const std::size_t n = ZSTD_decompress(planes.data(), planes.size(), body, coded);
  if (ZSTD_isError(n)) return bad(std::string("zstd: ") + ZSTD_getErrorName(n));
  if (n != planes.size()) return bad("zstd frame shorter than its content size");
  c.colours = undelta_planes(planes.data(), count);
  return c;
}

SamplesFrameAssembly::SamplesFrameAssembly(const SamplesFrameInfo& frame) : frame_(frame), received_(frame.rays_cast, 0) {
  if (frame.coder == SamplesCoder::x264_levels) bytes_.assign(frame.rays_cast, 0);
  else colours_.assign(frame.rays_cast, 0u);
}

Status SamplesFrameAssembly::add(const SamplesChunk& c) {
  SamplesFrameInfo f = c.frame;
  f.gaze_capture_us = frame_.gaze_capture_us;  // may differ for a retransmission: not identity
  if (!(f == frame_)) return bad("chunk of frame " + std::to_string(c.frame.frame_index) + " disagrees with its frame header");
  if (c.chunk_count == 0) return bad("header-only chunk in a frame");
  if (chunk_count_ < 0) {
    chunk_count_ = c.chunk_count;
    chunk_seen_.assign(c.chunk_count, 0);
  } else if (chunk_count_ != c.chunk_count) {
    return bad("chunk count changed within frame " + std::to_string(frame_.frame_index));
  }
  if (chunk_seen_[c.chunk_index]) return ok_status();  // a duplicate or a repaired copy that came twice
  const bool bitstream = frame_.coder == SamplesCoder::x264_levels;
  const std::size_t first = c.first_ray, n = bitstream ? c.bytes.size() : c.colours.size();
  if (first + n > received_.size()) return bad("chunk past the frame's rays");
  for (std::size_t k = 0; k < n; ++k)
    if (received_[first + k]) return bad("chunk overlaps rays already received");
  if (bitstream) std::copy(c.bytes.begin(), c.bytes.end(), bytes_.begin() + static_cast<std::ptrdiff_t>(first));
  else std::copy(c.colours.begin(), c.colours.end(), colours_.begin() + static_cast<std::ptrdiff_t>(first));
  std::fill_n(received_.begin() + static_cast<std::ptrdiff_t>(first), n, std::uint8_t{1});
  chunk_seen_[c.chunk_index] = 1;
  received_rays_ += n;
  ++chunks_seen_;
  return ok_status();
}

std::vector<std::vector<std::uint8_t>> packetize_samples(const std::vector<std::vector<std::uint8_t>>& payloads,
                                                         std::uint32_t ssrc, std::uint16_t& sequence,
                                                         std::uint32_t rtp_timestamp, std::uint64_t capture_us) {
  std::vector<std::vector<std::uint8_t>> out;
  out.reserve(payloads.size());
  for (std::size_t i = 0; i < payloads.size(); ++i) {
    RtpHeader h;
    h.payload_type = kPayloadTypeSamples;
    h.marker = i + 1 == payloads.size();
    h.sequence = sequence++;
    h.timestamp = rtp_timestamp;
    h.ssrc = ssrc;
    h.capture_time_us = capture_us;
    const auto* p = payloads[i].data();
    FrameInfo fi;
    fi.frame_index = payloads[i].size() >= kSamplesHeaderBytes ? get32(p + 8) : 0;
    fi.packet_index = static_cast<std::uint16_t>(i);
    fi.packet_count = static_cast<std::uint16_t>(payloads.size());
    h.frame_info = fi;
    h.payload_crc = crc32(payloads[i]);
    std::vector<std::uint8_t> dg;
    write_rtp(h, payloads[i], dg);
    out.push_back(std::move(dg));
  }
  return out;
}

Result<SamplesChunk> parse_samples_datagram(std::span<const std::uint8_t> datagram, RtpHeader* header) {
  std::string err;
  auto pkt = parse_rtp(datagram, &err);
  if (!pkt) return bad("RTP: " + err);
  if (pkt->header.payload_type != kPayloadTypeSamples)
    return bad("RTP payload type " + std::to_string(pkt->header.payload_type) + " is not the samples stream's " +
               std::to_string(kPayloadTypeSamples));
  if (!payload_intact(*pkt)) return bad("payload CRC mismatch (datagram cut short or altered)");
  if (header) *header = pkt->header;
  return decode_samples_chunk(pkt->payload);
}

std::uint64_t mask_content_hash(std::span<const std::uint8_t> bytes) {
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a 64 offset basis
  for (std::uint8_t b : bytes) {
    h ^= b;
    h *= 1099511628211ull;
  }
  return h;
}

Result<std::uint64_t> mask_file_hash(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return Error{file.string() + ": cannot open the mask file"};
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return Error{file.string() + ": read error"};
  return mask_content_hash(bytes);
}

std::string hash_hex(std::uint64_t hash) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

}  // namespace gazecast::client
