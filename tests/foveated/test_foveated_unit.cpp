// Host-side parts of the foveated frame: gaze clamping, where the densest rays land for any
// gaze, mask caching, the quality metrics, online saccade detection.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "fixtures.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/foveated_quality.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gr = gazecast::renderer;
namespace gs = gazecast::stippling;
namespace ft = gazecast::foveated_testing;

TEST(foveated_unit, GazeIsRoundedAndClampedOntoTheScreen) {
  gs::SamplingMask m;
  m.screen_width = 128;
  m.screen_height = 96;
  EXPECT_EQ(gr::mask_gaze(m, 10.4, 20.6), (std::array<int, 2>{10, 21}));
  EXPECT_EQ(gr::mask_gaze(m, -5, 1000), (std::array<int, 2>{0, 96}));
  EXPECT_EQ(gr::mask_gaze(m, NAN, 3), (std::array<int, 2>{64, 3}));
}

TEST(foveated_unit, OneRayPerPixelMaskIsValid) {
  auto m = ft::one_ray_per_pixel_mask(32, 16);
  EXPECT_TRUE(gs::validate_sampling_mask(m)) << gs::validate_sampling_mask(m).error().message;
  EXPECT_EQ(ft::on_screen_rays(m, 0, 0).size(), 32u * 16u);
  EXPECT_EQ(ft::on_screen_rays(m, 32, 16).size(), 32u * 16u);
}

// The renderer's step table: inside the fovea the factor of step_start_deg alone; beyond the
// edge at least what a start at step_periphery_start_deg gives there (values by hand from the
// linear MAR, 1/48 + 0.0275 e).
TEST(foveated_unit, StepFactorsTakeThePeripheryFloorOnlyBeyondTheFoveasEdge) {
  gazecast::foveation::AcuityParams a;  // fovea 2.5 deg
  // Steps from the fovea's edge (-1), periphery floor from 1 deg.
  EXPECT_DOUBLE_EQ(gr::foveated_step_factor(a, 1.5, -1, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(gr::foveated_step_factor(a, 2.5, -1, 1.0), 1.0);
  // Just past the edge: MAR(2.5) / MAR(1) = 0.0895833 / 0.0483333 = 1.853448, not the usual
  // MAR(2.6) / MAR(2.5) = 0.0923333 / 0.0895833 = 1.030698.
  EXPECT_NEAR(gr::foveated_step_factor(a, 2.6, -1, 1.0), 1.853448, 1e-6);
  EXPECT_NEAR(gr::foveated_step_factor(a, 2.6, -1, -1), 1.030698, 1e-6);
  // At 10 deg the usual curve (0.295833 / 0.0895833 = 3.302326) is above the floor.
  EXPECT_NEAR(gr::foveated_step_factor(a, 10, -1, 1.0), 3.302326, 1e-6);
  // Steps from 2 deg inside the fovea: 1 at 2, MAR(2.4) / MAR(2) = 0.0868333 / 0.0758333 =
  // 1.145055 at 2.4, the periphery floor from 1 deg beyond the edge.
  EXPECT_DOUBLE_EQ(gr::foveated_step_factor(a, 2.0, 2.0, 1.0), 1.0);
  EXPECT_NEAR(gr::foveated_step_factor(a, 2.4, 2.0, 1.0), 1.145055, 1e-6);
  EXPECT_NEAR(gr::foveated_step_factor(a, 3.0, 2.0, 1.0), 1.853448, 1e-6);
  // A floor from later than the start changes nothing (1 deg start, 2 deg floor).
  EXPECT_NEAR(gr::foveated_step_factor(a, 3.0, 1.0, 2.0), 1.853448, 1e-6);
}

// For gazes all over the screen (corners included) the rays within the fovea are (almost) one
// per pixel and the density falls away from the gaze: the mask's dense centre follows the gaze.
// foveated_termination_alpha, the renderer's early-termination rule that the cost model's probes
// take: factor above 1 -> coarse_termination_alpha; factor 1 from mid_termination_from_deg on ->
// mid_termination_alpha; otherwise (and with step factors off) the frame's termination_alpha (-1).
TEST(foveated_unit, TerminationAlphaFollowsTheStepFactorAndTheOuterBand) {
  gr::FoveatedOptions o;
  ASSERT_EQ(o.coarse_termination_alpha, 0.95f);
  ASSERT_EQ(o.mid_termination_alpha, 0.98f);
  ASSERT_EQ(o.mid_termination_from_deg, 1.0);
  EXPECT_EQ(gr::foveated_termination_alpha(o, 1.0, 0.5), -1.0f);
  EXPECT_EQ(gr::foveated_termination_alpha(o, 1.0, 1.0), 0.98f);
  EXPECT_EQ(gr::foveated_termination_alpha(o, 1.0, 2.4), 0.98f);
  EXPECT_EQ(gr::foveated_termination_alpha(o, 1.85, 2.6), 0.95f);
  EXPECT_EQ(gr::foveated_termination_alpha(o, 1.85, 0.5), 0.95f);  // the factor decides, not the angle
  auto off = o;
  off.mid_termination_alpha = -1;
  EXPECT_EQ(gr::foveated_termination_alpha(off, 1.0, 2.0), -1.0f);
  EXPECT_EQ(gr::foveated_termination_alpha(off, 2.0, 5.0), 0.95f);
  off = o;
  off.mid_termination_from_deg = -1;
  EXPECT_EQ(gr::foveated_termination_alpha(off, 1.0, 2.0), -1.0f);
  off = o;
  off.mid_termination_from_deg = 1.5;
  EXPECT_EQ(gr::foveated_termination_alpha(off, 1.0, 1.2), -1.0f);
  EXPECT_EQ(gr::foveated_termination_alpha(off, 1.0, 1.6), 0.98f);
  off = o;
  off.step_factors = false;  // no step buffer, so no marks and no factor above 1
  EXPECT_EQ(gr::foveated_termination_alpha(off, 1.0, 2.0), -1.0f);
  EXPECT_EQ(gr::foveated_termination_alpha(off, 2.0, 5.0), -1.0f);
}

TEST(foveated_unit, DensestRaysSitUnderTheGazeAnywhere) {
  const int w = 128, h = 128;
  auto c = ft::small_config(w, h);
  auto mask = ft::build_mask(c);
  const auto& view = mask.view;
  const double fovea = mask.acuity.fovea_radius_deg;
  for (auto [gx, gy] : std::vector<std::pair<int, int>>{{64, 64}, {0, 0}, {w, 0}, {0, h}, {w, h}, {5, 100}, {120, 30}}) {
    auto on = ft::on_screen_rays(mask, gx, gy);
    std::vector<std::uint8_t> hit(static_cast<std::size_t>(w) * h, 0);
    for (auto i : on) {
      int sx = static_cast<int>(mask.ray_x[i]) + gx - w, sy = static_cast<int>(mask.ray_y[i]) + gy - h;
      ASSERT_TRUE(sx >= 0 && sy >= 0 && sx < w && sy < h);
      hit[static_cast<std::size_t>(sy) * w + sx] = 1;
    }
    // Rays per pixel in the fovea and beyond 3x its radius, over the screen pixels there.
    double in_px = 0, in_rays = 0, out_px = 0, out_rays = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        double e = view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy);
        int r = hit[static_cast<std::size_t>(y) * w + x];
        if (e <= fovea) {
          in_px += 1;
          in_rays += r;
        } else if (e > 3 * fovea) {
          out_px += 1;
          out_rays += r;
        }
      }
    }
    ASSERT_GT(in_px, 0);
    EXPECT_GE(in_rays / in_px, 0.9) << "gaze " << gx << "," << gy;
    if (out_px > 0) {
      EXPECT_LT(out_rays / out_px, 0.25 * in_rays / in_px) << "gaze " << gx << "," << gy;
    }
  }
}

TEST(foveated_unit, MaskCacheIsKeyedByParametersAndRoundTrips) {
  auto c = ft::small_config(64, 64);
  auto d = c;
  d.seed = 4;
  auto e = c;
  e.acuity.gaussian_sigma_deg = 2.0;
  EXPECT_NE(gr::mask_cache_name(c), gr::mask_cache_name(d));
  EXPECT_NE(gr::mask_cache_name(c), gr::mask_cache_name(e));
  EXPECT_EQ(gr::mask_cache_name(c), gr::mask_cache_name(ft::small_config(64, 64)));
  auto dir = std::filesystem::temp_directory_path() / ("gazecast-fov-cache-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  bool built = false;
  auto a = gr::cached_sampling_mask(c, dir, &built);
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_TRUE(built);
  auto b = gr::cached_sampling_mask(c, dir, &built);
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_FALSE(built);
  EXPECT_EQ(a->ray_x, b->ray_x);
  EXPECT_EQ(a->neighbours, b->neighbours);
  std::filesystem::remove_all(dir);
}

TEST(foveated_unit, QualityOfIdenticalAndDifferentImages) {
  auto view = gazecast::foveation::View::centred(gazecast::foveation::Display::thesis_monitor(), 128, 128);
  gazecast::foveation::AcuityParams acuity;
  gazecast::ImageRGBA8 a(128, 128);
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) a.set(x, y, static_cast<std::uint8_t>(x * 2), static_cast<std::uint8_t>(y * 2), 50);
  auto same = gr::compare_foveated(a, a, view, acuity, 0, 0);
  EXPECT_EQ(same.fovea.psnr_db(), 99.0);
  EXPECT_NEAR(same.periphery.ssim(), 1.0, 1e-9);
  EXPECT_NEAR(same.fwqi(), 1.0, 1e-9);
  auto b = a;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      if ((x + y) % 2) b.at(x, y)[0] = static_cast<std::uint8_t>(b.at(x, y)[0] ^ 16);
  auto diff = gr::compare_foveated(b, a, view, acuity, 0, 0);
  EXPECT_LT(diff.fovea.psnr_db(), 40.0);
  EXPECT_LT(diff.fwqi(), 1.0);
  EXPECT_GT(diff.fovea.pixels, 0);
  EXPECT_GT(diff.periphery.pixels, 0);
}

TEST(foveated_unit, SaccadeDetectorFiresOncePerSaccade) {
  gr::SaccadeDetector d(37.8);
  std::int64_t t = 0;
  auto feed = [&](double x, int n) {
    for (int i = 0; i < n; ++i, t += 8333) d.add({t, x, 500, true, std::nullopt});
  };
  feed(500, 30);
  EXPECT_FALSE(d.took_saccade());
  // A 10-degree jump within one sample: hundreds of degrees per second.
  feed(878, 1);
  feed(878, 2);
  EXPECT_TRUE(d.took_saccade());
  EXPECT_FALSE(d.took_saccade());
  feed(878, 30);
  EXPECT_FALSE(d.took_saccade());
  EXPECT_FALSE(d.saccade());
}
