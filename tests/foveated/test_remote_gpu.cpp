// The remote session's halves of a foveated frame on lavapipe (issue 16): the server casts the
// rays for a gaze and reads the colours back; a client on its own Vulkan device (a second
// context) holding the same mask reconstructs them. Over a sequence with fixation, a saccade
// and camera motion the client's pictures are the local foveated render's, bit for bit; a lost
// range of rays takes the previous picture's pixels and changes the picture only near them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "../renderer/gpu_fixture.hpp"
#include "fixtures.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gr = gazecast::renderer;
namespace ft = gazecast::foveated_testing;
using gazecast::ImageRGBA8;
using gr::testing::shared_context;

namespace {

int max_channel_difference(const ImageRGBA8& a, const ImageRGBA8& b) {
  int m = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) m = std::max(m, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
  return m;
}

struct Step {
  double gx, gy;
  bool saccade;
  float azimuth_step;
};

// The client's own device: a second context, as a separate process would have.
std::unique_ptr<gr::VulkanContext> client_context() {
  gr::ContextOptions o;
  if (const char* d = std::getenv("GAZECAST_TEST_DEVICE")) o.device = d;
  auto c = gr::VulkanContext::create(o);
  if (!c) return nullptr;
  return std::make_unique<gr::VulkanContext>(std::move(c).value());
}

}  // namespace

TEST(foveated_remote_gpu, ClientReconstructionIsTheLocalFoveatedRender) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto client_ctx = client_context();
  ASSERT_NE(client_ctx, nullptr);
  auto mask = ft::build_mask(ft::small_config(128, 128));
  auto v = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r) << r.error().message;
  auto local = gr::FoveatedRenderer::create(*ctx, *r, mask);
  auto server = gr::FoveatedRenderer::create(*ctx, *r, mask);
  auto client = gr::FoveatedRenderer::create_reconstructor(*client_ctx, mask);
  ASSERT_TRUE(local && server && client);
  gr::FoveatedOptions o;
  o.readback = true;
  auto cam = gr::frame_box(v.half_extent(), 1.0f);
  // Fixation with jitter (the history builds up), a saccade, a gaze at the corner, camera motion.
  const std::vector<Step> steps = {{80, 64, false, 0}, {82, 63, false, 0}, {79, 66, false, 0}, {81, 64, false, 0},
                                   {30, 100, true, 0}, {31, 101, false, 0}, {0, 0, false, 0},  {120, 20, false, 3},
                                   {118, 22, false, 3}, {117, 22, false, 0}};
  int restarts = 0;
  ImageRGBA8 previous, spare;
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const Step& s = steps[i];
    cam.azimuth_deg += s.azimuth_step;
    gr::GazeInput g{s.gx, s.gy, s.saccade};
    auto want = local->render(cam, g, o);
    ASSERT_TRUE(want) << want.error().message;
    auto cast = server->cast_samples(cam, g, o);
    ASSERT_TRUE(cast) << cast.error().message;
    EXPECT_EQ(cast->gaze_x, want->stats.gaze_x);
    EXPECT_EQ(cast->gaze_y, want->stats.gaze_y);
    EXPECT_EQ(cast->colours.size(), want->stats.rays_cast) << "frame " << i;
    EXPECT_EQ(cast->colours.size(), gazecast::stippling::rays_on_screen(mask, cast->gaze_x, cast->gaze_y).size());
    // The local renderer's history restarts exactly when the server says so.
    EXPECT_EQ(cast->restart_history, want->stats.frames_averaged == 1) << "frame " << i;
    restarts += cast->restart_history ? 1 : 0;
    // The cast is timed as the local render is (it read -1 for every pass before: the
    // reconstruction's timestamps were never written, so no query result was available).
    if (want->stats.raycast_gpu_ms >= 0) {
      EXPECT_GE(cast->stats.raycast_gpu_ms, 0) << "frame " << i;
      EXPECT_GE(cast->stats.compact_gpu_ms, 0) << "frame " << i;
      // The frame's span closes after the raycast (lavapipe stamps each write as it executes).
      EXPECT_GE(cast->stats.frame_gpu_ms, cast->stats.compact_gpu_ms + cast->stats.raycast_gpu_ms) << "frame " << i;
    }
    auto colours = gr::mask_order_samples(mask, cast->gaze_x, cast->gaze_y, cast->colours, {}, nullptr);
    // From the third frame on, the read-back writes into the storage of the picture before
    // last (ReceivedSamples::reuse), and the picture is the same.
    const std::uint8_t* lent = spare.pixels.empty() ? nullptr : spare.pixels.data();
    auto got = client->reconstruct_samples({cast->gaze_x, cast->gaze_y, cast->restart_history, colours, &spare}, o);
    ASSERT_TRUE(got) << got.error().message;
    EXPECT_EQ(got->stats.frames_averaged, want->stats.frames_averaged) << "frame " << i;
    EXPECT_EQ(max_channel_difference(got->image, want->image), 0) << "frame " << i;
    if (i >= 2) {
      EXPECT_EQ(got->image.pixels.data(), lent) << "frame " << i << ": the spare picture's storage was not reused";
    }
    spare = std::move(previous);
    previous = std::move(got->image);
  }
  EXPECT_EQ(restarts, 4) << "the first frame, the saccade and both frames with a new camera";
  auto no_volume = client->render(cam, {80, 64, false}, o);
  ASSERT_FALSE(no_volume);
  EXPECT_NE(no_volume.error().message.find("reconstruction-only"), std::string::npos);
  std::vector<std::uint32_t> short_list(3);
  EXPECT_FALSE(client->reconstruct_samples({0, 0, false, short_list}, o));
}

TEST(foveated_remote_gpu, LostRaysTakeThePreviousPictureAndChangeItOnlyNearThem) {
  GAZECAST_REQUIRE_GPU(ctx);
  auto client_ctx = client_context();
  ASSERT_NE(client_ctx, nullptr);
  auto mask = ft::build_mask(ft::small_config(128, 128));
  auto v = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
  auto r = gr::Renderer::create(*ctx, v, gr::preset("default").value());
  ASSERT_TRUE(r);
  auto server = gr::FoveatedRenderer::create(*ctx, *r, mask);
  auto whole = gr::FoveatedRenderer::create_reconstructor(*client_ctx, mask);
  auto lossy = gr::FoveatedRenderer::create_reconstructor(*client_ctx, mask);
  ASSERT_TRUE(server && whole && lossy);
  gr::FoveatedOptions o;
  o.readback = true;
  o.temporal = false;  // one frame's effect, no history in either
  auto cam = gr::frame_box(v.half_extent(), 1.0f);

  auto first = server->cast_samples(cam, {64, 64, false}, o).value();
  auto c1 = gr::mask_order_samples(mask, first.gaze_x, first.gaze_y, first.colours, {}, nullptr);
  auto previous = whole->reconstruct_samples({first.gaze_x, first.gaze_y, true, c1}, o).value().image;

  cam.azimuth_deg += 4;  // the picture changes
  auto second = server->cast_samples(cam, {70, 60, false}, o).value();
  const std::size_t n = second.colours.size();
  const std::size_t lost_first = n / 2, lost_count = std::min<std::size_t>(150, n / 4);
  std::vector<std::uint8_t> received(n, 1);
  std::fill_n(received.begin() + static_cast<std::ptrdiff_t>(lost_first), lost_count, std::uint8_t{0});
  auto full = gr::mask_order_samples(mask, second.gaze_x, second.gaze_y, second.colours, {}, nullptr);
  auto filled = gr::mask_order_samples(mask, second.gaze_x, second.gaze_y, second.colours, received, &previous);
  auto blank = gr::mask_order_samples(mask, second.gaze_x, second.gaze_y, second.colours, received, nullptr);
  // The lost rays carry the previous picture's pixel under them; without one they are left out.
  const auto on = gazecast::stippling::rays_on_screen(mask, second.gaze_x, second.gaze_y);
  std::vector<std::array<int, 2>> lost_px;
  for (std::size_t k = lost_first; k < lost_first + lost_count; ++k) {
    const std::uint32_t i = on[k];
    const int sx = static_cast<int>(mask.ray_x[i]) + second.gaze_x - 128;
    const int sy = static_cast<int>(mask.ray_y[i]) + second.gaze_y - 128;
    lost_px.push_back({sx, sy});
    const std::uint8_t* p = previous.at(sx, sy);
    std::uint32_t want = p[0] | (p[1] << 8) | (p[2] << 16) | (std::uint32_t(p[3]) << 24);
    if (want == gr::kSampleNotCast) want ^= 1u;
    ASSERT_EQ(filled[i], want) << "cast ray " << k;
    ASSERT_EQ(blank[i], gr::kSampleNotCast);
  }
  for (std::size_t k = 0; k < n; ++k)
    if (received[k]) {
      ASSERT_EQ(filled[on[k]], full[on[k]]);
    }

  auto a = whole->reconstruct_samples({second.gaze_x, second.gaze_y, false, full}, o).value().image;
  auto b = lossy->reconstruct_samples({second.gaze_x, second.gaze_y, false, filled}, o).value().image;
  EXPECT_GT(max_channel_difference(a, previous), 0) << "the new frame shows something new";
  // Far from every lost ray (beyond their natural neighbourhoods) the lossy picture is the whole one.
  constexpr int kReach = 40;
  int far_pixels = 0;
  for (int y = 0; y < 128; ++y) {
    for (int x = 0; x < 128; ++x) {
      bool near = false;
      for (const auto& p : lost_px) near = near || (std::abs(p[0] - x) <= kReach && std::abs(p[1] - y) <= kReach);
      if (near) continue;
      ++far_pixels;
      for (int ch = 0; ch < 4; ++ch) ASSERT_EQ(a.at(x, y)[ch], b.at(x, y)[ch]) << x << "," << y;
    }
  }
  EXPECT_GT(far_pixels, 128 * 128 / 4) << "the lost rays should be one compact range";
}
