// Head-tracked users walking in front of a display wall.
#include <algorithm>
#include <cmath>
#include <string>

#include "gazecast/gaze_sim/simulate.hpp"

namespace gazecast::gaze {

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
}

std::vector<GazeStream> simulate_wall_users(const WallUsersParams& p, double duration_s) {
  std::vector<GazeStream> out;
  const WallSpec& w = p.wall;
  if (p.users <= 0 || !(p.rate_hz > 0) || !(duration_s > 0) || !(w.width_m > 0) || !(w.height_m > 0)) return out;
  const double dt = 1.0 / p.rate_hz;
  const auto n = static_cast<std::size_t>(std::llround(duration_s * p.rate_hz));
  const double edge = std::min(0.3, 0.25 * w.width_m);
  for (int u = 0; u < p.users; ++u) {
    Rng rng(p.seed * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(u + 1));
    GazeStream s;
    s.source = "simulated wall user " + std::to_string(u + 1) + " of " + std::to_string(p.users) + " (seed " +
               std::to_string(p.seed) + ")";
    s.format = "simulated-wall";
    s.screen_width_px = w.width_px;
    s.screen_height_px = w.height_px;
    s.nominal_rate_hz = p.rate_hz;
    s.samples.reserve(n);

    double x = rng.uniform(edge, w.width_m - edge), z = rng.uniform(p.min_distance_m, p.max_distance_m);
    const double eye_h = rng.uniform(p.min_eye_height_m, p.max_eye_height_m);
    bool walking = false;
    double pause_end = rng.lognormal_median(p.pause_median_s, 0.5), tx = x, tz = z, speed = 0, walked = 0;
    double look_end = 0, yaw = 0, pitch_off = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double t = static_cast<double>(k) * dt;
      if (walking) {
        double dx = tx - x, dz = tz - z, d = std::hypot(dx, dz), step = speed * dt;
        if (d <= step) {
          x = tx, z = tz, walking = false;
          pause_end = t + rng.lognormal_median(p.pause_median_s, 0.5);
        } else {
          x += dx / d * step, z += dz / d * step, walked += step;
        }
      } else if (t >= pause_end) {
        walking = true;
        tx = rng.uniform(edge, w.width_m - edge);
        tz = rng.uniform(p.min_distance_m, p.max_distance_m);
        speed = rng.uniform(p.min_speed_m_s, p.max_speed_m_s);
      }
      // Eye height with a small bob while walking (one bob per step of about 0.7 m).
      const double head_y = eye_h + (walking ? 0.015 * std::sin(2 * 3.14159265358979323846 * walked / 0.7) : 0.0);
      if (t >= look_end) {
        yaw = rng.normal(0, p.look_spread_deg) * kDeg;
        pitch_off = rng.normal(0, 0.6 * p.look_spread_deg) * kDeg;
        look_end = t + rng.lognormal_median(p.look_median_s, 0.4);
      }
      // Looking around the wall's mid-height from where they stand.
      const double pitch0 = std::atan2(0.5 * w.height_m - head_y, z);
      const double lx = x + z * std::tan(std::clamp(yaw, -80 * kDeg, 80 * kDeg));
      const double ly = head_y + z * std::tan(std::clamp(pitch0 + pitch_off, -80 * kDeg, 80 * kDeg));
      GazeSample g;
      g.t_us = static_cast<std::int64_t>(std::llround(t * 1e6));
      g.head = HeadPosition{x + rng.normal(0, p.head_noise_m), head_y + rng.normal(0, p.head_noise_m),
                            z + rng.normal(0, p.head_noise_m)};
      g.valid = lx >= 0 && lx <= w.width_m && ly >= 0 && ly <= w.height_m;
      g.x_px = lx / w.width_m * w.width_px;
      g.y_px = (w.height_m - ly) / w.height_m * w.height_px;
      s.samples.push_back(g);
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace gazecast::gaze
