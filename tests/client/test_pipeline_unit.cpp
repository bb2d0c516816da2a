// Pieces of the rendered pipeline that need no network: the off-axis sub-frustum (a node's
// window of one camera renders exactly that part of the full picture) and the sort-first split.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>

#include "gazecast/client/server_group.hpp"
#include "gazecast/client/strips.hpp"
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

TEST(BalancedStrips, EqualStripsOnQuantumBorders) {
  EXPECT_EQ(client::equal_strips(1280, 2, 16), std::vector<int>({0, 640, 1280}));
  // 1350 / 2 = 675 -> 42.2 quanta -> 672; the last strip takes the remainder.
  EXPECT_EQ(client::equal_strips(1350, 2, 16), std::vector<int>({0, 672, 1350}));
  EXPECT_EQ(client::equal_strips(960, 3, 16), std::vector<int>({0, 320, 640, 960}));
  EXPECT_EQ(client::equal_strips(500, 1, 16), std::vector<int>({0, 500}));
}

TEST(BalancedStrips, BorderMovesTowardsEqualCostByHand) {
  // Strips of 640 columns took 58 and 75 ms: 0.0906 and 0.1172 ms per column. Half of the 133 ms
  // is 66.5 ms, reached 8.5 ms into strip 1, i.e. at 640 + 8.5 / 0.1172 = 712.5.
  EXPECT_EQ(client::rebalance_strips({0, 640, 1280}, {58, 75}, 16, 1.0), std::vector<int>({0, 720, 1280}));
  // Half way: 676.3 -> 672.
  EXPECT_EQ(client::rebalance_strips({0, 640, 1280}, {58, 75}, 16, 0.5), std::vector<int>({0, 672, 1280}));
  // The other way round the border moves left by as much.
  EXPECT_EQ(client::rebalance_strips({0, 640, 1280}, {75, 58}, 16, 1.0), std::vector<int>({0, 560, 1280}));
  // Equal cost: nothing moves.
  EXPECT_EQ(client::rebalance_strips({0, 320, 640, 960}, {10, 10, 10}, 16), std::vector<int>({0, 320, 640, 960}));
}

TEST(BalancedStrips, UnusableTimesKeepTheBorders) {
  const std::vector<int> b = {0, 640, 1280};
  EXPECT_EQ(client::rebalance_strips(b, {0, 75}, 16), b);
  EXPECT_EQ(client::rebalance_strips(b, {std::numeric_limits<double>::quiet_NaN(), 75}, 16), b);
  EXPECT_EQ(client::rebalance_strips(b, {-1, 75}, 16), b);
  EXPECT_EQ(client::rebalance_strips(b, {10}, 16), b);  // one time for two strips
}

TEST(BalancedStrips, WorkShapeFindsTheBorderInsideAConcentratedVolume) {
  // The volume's work lies in columns 576-736 only (bins 36-45 of 16, equal work each); the
  // strips [0, 640) and [640, 1280) hold 4 and 6 of those bins and took 40 and 60 ms: 0.625 ms
  // per column over 576-736 on both sides. Half of 100 ms is reached 80 columns in: at 656.
  std::vector<double> work(80, 0.0);
  for (int i = 36; i <= 45; ++i) work[static_cast<std::size_t>(i)] = 1000;
  EXPECT_EQ(client::rebalance_strips({0, 640, 1280}, {40, 60}, 16, 1.0, work), std::vector<int>({0, 656, 1280}));
  // Without the shape the uniform model overshoots: 640 + 10 / (60 / 640) = 746.7 -> 752.
  EXPECT_EQ(client::rebalance_strips({0, 640, 1280}, {40, 60}, 16, 1.0), std::vector<int>({0, 752, 1280}));
  // A work vector of the wrong length is ignored (the uniform model).
  EXPECT_EQ(client::rebalance_strips({0, 640, 1280}, {40, 60}, 16, 1.0, std::vector<double>(79, 1.0)),
            std::vector<int>({0, 752, 1280}));
}

TEST(BalancedStrips, StripsStayAtLeastAQuantumWide) {
  // Nearly all cost in the last strip: the others shrink to one quantum, never to nothing.
  std::vector<int> b = client::equal_strips(960, 3, 16);
  for (int i = 0; i < 20; ++i) b = client::rebalance_strips(b, {0.001, 0.001, 1000}, 16, 1.0);
  ASSERT_EQ(b.size(), 4u);
  for (std::size_t r = 0; r + 1 < b.size(); ++r) EXPECT_GE(b[r + 1] - b[r], 16) << "strip " << r;
  EXPECT_EQ(b.front(), 0);
  EXPECT_EQ(b.back(), 960);
}

TEST(BalancedStrips, ConvergesOnAnUnevenCostProfile) {
  // A cost per column that grows from left to right (a volume off centre), as the ranks would
  // measure it: each strip's time is the integral of the profile over its columns.
  const int width = 1280;
  auto cost = [](double x) { return 0.02 + 0.0002 * x; };  // ms per column
  auto strip_ms = [&](int x0, int x1) {
    double ms = 0;
    for (int x = x0; x < x1; ++x) ms += cost(x + 0.5);
    return ms;
  };
  std::vector<int> b = client::equal_strips(width, 2, 16);
  const double before = strip_ms(b[1], b[2]) / strip_ms(b[0], b[1]);
  for (int i = 0; i < 12; ++i) b = client::rebalance_strips(b, {strip_ms(b[0], b[1]), strip_ms(b[1], b[2])}, 16);
  const double a = strip_ms(b[0], b[1]), c = strip_ms(b[1], b[2]);
  EXPECT_GT(before, 1.9);  // the equal split's imbalance
  // Within one quantum's cost of equal: a 16-column move changes each side by <= 16 * 0.276 ms.
  EXPECT_LE(std::abs(a - c), 2 * 16 * cost(width)) << "strips " << b[1] << ": " << a << " vs " << c << " ms";
}

TEST(BalancedStrips, StripPartOfANode) {
  const client::WallRect node{320, 0, 320, 240};
  EXPECT_EQ(client::strip_part(node, 0, 400), (client::WallRect{320, 0, 80, 240}));
  EXPECT_EQ(client::strip_part(node, 400, 1280), (client::WallRect{400, 0, 240, 240}));
  EXPECT_EQ(client::strip_part(node, 0, 1280), node);
  EXPECT_TRUE(client::strip_part(node, 640, 1280).empty());  // touching is not meeting
  EXPECT_TRUE(client::strip_part(node, 0, 320).empty());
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
