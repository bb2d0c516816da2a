#include "gazecast/client/scene.hpp"

#include <cmath>

namespace gazecast::client {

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
