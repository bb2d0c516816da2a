#pragma once
// Small masks and scenes for the foveated tests: screens of 128^2..256^2 pixels.
#include <algorithm>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "gazecast/foveation/geometry.hpp"
#include "gazecast/stippling/mask.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace gazecast::foveated_testing {

// The stippling tests' small display (256x256 px, 28", 60 cm: ~5.4 px/deg, fovea ~13 px).
inline stippling::StippleConfig small_config(int w, int h, std::uint64_t seed = 3) {
  stippling::StippleConfig c;
  c.screen_width = w;
  c.screen_height = h;
  c.display = foveation::Display::from_diagonal(256, 256, 28.0, 0.60);
  c.seed = seed;
  c.progress = false;
  c.threads = 2;
  return c;
}

inline stippling::SamplingMask build_mask(const stippling::StippleConfig& c) {
  auto r = stippling::build_sampling_mask(c);
  if (!r) throw std::runtime_error(r.error().message);
  return std::move(r).value().mask;
}

// A mask with a ray at every mask pixel, each pixel interpolating only its own ray: the dense
// frame in foveated form.
inline stippling::SamplingMask one_ray_per_pixel_mask(int w, int h) {
  stippling::SamplingMask m;
  m.screen_width = w;
  m.screen_height = h;
  m.mask_width = 2 * w;
  m.mask_height = 2 * h;
  m.view = foveation::View::centred(foveation::Display::from_diagonal(256, 256, 28.0, 0.60), w, h);
  m.acuity.max_step_factor = 1.0;
  std::vector<std::uint32_t> order(static_cast<std::size_t>(m.mask_width) * m.mask_height);
  std::iota(order.begin(), order.end(), 0u);
  auto code = [&](std::uint32_t p) {
    return stippling::morton_code(p % static_cast<std::uint32_t>(m.mask_width), p / static_cast<std::uint32_t>(m.mask_width));
  };
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return code(a) < code(b); });
  m.index_bits = stippling::index_bits_for(order.size());
  m.weight_bits = 32 - m.index_bits;
  m.slots = 1;
  m.neighbours.assign(order.size(), 0);
  const std::uint32_t full = (1u << m.weight_bits) - 1u;
  for (std::size_t i = 0; i < order.size(); ++i) {
    std::uint32_t p = order[i];
    m.ray_x.push_back(static_cast<float>(p % static_cast<std::uint32_t>(m.mask_width)) + 0.5f);
    m.ray_y.push_back(static_cast<float>(p / static_cast<std::uint32_t>(m.mask_width)) + 0.5f);
    m.neighbours[p] = (full << m.index_bits) | static_cast<std::uint32_t>(i);
  }
  return m;
}

// Indices (mask order) of the rays whose origins land on screen for an integer gaze: mask pixel
// (mx, my) shows on screen pixel (mx - W + gaze_x, my - H + gaze_y). An independent host
// version of what the compaction pass casts.
inline std::vector<std::uint32_t> on_screen_rays(const stippling::SamplingMask& m, int gaze_x, int gaze_y) {
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    const int sx = static_cast<int>(m.ray_x[i]) + gaze_x - m.screen_width;
    const int sy = static_cast<int>(m.ray_y[i]) + gaze_y - m.screen_height;
    if (sx >= 0 && sy >= 0 && sx < m.screen_width && sy < m.screen_height) out.push_back(static_cast<std::uint32_t>(i));
  }
  return out;
}

}  // namespace gazecast::foveated_testing
