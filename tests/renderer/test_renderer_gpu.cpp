// GPU tests of the raycaster (label gpu): analytic alpha, accelerations that change time and not
// the image, agreement with the CPU reference, ray lists, transfer-function changes, timestamps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <vector>

#include "gazecast/common/stats.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gpu_fixture.hpp"
#include "reference_raycaster.hpp"

namespace gr = gazecast::renderer;
using namespace gazecast::renderer::testing;

namespace {

gr::Camera front_camera(float distance = 2.2f) {
  gr::Camera c;
  c.azimuth_deg = 0;
  c.elevation_deg = 0;
  c.distance = distance;
  c.fov_y_deg = 35;
  return c;
}

gr::RenderOptions plain(bool readback = true) {
  gr::RenderOptions o;
  o.shading = false;
  o.readback = readback;
  return o;
}

// Expected alpha of a uniform box: 1 - (1 - a)^(L / base_step), L the ray's path in the box.
void expect_uniform_alpha(const gr::Volume& v, const gr::Camera& cam, const gazecast::ImageRGBA8& img, float alpha,
                          int* inside_count) {
  double base = 0.5 * v.min_voxel_world();
  int inside = 0, bad = 0;
  double worst = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      double len = path_length_in_box(v, cam, x + 0.5, y + 0.5, img.width, img.height);
      double expected = 1.0 - std::pow(1.0 - alpha, len / base);
      double got = img.at(x, y)[3] / 255.0;
      double err = std::fabs(got - expected);
      worst = std::max(worst, err);
      if (err > 1.0 / 255.0 + 1e-9) ++bad;
      if (len > 0) ++inside;
    }
  EXPECT_EQ(bad, 0) << "pixels whose alpha is off by more than 1/255 (worst " << worst * 255 << "/255)";
  *inside_count = inside;
}

}  // namespace

TEST(renderer_gpu, UniformBoxAlphaMatchesPathLength) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  const float a = 0.02f;
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({1, 1, 1, a}));
  ASSERT_TRUE(r) << r.error().message;
  auto cam = front_camera();
  for (bool et : {false, true}) {
    auto o = plain();
    o.early_termination = et;
    auto f = r->render(cam, 128, 128, o);
    ASSERT_TRUE(f) << f.error().message;
    int inside = 0;
    expect_uniform_alpha(v, cam, f->image, a, &inside);
    EXPECT_GT(inside, 128 * 128 / 4) << "the box should cover a good part of the image";
    // The central ray crosses the full depth of 1: 64 base steps.
    double centre = f->image.at(64, 64)[3] / 255.0;
    EXPECT_NEAR(centre, 1.0 - std::pow(1.0 - a, 64.0), 1.5 / 255.0);
  }
}

// Sample counts: a ray through a uniform box takes ceil(path / step) samples (one either way
// for float rounding at the box faces), a ray that misses takes none; the mean is reported.
TEST(renderer_gpu, SampleCountsFollowPathLengthAndStep) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({1, 1, 1, 0.01f}));
  ASSERT_TRUE(r) << r.error().message;
  auto cam = front_camera();
  cam.azimuth_deg = 30;
  cam.elevation_deg = 20;
  const double base = 0.5 * v.min_voxel_world();
  for (float scale : {1.0f, 3.0f}) {
    auto o = plain(false);
    o.early_termination = false;
    o.step_scale = scale;
    o.count_samples = true;
    auto f = r->render(cam, 96, 80, o);
    ASSERT_TRUE(f) << f.error().message;
    auto counts = r->sample_counts(96 * 80);
    ASSERT_EQ(counts.size(), 96u * 80u);
    int bad = 0, missed = 0;
    double sum = 0;
    for (int y = 0; y < 80; ++y)
      for (int x = 0; x < 96; ++x) {
        double len = path_length_in_box(v, cam, x + 0.5, y + 0.5, 96, 80);
        double want = len > 0 ? std::ceil(len / (base * scale)) : 0.0;
        std::uint32_t got = counts[static_cast<std::size_t>(y) * 96 + static_cast<std::size_t>(x)];
        if (std::fabs(double(got) - want) > 1.0) ++bad;
        missed += got == 0;
        sum += got;
      }
    EXPECT_EQ(bad, 0) << "step scale " << scale;
    EXPECT_GT(missed, 0) << "the corners should miss the box";
    EXPECT_NEAR(f->stats.samples_per_ray, sum / (96.0 * 80.0), 1e-9);
  }
  // Without count_samples the frame reports none.
  auto f = r->render(cam, 96, 80, plain(false));
  ASSERT_TRUE(f);
  EXPECT_LT(f->stats.samples_per_ray, 0);
}

TEST(renderer_gpu, OpacityCorrectionKeepsAlphaForLongerSteps) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  const float a = 0.03f;
  auto r = gr::Renderer::create(*ctx, v, gr::constant_transfer_function({1, 1, 1, a}));
  ASSERT_TRUE(r) << r.error().message;
  auto cam = front_camera();
  cam.azimuth_deg = 25;  // oblique paths of many lengths
  cam.elevation_deg = 15;
  for (float scale : {0.5f, 2.5f, 4.0f}) {
    auto o = plain();
    o.step_scale = scale;
    auto f = r->render(cam, 128, 128, o);
    ASSERT_TRUE(f) << f.error().message;
    int inside = 0;
    SCOPED_TRACE("step scale " + std::to_string(scale));
    expect_uniform_alpha(v, cam, f->image, a, &inside);
    EXPECT_GT(inside, 1000);
  }
  // Per-ray step factors from a ray list (the foveated path) are corrected the same way.
  auto rays = gr::RayList::dense(96, 96);
  rays.step_factor.resize(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) rays.step_factor[i] = 1.0f + static_cast<float>(i % 4);
  auto f = r->render_rays(cam, 96, 96, rays, plain());
  ASSERT_TRUE(f) << f.error().message;
  gazecast::ImageRGBA8 img(96, 96);
  std::memcpy(img.pixels.data(), f->ray_colours.data(), img.pixels.size());
  int inside = 0;
  expect_uniform_alpha(v, cam, img, a, &inside);
}

TEST(renderer_gpu, AccelerationsChangeTimeNotImage) {
  GAZECAST_REQUIRE_GPU(ctx);
  // A ball in empty space: skipping has most of the volume to skip.
  auto v = gr::make_synthetic(gr::SyntheticKind::sphere, 128);
  auto tf = gr::preset("default").value();
  auto r = gr::Renderer::create(*ctx, v, tf);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_GT(r->empty_block_fraction(), 0.5);
  auto cam = gr::frame_box(v.half_extent(), 1.0f);
  auto render = [&](bool et, bool ess, std::vector<double>* times) {
    gr::RenderOptions o;
    o.early_termination = et;
    o.empty_space_skipping = ess;
    o.readback = true;
    auto f = r->render(cam, 160, 160, o);
    EXPECT_TRUE(f) << f.error().message;
    if (times) times->push_back(f->stats.raycast_gpu_ms >= 0 ? f->stats.raycast_gpu_ms : f->stats.cpu_ms);
    return f->image;
  };
  auto reference = render(false, false, nullptr);  // also warms the pipeline up
  for (auto [et, ess] : {std::pair{true, false}, std::pair{false, true}, std::pair{true, true}}) {
    auto img = render(et, ess, nullptr);
    int diff = max_channel_difference(img, reference);
    SCOPED_TRACE(std::string("early termination ") + (et ? "on" : "off") + ", skipping " + (ess ? "on" : "off"));
    // Skipping passes over samples of zero opacity only; termination leaves < 1% of light out.
    EXPECT_LE(diff, ess && !et ? 1 : 4);
    EXPECT_GE(psnr(img, reference), 45.0);
    if (diff > 4) save_failure_images("accelerations", img, reference);
  }
  // Time: skipping must pay off on this volume (medians of 3 frames).
  std::vector<double> with, without;
  for (int i = 0; i < 3; ++i) {
    render(false, true, &with);
    render(false, false, &without);
  }
  double m_with = gazecast::percentile(with, 50), m_without = gazecast::percentile(without, 50);
  std::printf("empty-space skipping: %.1f ms with, %.1f ms without\n", m_with, m_without);
  EXPECT_LT(m_with, m_without);

  // Early termination on an opaque box: rays stop after a few samples.
  auto u = gr::make_synthetic(gr::SyntheticKind::uniform, 96, 200);
  auto opaque = gr::Renderer::create(*ctx, u, gr::constant_transfer_function({0.8f, 0.8f, 0.8f, 0.5f}));
  ASSERT_TRUE(opaque) << opaque.error().message;
  std::vector<double> et_on, et_off;
  gazecast::ImageRGBA8 img_on, img_off;
  for (int i = 0; i < 4; ++i) {
    for (bool et : {true, false}) {
      gr::RenderOptions o = plain();
      o.early_termination = et;
      auto f = opaque->render(front_camera(), 160, 160, o);
      ASSERT_TRUE(f) << f.error().message;
      if (i == 0) continue;  // warm-up
      (et ? et_on : et_off).push_back(f->stats.raycast_gpu_ms >= 0 ? f->stats.raycast_gpu_ms : f->stats.cpu_ms);
      (et ? img_on : img_off) = f->image;
    }
  }
  double m_on = gazecast::percentile(et_on, 50), m_off = gazecast::percentile(et_off, 50);
  std::printf("early termination: %.1f ms on, %.1f ms off\n", m_on, m_off);
  EXPECT_LT(m_on, m_off);
  EXPECT_LE(max_channel_difference(img_on, img_off), 4);
}

// RenderOptions::coarse_termination_alpha: in a ray list, rays with a step factor above 1 stop
// once their alpha exceeds it, rays with factor 1 at termination_alpha, bit for bit as without
// it; the dense frame (factor 1) is unchanged. A uniform box of 0.08 alpha per base step whose
// central rays cross 64 base steps: a factor-2 ray passes 0.95 after 18 of its 32 samples and
// would pass 0.99 after 28, so the two thresholds give opacities 10 levels apart. Held to the
// CPU reference's rule and to the threshold itself.
TEST(renderer_gpu, CoarseRaysStopAtTheCoarseTerminationAlpha) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto tf = gr::constant_transfer_function({0.9f, 0.6f, 0.3f, 0.08f});
  auto r = gr::Renderer::create(*ctx, v, tf);
  ASSERT_TRUE(r) << r.error().message;
  const auto cam = front_camera();
  const int w = 128, h = 128;
  auto rays = gr::RayList::dense(w, h);
  rays.step_factor.resize(rays.size());
  // Stripes 16 pixels wide: factor 1 and 2 side by side in the box.
  for (std::size_t i = 0; i < rays.size(); ++i) rays.step_factor[i] = (i % w) / 16 % 2 == 0 ? 1.0f : 2.0f;
  auto o = plain();
  o.count_samples = true;
  ASSERT_TRUE(o.early_termination);
  ASSERT_LT(o.coarse_termination_alpha, 0.0f) << "the raycaster's own default is off";
  auto off = r->render_rays(cam, w, h, rays, o);
  ASSERT_TRUE(off) << off.error().message;
  auto off_samples = r->sample_counts(rays.size());
  o.coarse_termination_alpha = 0.95f;
  auto on = r->render_rays(cam, w, h, rays, o);
  ASSERT_TRUE(on) << on.error().message;
  auto on_samples = r->sample_counts(rays.size());
  ASSERT_EQ(on->ray_colours.size(), rays.size());

  int fine_changed = 0, coarse_stopped = 0, coarse_rays = 0, worst_reference = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x);
      const float f = rays.step_factor[i];
      const std::uint32_t c = on->ray_colours[i];
      if (f == 1.0f) {
        fine_changed += c != off->ray_colours[i] || on_samples[i] != off_samples[i];
        continue;
      }
      auto want = reference_ray(v, tf, cam, x + 0.5, y + 0.5, w, h, o, f);
      for (int ch = 0; ch < 4; ++ch)
        worst_reference = std::max(worst_reference, std::abs(int((c >> (8 * ch)) & 255u) - int(std::lround(want[std::size_t(ch)] * 255.0))));
      // Long paths (the box's middle): stopped past 0.95, well before 0.99, with fewer samples.
      if (path_length_in_box(v, cam, x + 0.5, y + 0.5, w, h) > 0.95) {
        ++coarse_rays;
        const double a = (c >> 24) / 255.0;
        coarse_stopped += a >= 0.95 - 0.5 / 255 && a <= 0.97 && on_samples[i] < off_samples[i] &&
                          (off->ray_colours[i] >> 24) >= 252;
      }
    }
  EXPECT_EQ(fine_changed, 0) << "factor-1 rays must not change";
  EXPECT_GT(coarse_rays, 1000);
  EXPECT_EQ(coarse_stopped, coarse_rays);
  // Float against double at the stopping sample: one sample's colour at most.
  EXPECT_LE(worst_reference, 3);

  // The dense frame has factor 1 everywhere: the option changes nothing, bit for bit.
  auto d = plain();
  auto dense_off = r->render(cam, w, h, d);
  d.coarse_termination_alpha = 0.5f;
  auto dense_on = r->render(cam, w, h, d);
  ASSERT_TRUE(dense_off && dense_on);
  EXPECT_TRUE(dense_off->image.pixels == dense_on->image.pixels);
}

// RenderOptions::mid_termination_alpha: rays a list marks (a negative step value -f: factor f;
// the foveated frame's band from 1 deg to the fovea's edge) stop once their alpha exceeds it;
// unmarked rays of factor 1 stop at termination_alpha and those above 1 at
// coarse_termination_alpha, bit for bit as without it; with it off a marked ray is its unmarked
// self. The uniform box of the test above: a factor-1 ray passes 0.98 after 47 base steps and
// 0.99 after 56, so the opacities differ by 2 levels or more. Held to the CPU reference's rule.
TEST(renderer_gpu, MarkedRaysStopAtTheMidTerminationAlpha) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto tf = gr::constant_transfer_function({0.9f, 0.6f, 0.3f, 0.08f});
  auto r = gr::Renderer::create(*ctx, v, tf);
  ASSERT_TRUE(r) << r.error().message;
  const auto cam = front_camera();
  const int w = 128, h = 128;
  auto rays = gr::RayList::dense(w, h);
  rays.step_factor.resize(rays.size());
  // Stripes 16 pixels wide: factor 1, marked factor 1 and factor 2 side by side in the box.
  const float kinds[3] = {1.0f, -1.0f, 2.0f};
  for (std::size_t i = 0; i < rays.size(); ++i) rays.step_factor[i] = kinds[(i % w) / 16 % 3];
  auto unmarked = rays;
  for (float& f : unmarked.step_factor) f = std::abs(f);

  auto o = plain();
  o.count_samples = true;
  ASSERT_TRUE(o.early_termination);
  ASSERT_LT(o.mid_termination_alpha, 0.0f) << "the raycaster's own default is off";
  o.coarse_termination_alpha = 0.95f;
  auto off = r->render_rays(cam, w, h, rays, o);  // marked rays, the option off
  ASSERT_TRUE(off) << off.error().message;
  auto off_samples = r->sample_counts(rays.size());
  auto plain_list = r->render_rays(cam, w, h, unmarked, o);
  ASSERT_TRUE(plain_list) << plain_list.error().message;
  EXPECT_TRUE(off->ray_colours == plain_list->ray_colours) << "with the option off a mark changes nothing";
  o.mid_termination_alpha = 0.98f;
  auto on = r->render_rays(cam, w, h, rays, o);
  ASSERT_TRUE(on) << on.error().message;
  auto on_samples = r->sample_counts(rays.size());
  ASSERT_EQ(on->ray_colours.size(), rays.size());

  int unmarked_changed = 0, marked_stopped = 0, marked_rays = 0, worst_reference = 0, worst_reference_alpha = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x);
      const float f = rays.step_factor[i];
      const std::uint32_t c = on->ray_colours[i];
      if (f > 0) {
        unmarked_changed += c != off->ray_colours[i] || on_samples[i] != off_samples[i];
        continue;
      }
      auto want = reference_ray(v, tf, cam, x + 0.5, y + 0.5, w, h, o, f);
      for (int ch = 0; ch < 4; ++ch)
        worst_reference = std::max(worst_reference, std::abs(int((c >> (8 * ch)) & 255u) - int(std::lround(want[std::size_t(ch)] * 255.0))));
      worst_reference_alpha = std::max(worst_reference_alpha, std::abs(int(c >> 24) - int(std::lround(want[3] * 255.0))));
      // Long paths: stopped past 0.98, before 0.99, with fewer samples.
      if (path_length_in_box(v, cam, x + 0.5, y + 0.5, w, h) > 0.95) {
        ++marked_rays;
        const double a = (c >> 24) / 255.0;
        marked_stopped += a >= 0.98 - 0.5 / 255 && a <= 0.985 && on_samples[i] < off_samples[i] &&
                          (off->ray_colours[i] >> 24) >= 252;
      }
    }
  EXPECT_EQ(unmarked_changed, 0) << "unmarked rays (factor 1 and 2) must not change";
  EXPECT_GT(marked_rays, 600);
  EXPECT_EQ(marked_stopped, marked_rays);
  EXPECT_LE(worst_reference, 3);  // float against double at the stopping sample
  EXPECT_LE(worst_reference_alpha, 1) << "the reference stops the marked rays where the shader does";
  std::printf("marked rays against the reference: colour %d, alpha %d levels at most\n", worst_reference, worst_reference_alpha);

  // The dense frame has no marks: the option changes nothing, bit for bit.
  auto d = plain();
  auto dense_off = r->render(cam, w, h, d);
  d.mid_termination_alpha = 0.5f;
  auto dense_on = r->render(cam, w, h, d);
  ASSERT_TRUE(dense_off && dense_on);
  EXPECT_TRUE(dense_off->image.pixels == dense_on->image.pixels);
}

TEST(renderer_gpu, AgreesWithCpuReference) {
  GAZECAST_REQUIRE_GPU(ctx);
  struct Case {
    gr::SyntheticKind kind;
    int size;
    const char* tf;
    bool shading;
  };
  for (const Case& c : {Case{gr::SyntheticKind::mandelbulb, 64, "default", true},
                        Case{gr::SyntheticKind::high_frequency, 48, "rainbow", true},
                        Case{gr::SyntheticKind::gradient, 48, "grayscale", false}}) {
    auto v = gr::make_synthetic(c.kind, c.size);
    auto tf = gr::preset(c.tf).value();
    auto r = gr::Renderer::create(*ctx, v, tf);
    ASSERT_TRUE(r) << r.error().message;
    auto cam = gr::frame_box(v.half_extent(), 1.0f, 35.0f, 25.0f);
    gr::RenderOptions o;
    o.shading = c.shading;
    o.readback = true;
    o.early_termination = false;  // the reference composites every sample
    auto f = r->render(cam, 128, 128, o);
    ASSERT_TRUE(f) << f.error().message;
    auto expected = reference_image(v, tf, cam, 128, 128, o);
    double p = psnr(f->image, expected);
    std::printf("%s %d^3, tf %s: PSNR %.1f dB against the CPU reference\n", gr::to_string(c.kind), c.size, c.tf, p);
    EXPECT_GE(p, 40.0) << gr::to_string(c.kind);
    if (p < 40.0) save_failure_images(std::string("reference-") + gr::to_string(c.kind), f->image, expected);
    // The reference must see something, or the comparison proves nothing.
    int lit = 0;
    for (std::size_t i = 3; i < expected.pixels.size(); i += 4) lit += expected.pixels[i] > 10;
    EXPECT_GT(lit, 128 * 128 / 10);
  }
}

// Shading from the texture's per-voxel gradients, against the lighting model itself: a ramp
// v = (31 - x) + (31 - z) (voxel indices) in anisotropic voxels (spacing 1, 1, 2) has the world
// gradient -(1 / voxel_x, 0, 1 / voxel_z), i.e. along (1, 0, 0.5), in every voxel. Seen along
// it, the centre ray's samples take ambient + diffuse + specular; seen from above (along -y, at
// right angles), ambient only. A normal left in index space (the voxel size not divided out)
// would point along (1, 0, 1) and miss the first by far. The transfer function is opaque only in
// the middle of the value range, so no sample near a face (where the clamped differences are
// one-sided and tilt the normal) is seen. 8-bit (RGBA8 texels) and 16-bit (RGBA16) alike.
TEST(renderer_gpu, ShadingFollowsTheWorldGradientOfAnisotropicVoxels) {
  GAZECAST_REQUIRE_GPU(ctx);
  const std::array<float, 3> rgb{0.6f, 0.5f, 0.4f};
  gr::TransferFunction band;
  band.name = "band";
  for (auto [x, a] : {std::pair{0.30f, 0.0f}, {0.31f, 0.05f}, {0.69f, 0.05f}, {0.70f, 0.0f}}) {
    band.points.push_back({x, {rgb[0], rgb[1], rgb[2], a}});
  }
  for (gr::VoxelFormat fmt : {gr::VoxelFormat::u8, gr::VoxelFormat::u16}) {
    gr::Volume v;
    v.dims = {32, 32, 32};
    v.spacing = {1.0, 1.0, 2.0};
    v.format = fmt;
    v.name = "ramp";
    v.data.resize(v.voxel_count() * gr::voxel_bytes(fmt));
    for (int z = 0; z < 32; ++z)
      for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) {
          std::size_t i = (static_cast<std::size_t>(z) * 32 + y) * 32 + x;
          int value = (31 - x) + (31 - z);
          if (fmt == gr::VoxelFormat::u8) {
            v.data[i] = static_cast<std::byte>(value);
          } else {
            auto s = static_cast<std::uint16_t>(value * 1000);
            std::memcpy(v.data.data() + 2 * i, &s, 2);
          }
        }
    gr::compute_value_range(v);
    auto r = gr::Renderer::create(*ctx, v, band);
    ASSERT_TRUE(r) << r.error().message;
    gr::RenderOptions o;
    o.readback = true;
    for (bool along : {true, false}) {
      gr::Camera cam;
      cam.azimuth_deg = static_cast<float>(std::atan2(1.0, 0.5) * 180.0 / 3.14159265358979323846);  // eye on (1, 0, 0.5)
      cam.elevation_deg = along ? 0.0f : 90.0f;
      cam.distance = 2.0f;
      auto f = r->render(cam, 33, 33, o);
      ASSERT_TRUE(f) << f.error().message;
      const std::uint8_t* p = f->image.at(16, 16);
      ASSERT_GT(p[3], 200) << "the centre ray should cross the opaque band";
      const gr::PhongParams ph = o.phong;
      const double ndl = along ? 1.0 : 0.0;
      for (int c = 0; c < 3; ++c) {
        double want = rgb[c] * (ph.ambient + ph.diffuse * ndl) + ph.specular * std::pow(ndl, ph.shininess);
        double got = p[c] / static_cast<double>(p[3]);  // one colour throughout: rgb = shaded * alpha
        EXPECT_NEAR(got, want, 0.01) << gr::to_string(fmt) << (along ? " along" : " across") << " channel " << c;
      }
    }
  }
}

TEST(renderer_gpu, RayListReproducesDenseImage) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  auto cam = gr::frame_box(v.half_extent(), 1.5f);
  gr::RenderOptions o;
  o.readback = true;
  auto dense = r->render(cam, 120, 80, o);
  ASSERT_TRUE(dense) << dense.error().message;
  // Every pixel as a list: the same colours, in row-major order.
  auto all = r->render_rays(cam, 120, 80, gr::RayList::dense(120, 80), o);
  ASSERT_TRUE(all) << all.error().message;
  ASSERT_EQ(all->ray_colours.size(), 120u * 80u);
  gazecast::ImageRGBA8 img(120, 80);
  std::memcpy(img.pixels.data(), all->ray_colours.data(), img.pixels.size());
  EXPECT_EQ(max_channel_difference(img, dense->image), 0);
  // A sparse, shuffled subset: each ray's colour is its pixel's colour.
  gr::RayList sparse;
  for (int i = 0; i < 120 * 80; i += 7) {
    int j = (i * 37) % (120 * 80);
    sparse.x.push_back(static_cast<float>(j % 120) + 0.5f);
    sparse.y.push_back(static_cast<float>(j / 120) + 0.5f);
  }
  auto some = r->render_rays(cam, 120, 80, sparse, o);
  ASSERT_TRUE(some) << some.error().message;
  ASSERT_EQ(some->ray_colours.size(), sparse.size());
  int mismatches = 0;
  for (std::size_t i = 0; i < sparse.size(); ++i) {
    int x = static_cast<int>(sparse.x[i]), y = static_cast<int>(sparse.y[i]);
    std::uint32_t want = 0;
    std::memcpy(&want, dense->image.at(x, y), 4);
    mismatches += some->ray_colours[i] != want;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_EQ(some->stats.rays, sparse.size());
  // Without readback nothing comes back.
  o.readback = false;
  auto quiet = r->render_rays(cam, 120, 80, sparse, o);
  ASSERT_TRUE(quiet) << quiet.error().message;
  EXPECT_TRUE(quiet->ray_colours.empty());
}

TEST(renderer_gpu, TransferFunctionChangeRecomputesSkipping) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::gradient, 64);  // values rise along x
  gr::TransferFunction high;
  high.name = "high";
  high.points = {{0.0f, {0, 0, 0, 0}}, {0.7f, {0, 0, 0, 0}}, {0.75f, {1, 0.5f, 0, 0.1f}}, {1.0f, {1, 1, 1, 0.3f}}};
  auto r = gr::Renderer::create(*ctx, v, high);
  ASSERT_TRUE(r) << r.error().message;
  double empty_high = r->empty_block_fraction();
  EXPECT_GT(empty_high, 0.4);
  ASSERT_TRUE(r->set_transfer_function(gr::preset("constant").value()));
  EXPECT_EQ(r->empty_block_fraction(), 0.0);
  // After the change, skipping must not hide what the new function shows.
  auto cam = gr::frame_box(v.half_extent(), 1.0f);
  gr::RenderOptions on, off;
  on.readback = off.readback = true;
  off.empty_space_skipping = false;
  auto a = r->render(cam, 96, 96, on);
  auto b = r->render(cam, 96, 96, off);
  ASSERT_TRUE(a && b);
  EXPECT_LE(max_channel_difference(a->image, b->image), 1);
  ASSERT_TRUE(r->set_transfer_function(high));
  EXPECT_DOUBLE_EQ(r->empty_block_fraction(), empty_high);
  a = r->render(cam, 96, 96, on);
  b = r->render(cam, 96, 96, off);
  ASSERT_TRUE(a && b);
  EXPECT_LE(max_channel_difference(a->image, b->image), 1);
}

TEST(renderer_gpu, TimestampsAndFormats) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::sphere, 32);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  // 8-bit volumes: the raw value in R, the voxel's quantized gradient in GBA (docs/RENDERER.md).
  EXPECT_EQ(r->volume_format(), VK_FORMAT_R8G8B8A8_UNORM);
  gr::RenderOptions o;
  o.readback = true;
  auto f = r->render(gr::frame_box(v.half_extent(), 1.0f), 64, 64, o);
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_GT(f->stats.cpu_ms, 0.0);
  if (ctx->timestamp_valid_bits() > 0) {
    // Differences of the frame's timestamps modulo the counter width: the raycast and the
    // readback add up to the frame (a timestamp out of order would show as a ~2^64-tick pass).
    EXPECT_GT(f->stats.raycast_gpu_ms, 0.0);
    EXPECT_LE(f->stats.readback_gpu_ms, f->stats.frame_gpu_ms);
    EXPECT_NEAR(f->stats.raycast_gpu_ms + f->stats.readback_gpu_ms, f->stats.frame_gpu_ms, 1e-6 * f->stats.frame_gpu_ms + 1e-9);
    EXPECT_LT(f->stats.frame_gpu_ms, 60'000.0);  // one 64x64 frame, not a wrapped counter
  }
  // 16-bit and float volumes upload and render the same picture as the 8-bit one.
  for (gr::VoxelFormat fmt : {gr::VoxelFormat::u16, gr::VoxelFormat::f32}) {
    gr::Volume w = v;
    w.format = fmt;
    w.data.assign(w.voxel_count() * gr::voxel_bytes(fmt), std::byte{0});
    for (std::size_t i = 0; i < w.voxel_count(); ++i) {
      double x = std::to_integer<std::uint8_t>(v.data[i]);
      if (fmt == gr::VoxelFormat::u16) {
        auto s = static_cast<std::uint16_t>(x * 100);
        std::memcpy(w.data.data() + 2 * i, &s, 2);
      } else {
        float s = static_cast<float>(x * 0.01 - 1.0);
        std::memcpy(w.data.data() + 4 * i, &s, 4);
      }
    }
    w.value_min = fmt == gr::VoxelFormat::u16 ? 0 : -1.0;
    w.value_max = fmt == gr::VoxelFormat::u16 ? 25500 : 1.55;
    auto r2 = gr::Renderer::create(*ctx, w, gr::preset("default").value());
    ASSERT_TRUE(r2) << r2.error().message;
    // Wider volumes keep 16 bits of their range (and 16-bit gradients) where RGBA16 filters.
    if (ctx->supports_optimal_features(VK_FORMAT_R16G16B16A16_UNORM, VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT)) {
      EXPECT_EQ(r2->volume_format(), VK_FORMAT_R16G16B16A16_UNORM) << gr::to_string(fmt);
    }
    auto f2 = r2->render(gr::frame_box(v.half_extent(), 1.0f), 64, 64, o);
    ASSERT_TRUE(f2) << f2.error().message;
    EXPECT_GE(psnr(f2->image, f->image), 40.0) << gr::to_string(fmt);
  }
}

TEST(renderer_gpu, RealMriRenders) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::load_volume("/usr/share/mricron/templates/ch2.nii.gz");
  ASSERT_TRUE(v) << v.error().message;
  auto r = gr::Renderer::create(*ctx, *v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  gr::RenderOptions o;
  o.readback = true;
  auto f = r->render(gr::frame_box(v->half_extent(), 1.0f), 96, 96, o);
  ASSERT_TRUE(f) << f.error().message;
  int lit = 0;
  for (std::size_t i = 3; i < f->image.pixels.size(); i += 4) lit += f->image.pixels[i] > 128;
  EXPECT_GT(lit, 96 * 96 / 8) << "the head should cover a good part of the frame";
}

TEST(renderer_gpu, TwoRaycastsRecordedInOneCommandBuffer) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto v = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 32);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  auto cam_a = gr::frame_box(v.half_extent(), 1.0f, 30.0f);
  auto cam_b = gr::frame_box(v.half_extent(), 1.0f, 120.0f);
  gr::RenderOptions o;
  o.readback = true;
  auto want_a = r->render(cam_a, 64, 64, o);
  auto want_b = r->render(cam_b, 64, 64, o);
  ASSERT_TRUE(want_a && want_b);
  ASSERT_GT(max_channel_difference(want_a->image, want_b->image), 10) << "the two views should differ";

  // The caller's buffers: a dense ray list for view b, its colours, and the image readback.
  auto rays = gr::RayList::dense(64, 64);
  std::vector<float> xy(rays.size() * 2);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    xy[2 * i] = rays.x[i];
    xy[2 * i + 1] = rays.y[i];
  }
  auto pos = gr::Buffer::create(*ctx, xy.size() * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gr::MemoryUse::upload);
  auto col = gr::Buffer::create(*ctx, rays.size() * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gr::MemoryUse::readback);
  auto img = gr::Buffer::create(*ctx, 64 * 64 * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, gr::MemoryUse::readback);
  ASSERT_TRUE(pos && col && img);
  pos->write(xy.data(), xy.size() * 4);
  gr::GpuRays g;
  g.positions = pos->get();
  g.colours = col->get();
  g.count = static_cast<std::uint32_t>(rays.size());
  ASSERT_TRUE(r->resize(64, 64));
  o.readback = false;
  gazecast::Status recorded = gazecast::ok_status();
  auto s = ctx->submit_and_wait([&](VkCommandBuffer cmd) {
    recorded = r->record_rays(cmd, cam_b, 64, 64, g, o);
    if (recorded) recorded = r->record_dense(cmd, cam_a, o);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {64, 64, 1};
    vkCmdCopyImageToBuffer(cmd, r->output_image().get(), VK_IMAGE_LAYOUT_GENERAL, img->get(), 1, &region);
    VkMemoryBarrier host{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    host.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    host.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                         VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &host, 0, nullptr, 0, nullptr);
  });
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE(recorded) << recorded.error().message;
  img->invalidate();
  col->invalidate();
  gazecast::ImageRGBA8 got_a(64, 64), got_b(64, 64);
  std::memcpy(got_a.pixels.data(), img->mapped(), got_a.pixels.size());
  std::memcpy(got_b.pixels.data(), col->mapped(), got_b.pixels.size());
  EXPECT_EQ(max_channel_difference(got_a, want_a->image), 0);
  EXPECT_EQ(max_channel_difference(got_b, want_b->image), 0);
  if (ctx->timestamp_valid_bits() > 0) {
    EXPECT_GT(r->read_timings().raycast_gpu_ms, 0.0);
  }
}
