// The foveated frame on the GPU (lavapipe here): compaction, reconstruction, temporal filter.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>

#include "../renderer/gpu_fixture.hpp"
#include "fixtures.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gr = gazecast::renderer;
namespace gs = gazecast::stippling;
namespace ft = gazecast::foveated_testing;
using gazecast::ImageRGBA8;
using gr::testing::shared_context;

namespace {

int max_channel_difference(const ImageRGBA8& a, const ImageRGBA8& b) {
  int m = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) m = std::max(m, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
  return m;
}

// The camera inside the uniform box's front face, so every ray hits it: with an opaque
// constant transfer function every ray returns exactly the same colour.
gr::Camera close_camera() {
  gr::Camera c;
  c.distance = 0.8f;
  c.azimuth_deg = 0;
  c.elevation_deg = 0;
  return c;
}

// The remote path's samples (cast order: the host's on-screen list) against the frame's pixels
// for the gaze (64, 64) on a 128^2 one-ray-per-pixel mask: how many differ.
int cast_colours_not_in_frame(const gs::SamplingMask& mask, const gr::CastSamples& cast, const ImageRGBA8& frame) {
  const auto order = ft::on_screen_rays(mask, 64, 64);
  if (cast.colours.size() != order.size()) return static_cast<int>(std::max(cast.colours.size(), order.size()));
  int wrong = 0;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const int sx = static_cast<int>(mask.ray_x[order[k]]) + 64 - 128;
    const int sy = static_cast<int>(mask.ray_y[order[k]]) + 64 - 128;
    std::uint32_t px;
    std::memcpy(&px, frame.at(sx, sy), 4);
    wrong += cast.colours[k] != px;
  }
  return wrong;
}

gr::RenderOptions unshaded() {
  gr::RenderOptions o;
  o.shading = false;
  return o;
}

// The scene most of these tests render: a 48^3 Mandelbulb framed whole, the default transfer
// function, and a foveated renderer on a small stippled mask for a w x h screen. Held by
// pointer: the foveated renderer keeps a reference to the renderer.
struct MandelbulbScene {
  gs::SamplingMask mask;
  gr::Volume volume;
  std::optional<gr::Renderer> renderer;
  std::optional<gr::FoveatedRenderer> fov;
  gr::Camera camera;
};

std::unique_ptr<MandelbulbScene> mandelbulb_scene(const gr::VulkanContext& ctx, int w, int h) {
  auto s = std::make_unique<MandelbulbScene>();
  s->mask = ft::build_mask(ft::small_config(w, h));
  s->volume = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
  auto r = gr::Renderer::create(ctx, s->volume, gr::preset("default").value());
  if (!r) {
    ADD_FAILURE() << r.error().message;
    return nullptr;
  }
  s->renderer.emplace(std::move(r).value());
  auto f = gr::FoveatedRenderer::create(ctx, *s->renderer, s->mask);
  if (!f) {
    ADD_FAILURE() << f.error().message;
    return nullptr;
  }
  s->fov.emplace(std::move(f).value());
  s->camera = gr::frame_box(s->volume.half_extent(), 1.0f);
  return s;
}

const std::vector<std::pair<int, int>> kGazes = {{64, 64}, {0, 0}, {128, 0}, {0, 128}, {128, 128}, {17, 99}};

// Whether pixel (x, y) lies in the exact region FoveatedRenderer::exact_rows gave: per row of
// 8x8 tiles (row k: pixel rows 8k..8k+7) the pixels [x0, x1).
bool in_exact_region(const std::vector<std::array<int, 2>>& rows, int x, int y) {
  const auto& row = rows[std::size_t(y / 8)];
  return x >= row[0] && x < row[1];
}

}  // namespace

// Every pixel of a constant-colour scene reconstructs to exactly that colour (integer weights
// renormalised over the rays that were cast), for gazes anywhere, corners included; the rays
// cast are exactly the host's on-screen list, and the sparse view shows one sample per ray.
TEST(foveated_gpu, ConstantColourReconstructsExactlyAndNoRayIsCastOffScreen) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::build_mask(ft::small_config(128, 128));
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 200);
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({1.0f, 0.5f, 0.25f, 1.0f}));
  ASSERT_TRUE(r) << r.error().message;
  auto dense = r->render(close_camera(), 128, 128, [] { auto o = unshaded(); o.readback = true; return o; }());
  ASSERT_TRUE(dense) << dense.error().message;
  const std::uint8_t* c0 = dense->image.at(0, 0);
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) ASSERT_EQ(std::memcmp(dense->image.at(x, y), c0, 4), 0) << "scene not constant at " << x << "," << y;
  ASSERT_GT(c0[3], 0);

  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  for (auto [gx, gy] : kGazes) {
    gr::FoveatedOptions o;
    o.render = unshaded();
    o.readback = true;
    auto frame = f->render(close_camera(), {double(gx), double(gy), false}, o);
    ASSERT_TRUE(frame) << frame.error().message;
    EXPECT_EQ(frame->stats.rays_cast, ft::on_screen_rays(mask, gx, gy).size()) << "gaze " << gx << "," << gy;
    EXPECT_LT(frame->stats.rays_cast, mask.ray_count());
    int wrong = max_channel_difference(frame->image, dense->image);
    EXPECT_EQ(wrong, 0) << "gaze " << gx << "," << gy;
    if (wrong) gr::testing::save_failure_images("foveated-constant", frame->image, dense->image);

    // Sparse view: exactly one lit pixel per cast ray, all of them on screen.
    o.sparse_only = true;
    auto sparse = f->render(close_camera(), {double(gx), double(gy), false}, o);
    ASSERT_TRUE(sparse) << sparse.error().message;
    std::size_t lit = 0;
    for (int y = 0; y < 128; ++y)
      for (int x = 0; x < 128; ++x) lit += std::memcmp(sparse->image.at(x, y), c0, 4) == 0;
    EXPECT_EQ(lit, sparse->stats.rays_cast) << "gaze " << gx << "," << gy;
  }
}

// The sparse view of a scene with varying colour: every cast ray's pixel shows that ray's own
// colour - which is also the full reconstruction there, the own ray holding the whole Sibson
// weight - and every other pixel the background (the sparse view shares the full
// reconstruction's fetches, so a wrong slot or a leaked weighted mean would show here).
TEST(foveated_gpu, SparseViewShowsEachCastRaysOwnColourAndBackgroundElsewhere) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto scene = mandelbulb_scene(*ctx, 128, 128);
  ASSERT_TRUE(scene);
  const auto& mask = scene->mask;
  auto& f = scene->fov;
  const auto& cam = scene->camera;
  gr::FoveatedOptions o;
  o.readback = true;
  o.temporal = false;
  o.coarse_periphery = false;
  std::uint8_t bg[4] = {0, 0, 0, 0};
  for (int i = 0; i < 3; ++i) bg[i] = static_cast<std::uint8_t>(std::lround(o.render.background[std::size_t(i)] * 255.0f));
  std::size_t varied = 0;  // cast pixels that show the volume, not the background
  for (auto [gx, gy] : std::vector<std::pair<int, int>>{{64, 64}, {5, 120}}) {
    auto full = f->render(cam, {double(gx), double(gy), false}, o);
    auto so = o;
    so.sparse_only = true;
    auto sparse = f->render(cam, {double(gx), double(gy), false}, so);
    ASSERT_TRUE(full && sparse);
    std::vector<bool> cast(128 * 128, false);
    for (std::uint32_t i : ft::on_screen_rays(mask, gx, gy)) {
      const int sx = static_cast<int>(mask.ray_x[i]) + gx - mask.screen_width;
      const int sy = static_cast<int>(mask.ray_y[i]) + gy - mask.screen_height;
      cast[std::size_t(sy) * 128 + std::size_t(sx)] = true;
    }
    std::size_t wrong_cast = 0, wrong_empty = 0;
    for (int y = 0; y < 128; ++y) {
      for (int x = 0; x < 128; ++x) {
        const std::uint8_t* got = sparse->image.at(x, y);
        if (cast[std::size_t(y) * 128 + std::size_t(x)]) {
          wrong_cast += std::memcmp(got, full->image.at(x, y), 4) != 0;
          varied += std::memcmp(got, bg, 4) != 0;
        } else {
          wrong_empty += std::memcmp(got, bg, 4) != 0;
        }
      }
    }
    EXPECT_EQ(wrong_cast, 0u) << "gaze " << gx << "," << gy;
    EXPECT_EQ(wrong_empty, 0u) << "gaze " << gx << "," << gy;
  }
  EXPECT_GT(varied, 50u) << "the scene shows too little of the volume to test anything";
}

// A mask with one ray per pixel (and step factor 1) gives the regular image.
TEST(foveated_gpu, OneRayPerPixelMaskReproducesTheRegularImage) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::one_ray_per_pixel_mask(128, 128);
  auto v = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  auto cam = gr::frame_box(v.half_extent(), 1.0f);
  gr::RenderOptions ro;
  ro.readback = true;
  auto dense = r->render(cam, 128, 128, ro);
  ASSERT_TRUE(dense) << dense.error().message;
  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  for (auto [gx, gy] : std::vector<std::pair<int, int>>{{64, 64}, {0, 128}}) {
    gr::FoveatedOptions o;
    o.readback = true;
    // Every ray has factor 1 on this mask (max_step_factor 1), so the outer band's early
    // termination would reach every ray from 1 deg out: off, the frame must be the regular one.
    o.mid_termination_alpha = -1;
    auto frame = f->render(cam, {double(gx), double(gy), false}, o);
    ASSERT_TRUE(frame) << frame.error().message;
    EXPECT_EQ(frame->stats.rays_cast, 128u * 128u);
    int d = max_channel_difference(frame->image, dense->image);
    EXPECT_EQ(d, 0) << "gaze " << gx << "," << gy;
    if (d) gr::testing::save_failure_images("foveated-one-ray-per-pixel", frame->image, dense->image);
  }
}

// The reconstruction is the weighted mean of each pixel's largest natural neighbours that were
// cast: the GPU image against a host computation from the mask's words and the ray colours of
// the same rays (Renderer::render_rays), with all 8 stored slots and with the default 4.
TEST(foveated_gpu, ReconstructionIsTheWeightedMeanOfTheLargestCastNeighbours) {
  GAZECAST_REQUIRE_GPU(ctx);
  const int w = 128, h = 128, gx = 40, gy = 90;
  auto mask = ft::build_mask(ft::small_config(w, h));
  auto v = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  auto cam = gr::frame_box(v.half_extent(), 1.0f);

  // Host side: every on-screen mask ray's colour, at the position the compaction casts it.
  const auto cast = ft::on_screen_rays(mask, gx, gy);
  gr::RayList rays;
  for (std::uint32_t i : cast) {
    rays.x.push_back(mask.ray_x[i] + static_cast<float>(gx - w));
    rays.y.push_back(mask.ray_y[i] + static_cast<float>(gy - h));
  }
  gr::RenderOptions ro;
  ro.readback = true;
  auto colours = r->render_rays(cam, w, h, rays, ro);
  ASSERT_TRUE(colours) << colours.error().message;
  std::vector<std::optional<std::uint32_t>> colour_of(mask.ray_count());
  for (std::size_t k = 0; k < cast.size(); ++k) colour_of[cast[k]] = colours->ray_colours[k];

  auto expected = [&](int slots) {
    ImageRGBA8 img(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const int mx = x + w - gx, my = y + h - gy;
        // The pixel's used slots, largest weight first: the kept ones (up to 4 in the first
        // quad), then the next 4, which count when it keeps more than 4 or none of the kept
        // ones was cast.
        std::vector<std::uint32_t> used;
        for (int s = 0; s < mask.slots; ++s)
          if ((mask.word(mx, my, s) >> mask.index_bits) != 0) used.push_back(mask.word(mx, my, s));
        const std::size_t in_near = static_cast<std::size_t>(std::min(slots, 4));
        std::uint64_t acc[4] = {0, 0, 0, 0}, wsum = 0;
        auto add = [&](std::size_t from, std::size_t to) {
          for (std::size_t k = from; k < std::min(to, used.size()); ++k) {
            const auto& c = colour_of[used[k] & mask.index_mask()];
            if (!c) continue;
            const std::uint64_t wq = used[k] >> mask.index_bits;
            for (int ch = 0; ch < 4; ++ch) acc[ch] += ((*c >> (8 * ch)) & 255u) * wq;
            wsum += wq;
          }
        };
        add(0, in_near);
        if (slots > 4 || wsum == 0) add(in_near, slots > 4 ? static_cast<std::size_t>(slots) : in_near + 4);
        for (int ch = 0; ch < 4; ++ch)
          img.at(x, y)[ch] = wsum ? static_cast<std::uint8_t>((acc[ch] + wsum / 2) / wsum) : 0;
      }
    return img;
  };

  gr::FoveatedOptions o;
  o.readback = true;
  o.temporal = false;
  o.step_factors = false;  // the host colours were cast with the base step
  o.coarse_periphery = false;  // every pixel exact (the coarse grid has its own test)
  ImageRGBA8 gpu_images[2];
  for (int slots : {8, 4}) {
    auto f = gr::FoveatedRenderer::create(*ctx, *r, mask, slots);
    ASSERT_TRUE(f) << f.error().message;
    EXPECT_EQ(f->reconstruction_slots(), std::min(slots, mask.slots));
    auto frame = f->render(cam, {double(gx), double(gy), false}, o);
    ASSERT_TRUE(frame) << frame.error().message;
    auto want = expected(slots);
    // Float against integer rounding of the same mean: at most one level apart.
    int d = max_channel_difference(frame->image, want);
    EXPECT_LE(d, 1) << slots << " slots";
    if (d > 1) gr::testing::save_failure_images("foveated-weighted-mean", frame->image, want);
    gpu_images[slots == 8 ? 0 : 1] = frame->image;
  }
  // The mask has pixels with more than 4 natural neighbours, so the two differ somewhere.
  EXPECT_GT(max_channel_difference(gpu_images[0], gpu_images[1]), 0);
}

// The raycaster's opacity correction uses each ray's real (foveated) step: a semi-transparent
// uniform box keeps its opacity when the periphery steps coarser.
TEST(foveated_gpu, StepFactorsKeepOpacity) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::one_ray_per_pixel_mask(128, 128);
  mask.acuity = {};  // default fall-off: up to 4x coarser steps in the periphery
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({1, 1, 1, 0.02f}));
  ASSERT_TRUE(r) << r.error().message;
  gr::Camera cam;
  cam.distance = 2.5f;
  cam.azimuth_deg = 0;
  cam.elevation_deg = 0;
  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  gr::FoveatedOptions o;
  o.render = unshaded();
  o.render.early_termination = false;
  o.readback = true;
  o.temporal = false;
  o.step_factors = false;
  o.render.count_samples = true;
  auto base = f->render(cam, {0, 0, false}, o);
  o.step_factors = true;
  auto coarse = f->render(cam, {0, 0, false}, o);
  ASSERT_TRUE(base && coarse);
  // Coarser steps take fewer samples (counted over the rays cast).
  EXPECT_EQ(base->stats.rays_cast, 128u * 128u);
  EXPECT_GT(base->stats.samples_per_ray, 10.0);
  EXPECT_LT(coarse->stats.samples_per_ray, 0.8 * base->stats.samples_per_ray);
  // Far corner from the gaze: steps there are coarser, the opacity the same within rounding
  // and the sampling of the box's exit.
  double sum = 0;
  int n = 0;
  for (int y = 96; y < 128; ++y)
    for (int x = 96; x < 128; ++x) {
      sum += std::abs(int(coarse->image.at(x, y)[3]) - int(base->image.at(x, y)[3]));
      ++n;
    }
  EXPECT_LT(sum / n, 3.0);
}

// FoveatedOptions::step_periphery_start_deg: beyond the fovea's edge the steps are at least a
// 1-deg start's (1.85x), inside it they are the step start's alone (here the edge: the base
// step), so the fovea's pixels are bit for bit those without the floor and the rays beyond it
// take fewer samples.
TEST(foveated_gpu, PeripheryStepFloorCoarsensOnlyBeyondTheFovea) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::one_ray_per_pixel_mask(128, 128);
  mask.acuity = {};
  // This mask's pixels are large (about 6 per degree): a fovea of 8 deg puts both sides of its
  // edge on the 128^2 screen.
  mask.acuity.fovea_radius_deg = 8.0;
  const double edge = mask.acuity.fovea_radius_deg;
  // Detail a few voxels across, so a coarser step changes the colour.
  auto v = gr::make_synthetic(gr::SyntheticKind::high_frequency, 32);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("bone").value());
  ASSERT_TRUE(r) << r.error().message;
  gr::Camera cam;
  cam.distance = 2.5f;
  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  gr::FoveatedOptions o;
  o.render = unshaded();
  o.render.early_termination = false;
  o.render.count_samples = true;
  o.readback = true;
  o.temporal = false;
  o.step_start_deg = -1;
  o.step_periphery_start_deg = -1;
  auto plain = f->render(cam, {64, 64, false}, o);
  o.step_periphery_start_deg = 1.0;
  auto floored = f->render(cam, {64, 64, false}, o);
  ASSERT_TRUE(plain && floored);
  int inside = 0, beyond = 0, differ_inside = 0, differ_beyond = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      double e = mask.view.eccentricity_deg(x + 0.5, y + 0.5, 64, 64);
      if (e < edge - 0.05) {
        ++inside;
        differ_inside += std::memcmp(plain->image.at(x, y), floored->image.at(x, y), 4) != 0;
      } else if (e > edge + 0.05) {
        ++beyond;
        differ_beyond += std::memcmp(plain->image.at(x, y), floored->image.at(x, y), 4) != 0;
      }
    }
  ASSERT_GT(inside, 1000);
  ASSERT_GT(beyond, 1000);
  EXPECT_EQ(differ_inside, 0);
  EXPECT_GT(differ_beyond, beyond / 4);
  EXPECT_LT(floored->stats.samples_per_ray, 0.95 * plain->stats.samples_per_ray);
  // A floor from no earlier than the start changes nothing: 1 deg both.
  o.step_start_deg = 1.0;
  o.step_periphery_start_deg = -1;
  auto one = f->render(cam, {64, 64, false}, o);
  o.step_periphery_start_deg = 1.0;
  auto one_floored = f->render(cam, {64, 64, false}, o);
  ASSERT_TRUE(one && one_floored);
  EXPECT_EQ(one->stats.samples_per_ray, one_floored->stats.samples_per_ray);
  EXPECT_TRUE(one->image.pixels == one_floored->image.pixels);
}

// FoveatedOptions::coarse_termination_alpha (default 0.95): the rays beyond the fovea's edge
// (step factor above 1) stop once their alpha passes it, the fovea's rays at the render options'
// 0.99, bit for bit as with it off; cast_samples (the remote path) casts by the same rule. A
// uniform box of 0.08 alpha per base step that every ray crosses for long enough to pass 0.99.
TEST(foveated_gpu, RaysBeyondTheFoveaStopAtTheCoarseTerminationAlpha) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::one_ray_per_pixel_mask(128, 128);
  mask.acuity = {};
  mask.acuity.fovea_radius_deg = 8.0;  // both sides of the edge on this 128^2 screen (see above)
  const double edge = mask.acuity.fovea_radius_deg;
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({0.9f, 0.6f, 0.3f, 0.08f}));
  ASSERT_TRUE(r) << r.error().message;
  const auto cam = close_camera();
  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  gr::FoveatedOptions o;
  ASSERT_EQ(o.coarse_termination_alpha, gr::kDefaultCoarseTerminationAlpha);
  ASSERT_EQ(gr::kDefaultCoarseTerminationAlpha, 0.95f);
  o.render = unshaded();
  o.render.count_samples = true;
  o.readback = true;
  o.temporal = false;
  o.coarse_periphery = false;  // every pixel is its own ray's colour
  const gr::GazeInput gaze{64, 64, false};
  auto on = f->render(cam, gaze, o);
  auto cast = f->cast_samples(cam, gaze, o);
  auto o_off = o;
  o_off.coarse_termination_alpha = -1;
  auto off = f->render(cam, gaze, o_off);
  ASSERT_TRUE(on && off && cast);
  int inside = 0, beyond = 0, changed_inside = 0, stopped_beyond = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      const double e = mask.view.eccentricity_deg(x + 0.5, y + 0.5, 64, 64);
      const int a_on = on->image.at(x, y)[3], a_off = off->image.at(x, y)[3];
      if (e < edge - 0.05) {
        ++inside;
        changed_inside += std::memcmp(on->image.at(x, y), off->image.at(x, y), 4) != 0;
      } else if (e > edge + 0.05) {
        ++beyond;
        stopped_beyond += a_on >= 242 && a_on <= 248 && a_off >= 252;
      }
    }
  ASSERT_GT(inside, 1000);
  ASSERT_GT(beyond, 1000);
  EXPECT_EQ(changed_inside, 0);
  EXPECT_EQ(stopped_beyond, beyond);
  EXPECT_LT(on->stats.samples_per_ray, 0.95 * off->stats.samples_per_ray);
  EXPECT_EQ(cast_colours_not_in_frame(mask, *cast, on->image), 0);
}

// FoveatedOptions::mid_termination_alpha (default 0.98 from mid_termination_from_deg, 1 deg):
// the rays of step factor 1 from 1 deg to the fovea's edge stop once their alpha passes it;
// within 1 deg and beyond the edge (the coarse rule's 0.95) every pixel is bit for bit as with
// it off; cast_samples casts by the same rule; a new start takes effect in the next frame. The
// screen and box of the test above (0.98 reached after 47 base steps, 0.99 after 56).
TEST(foveated_gpu, RaysOfTheFoveasOuterBandStopAtTheMidTerminationAlpha) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::one_ray_per_pixel_mask(128, 128);
  mask.acuity = {};
  mask.acuity.fovea_radius_deg = 8.0;
  const double edge = mask.acuity.fovea_radius_deg;
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({0.9f, 0.6f, 0.3f, 0.08f}));
  ASSERT_TRUE(r) << r.error().message;
  const auto cam = close_camera();
  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  gr::FoveatedOptions o;
  ASSERT_EQ(o.mid_termination_alpha, gr::kDefaultMidTerminationAlpha);
  ASSERT_EQ(gr::kDefaultMidTerminationAlpha, 0.98f);
  ASSERT_EQ(o.mid_termination_from_deg, 1.0);
  o.render = unshaded();
  o.render.count_samples = true;
  o.readback = true;
  o.temporal = false;
  o.coarse_periphery = false;  // every pixel is its own ray's colour
  const gr::GazeInput gaze{64, 64, false};
  auto on = f->render(cam, gaze, o);
  ASSERT_TRUE(on) << on.error().message;
  auto cast = f->cast_samples(cam, gaze, o);
  auto o_off = o;
  o_off.mid_termination_alpha = -1;
  auto off = f->render(cam, gaze, o_off);
  auto o_later = o;
  o_later.mid_termination_from_deg = 3.0;
  auto later = f->render(cam, gaze, o_later);
  ASSERT_TRUE(off && cast && later);
  int inner = 0, band = 0, beyond = 0, changed = 0, stopped_band = 0, later_wrong = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      const double e = mask.view.eccentricity_deg(x + 0.5, y + 0.5, 64, 64);
      const bool same = std::memcmp(on->image.at(x, y), off->image.at(x, y), 4) == 0;
      const int a_on = on->image.at(x, y)[3], a_off = off->image.at(x, y)[3];
      if (e < 1.0 - 0.05 || e > edge + 0.05) {
        ++(e < 1.0 ? inner : beyond);
        changed += !same;
      } else if (e > 1.0 + 0.05 && e < edge - 0.05) {
        ++band;
        stopped_band += a_on >= 249 && a_on <= 251 && a_off >= 252;
        // From 3 deg: the band's inner part as with the option off, the rest as from 1 deg.
        const bool want_off = e < 3.0 - 0.05, want_on = e > 3.0 + 0.05;
        if (want_off) later_wrong += std::memcmp(later->image.at(x, y), off->image.at(x, y), 4) != 0;
        if (want_on) later_wrong += std::memcmp(later->image.at(x, y), on->image.at(x, y), 4) != 0;
      }
    }
  ASSERT_GT(inner, 50);
  ASSERT_GT(band, 1000);
  ASSERT_GT(beyond, 1000);
  EXPECT_EQ(changed, 0) << "within 1 deg and beyond the fovea nothing may change";
  EXPECT_EQ(stopped_band, band);
  EXPECT_EQ(later_wrong, 0);
  EXPECT_LT(on->stats.samples_per_ray, 0.97 * off->stats.samples_per_ray);
  EXPECT_EQ(cast_colours_not_in_frame(mask, *cast, on->image), 0);
}

// Temporal smoothing: the history grows to 8 frames while camera and transfer function stay;
// it is off (one frame, the image equal to an unsmoothed reconstruction) while the camera
// moves, and restarts on a saccade or a transfer-function change.
TEST(foveated_gpu, TemporalFilterIsOffDuringCameraMotion) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto scene = mandelbulb_scene(*ctx, 128, 128);
  ASSERT_TRUE(scene);
  auto& f = scene->fov;
  auto& r = scene->renderer;
  auto cam = scene->camera;  // a copy: the camera moves below
  gr::FoveatedOptions o;
  o.readback = true;
  auto off = o;
  off.temporal = false;

  // Fixation with small gaze jitter: the periphery is averaged over more and more frames.
  std::vector<int> averaged;
  ImageRGBA8 last_smoothed;
  for (int i = 0; i < 10; ++i) {
    auto fr = f->render(cam, {60.0 + (i % 3) * 3, 64.0 + (i % 2) * 3, false}, o);
    ASSERT_TRUE(fr) << fr.error().message;
    averaged.push_back(fr->stats.frames_averaged);
    last_smoothed = fr->image;
  }
  EXPECT_EQ(averaged.front(), 1);
  EXPECT_EQ(averaged.back(), gr::kTemporalFrames);
  auto plain = f->render(cam, {60.0 + (9 % 3) * 3, 64.0 + (9 % 2) * 3, false}, off);
  ASSERT_TRUE(plain);
  EXPECT_GT(max_channel_difference(plain->image, last_smoothed), 0) << "averaging changed nothing";

  // Camera motion: every frame a new camera, no averaging, the image unsmoothed.
  for (int i = 0; i < 4; ++i) {
    cam.azimuth_deg += 2.0f;
    auto fr = f->render(cam, {60, 64, false}, o);
    ASSERT_TRUE(fr);
    EXPECT_EQ(fr->stats.frames_averaged, 1) << "frame " << i << " of the camera motion";
    auto ref = f->render(cam, {60, 64, false}, off);
    ASSERT_TRUE(ref);
    EXPECT_EQ(max_channel_difference(fr->image, ref->image), 0);
  }
  // Still camera again: the history builds up; a saccade restarts it.
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(f->render(cam, {60, 64, false}, o));
  auto s = f->render(cam, {100, 30, true}, o);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->stats.frames_averaged, 1);
  auto t = f->render(cam, {100, 30, false}, o);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->stats.frames_averaged, 2);
  // A transfer-function change restarts it too.
  ASSERT_TRUE(r->set_transfer_function(gr::preset("bone").value()));
  auto u = f->render(cam, {100, 30, false}, o);
  ASSERT_TRUE(u);
  EXPECT_EQ(u->stats.frames_averaged, 1);
}

// Each pass is timed; without readback nothing comes back.
TEST(foveated_gpu, PassesAreTimedAndNothingIsReadBackUnlessAsked) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto mask = ft::build_mask(ft::small_config(128, 96));
  auto v = gr::make_synthetic(gr::SyntheticKind::sphere, 32);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r);
  auto f = gr::FoveatedRenderer::create(*ctx, *r, mask);
  ASSERT_TRUE(f) << f.error().message;
  gr::FoveatedOptions o;
  auto fr = f->render(gr::frame_box(v.half_extent(), 128.0f / 96.0f), {64, 48, false}, o);
  ASSERT_TRUE(fr) << fr.error().message;
  EXPECT_TRUE(fr->image.pixels.empty());
  EXPECT_EQ(fr->stats.rays_cast, 0u);
  if (ctx->timestamp_valid_bits() > 0) {
    // The pass times are differences of one frame's timestamps, taken modulo the counter width:
    // a timestamp written out of order shows as a pass of ~2^64 ticks, so each pass must lie
    // within the frame and together they cannot exceed it (equal when the temporal pass ran).
    const auto& st = fr->stats;
    EXPECT_GT(st.raycast_gpu_ms, 0);
    for (double pass : {st.compact_gpu_ms, st.raycast_gpu_ms, st.reconstruct_gpu_ms, st.temporal_gpu_ms})
      EXPECT_LE(pass, st.frame_gpu_ms);
    EXPECT_LE(st.compact_gpu_ms + st.raycast_gpu_ms + st.reconstruct_gpu_ms + st.temporal_gpu_ms,
              st.frame_gpu_ms * (1 + 1e-9) + 1e-9);
    EXPECT_LT(st.frame_gpu_ms, 60'000.0);  // one 128x96 frame, not a wrapped counter
  }
  // A mask for another screen size is refused with a message.
  gs::SamplingMask bad = mask;
  bad.mask_width = 100;
  auto b = gr::FoveatedRenderer::create(*ctx, *r, bad);
  EXPECT_FALSE(b);
}

// The far periphery on the coarse grid: every pixel of the exact region around the gaze equals
// the exact reconstruction, the region holds every pixel within coarse_from_deg() of the gaze,
// and every pixel outside it is the grid upsampled: the linear blit of the 4-pixel grid, Catmull-Rom
// cubics over the 8-pixel one (grid point i at pixel floor((i + 0.5) * W / grid width) of the
// exact image; Vulkan's linear filter: texel centres at i + 0.5, edges clamped).
// The region is whole 8x8 tiles of exact_region()'s box, row by row (exact_rows(): the box's
// corners beyond coarse_from_deg() are coarse). For both grid steps (4 and 8 pixels per point):
// 128^2 takes upsample.comp's block path (4x4 or 8x8 pixels per invocation), 126^2 (not a
// multiple of either step) its per-pixel one. The renderer alternates the steps frame by frame,
// so a grid of one step never shows the other's leftovers.
TEST(foveated_gpu, CoarsePeripheryIsTheGridUpsampledAndExactAroundTheGaze) {
  GAZECAST_REQUIRE_GPU(ctx);
  for (const int side : {128, 126}) {
    SCOPED_TRACE(side);
    const int w = side, h = side;
    auto scene = mandelbulb_scene(*ctx, w, h);
    ASSERT_TRUE(scene);
    const auto& mask = scene->mask;
    auto& f = scene->fov;
    ASSERT_GE(f->coarse_from_deg(), mask.acuity.fovea_radius_deg + 1.5);
    std::printf("coarse periphery from %.2f deg\n", f->coarse_from_deg());
    const auto& cam = scene->camera;
    gr::FoveatedOptions o;
    o.readback = true;
    o.temporal = false;
    auto exact_options = o;
    exact_options.coarse_periphery = false;
    for (auto [step, gx, gy] : std::vector<std::array<int, 3>>{{4, 64, 64}, {8, 64, 64}, {4, 20, 100}, {8, 20, 100}}) {
      SCOPED_TRACE(step);
      o.coarse_step = step;
      const int cw = (w + step - 1) / step, ch = (h + step - 1) / step;
      auto exact = f->render(cam, {double(gx), double(gy), false}, exact_options);
      auto coarse = f->render(cam, {double(gx), double(gy), false}, o);
      ASSERT_TRUE(exact && coarse);
      EXPECT_EQ(exact->stats.exact_pixels, std::size_t(w) * h);
      auto box = f->exact_region(gx, gy);
      auto rows = f->exact_rows(gx, gy);
      ASSERT_EQ(rows.size(), std::size_t(h + 7) / 8);
      std::size_t exact_pixels = 0;
      for (int y = 0; y < h; ++y) {
        const auto& row = rows[std::size_t(y / 8)];
        if (row[0] == row[1]) continue;
        // Whole tiles within the box.
        EXPECT_EQ(row[0] % 8, 0);
        EXPECT_TRUE(row[1] % 8 == 0 || row[1] == w);
        EXPECT_GE(row[0], box[0]);
        EXPECT_LE(row[1], box[2]);
        EXPECT_TRUE(y >= box[1] && y < box[3]);
        exact_pixels += std::size_t(row[1] - row[0]);
      }
      EXPECT_EQ(coarse->stats.exact_pixels, exact_pixels);
      ASSERT_LT(coarse->stats.exact_pixels, std::size_t(w) * h) << "nothing was coarse";
      EXPECT_EQ(box[0] % 8, 0);
      EXPECT_EQ(box[1] % 8, 0);
      auto grid = [&](int i, int j, int c) {
        i = std::clamp(i, 0, cw - 1);
        j = std::clamp(j, 0, ch - 1);
        int px = std::min(int(std::floor((i + 0.5) * w / cw)), w - 1), py = std::min(int(std::floor((j + 0.5) * h / ch)), h - 1);
        return double(exact->image.at(px, py)[c]);
      };
      int worst_exact = 0, worst_blit = 0;
      std::size_t near_outside = 0;
      // Upsampled pixels whose 4 x 4 grid points are one colour (the background all round:
      // upsample.comp's flat path) and others (the cubic's): the comparison below covers both.
      std::size_t flat_pixels = 0, cubic_pixels = 0;
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          const bool inside = in_exact_region(rows, x, y);
          if (!inside && mask.view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy) < f->coarse_from_deg()) ++near_outside;
          for (int c = 0; c < 4; ++c) {
            int got = coarse->image.at(x, y)[c];
            if (inside) {
              worst_exact = std::max(worst_exact, std::abs(got - int(exact->image.at(x, y)[c])));
            } else {
              double u = (x + 0.5) * cw / w - 0.5, t = (y + 0.5) * ch / h - 0.5;
              int i0 = int(std::floor(u)), j0 = int(std::floor(t));
              double fu = u - i0, ft_ = t - j0;
              double want = 0;
              if (step == 8) {
                // Catmull-Rom over the 4 x 4 grid points around the pixel, clamped to the range.
                auto weights = [](double s) {
                  double s2 = s * s, s3 = s2 * s;
                  return std::array<double, 4>{0.5 * (-s3 + 2 * s2 - s), 0.5 * (3 * s3 - 5 * s2 + 2),
                                               0.5 * (-3 * s3 + 4 * s2 + s), 0.5 * (s3 - s2)};
                };
                auto wx = weights(fu), wy = weights(ft_);
                if (c == 0) {
                  bool flat = true;
                  for (int row_k = 0; row_k < 4; ++row_k)
                    for (int k = 0; k < 4; ++k)
                      for (int cc = 0; cc < 4; ++cc) flat = flat && grid(i0 + k - 1, j0 + row_k - 1, cc) == grid(i0, j0, cc);
                  ++(flat ? flat_pixels : cubic_pixels);
                }
                for (int row_k = 0; row_k < 4; ++row_k)
                  for (int k = 0; k < 4; ++k)
                    want += wy[std::size_t(row_k)] * wx[std::size_t(k)] * grid(i0 + k - 1, j0 + row_k - 1, c);
                want = std::clamp(want, 0.0, 255.0);
              } else {
                want = (1 - ft_) * ((1 - fu) * grid(i0, j0, c) + fu * grid(i0 + 1, j0, c)) +
                       ft_ * ((1 - fu) * grid(i0, j0 + 1, c) + fu * grid(i0 + 1, j0 + 1, c));
              }
              worst_blit = std::max(worst_blit, int(std::ceil(std::abs(got - want) - 0.5)));
            }
          }
        }
      }
      EXPECT_EQ(near_outside, 0u) << "pixels within " << f->coarse_from_deg() << " deg left out of the exact region";
      if (step == 8) {
        EXPECT_GT(flat_pixels, 500u);
        EXPECT_GT(cubic_pixels, 500u);
      }
      EXPECT_EQ(worst_exact, 0) << "gaze " << gx << "," << gy;
      // The blit filters in its own precision: within one level of the exact bilinear mean.
      EXPECT_LE(worst_blit, 1) << "gaze " << gx << "," << gy << ", step " << step;
      if (worst_exact || worst_blit > 1) gr::testing::save_failure_images("foveated-coarse", coarse->image, exact->image);
    }
    // A step the buffers and pipelines are not made for is refused with a message.
    o.coarse_step = 6;
    auto odd = f->render(cam, {64.0, 64.0, false}, o);
    ASSERT_FALSE(odd);
    EXPECT_NE(odd.error().message.find("coarse_step 6"), std::string::npos) << odd.error().message;
  }
}

// The exact region's temporal mean, against a host computation: each pixel whose tile stayed in
// the region shows the rounded integer mean (sum + n / 2) / n of its last n <= 8 reconstructions
// (n = 1..8 and the ring wrapping, so divisions by 3, 5, 6 and 7 too), the current one within the
// fovea, blended over the degree beyond its edge (mix with weight clamp(e - fovea radius, 0, 1)).
// The reconstructions come from a second renderer on the same mask with temporal smoothing off.
TEST(foveated_gpu, TemporalMeanIsTheRoundedMeanOfTheLastFramesBlendedBeyondTheFovea) {
  GAZECAST_REQUIRE_GPU(ctx);
  const int w = 128, h = 128;
  auto scene = mandelbulb_scene(*ctx, w, h);
  ASSERT_TRUE(scene);
  auto& f = scene->fov;
  auto plain_fov = gr::FoveatedRenderer::create(*ctx, *scene->renderer, scene->mask);
  ASSERT_TRUE(plain_fov) << plain_fov.error().message;
  const auto& cam = scene->camera;
  const double fovea = scene->mask.acuity.fovea_radius_deg;
  gr::FoveatedOptions o;
  o.readback = true;
  auto plain = o;
  plain.temporal = false;
  std::vector<ImageRGBA8> recon;
  std::vector<std::vector<std::array<int, 2>>> rows;
  int inside = 0, band = 0, beyond = 0;
  for (int i = 0; i < 11; ++i) {
    // A pixel of jitter, so the frames differ.
    const int gx = 60 + (i % 2), gy = 64 + (i % 3 == 0 ? 1 : 0);
    auto fr = f->render(cam, {double(gx), double(gy), false}, o);
    auto now = plain_fov->render(cam, {double(gx), double(gy), false}, plain);
    ASSERT_TRUE(fr && now);
    recon.push_back(now->image);
    rows.push_back(f->exact_rows(gx, gy));
    const int n = std::min(i + 1, gr::kTemporalFrames);
    ASSERT_EQ(fr->stats.frames_averaged, n);
    int wrong = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        bool stayed = true;
        for (int k = i + 1 - n; k <= i; ++k) {
          const auto& r = rows[std::size_t(k)][std::size_t(y / 8)];
          stayed = stayed && x >= r[0] && x < r[1];
        }
        if (!stayed) continue;
        const double e = scene->mask.view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy);
        const double t = std::clamp(e - fovea, 0.0, 1.0);
        (t == 0.0 ? inside : t == 1.0 ? beyond : band) += n > 1;
        for (int c = 0; c < 4; ++c) {
          int sum = 0;
          for (int k = i + 1 - n; k <= i; ++k) sum += recon[std::size_t(k)].at(x, y)[c];
          const int mean = (sum + n / 2) / n, cur = recon.back().at(x, y)[c];
          const int got = fr->image.at(x, y)[c];
          // In the band the GPU blends in floats and rounds on the store: within half a level.
          const double want = n == 1 ? cur : cur + (mean - cur) * t;
          const bool ok = (t == 0.0 || t == 1.0 || n == 1) ? got == static_cast<int>(want) : std::abs(got - want) <= 0.5 + 1e-3;
          wrong += !ok;
        }
      }
    }
    EXPECT_EQ(wrong, 0) << "frame " << i << ": channels off the host's mean of " << n << " frames";
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(band, 100);
  EXPECT_GT(beyond, 100);
}

// A change of the coarse grid's step restarts the grid's history (its ring holds points of the
// other step): the first frame at the new step shows, outside the exact region, exactly what a
// frame without temporal smoothing shows, while the exact region keeps averaging.
TEST(foveated_gpu, CoarseStepChangeRestartsTheGridsHistory) {
  GAZECAST_REQUIRE_GPU(ctx);
  const int w = 128, h = 128;
  auto scene = mandelbulb_scene(*ctx, w, h);
  ASSERT_TRUE(scene);
  auto& f = scene->fov;
  const auto& cam = scene->camera;
  gr::FoveatedOptions o;
  o.readback = true;
  o.coarse_step = 4;
  // Jitter by a pixel so the frames differ and the means are not the current frame.
  for (int i = 0; i < 8; ++i) ASSERT_TRUE(f->render(cam, {64.0 + (i % 2), 64.0, false}, o));
  o.coarse_step = 8;
  auto fr = f->render(cam, {64.0, 64.0, false}, o);
  auto plain_options = o;
  plain_options.temporal = false;
  auto now = f->render(cam, {64.0, 64.0, false}, plain_options);
  ASSERT_TRUE(fr && now);
  EXPECT_EQ(fr->stats.frames_averaged, gr::kTemporalFrames) << "the exact region's history must go on";
  auto rows = f->exact_rows(64, 64);
  int coarse_differ = 0, coarse_pixels = 0, exact_differ = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      int d = 0;
      for (int c = 0; c < 4; ++c) d = std::max(d, std::abs(int(fr->image.at(x, y)[c]) - int(now->image.at(x, y)[c])));
      if (in_exact_region(rows, x, y)) {
        exact_differ += d > 0;
      } else {
        ++coarse_pixels;
        coarse_differ += d > 0;
      }
    }
  }
  ASSERT_GT(coarse_pixels, 0);
  EXPECT_EQ(coarse_differ, 0) << "the 8-pixel grid averaged points of the 4-pixel one";
  EXPECT_GT(exact_differ, 0) << "the exact region was not averaged";
}

// The exact region follows the gaze without a saccade (fixational drift): tiles that join it
// have no history of their own and show the current reconstruction, tiles that stay in it keep
// averaging.
TEST(foveated_gpu, TilesJoiningTheExactRegionStartTheirHistoryAgain) {
  GAZECAST_REQUIRE_GPU(ctx);
  const int w = 128, h = 128;
  auto scene = mandelbulb_scene(*ctx, w, h);
  ASSERT_TRUE(scene);
  auto& f = scene->fov;
  const auto& cam = scene->camera;
  gr::FoveatedOptions o;
  o.readback = true;
  auto plain = o;
  plain.temporal = false;
  plain.coarse_periphery = false;
  // Jitter by a pixel so the frames differ, then drift 24 pixels to the right.
  for (int i = 0; i < 9; ++i) ASSERT_TRUE(f->render(cam, {40.0 + (i % 2), 64.0, false}, o));
  auto before = f->exact_region(40, 64), after = f->exact_region(64, 64);
  ASSERT_GT(after[2], before[2]) << "the drift must move the region";
  auto before_rows = f->exact_rows(40, 64), after_rows = f->exact_rows(64, 64);
  auto fr = f->render(cam, {64.0, 64.0, false}, o);
  auto now = f->render(cam, {64.0, 64.0, false}, plain);
  ASSERT_TRUE(fr && now);
  EXPECT_EQ(fr->stats.frames_averaged, gr::kTemporalFrames);
  int joined = 0, stayed = 0;
  for (int y = after[1]; y < after[3]; ++y) {
    const auto& row = after_rows[std::size_t(y / 8)];
    for (int x = row[0]; x < row[1]; ++x) {
      const bool was_inside = in_exact_region(before_rows, x, y);
      int d = 0;
      for (int c = 0; c < 4; ++c) d = std::max(d, std::abs(int(fr->image.at(x, y)[c]) - int(now->image.at(x, y)[c])));
      (was_inside ? stayed : joined) += d > 0;
    }
  }
  EXPECT_EQ(joined, 0) << "pixels that joined the region showed a stale history";
  EXPECT_GT(stayed, 0) << "the tiles that stayed were not averaged";
}

// The 8-pixel upsample leaves a one-colour block unwritten when its pixels already hold that
// colour from the last frame (upsample.comp's block_colour). Frames that wrote the image
// otherwise - every pixel exact, or the 4-pixel grid - and the exact region moving away must
// not leave their pixels behind: with temporal smoothing off a frame depends only on its camera
// and gaze, so the same frame rendered again after them is the same image, byte for byte.
TEST(foveated_gpu, UpsampledBlocksKeptFromTheLastFrameAreRedrawnAfterOtherWrites) {
  GAZECAST_REQUIRE_GPU(ctx);
  const int w = 128, h = 128;
  auto scene = mandelbulb_scene(*ctx, w, h);
  ASSERT_TRUE(scene);
  auto& f = scene->fov;
  const auto& far_cam = scene->camera;
  // Close up, the data covers much of what the framed camera shows as background.
  gr::Camera near_cam = far_cam;
  near_cam.distance *= 0.35f;
  gr::FoveatedOptions o;
  o.readback = true;
  o.temporal = false;
  o.coarse_step = 8;
  auto all_exact = o;
  all_exact.coarse_periphery = false;
  auto grid4 = o;
  grid4.coarse_step = 4;
  const gr::GazeInput gaze{64.0, 64.0, false}, away{24.0, 100.0, false};
  auto first = f->render(far_cam, gaze, o);
  ASSERT_TRUE(first);
  const ImageRGBA8 want = first->image;
  const auto rows = f->exact_rows(64, 64);
  // Pixels outside the exact region where the close-up differs from the framed view: what a
  // skipped block would keep if the upsample trusted a stale record.
  auto changed_outside = [&](const ImageRGBA8& other) {
    int n = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (!in_exact_region(rows, x, y)) n += std::memcmp(other.at(x, y), want.at(x, y), 4) != 0;
    return n;
  };
  struct Between {
    const char* what;
    gr::Camera cam;
    gr::GazeInput gaze;
    gr::FoveatedOptions options;
  };
  for (const Between& b : {Between{"every pixel exact", near_cam, gaze, all_exact},
                           Between{"the 4-pixel grid", near_cam, gaze, grid4},
                           Between{"the 8-pixel grid", near_cam, gaze, o},
                           Between{"the exact region elsewhere", far_cam, away, o}}) {
    SCOPED_TRACE(b.what);
    ASSERT_TRUE(f->render(far_cam, gaze, o));  // the blocks' record valid again
    auto between = f->render(b.cam, b.gaze, b.options);
    ASSERT_TRUE(between);
    if (b.cam.distance != far_cam.distance) {
      EXPECT_GT(changed_outside(between->image), 500) << "the frames hardly differ";
    }
    auto again = f->render(far_cam, gaze, o);
    ASSERT_TRUE(again);
    const int differ = changed_outside(again->image);
    EXPECT_EQ(differ, 0) << "pixels kept from the frame before";
    EXPECT_EQ(max_channel_difference(again->image, want), 0);
    if (differ) gr::testing::save_failure_images("foveated-kept-blocks", again->image, want);
  }
}
