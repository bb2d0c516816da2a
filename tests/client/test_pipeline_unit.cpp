// Pieces of the rendered pipeline that need no network: the off-axis sub-frustum (a node's
// window of one camera renders exactly that part of the full picture) and the sort-first split.
#include <gtest/gtest.h>

#include <cstdlib>

#include "gazecast/client/server_group.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

using namespace gazecast;

TEST(SortFirst, ContiguousNodesPerRankCoveringTheWall) {
  EXPECT_EQ(client::nodes_of_rank(3, 2, 0), std::vector<int>({0}));
  EXPECT_EQ(client::nodes_of_rank(3, 2, 1), std::vector<int>({1, 2}));
  EXPECT_EQ(client::nodes_of_rank(4, 2, 0), std::vector<int>({0, 1}));
  EXPECT_EQ(client::nodes_of_rank(4, 2, 1), std::vector<int>({2, 3}));
  EXPECT_EQ(client::nodes_of_rank(9, 1, 0).size(), 9u);
  for (int n : {1, 3, 4, 9})
    for (int k = 1; k <= n; ++k)
      for (int node = 0; node < n; ++node) {
        const int r = client::rank_of_node(n, k, node);
        const auto mine = client::nodes_of_rank(n, k, r);
        EXPECT_NE(std::find(mine.begin(), mine.end(), node), mine.end()) << n << " nodes, " << k << " ranks, node " << node;
      }
}

TEST(SubFrustum, RayThroughAWindowPixelIsTheFullPicturesRay) {
  renderer::Camera c;
  c.azimuth_deg = 40;
  c.elevation_deg = 10;
  const auto sub = renderer::sub_frustum(c, 300, 100, 200, 50);
  for (float px : {0.5f, 17.25f, 99.5f})
    for (float py : {0.5f, 33.0f, 49.5f}) {
      const auto a = sub.ray_direction(px, py, 100, 50);
      const auto b = c.ray_direction(200 + px, 50 + py, 300, 100);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], 1e-5) << px << "," << py;
    }
  // Without a window nothing changes: the centre ray is the view direction.
  renderer::Vec3f r, u, f;
  c.basis(r, u, f);
  const auto centre = c.ray_direction(150, 50, 300, 100);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(centre[i], f[i], 1e-6);
}

TEST(SubFrustum, ThreeWindowsRenderTheFullPicture) {
  setenv("LP_NUM_THREADS", "1", 0);
  auto ctx = renderer::VulkanContext::create();
  ASSERT_TRUE(ctx) << ctx.error().message;
  auto vol = renderer::make_synthetic(renderer::SyntheticKind::mandelbulb, 48);
  auto tf = renderer::preset("default");
  ASSERT_TRUE(tf);
  auto rnd = renderer::Renderer::create(*ctx, vol, *tf);
  ASSERT_TRUE(rnd) << rnd.error().message;
  constexpr int kW = 144, kH = 48, kNodeW = 48;
  renderer::Camera cam = renderer::frame_box(vol.half_extent(), static_cast<float>(kW) / kH, 35.0f, 15.0f);
  cam.distance /= 2.5f;  // the volume crosses both window borders
  renderer::RenderOptions ro;
  ro.readback = true;
  auto full = rnd->render(cam, kW, kH, ro);
  ASSERT_TRUE(full) << full.error().message;
  double max_diff = 0, lit = 0;
  for (int k = 0; k < 3; ++k) {
    auto part = rnd->render(renderer::sub_frustum(cam, kW, kH, k * kNodeW, 0), kNodeW, kH, ro);
    ASSERT_TRUE(part) << part.error().message;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kNodeW; ++x)
        for (int ch = 0; ch < 4; ++ch) {
          const int a = part->image.at(x, y)[ch], b = full->image.at(k * kNodeW + x, y)[ch];
          max_diff = std::max(max_diff, static_cast<double>(std::abs(a - b)));
          if (ch == 3 && b > 0) ++lit;
        }
  }
  EXPECT_GT(lit, 0.2 * kW * kH) << "the volume should fill much of the picture";
  // The same rays up to float rounding of their directions.
  EXPECT_LE(max_diff, 2.0);
}
