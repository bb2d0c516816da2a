#include "gazecast/client/fec.hpp"
#include "byte_order.hpp"

#include <algorithm>
#include <bit>

namespace gazecast::client {
namespace {

using wire::get16, wire::get32, wire::get64, wire::put16, wire::put32, wire::put64;

std::uint16_t seq_of(std::span<const std::uint8_t> d) { return get16(d.data() + 2); }
std::uint32_t ssrc_of(std::span<const std::uint8_t> d) { return get32(d.data() + 8); }

}  // namespace

FecEncoder::FecEncoder(const FecConfig& c, std::uint32_t fec_ssrc, std::uint16_t first_sequence)
    : cfg_(c), ssrc_(fec_ssrc), sequence_(first_sequence) {
  cfg_.columns = std::clamp(cfg_.columns, 1, static_cast<int>(kFecMaxSpan));
  cfg_.rows = std::max(1, cfg_.rows);
  cfg_.block_frames = std::max(1, cfg_.block_frames);
}

void FecEncoder::add_media(std::span<const std::uint8_t> d) {
  if (d.size() < kRtpFixedHeader) return;
  // A mask names at most kFecMaxSpan packets from its base: a block that would exceed it is
  // closed first, in the middle of a frame if need be (a large IDR).
  if (block_.size() == kFecMaxSpan) {
    // Parity of a block closed early carries the timestamp of the packets it protects.
    auto early = close_block(get32(block_.back().data() + 4));
    pending_.insert(pending_.end(), std::make_move_iterator(early.begin()), std::make_move_iterator(early.end()));
  }
  block_.emplace_back(d.begin(), d.end());
}

std::vector<std::vector<std::uint8_t>> FecEncoder::end_frame(std::uint32_t ts) {
  std::vector<std::vector<std::uint8_t>> out = std::move(pending_);
  pending_.clear();
  ++frames_in_block_;
  const auto full = static_cast<std::size_t>(cfg_.columns) * static_cast<std::size_t>(cfg_.rows);
  if (frames_in_block_ >= cfg_.block_frames || block_.size() >= full) {
    auto more = close_block(ts);
    out.insert(out.end(), std::make_move_iterator(more.begin()), std::make_move_iterator(more.end()));
  }
  return out;
}

std::vector<std::vector<std::uint8_t>> FecEncoder::close_block(std::uint32_t ts) {
  std::vector<std::vector<std::uint8_t>> out;
  const std::size_t n = block_.size();
  frames_in_block_ = 0;
  if (n == 0) return out;
  const auto L = static_cast<std::size_t>(cfg_.columns);
  // Rows: L consecutive packets each (the last row may be shorter).
  for (std::size_t start = 0; start < n; start += L) {
    std::vector<std::size_t> members;
    for (std::size_t i = start; i < std::min(n, start + L); ++i) members.push_back(i);
    out.push_back(parity(members, ts));
  }
  // Columns: only when there are two rows or more (with one row a column is one packet, and
  // its parity a plain copy).
  if (cfg_.rows > 1 && n > L) {
    for (std::size_t c = 0; c < L && c < n; ++c) {
      std::vector<std::size_t> members;
      for (std::size_t i = c; i < n; i += L) members.push_back(i);
      if (members.size() > 1) out.push_back(parity(members, ts));
    }
  }
  block_.clear();
  return out;
}

std::vector<std::uint8_t> FecEncoder::parity(const std::vector<std::size_t>& members, std::uint32_t ts) {
  const std::uint16_t base = seq_of(block_[members.front()]);
  std::uint64_t mask = 0;
  std::uint16_t length = 0;
  std::size_t longest = 0;
  for (std::size_t i : members) {
    mask |= std::uint64_t{1} << static_cast<std::uint16_t>(seq_of(block_[i]) - base);
    length = static_cast<std::uint16_t>(length ^ block_[i].size());
    longest = std::max(longest, block_[i].size());
  }
  std::vector<std::uint8_t> bits(longest, 0);
  for (std::size_t i : members)
    for (std::size_t b = 0; b < block_[i].size(); ++b) bits[b] ^= block_[i][b];
  std::vector<std::uint8_t> out;
  out.reserve(kRtpFixedHeader + kFecHeaderBytes + longest);
  out.push_back(0x80);
  out.push_back(kPayloadTypeFec);
  put16(out, sequence_++);
  put32(out, ts);
  put32(out, ssrc_);
  put32(out, ssrc_of(block_[members.front()]));
  put16(out, base);
  put64(out, mask);
  put16(out, length);
  out.insert(out.end(), bits.begin(), bits.end());
  ++parity_packets_;
  parity_bytes_ += out.size();
  return out;
}

void FecDecoder::remember(std::uint32_t ssrc, std::uint16_t seq, std::vector<std::uint8_t> d) {
  const auto key = std::make_pair(ssrc, seq);
  if (media_.count(key)) return;
  media_.emplace(key, std::move(d));
  media_order_.push_back(key);
  while (media_order_.size() > media_memory_) {
    media_.erase(media_order_.front());
    media_order_.pop_front();
  }
}

bool FecDecoder::have(std::uint32_t ssrc, std::uint16_t seq) const { return media_.count({ssrc, seq}) != 0; }

std::vector<std::vector<std::uint8_t>> FecDecoder::push(std::span<const std::uint8_t> d) {
  std::vector<std::vector<std::uint8_t>> out;
  if (d.size() < kRtpFixedHeader || (d[0] >> 6) != 2) return out;
  if (is_parity(d)) {
    // Our parity packets carry no CSRC and no extension: the FEC header follows the fixed one.
    if (d.size() < kRtpFixedHeader + kFecHeaderBytes || (d[0] & 0x3f) != 0) {
      ++stats_.parity_garbage;
      return out;
    }
    const std::uint8_t* p = d.data() + kRtpFixedHeader;
    Parity par;
    par.media_ssrc = get32(p);
    par.base = get16(p + 4);
    par.mask = get64(p + 6);
    par.length_recovery = get16(p + 14);
    par.bits.assign(d.begin() + static_cast<std::ptrdiff_t>(kRtpFixedHeader + kFecHeaderBytes), d.end());
    if (par.mask == 0 || par.bits.size() < kRtpFixedHeader) {
      ++stats_.parity_garbage;
      return out;
    }
    ++stats_.parity_received;
    parities_.push_back(std::move(par));
    while (parities_.size() > parity_memory_) {
      const Parity& old = parities_.front();
      int missing = 0;
      for (int i = 0; i < 64; ++i)
        if ((old.mask >> i) & 1) missing += have(old.media_ssrc, static_cast<std::uint16_t>(old.base + i)) ? 0 : 1;
      if (missing > 1) ++stats_.parity_useless;
      parities_.pop_front();
    }
  } else {
    remember(ssrc_of(d), seq_of(d), std::vector<std::uint8_t>(d.begin(), d.end()));
  }
  repair(out);
  return out;
}

void FecDecoder::repair(std::vector<std::vector<std::uint8_t>>& out) {
  bool progress = true;
  while (progress) {
    progress = false;
    for (auto it = parities_.begin(); it != parities_.end();) {
      int missing = 0;
      std::uint16_t lost = 0;
      for (int i = 0; i < 64; ++i) {
        if (!((it->mask >> i) & 1)) continue;
        const auto s = static_cast<std::uint16_t>(it->base + i);
        if (!have(it->media_ssrc, s)) {
          ++missing;
          lost = s;
        }
      }
      if (missing == 0) {
        it = parities_.erase(it);  // everything it protects is here: it has done its work
        continue;
      }
      if (missing > 1) {
        ++it;
        continue;
      }
      std::vector<std::uint8_t> bits = it->bits;
      std::uint16_t length = it->length_recovery;
      for (int i = 0; i < 64; ++i) {
        if (!((it->mask >> i) & 1)) continue;
        const auto s = static_cast<std::uint16_t>(it->base + i);
        if (s == lost) continue;
        const auto& m = media_.at({it->media_ssrc, s});
        length = static_cast<std::uint16_t>(length ^ m.size());
        for (std::size_t b = 0; b < m.size() && b < bits.size(); ++b) bits[b] ^= m[b];
      }
      const std::uint32_t media_ssrc = it->media_ssrc;
      it = parities_.erase(it);
      // A length past the parity's own, or bytes that are not our media packet, mean the parity
      // (or a packet it was combined with) was not what it claims: drop the result.
      if (length < kRtpFixedHeader || length > bits.size()) continue;
      bits.resize(length);
      if ((bits[0] >> 6) != 2 || seq_of(bits) != lost || ssrc_of(bits) != media_ssrc) continue;
      ++stats_.recovered;
      remember(media_ssrc, lost, bits);
      out.push_back(std::move(bits));
      progress = true;
    }
  }
}

}  // namespace gazecast::client
