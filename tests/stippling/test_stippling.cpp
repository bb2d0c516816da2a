// The stippler's invariants: weights, linear precision, density following Phi, Morton order,
// one ray per pixel, determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "gazecast/foveation/maps.hpp"
#include "mask_figures.hpp"
#include "small_config.hpp"

namespace st = gazecast::stippling;
using st::testing::build_or_die;
using st::testing::small_config;

TEST(StipplingMorton, InterleavesXInEvenBits) {
  EXPECT_EQ(st::morton_code(0, 0), 0u);
  EXPECT_EQ(st::morton_code(1, 0), 1u);
  EXPECT_EQ(st::morton_code(0, 1), 2u);
  EXPECT_EQ(st::morton_code(3, 3), 15u);
  EXPECT_EQ(st::morton_code(2, 1), 6u);
  EXPECT_EQ(st::morton_code(0xffff, 0xffff), 0xffffffffu);
}

TEST(StipplingPacking, IndexBitsFitTheRays) {
  EXPECT_EQ(st::index_bits_for(1), 1);
  EXPECT_EQ(st::index_bits_for(2), 1);
  EXPECT_EQ(st::index_bits_for(3), 2);
  EXPECT_EQ(st::index_bits_for(92702), 17);   // the prototype's ray count
  EXPECT_EQ(st::index_bits_for(131072), 17);
  EXPECT_EQ(st::index_bits_for(131073), 18);
}

TEST(StipplingBuild, WeightsAreNonNegativeSumToOneAndNameValidRays) {
  auto out = build_or_die(small_config());
  const auto& m = out.mask;
  ASSERT_GT(m.ray_count(), 100u);
  std::size_t bad_sum = 0;
  for (int y = 0; y < m.mask_height; ++y)
    for (int x = 0; x < m.mask_width; ++x) {
      double sum = 0;
      for (int s = 0; s < m.slots; ++s) {
        auto nw = m.neighbour(x, y, s);
        ASSERT_GE(nw.weight, 0.0f);
        ASSERT_LT(nw.index, m.ray_count()) << "pixel " << x << "," << y;
        sum += nw.weight;
      }
      bad_sum += std::abs(sum - 1.0) > 1e-5;
    }
  EXPECT_EQ(bad_sum, 0u);
  EXPECT_TRUE(st::validate_sampling_mask(m).ok());
}

TEST(StipplingBuild, NaturalNeighbourCoordinatesReproduceLinearFunctions) {
  auto c = small_config();
  c.max_slots = 16;
  c.max_drop = 0.0;  // keep every neighbour: linear precision is exact only without dropping
  auto out = build_or_die(c);
  const auto& m = out.mask;
  EXPECT_EQ(out.stats["max_dropped_weight"].get<double>(), 0.0);
  const double a = 0.37, b = -0.21, cc = 5.0;
  auto f = [&](double x, double y) { return a * x + b * y + cc; };
  double worst = 0;
  for (int y = 0; y < m.mask_height; ++y)
    for (int x = 0; x < m.mask_width; ++x) {
      double v = 0;
      for (int s = 0; s < m.slots; ++s) {
        auto nw = m.neighbour(x, y, s);
        v += nw.weight * f(m.ray_x[nw.index], m.ray_y[nw.index]);
      }
      worst = std::max(worst, std::abs(v - f(x + 0.5, y + 0.5)));
    }
  // Every pixel centre lies in the rays' hull (border rays), so this holds on the whole mask.
  EXPECT_LT(worst, 1e-3);
}

TEST(StipplingBuild, PixelWithARayInterpolatesOnlyThatRay) {
  auto out = build_or_die(small_config());
  const auto& m = out.mask;
  for (std::size_t i = 0; i < m.ray_count(); i += 7) {
    auto nw = m.neighbour(static_cast<int>(m.ray_x[i]), static_cast<int>(m.ray_y[i]), 0);
    EXPECT_EQ(nw.index, i);
    EXPECT_FLOAT_EQ(nw.weight, 1.0f);
  }
}

TEST(StipplingBuild, RayCountsInEccentricityRingsFollowThePhiIntegral) {
  auto c = small_config(128, 128);
  c.acuity.density_floor = 1.0 / 40.0;  // enough rays in the periphery for a 10% statement
  auto out = build_or_die(c);
  // Counted on the mask as its file holds it, against Phi from the foveation model.
  auto m = st::parse_sampling_mask(st::serialise_sampling_mask(out.mask));
  ASSERT_TRUE(m.ok()) << m.error().message;
  const auto f = st::testing::mask_figures(*m, {0.0, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 1e9});
  // The count as a whole: the integral of Phi over one ray's area.
  EXPECT_NEAR(static_cast<double>(f.rays) / (f.total_phi / m->ray_area), 1.0, 0.10);
  // Per ring: the ring's share of the integral of Phi, times the rays built.
  int checked = 0;
  for (const auto& ring : f.rings) {
    const double expected = ring.phi / f.total_phi * static_cast<double>(f.rays);
    if (expected < 150) continue;  // Poisson noise alone is ~8% below this
    EXPECT_NEAR(ring.rays / expected, 1.0, 0.10) << "ring " << ring.from_deg << ".." << ring.to_deg << " deg: " << ring.rays
                                                 << " rays, expected " << expected;
    ++checked;
  }
  EXPECT_GE(checked, 4);
  // The tool's own ring report says the same.
  ASSERT_EQ(out.stats["rings"].size(), f.rings.size());
  for (std::size_t r = 0; r < f.rings.size(); ++r) {
    EXPECT_EQ(out.stats["rings"][r]["rays"].get<double>(), f.rings[r].rays) << "ring " << r;
    EXPECT_EQ(out.stats["rings"][r]["pixels"].get<double>(), f.rings[r].pixels) << "ring " << r;
  }
}

TEST(StipplingBuild, FoveaGetsAtLeastOneRayPerOnePointFivePixels) {
  auto out = build_or_die(small_config());
  const auto f = st::testing::mask_figures(out.mask, {0.0, 1e9});
  ASSERT_GT(f.fovea_pixels, 100);
  EXPECT_GE(f.fovea_rays / f.fovea_pixels, 1.0 / 1.5);
  EXPECT_DOUBLE_EQ(out.stats["fovea_rays_per_pixel"].get<double>(), f.fovea_rays / f.fovea_pixels);
}

TEST(StipplingBuild, RaysAreInMortonOrderAtPixelCentresOnePerPixel) {
  auto out = build_or_die(small_config());
  const auto& m = out.mask;
  std::set<std::pair<int, int>> pixels;
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    EXPECT_EQ(m.ray_x[i] - std::floor(m.ray_x[i]), 0.5f);
    EXPECT_EQ(m.ray_y[i] - std::floor(m.ray_y[i]), 0.5f);
    const int px = static_cast<int>(m.ray_x[i]), py = static_cast<int>(m.ray_y[i]);
    EXPECT_TRUE(pixels.insert({px, py}).second) << "two rays in pixel " << px << "," << py;
    if (i > 0) {
      EXPECT_LT(st::morton_code(static_cast<std::uint32_t>(m.ray_x[i - 1]), static_cast<std::uint32_t>(m.ray_y[i - 1])),
                st::morton_code(static_cast<std::uint32_t>(px), static_cast<std::uint32_t>(py)));
    }
  }
  // Corners are rays: the convex hull covers every pixel centre.
  for (auto corner : {std::pair{0, 0}, std::pair{m.mask_width - 1, 0}, std::pair{0, m.mask_height - 1},
                      std::pair{m.mask_width - 1, m.mask_height - 1}})
    EXPECT_TRUE(pixels.count(corner)) << corner.first << "," << corner.second;
}

TEST(StipplingBuild, DenseCentreIsTheMaskCentre) {
  auto out = build_or_die(small_config());
  const auto& m = out.mask;
  // Rays per pixel in a 9x9 window at the centre and at the four corners of the mask.
  auto density = [&](int x0, int y0) {
    int n = 0;
    for (std::size_t i = 0; i < m.ray_count(); ++i) {
      const int px = static_cast<int>(m.ray_x[i]), py = static_cast<int>(m.ray_y[i]);
      n += px >= x0 && px < x0 + 9 && py >= y0 && py < y0 + 9;
    }
    return n / 81.0;
  };
  EXPECT_GT(density(m.mask_width / 2 - 4, m.mask_height / 2 - 4), 0.9);
  for (auto [x, y] : {std::pair{1, 1}, std::pair{m.mask_width - 10, 1}, std::pair{1, m.mask_height - 10},
                      std::pair{m.mask_width - 10, m.mask_height - 10}})
    EXPECT_LT(density(x, y), 0.1);
}

TEST(StipplingBuild, LbgConvergesAndReportsIterations) {
  auto out = build_or_die(small_config());
  EXPECT_TRUE(out.stats["converged"].get<bool>());
  EXPECT_GE(out.stats["iterations"].get<int>(), 2);
  EXPECT_EQ(out.stats["lbg_log"].size(), out.stats["iterations"].get<std::size_t>());
  // The statistics are what the mask holds, not just present.
  const auto& m = out.mask;
  const auto f = st::testing::mask_figures(m, {0.0, 1e9});
  EXPECT_EQ(out.stats["rays_total"].get<std::size_t>(), m.ray_count());
  EXPECT_EQ(out.stats["iterations"].get<std::uint32_t>(), m.iterations);
  EXPECT_EQ(out.stats["rays_on_screen"].get<std::size_t>(), f.rays_on_screen);
  EXPECT_DOUBLE_EQ(out.stats["rays_on_screen_fraction"].get<double>(), f.on_screen_fraction(m));
  EXPECT_DOUBLE_EQ(out.stats["fovea_rays_per_pixel"].get<double>(), f.fovea_rays / f.fovea_pixels);
  EXPECT_EQ(out.stats["weights_gpu_bytes"].get<std::size_t>(), f.gpu_bytes);
  EXPECT_EQ(f.gpu_bytes, static_cast<std::size_t>(m.mask_width) * m.mask_height * m.slots * 4);
  const double dropped = out.stats["max_dropped_weight"].get<double>();
  EXPECT_GE(dropped, 0.0);
  EXPECT_LE(dropped, out.stats["max_dropped_weight_total"].get<double>());
  EXPECT_LT(out.stats["max_dropped_weight_total"].get<double>(), 1.0);
  // The stages are parts of the whole build.
  double stages = 0;
  for (const auto& [name, sec] : out.stats["stage_seconds"].items()) {
    EXPECT_GE(sec.get<double>(), 0.0) << name;
    stages += sec.get<double>();
  }
  EXPECT_GT(stages, 0.0);
  EXPECT_LE(stages, out.stats["seconds"].get<double>() * (1 + 1e-9) + 1e-9);
}

TEST(StipplingBuild, SameSeedSameBytesAnyThreadCount) {
  auto c = small_config(48, 40, 11);
  auto a = st::serialise_sampling_mask(build_or_die(c).mask);
  c.threads = 1;
  auto b = st::serialise_sampling_mask(build_or_die(c).mask);
  c.threads = 3;
  auto d = st::serialise_sampling_mask(build_or_die(c).mask);
  EXPECT_EQ(a, b);
  EXPECT_EQ(a, d);
  c.seed = 12;
  EXPECT_NE(a, st::serialise_sampling_mask(build_or_die(c).mask));
}

TEST(StipplingBuild, RejectsConfigurationsItCannotServe) {
  auto c = small_config(2, 2);
  auto r = st::build_sampling_mask(c);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("screen size"), std::string::npos);
  c = small_config();
  c.slots = 99;
  EXPECT_FALSE(st::build_sampling_mask(c).ok());
}

TEST(StipplingBuild, ExplicitSlotCountRenormalises) {
  auto c = small_config();
  c.slots = 3;  // fewer than most pixels have: weights renormalised, loss reported
  auto out = build_or_die(c);
  EXPECT_EQ(out.mask.slots, 3);
  EXPECT_GT(out.stats["max_dropped_weight"].get<double>(), 0.0);
  EXPECT_TRUE(st::validate_sampling_mask(out.mask).ok());
}

TEST(StipplingBuild, RaysOnScreenFollowTheGaze) {
  auto out = build_or_die(small_config());
  const auto& m = out.mask;
  const int W = m.screen_width, H = m.screen_height;
  auto centred = st::rays_on_screen(m, W / 2, H / 2);
  EXPECT_EQ(centred.size(), out.stats["rays_on_screen"].get<std::size_t>());
  EXPECT_TRUE(std::is_sorted(centred.begin(), centred.end()));
  // A gaze at a corner still keeps the dense centre on screen, and every on-screen pixel
  // reads only rays in the returned set.
  for (auto [gx, gy] : {std::pair{0, 0}, std::pair{W - 1, H - 1}, std::pair{W - 1, 0}}) {
    auto on = st::rays_on_screen(m, gx, gy);
    auto read = st::rays_read_by_screen(m, gx, gy);
    EXPECT_GE(read.size(), on.size());
    std::set<std::uint32_t> readable(read.begin(), read.end());
    for (int sy = 0; sy < H; sy += 5)
      for (int sx = 0; sx < W; sx += 5)
        for (int s = 0; s < m.slots; ++s) {
          auto nw = m.neighbour(sx - gx + W, sy - gy + H, s);
          if (nw.weight > 0) {
            EXPECT_TRUE(readable.count(nw.index));
          }
        }
    // The ray under the gaze is on screen (the fovea is dense: every pixel holds a ray).
    bool found = false;
    for (std::uint32_t i : on)
      found |= static_cast<int>(m.ray_x[i]) == W && static_cast<int>(m.ray_y[i]) == H;
    EXPECT_TRUE(found);
  }
}
