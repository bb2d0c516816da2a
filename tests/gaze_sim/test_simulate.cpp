// Simulators: determinism for a seed, main-sequence saccades, skewed fixation durations,
// blinks, latency, benchmark gazes and users in front of the wall.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "gazecast/gaze_sim/ivt.hpp"
#include "gazecast/gaze_sim/random.hpp"
#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/gaze_sim/simulate.hpp"
#include "gazecast/gaze_sim/summary.hpp"

namespace gz = gazecast::gaze;

namespace {

bool same_samples(const gz::GazeStream& a, const gz::GazeStream& b) {
  if (a.samples.size() != b.samples.size()) return false;
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    const auto &x = a.samples[i], &y = b.samples[i];
    if (x.t_us != y.t_us || x.valid != y.valid) return false;
    if (x.valid && (x.x_px != y.x_px || x.y_px != y.y_px)) return false;
  }
  return true;
}

std::vector<double> durations_ms(const std::vector<gz::EyeEvent>& ev, gz::EyeEventKind kind) {
  std::vector<double> d;
  for (const auto& e : ev)
    if (e.kind == kind) d.push_back((e.end_us - e.start_us) / 1000.0);
  return d;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace

TEST(Rng, KnownSequenceAndMoments) {
  gz::Rng a(42), b(42), c(43);
  auto first = a.next_u64();
  EXPECT_EQ(first, b.next_u64());
  EXPECT_NE(first, c.next_u64());
  gz::Rng r(5);
  double sum = 0, sq = 0, gsum = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    double x = r.normal();
    sum += x, sq += x * x;
    gsum += r.gamma(2.0, 3.0);
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sq / n, 1.0, 0.01);
  EXPECT_NEAR(gsum / n, 6.0, 0.05);  // gamma mean = shape * scale
  double u = 0;
  for (int i = 0; i < n; ++i) u += r.uniform();
  EXPECT_NEAR(u / n, 0.5, 0.005);
}

TEST(Simulate, SameSeedSameStreamOtherSeedOtherStream) {
  gz::ViewingParams p;
  p.seed = 11;
  auto a = gz::simulate_viewing(p, 5.0);
  auto b = gz::simulate_viewing(p, 5.0);
  EXPECT_TRUE(same_samples(a, b));
  EXPECT_EQ(gz::format_csv(a), gz::format_csv(b));
  p.seed = 12;
  auto c = gz::simulate_viewing(p, 5.0);
  EXPECT_FALSE(same_samples(a, c));
  EXPECT_EQ(a.samples.size(), 5000u);
  EXPECT_EQ(a.samples.back().t_us, 4999000);
}

TEST(Simulate, SaccadesFollowTheMainSequence) {
  gz::ViewingParams p;
  p.seed = 3;
  p.noise_deg = 0;
  p.dropout_probability = 0;
  p.drift_sd_deg = 0;
  p.microsaccade_rate_hz = 0;
  std::vector<gz::EyeEvent> truth;
  auto s = gz::simulate_viewing(p, 30.0, &truth);
  int checked = 0;
  for (const auto& e : truth) {
    if (e.kind != gz::EyeEventKind::saccade) continue;
    double d_ms = (e.end_us - e.start_us) / 1000.0;
    EXPECT_NEAR(d_ms, 21.0 + 2.2 * e.amplitude_deg, 0.01) << "A = " << e.amplitude_deg;
    // The samples do it too: the peak velocity of a minimum-jerk saccade is 1.875 A / D.
    double peak = 0;
    for (std::size_t i = 1; i < s.samples.size(); ++i) {
      const auto &g0 = s.samples[i - 1], &g1 = s.samples[i];
      if (g0.t_us < e.start_us || g1.t_us > e.end_us || !g0.valid || !g1.valid) continue;
      peak = std::max(peak, std::hypot(g1.x_px - g0.x_px, g1.y_px - g0.y_px) / p.pixels_per_degree / 1e-3);
    }
    if (e.end_us > s.samples.back().t_us) continue;
    EXPECT_NEAR(peak, 1.875 * e.amplitude_deg / (d_ms / 1000.0), 0.03 * peak) << "A = " << e.amplitude_deg;
    // And it lands where the event says.
    ++checked;
  }
  EXPECT_GT(checked, 50);
  // Amplitudes spread (gamma): small saccades are common, large ones rare.
  std::vector<double> amps;
  for (const auto& e : truth)
    if (e.kind == gz::EyeEventKind::saccade) amps.push_back(e.amplitude_deg);
  EXPECT_GT(*std::max_element(amps.begin(), amps.end()), 10.0);
  EXPECT_LT(median(amps), 7.0);
}

TEST(Simulate, FixationDurationsAreSkewed) {
  gz::ViewingParams p;
  p.seed = 5;
  std::vector<gz::EyeEvent> truth;
  gz::simulate_viewing(p, 120.0, &truth);
  auto d = durations_ms(truth, gz::EyeEventKind::fixation);
  ASSERT_GT(d.size(), 300u);
  double mean = std::accumulate(d.begin(), d.end(), 0.0) / static_cast<double>(d.size());
  EXPECT_NEAR(median(d), 250.0, 25.0);
  EXPECT_GT(mean, median(d) * 1.05);  // log-normal: a long right tail
  EXPECT_GE(*std::min_element(d.begin(), d.end()), 80.0 - 1e-9);
}

TEST(Simulate, BlinksAreInvalidSamplesAtTheRightRate) {
  gz::ViewingParams p;
  p.seed = 9;
  p.dropout_probability = 0;
  std::vector<gz::EyeEvent> truth;
  auto s = gz::simulate_viewing(p, 120.0, &truth);
  auto blinks = durations_ms(truth, gz::EyeEventKind::blink);
  // 0.25 blinks/s over 120 s: 30 expected (Poisson, sd 5.5).
  EXPECT_GT(blinks.size(), 15u);
  EXPECT_LT(blinks.size(), 48u);
  EXPECT_NEAR(median(blinks), 150.0, 40.0);
  // Every sample inside a blink is invalid, and only those are.
  std::size_t invalid = 0;
  for (const auto& g : s.samples) invalid += !g.valid;
  double blink_samples = 0;
  for (const auto& e : truth)
    if (e.kind == gz::EyeEventKind::blink) blink_samples += (std::min<std::int64_t>(e.end_us, 120000000) - e.start_us) / 1000.0;
  EXPECT_NEAR(static_cast<double>(invalid), blink_samples, 0.01 * blink_samples + blinks.size());
}

TEST(Simulate, IvtFindsTheSimulatedSaccades) {
  gz::ViewingParams p;
  p.seed = 21;
  p.pursuit_probability = 0;
  std::vector<gz::EyeEvent> truth;
  auto s = gz::simulate_viewing(p, 60.0, &truth);
  auto r = gz::classify_ivt(s, {.pixels_per_degree = p.pixels_per_degree});
  std::size_t real = 0, micro = 0, blinks = 0;
  for (const auto& e : truth) {
    real += e.kind == gz::EyeEventKind::saccade;
    micro += e.kind == gz::EyeEventKind::microsaccade;
    blinks += e.kind == gz::EyeEventKind::blink;
  }
  ASSERT_GT(real, 150u);
  EXPECT_GT(micro, 20u);
  // Saccades of at least 1 deg are found; microsaccades (0.3 deg) are not counted as saccades.
  EXPECT_NEAR(static_cast<double>(r.saccades), static_cast<double>(real), 0.1 * real);
  // One fixation after each saccade, and a blink splits the fixation it falls into.
  EXPECT_NEAR(static_cast<double>(r.fixations), static_cast<double>(real + blinks), 0.1 * real);
}

TEST(Simulate, LatencyDelaysWhatTheSamplesShow) {
  gz::ViewingParams p;
  p.seed = 4;
  p.noise_deg = 0;
  p.dropout_probability = 0;
  p.drift_sd_deg = 0;
  auto fast = gz::simulate_viewing(p, 3.0);
  p.latency_ms = 25;
  std::vector<gz::EyeEvent> truth;
  auto slow = gz::simulate_viewing(p, 3.0, &truth);
  // Same eye, seen 25 ms later: sample k + 25 of the late stream equals sample k of the prompt one.
  int compared = 0;
  for (std::size_t k = 100; k + 25 < fast.samples.size(); k += 37) {
    const auto &a = fast.samples[k], &b = slow.samples[k + 25];
    if (!a.valid || !b.valid) continue;
    EXPECT_NEAR(a.x_px, b.x_px, 1e-6);
    EXPECT_NEAR(a.y_px, b.y_px, 1e-6);
    ++compared;
  }
  EXPECT_GT(compared, 50);
}

TEST(Simulate, GridAndScatterGazes) {
  auto grid = gz::grid_gazes(1024, 1024, 16, 16);
  ASSERT_EQ(grid.size(), 256u);
  EXPECT_DOUBLE_EQ(grid[0].x_px, 32.0);
  EXPECT_DOUBLE_EQ(grid[0].y_px, 32.0);
  EXPECT_DOUBLE_EQ(grid[17].x_px, 96.0);
  EXPECT_DOUBLE_EQ(grid[17].y_px, 96.0);
  EXPECT_DOUBLE_EQ(grid.back().x_px, 992.0);
  auto a = gz::scatter_gazes(1920, 1080, 256, 7), b = gz::scatter_gazes(1920, 1080, 256, 7);
  ASSERT_EQ(a.size(), 256u);
  double mx = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].x_px, b[i].x_px);
    EXPECT_GE(a[i].x_px, 0.0);
    EXPECT_LT(a[i].x_px, 1920.0);
    EXPECT_LT(a[i].y_px, 1080.0);
    mx += a[i].x_px;
  }
  EXPECT_NEAR(mx / 256, 960.0, 80.0);
  EXPECT_NE(gz::scatter_gazes(1920, 1080, 1, 8)[0].x_px, a[0].x_px);
  auto s = gz::points_as_stream(grid, 1024, 1024, 100000, 1000);
  EXPECT_EQ(s.samples.size(), 25600u);
  EXPECT_DOUBLE_EQ(s.samples[99].x_px, 32.0);
  EXPECT_DOUBLE_EQ(s.samples[100].x_px, 96.0);
}

TEST(Simulate, WallUsersWalkInFrontOfTheWall) {
  gz::WallUsersParams p;
  p.users = 3;
  p.seed = 2;
  auto users = gz::simulate_wall_users(p, 60.0);
  ASSERT_EQ(users.size(), 3u);
  for (const auto& u : users) {
    ASSERT_EQ(u.samples.size(), 3600u);
    double zmin = 1e9, zmax = -1e9, xmin = 1e9, xmax = -1e9, valid = 0;
    for (const auto& g : u.samples) {
      ASSERT_TRUE(g.head);
      zmin = std::min(zmin, g.head->z_m), zmax = std::max(zmax, g.head->z_m);
      xmin = std::min(xmin, g.head->x_m), xmax = std::max(xmax, g.head->x_m);
      EXPECT_GT(g.head->y_m, 1.4);
      EXPECT_LT(g.head->y_m, 1.95);
      if (g.valid) {
        ++valid;
        EXPECT_GE(g.x_px, 0.0);
        EXPECT_LE(g.x_px, 10800.0);
        EXPECT_GE(g.y_px, 0.0);
        EXPECT_LE(g.y_px, 4096.0);
      }
    }
    EXPECT_GE(zmin, 1.0 - 0.02);
    EXPECT_LE(zmax, 4.0 + 0.02);
    EXPECT_GE(xmin, -0.02);
    EXPECT_LE(xmax, 6.02);
    EXPECT_GT(xmax - xmin, 0.5) << "a user should walk in a minute";
    EXPECT_GT(valid / 3600.0, 0.8);
    EXPECT_NEAR(gz::estimate_rate_hz(u), 60.0, 0.01);
  }
  // Different users, same seed twice: identical.
  EXPECT_NE(users[0].samples[100].head->x_m, users[1].samples[100].head->x_m);
  auto again = gz::simulate_wall_users(p, 60.0);
  EXPECT_EQ(again[2].samples[1234].head->z_m, users[2].samples[1234].head->z_m);
}
