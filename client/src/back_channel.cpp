#include "gazecast/client/back_channel.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace gazecast::client {
namespace {

enum : std::uint8_t { kTypeRegions = 1, kTypeKeyframe = 2, kTypeBye = 3, kTypeNack = 4, kTypeGaze = 16 };

struct Writer {
  std::vector<std::uint8_t> out;
  void u8(std::uint8_t v) { out.push_back(v); }
  void u16(std::uint16_t v) { u8(static_cast<std::uint8_t>(v >> 8)); u8(static_cast<std::uint8_t>(v)); }
  void u32(std::uint32_t v) { u16(static_cast<std::uint16_t>(v >> 16)); u16(static_cast<std::uint16_t>(v)); }
  void u64(std::uint64_t v) { u32(static_cast<std::uint32_t>(v >> 32)); u32(static_cast<std::uint32_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
};

struct Reader {
  std::span<const std::uint8_t> d;
  std::size_t pos = 0;
  bool ok = true;
  bool need(std::size_t n) {
    if (!ok || d.size() - pos < n) ok = false;
    return ok;
  }
  std::uint8_t u8() { return need(1) ? d[pos++] : 0; }
  std::uint16_t u16() { std::uint16_t hi = u8(); return static_cast<std::uint16_t>((hi << 8) | u8()); }
  std::uint32_t u32() { std::uint32_t hi = u16(); return (hi << 16) | u16(); }
  std::uint64_t u64() { std::uint64_t hi = u32(); return (hi << 32) | u32(); }
  float f32() { return std::bit_cast<float>(u32()); }
};

void header(Writer& w, std::uint8_t type) {
  w.u32(kBackChannelMagic);
  w.u8(kBackChannelVersion);
  w.u8(type);
}

std::nullopt_t fail(std::string* error, const char* what) {
  if (error) *error = what;
  return std::nullopt;
}

}  // namespace

std::vector<NackEntry> pack_nacks(std::vector<std::uint16_t> seqs) {
  // Sorted in wrap-around order: relative to the first number asked for, so 65535, 0, 1 stay
  // together in one entry.
  std::vector<NackEntry> out;
  if (seqs.empty()) return out;
  const std::uint16_t origin = seqs.front();
  std::sort(seqs.begin(), seqs.end(), [origin](std::uint16_t a, std::uint16_t b) {
    return static_cast<std::uint16_t>(a - origin) < static_cast<std::uint16_t>(b - origin);
  });
  for (std::uint16_t s : seqs) {
    if (!out.empty()) {
      const auto d = static_cast<std::uint16_t>(s - out.back().pid);
      if (d == 0) continue;
      if (d <= 16) {
        out.back().blp = static_cast<std::uint16_t>(out.back().blp | (1u << (d - 1)));
        continue;
      }
    }
    if (out.size() == kMaxNackEntries) break;
    out.push_back({s, 0});
  }
  return out;
}

std::vector<std::uint16_t> unpack_nacks(const std::vector<NackEntry>& entries) {
  std::vector<std::uint16_t> out;
  for (const auto& e : entries) {
    out.push_back(e.pid);
    for (int i = 0; i < 16; ++i)
      if (e.blp & (1u << i)) out.push_back(static_cast<std::uint16_t>(e.pid + i + 1));
  }
  return out;
}

std::vector<std::uint8_t> encode(const BackChannelMsg& msg) {
  Writer w;
  if (const auto* r = std::get_if<FovealRegionsMsg>(&msg)) {
    header(w, kTypeRegions);
    w.u32(r->seq);
    w.u64(r->sent_us);
    const std::size_t n = r->regions.size() < kMaxRegions ? r->regions.size() : kMaxRegions;
    w.u16(static_cast<std::uint16_t>(n));
    for (std::size_t i = 0; i < n; ++i) {
      const auto& rect = r->regions[i];
      w.f32(static_cast<float>(rect.x0));
      w.f32(static_cast<float>(rect.y0));
      w.f32(static_cast<float>(rect.x1));
      w.f32(static_cast<float>(rect.y1));
    }
    const std::size_t v = std::min(r->viewers.size(), kMaxViewers);
    w.u16(static_cast<std::uint16_t>(v));
    for (std::size_t i = 0; i < v; ++i)
      for (const auto& p : {r->viewers[i].eye, r->viewers[i].gaze}) {
        w.f32(static_cast<float>(p.x));
        w.f32(static_cast<float>(p.y));
        w.f32(static_cast<float>(p.z));
      }
  } else if (const auto* k = std::get_if<KeyframeRequestMsg>(&msg)) {
    header(w, kTypeKeyframe);
    w.u16(k->node);
    w.u8(k->hello ? 1 : 0);
    w.u32(k->seq);
    w.u64(k->sent_us);
  } else if (const auto* b = std::get_if<ByeMsg>(&msg)) {
    header(w, kTypeBye);
    w.u16(b->node);
    w.u64(b->sent_us);
  } else if (const auto* n = std::get_if<NackMsg>(&msg)) {
    header(w, kTypeNack);
    w.u16(n->node);
    w.u32(n->ssrc);
    w.u64(n->sent_us);
    const std::size_t count = std::min(n->entries.size(), kMaxNackEntries);
    w.u16(static_cast<std::uint16_t>(count));
    for (std::size_t i = 0; i < count; ++i) {
      w.u16(n->entries[i].pid);
      w.u16(n->entries[i].blp);
    }
  } else if (const auto* g = std::get_if<GazeSampleMsg>(&msg)) {
    header(w, kTypeGaze);
    w.u32(g->seq);
    w.u64(g->capture_us);
    w.f32(g->x_px);
    w.f32(g->y_px);
    w.u8(static_cast<std::uint8_t>((g->valid ? 1 : 0) | (g->saccade ? 2 : 0)));
    w.u64(g->mask_hash);
  }
  return w.out;
}

std::optional<BackChannelMsg> decode_back_channel(std::span<const std::uint8_t> d, std::string* error) {
  Reader r{d};
  if (r.u32() != kBackChannelMagic || !r.ok) return fail(error, "not a gazecast back-channel message");
  if (r.u8() != kBackChannelVersion) return fail(error, "unknown back-channel version");
  const std::uint8_t type = r.u8();
  if (!r.ok) return fail(error, "truncated header");
  switch (type) {
    case kTypeRegions: {
      FovealRegionsMsg m;
      m.seq = r.u32();
      m.sent_us = r.u64();
      const std::size_t n = r.u16();
      if (!r.ok) return fail(error, "truncated regions message");
      if (n > kMaxRegions) return fail(error, "too many regions");
      if (!r.need(n * 16)) return fail(error, "regions past the end");
      for (std::size_t i = 0; i < n; ++i) {
        foveation::PixelRect rect;
        rect.x0 = r.f32();
        rect.y0 = r.f32();
        rect.x1 = r.f32();
        rect.y1 = r.f32();
        if (!std::isfinite(rect.x0) || !std::isfinite(rect.y0) || !std::isfinite(rect.x1) || !std::isfinite(rect.y1))
          return fail(error, "region coordinate not finite");
        m.regions.push_back(rect);
      }
      const std::size_t v = r.u16();
      if (!r.ok) return fail(error, "truncated regions message (no viewer count)");
      if (v > kMaxViewers) return fail(error, "too many viewers");
      if (d.size() - r.pos != v * 24) return fail(error, "bad viewers length");
      for (std::size_t i = 0; i < v; ++i) {
        foveation::Viewer viewer;
        for (auto* p : {&viewer.eye, &viewer.gaze}) {
          p->x = r.f32();
          p->y = r.f32();
          p->z = r.f32();
          if (!std::isfinite(p->x) || !std::isfinite(p->y) || !std::isfinite(p->z))
            return fail(error, "viewer coordinate not finite");
        }
        m.viewers.push_back(viewer);
      }
      return m;
    }
    case kTypeKeyframe: {
      KeyframeRequestMsg m;
      m.node = r.u16();
      m.hello = r.u8() != 0;
      m.seq = r.u32();
      m.sent_us = r.u64();
      if (!r.ok || r.pos != d.size()) return fail(error, "bad key-frame request length");
      return m;
    }
    case kTypeBye: {
      ByeMsg m;
      m.node = r.u16();
      m.sent_us = r.u64();
      if (!r.ok || r.pos != d.size()) return fail(error, "bad bye length");
      return m;
    }
    case kTypeNack: {
      NackMsg m;
      m.node = r.u16();
      m.ssrc = r.u32();
      m.sent_us = r.u64();
      const std::size_t n = r.u16();
      if (!r.ok) return fail(error, "truncated NACK");
      if (n == 0 || n > kMaxNackEntries) return fail(error, "NACK entry count out of range");
      if (d.size() - r.pos != n * 4) return fail(error, "bad NACK length");
      for (std::size_t i = 0; i < n; ++i) {
        NackEntry e;
        e.pid = r.u16();
        e.blp = r.u16();
        m.entries.push_back(e);
      }
      return m;
    }
    case kTypeGaze: {
      GazeSampleMsg m;
      m.seq = r.u32();
      m.capture_us = r.u64();
      m.x_px = r.f32();
      m.y_px = r.f32();
      const std::uint8_t flags = r.u8();
      m.mask_hash = r.u64();
      if (!r.ok || r.pos != d.size()) return fail(error, "bad gaze sample length");
      if (flags > 3) return fail(error, "unknown gaze sample flags");
      m.valid = (flags & 1) != 0;
      m.saccade = (flags & 2) != 0;
      if (m.valid && (!std::isfinite(m.x_px) || !std::isfinite(m.y_px))) return fail(error, "gaze position not finite");
      return m;
    }
    default:
      return fail(error, "unknown back-channel message type");
  }
}

}  // namespace gazecast::client
