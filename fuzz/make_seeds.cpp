// Writes the seed files that our own serialisers produce, into fuzz/corpus/<target>/gen-*:
// RTP datagrams of a small H.264 stream (SPS, PPS, an IDR slice split into FU-A fragments,
// a P slice), datagram sequences for the assembler (in order, reordered, with a loss and a
// duplicate), a few back-channel messages, and tiny valid sampling masks. The volume, NIfTI,
// gaze, transfer-function and layout seeds are text or written by fuzz/make_seeds.py.
//   build-fuzz/bin/fuzz-make-seeds fuzz/corpus
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <vector>

#include "gazecast/client/back_channel.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/rtp.hpp"
#include "gazecast/stippling/mask.hpp"

namespace fs = std::filesystem;
using namespace gazecast;

namespace {

void write(const fs::path& path, std::span<const std::uint8_t> bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

std::vector<std::uint8_t> nal(std::uint8_t header, std::size_t size) {
  std::vector<std::uint8_t> n(size);
  n[0] = header;
  for (std::size_t i = 1; i < size; ++i) n[i] = static_cast<std::uint8_t>(1 + (i * 131u) % 251u);
  return n;
}

// The packets of frame `index` (I frame with parameter sets when `idr`).
std::vector<std::vector<std::uint8_t>> frame(client::H264Packetizer& p, std::uint32_t index, bool idr) {
  std::vector<std::vector<std::uint8_t>> nals;
  if (idr) {
    nals.push_back(nal(0x67, 12));   // SPS
    nals.push_back(nal(0x68, 5));    // PPS
    nals.push_back(nal(0x65, 700));  // IDR slice, two FU-A fragments at 400 bytes
  } else {
    nals.push_back(nal(0x41, 90));   // P slice
  }
  std::vector<std::span<const std::uint8_t>> views(nals.begin(), nals.end());
  return p.packetize(views, index * 3000u, 1'000'000u + index * 33'333u, index);
}

// Assembler input records: [u16 BE length][u8 step][bytes].
void record(std::vector<std::uint8_t>& out, std::span<const std::uint8_t> d, std::uint8_t step) {
  out.push_back(static_cast<std::uint8_t>(d.size() >> 8));
  out.push_back(static_cast<std::uint8_t>(d.size()));
  out.push_back(step);
  out.insert(out.end(), d.begin(), d.end());
}

stippling::SamplingMask tiny_mask(int rays_every) {
  stippling::SamplingMask m;
  m.screen_width = 2;
  m.screen_height = 2;
  m.mask_width = 4;
  m.mask_height = 4;
  m.seed = 7;
  m.ray_area = 1.0;
  m.iterations = 1;
  // Rays at pixel centres in Morton order; every pixel takes its nearest ray (weight one).
  std::vector<std::pair<std::uint32_t, std::pair<int, int>>> px;
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) px.push_back({stippling::morton_code(x, y), {x, y}});
  std::sort(px.begin(), px.end());
  std::vector<std::pair<int, int>> rays;
  for (std::size_t i = 0; i < px.size(); i += static_cast<std::size_t>(rays_every)) rays.push_back(px[i].second);
  for (auto [x, y] : rays) {
    m.ray_x.push_back(static_cast<float>(x) + 0.5f);
    m.ray_y.push_back(static_cast<float>(y) + 0.5f);
  }
  m.slots = 1;
  m.index_bits = stippling::index_bits_for(rays.size());
  m.weight_bits = 32 - m.index_bits;
  const std::uint32_t one = static_cast<std::uint32_t>((1ull << m.weight_bits) - 1ull);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      std::uint32_t best = 0;
      int best_d = 1 << 30;
      for (std::size_t i = 0; i < rays.size(); ++i) {
        const int d = (rays[i].first - x) * (rays[i].first - x) + (rays[i].second - y) * (rays[i].second - y);
        if (d < best_d) {
          best_d = d;
          best = static_cast<std::uint32_t>(i);
        }
      }
      m.neighbours.push_back((one << m.index_bits) | best);
    }
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz-make-seeds <fuzz/corpus>\n");
    return 2;
  }
  const fs::path root = argv[1];
  client::PacketizerConfig pc;
  pc.ssrc = 0x1234abcd;
  pc.first_sequence = 65530;  // wraps inside the seeds
  pc.max_payload = 400;
  client::H264Packetizer packetizer(pc);
  std::vector<std::vector<std::vector<std::uint8_t>>> frames;
  for (std::uint32_t i = 0; i < 4; ++i) frames.push_back(frame(packetizer, i, i == 0));

  int n = 0;
  for (const auto& f : frames)
    for (const auto& d : f) write(root / "rtp" / ("gen-" + std::to_string(n++)), d);

  std::vector<std::uint8_t> in_order{0x00}, shuffled{0x21}, lossy{0x13};
  for (const auto& f : frames)
    for (const auto& d : f) record(in_order, d, 40);
  for (auto it = frames.rbegin(); it != frames.rend(); ++it)
    for (auto d = it->rbegin(); d != it->rend(); ++d) record(shuffled, *d, 8);
  for (std::size_t k = 0; k < frames.size(); ++k)
    for (std::size_t j = 0; j < frames[k].size(); ++j) {
      if (k == 0 && j == 3) continue;  // one FU-A fragment of the IDR lost
      record(lossy, frames[k][j], 40);
      if (k == 2) record(lossy, frames[k][j], 1);  // duplicated
    }
  write(root / "assembler" / "gen-in-order", in_order);
  write(root / "assembler" / "gen-reversed", shuffled);
  write(root / "assembler" / "gen-loss-dup", lossy);

  const client::BackChannelMsg msgs[] = {
      client::FovealRegionsMsg{3, 123456, {{10, 20, 310, 220}, {900, 0, 1028, 128}}, {{{3, 1.75, 1.5}, {3, 1.125, 0}}}},
      client::KeyframeRequestMsg{2, 9, 555, true},
      client::ByeMsg{1, 777},
  };
  n = 0;
  for (const auto& m : msgs) write(root / "rtp" / ("gen-back-channel-" + std::to_string(n++)), client::encode(m));

  for (int every : {1, 3, 16}) {
    const auto m = tiny_mask(every);
    auto ok = stippling::validate_sampling_mask(m);
    if (!ok.ok()) {
      std::fprintf(stderr, "tiny mask (a ray every %d pixels) does not validate: %s\n", every, ok.error().message.c_str());
      return 1;
    }
    auto bytes = stippling::serialise_sampling_mask(m);
    for (std::uint8_t flags : {0, 1, 3}) {  // harness flags: plain, CRCs repaired, expect 2x2
      std::vector<std::uint8_t> seed{flags};
      seed.insert(seed.end(), bytes.begin(), bytes.end());
      write(root / "mask" / ("gen-every" + std::to_string(every) + "-f" + std::to_string(flags)), seed);
    }
  }
  return 0;
}
