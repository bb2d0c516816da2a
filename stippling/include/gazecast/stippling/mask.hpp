#pragma once
// The sampling mask: what the stippler writes and the renderer reads. A mask serves one screen
// (viewport) of W x H pixels and is 2W x 2H pixels large; its centre (W, H) goes under the gaze,
// so mask pixel (mx, my) lands on screen pixel (mx - W + gaze_x, my - H + gaze_y).
//
// It holds the ray origins (Morton order, at most one per mask pixel) and, for every mask pixel,
// the natural-neighbour (Sibson) interpolation weights of that pixel's centre over the rays, in
// the packed layout the GPU reads. The file format is documented in docs/FORMATS.md.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/geometry.hpp"

namespace gazecast::stippling {

inline constexpr std::uint32_t kMaskFormatVersion = 1;

// One unpacked neighbour slot: index into the ray arrays and its weight in [0, 1].
struct NeighbourWeight {
  std::uint32_t index = 0;
  float weight = 0.0f;
};

struct SamplingMask {
  // Geometry the mask was built for.
  int screen_width = 0;   // viewport pixels
  int screen_height = 0;
  int mask_width = 0;     // = 2 * screen_width
  int mask_height = 0;    // = 2 * screen_height
  foveation::View view;   // display geometry and the viewport's place on it
  foveation::AcuityParams acuity;
  std::uint64_t seed = 0;
  double ray_area = 0.0;  // A_r: integral of Phi that one ray stands for
  std::uint32_t iterations = 0;  // LBG iterations the build took

  // Ray origins in mask pixels, structure of arrays, Morton (Z-curve) order of their pixels.
  // Every origin is a pixel centre (px + 0.5, py + 0.5); no two share a pixel. Ray i is the
  // ray that neighbour index i names.
  std::vector<float> ray_x;
  std::vector<float> ray_y;

  // Natural neighbours, pixel-major: `slots` 32-bit words per mask pixel,
  //   words[(my * mask_width + mx) * slots + s]
  // and one word is  (weight_q << index_bits) | ray_index  with
  //   ray_index = word & ((1 << index_bits) - 1),
  //   weight    = (word >> index_bits) / (2^weight_bits - 1),  index_bits + weight_bits = 32.
  // The quantised weights of a pixel sum to exactly 2^weight_bits - 1 (weights sum to 1).
  // Unused slots are 0 (ray 0, weight 0), so a shader can always read all slots.
  int slots = 0;
  int index_bits = 0;
  int weight_bits = 0;
  std::vector<std::uint32_t> neighbours;

  std::size_t ray_count() const { return ray_x.size(); }
  std::uint32_t index_mask() const { return index_bits >= 32 ? 0xffffffffu : ((1u << index_bits) - 1u); }
  float weight_scale() const { return 1.0f / static_cast<float>((1ull << weight_bits) - 1ull); }
  NeighbourWeight unpack(std::uint32_t word) const {
    return {word & index_mask(), static_cast<float>(word >> index_bits) * weight_scale()};
  }
  std::uint32_t word(int mx, int my, int slot) const {
    return neighbours[(static_cast<std::size_t>(my) * mask_width + mx) * slots + slot];
  }
  NeighbourWeight neighbour(int mx, int my, int slot) const { return unpack(word(mx, my, slot)); }
  // Bytes the GPU holds for neighbours and weights (one buffer of packed words).
  std::size_t weights_gpu_bytes() const { return neighbours.size() * sizeof(std::uint32_t); }
};

// For a gaze at whole screen pixel (gaze_x, gaze_y), screen pixel (sx, sy) reads mask pixel
// (sx - gaze_x + screen_width, sy - gaze_y + screen_height); ray i lands on screen pixel
// (floor(ray_x[i]) + gaze_x - screen_width, floor(ray_y[i]) + gaze_y - screen_height).
// Indices (ascending, so still Morton order) of the rays that land on screen for that gaze.
// A reconstruction also reads off-screen rays that are natural neighbours of on-screen pixels
// near the screen's edge; rays_read_by_screen lists those too.
std::vector<std::uint32_t> rays_on_screen(const SamplingMask& mask, int gaze_x, int gaze_y);
std::vector<std::uint32_t> rays_read_by_screen(const SamplingMask& mask, int gaze_x, int gaze_y);

// Morton (Z-curve) code of a pixel: x in the even bits, y in the odd bits (16 bits each).
std::uint32_t morton_code(std::uint32_t x, std::uint32_t y);

// Index bits for `rays` rays (at least 1), and the weight bits left in a 32-bit word.
int index_bits_for(std::size_t rays);

// What a caller needs the mask to fit; 0 accepts any value.
struct MaskExpectation {
  int screen_width = 0;
  int screen_height = 0;
};

// Checks every invariant listed above (sizes, Morton order, one ray per pixel, indices in
// range, weights summing to one). The loader runs it; the builder runs it before writing.
Status validate_sampling_mask(const SamplingMask& mask);

std::vector<std::uint8_t> serialise_sampling_mask(const SamplingMask& mask);
// Rejects truncated, corrupted (checksum), wrong-version and mismatched data with a message.
Result<SamplingMask> parse_sampling_mask(std::span<const std::uint8_t> bytes, const MaskExpectation& expect = {});

// Written atomically (temporary file, then rename).
Status save_sampling_mask(const std::filesystem::path& path, const SamplingMask& mask);
Result<SamplingMask> load_sampling_mask(const std::filesystem::path& path, const MaskExpectation& expect = {});

}  // namespace gazecast::stippling
