// PNG previews of a built mask, for eyes: density, Voronoi cells with ray origins, the Morton
// path and natural-neighbour counts.
#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "detail.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace gazecast::stippling {
namespace {

std::uint32_t hash32(std::uint32_t v) {
  v ^= v >> 16;
  v *= 0x7feb352du;
  v ^= v >> 15;
  v *= 0x846ca68bu;
  v ^= v >> 16;
  return v;
}

void line(ImageRGBA8& img, int x0, int y0, int x1, int y1, const std::uint8_t rgb[3]) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  for (;;) {
    if (x0 >= 0 && y0 >= 0 && x0 < img.width && y0 < img.height) img.set(x0, y0, rgb[0], rgb[1], rgb[2]);
    if (x0 == x1 && y0 == y1) return;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
}

}  // namespace

Status write_previews(const StippleOutput& out, const std::filesystem::path& dir, int threads) {
  const SamplingMask& m = out.mask;
  const int w = m.mask_width, h = m.mask_height;
  std::uint8_t rgb[3];

  ImageRGBA8 density(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      colormap_viridis(out.phi[static_cast<std::size_t>(y) * w + x], rgb);
      density.set(x, y, rgb[0], rgb[1], rgb[2]);
    }
  if (auto s = write_png(dir / "density.png", density); !s) return s;

  std::vector<detail::Site> sites(m.ray_count());
  for (std::size_t i = 0; i < m.ray_count(); ++i) sites[i] = {m.ray_x[i], m.ray_y[i]};
  const auto labels = detail::voronoi_labels(sites, w, h, threads);
  ImageRGBA8 cells(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::uint32_t c = hash32(labels[static_cast<std::size_t>(y) * w + x] + 1);
      cells.set(x, y, static_cast<std::uint8_t>(96 + (c & 127)), static_cast<std::uint8_t>(96 + ((c >> 8) & 127)),
                static_cast<std::uint8_t>(96 + ((c >> 16) & 127)));
    }
  for (std::size_t i = 0; i < m.ray_count(); ++i) cells.set(static_cast<int>(m.ray_x[i]), static_cast<int>(m.ray_y[i]), 0, 0, 0);
  if (auto s = write_png(dir / "voronoi.png", cells); !s) return s;

  ImageRGBA8 path(w, h);
  std::fill(path.pixels.begin(), path.pixels.end(), std::uint8_t{255});
  for (std::size_t i = 1; i < m.ray_count(); ++i) {
    colormap_viridis(static_cast<double>(i) / static_cast<double>(m.ray_count()), rgb);
    line(path, static_cast<int>(m.ray_x[i - 1]), static_cast<int>(m.ray_y[i - 1]), static_cast<int>(m.ray_x[i]),
         static_cast<int>(m.ray_y[i]), rgb);
  }
  if (auto s = write_png(dir / "morton.png", path); !s) return s;

  ImageRGBA8 counts(w, h);
  const int max_count = std::max<int>(1, *std::max_element(out.neighbour_count.begin(), out.neighbour_count.end()));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      colormap_viridis(static_cast<double>(out.neighbour_count[static_cast<std::size_t>(y) * w + x]) / max_count, rgb);
      counts.set(x, y, rgb[0], rgb[1], rgb[2]);
    }
  return write_png(dir / "neighbours.png", counts);
}

}  // namespace gazecast::stippling
