#pragma once
// The stippler's headline figures recomputed from a mask (as read back from its file), with the
// foveation module's geometry and Phi, so a test compares the tool's statistics with what the
// mask actually holds instead of reading the statistics back. Centred gaze, as the stats use:
// mask pixel centre (mx + 0.5) lies at viewport coordinate W / 2 + (mx + 0.5 - W).
#include <algorithm>
#include <cstddef>
#include <vector>

#include "gazecast/foveation/maps.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::stippling::testing {

struct MaskFigures {
  std::size_t rays = 0;
  std::size_t rays_on_screen = 0;  // ray origins inside the viewport for a centred gaze
  double fovea_pixels = 0, fovea_rays = 0;  // within the acuity model's fovea radius
  std::size_t gpu_bytes = 0;                // packed neighbour words
  struct Ring {
    double from_deg, to_deg, pixels = 0, phi = 0, rays = 0;
  };
  std::vector<Ring> rings;
  double total_phi = 0;
  double on_screen_fraction(const SamplingMask& m) const {
    return static_cast<double>(rays_on_screen) / (static_cast<double>(m.screen_width) * m.screen_height);
  }
};

inline MaskFigures mask_figures(const SamplingMask& m, const std::vector<double>& edges) {
  MaskFigures f;
  const int W = m.screen_width, H = m.screen_height, mw = m.mask_width, mh = m.mask_height;
  const double gx = 0.5 * W, gy = 0.5 * H;
  auto ecc = [&](double mx, double my) { return m.view.eccentricity_deg(gx + mx - W, gy + my - H, gx, gy); };
  for (std::size_t r = 0; r + 1 < edges.size(); ++r) f.rings.push_back({edges[r], edges[r + 1]});
  auto ring_of = [&](double e) -> MaskFigures::Ring* {
    for (auto& r : f.rings)
      if (e >= r.from_deg && e < r.to_deg) return &r;
    return nullptr;
  };
  const auto phi = foveation::density_map(m.view, m.acuity, mw, mh, 0.5 * mw, 0.5 * mh).phi;
  for (int y = 0; y < mh; ++y)
    for (int x = 0; x < mw; ++x) {
      const double e = ecc(x + 0.5, y + 0.5);
      const double p = phi[static_cast<std::size_t>(y) * mw + x];
      f.total_phi += p;
      if (e <= m.acuity.fovea_radius_deg) f.fovea_pixels += 1;
      if (auto* r = ring_of(e)) r->pixels += 1, r->phi += p;
    }
  f.rays = m.ray_count();
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    const double sx = gx + m.ray_x[i] - W, sy = gy + m.ray_y[i] - H;
    if (sx >= 0 && sy >= 0 && sx < W && sy < H) ++f.rays_on_screen;
    const double e = ecc(m.ray_x[i], m.ray_y[i]);
    if (e <= m.acuity.fovea_radius_deg) f.fovea_rays += 1;
    if (auto* r = ring_of(e)) r->rays += 1;
  }
  f.gpu_bytes = m.neighbours.size() * sizeof(std::uint32_t);
  return f;
}

}  // namespace gazecast::stippling::testing
