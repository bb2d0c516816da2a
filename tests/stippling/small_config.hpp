#pragma once
// A small, fast stippling set-up for tests: a 256x256-pixel 28" display seen from 60 cm has
// about 5.4 pixels per degree, so the fovea (2.5 deg) is ~13 px in radius and a 64x64 screen
// (128x128 mask) still shows fovea, fall-off and floor.
#include "gazecast/stippling/stipple.hpp"

namespace gazecast::stippling::testing {

inline StippleConfig small_config(int w = 64, int h = 64, std::uint64_t seed = 3) {
  StippleConfig c;
  c.screen_width = w;
  c.screen_height = h;
  c.display = foveation::Display::from_diagonal(256, 256, 28.0, 0.60);
  c.seed = seed;
  c.progress = false;
  return c;
}

inline StippleOutput build_or_die(const StippleConfig& c) {
  auto r = build_sampling_mask(c);
  if (!r) throw std::runtime_error(r.error().message);
  return std::move(r).value();
}

}  // namespace gazecast::stippling::testing
