#include "gazecast/client/scene.hpp"

#include <cmath>

namespace gazecast::client {

void draw_synthetic(Picture& pic, std::int64_t frame, int x0, int y0, int wall_w, int wall_h) {
  const int f = static_cast<int>(frame % 100000);
  const int sq = std::max(16, wall_h / 5);
  // The square bounces across the whole wall, so it crosses node borders.
  const int range_x = std::max(1, wall_w - sq), range_y = std::max(1, wall_h - sq);
  int sx = (f * 7) % (2 * range_x);
  if (sx >= range_x) sx = 2 * range_x - sx;
  int sy = (f * 5) % (2 * range_y);
  if (sy >= range_y) sy = 2 * range_y - sy;
  for (int yy = 0; yy < pic.height; ++yy) {
    const int wy = y0 + yy;
    std::uint8_t* row = &pic.y[static_cast<std::size_t>(yy) * pic.width];
    for (int xx = 0; xx < pic.width; ++xx) {
      const int wx = x0 + xx;
      int v = 40 + ((wx + wy + 3 * f) & 127);
      if (((wx + 2 * f) / 24) % 2 == 0) v += 30;
      if (wx >= sx && wx < sx + sq && wy >= sy && wy < sy + sq) v = 230;
      row[xx] = static_cast<std::uint8_t>(v);
    }
  }
  const int cw = pic.chroma_width(), ch = pic.chroma_height();
  for (int yy = 0; yy < ch; ++yy) {
    for (int xx = 0; xx < cw; ++xx) {
      const int wx = x0 / 2 + xx, wy = y0 / 2 + yy;
      pic.u[static_cast<std::size_t>(yy) * cw + xx] = static_cast<std::uint8_t>(128 + ((wx - f) & 63) - 32);
      pic.v[static_cast<std::size_t>(yy) * cw + xx] = static_cast<std::uint8_t>(128 + ((wy + f) & 63) - 32);
    }
  }
}

Walkers::Walkers(const foveation::Wall& wall, int users, double speed_m_s) : wall_(wall), users_(users), speed_(speed_m_s) {}

std::vector<foveation::Vec3> Walkers::heads_at(double t) const {
  std::vector<foveation::Vec3> heads;
  for (int u = 0; u < users_; ++u) {
    // Back and forth along the wall (a triangle wave), each user with their own phase and pace.
    const double period = 2.0 * wall_.width_m / (speed_ * (1.0 + 0.2 * u));
    double phase = std::fmod(t / period + 0.37 * u, 1.0);
    const double along = phase < 0.5 ? 2.0 * phase : 2.0 - 2.0 * phase;
    const double x = 0.1 * wall_.width_m + 0.8 * wall_.width_m * along;
    // 0.5 to 2.5 m from the wall, anywhere a person could stand: user 0 starts at 0.5 m, where the
    // 50 deg region of a small test wall is a few macroblocks and its best-QP core far smaller
    // than one (foveation::qp_map still gives the macroblock holding the centre the best QP).
    const double z = 1.5 - 1.0 * std::cos(1.2 * t + 1.3 * u);
    heads.push_back({x, 1.6 + 0.05 * u, z});
  }
  return heads;
}

std::vector<foveation::PixelRect> Walkers::regions_at(double t) const {
  std::vector<foveation::PixelRect> out;
  for (const auto& h : heads_at(t)) {
    auto r = foveation::foveal_region(wall_, h);
    if (!r.empty()) out.push_back(r);
  }
  return out;
}

}  // namespace gazecast::client
