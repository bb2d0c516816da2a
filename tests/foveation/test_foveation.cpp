// Numbers in these tests were worked out by hand; the derivation sits beside each one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/acuity_qp.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/foveation/wall.hpp"

namespace fov = gazecast::foveation;

TEST(FoveationDisplay, ThesisMonitorPixelsPerDegree) {
  // 24" diagonal over hypot(1920, 1080) = 2202.9 px: pitch 0.27673 mm. One pixel at 60 cm
  // subtends 2*atan(0.138365e-3 / 0.6) = 0.026424 deg, so 37.845 px/deg.
  auto d = fov::Display::thesis_monitor();
  EXPECT_NEAR(d.pitch_x_m(), 0.27673e-3, 1e-8);
  EXPECT_NEAR(d.width_m, 0.53132, 1e-4);
  EXPECT_NEAR(d.pixels_per_degree(), 37.845, 0.01);
}

TEST(FoveationDisplay, EccentricityIsTheExactAngle) {
  auto d = fov::Display::thesis_monitor();
  double cx = 960, cy = 540;
  // 100 px right of the centre: atan(100 * 0.27673 mm / 600 mm) = 2.6408 deg.
  EXPECT_NEAR(d.eccentricity_deg(cx + 100, cy, cx, cy), 2.6408, 1e-3);
  // Off-axis pair at the right edge: atan(960 p / d) - atan(860 p / d) = 23.884 - 21.637 deg,
  // smaller than the 2.64 deg the same 100 px make at the centre.
  double expected = fov::rad_to_deg(std::atan(960 * d.pitch_x_m() / 0.6) - std::atan(860 * d.pitch_x_m() / 0.6));
  EXPECT_NEAR(d.eccentricity_deg(1920, cy, 1820, cy), expected, 1e-9);
  EXPECT_NEAR(expected, 2.247, 2e-3);
}

TEST(FoveationDisplay, EccentricityIsSymmetric) {
  auto d = fov::Display::thesis_monitor();
  EXPECT_DOUBLE_EQ(d.eccentricity_deg(10, 20, 500, 700), d.eccentricity_deg(500, 700, 10, 20));
  // Mirror images about the centre have the same eccentricity from the centre.
  EXPECT_NEAR(d.eccentricity_deg(960 + 300, 540 - 200, 960, 540), d.eccentricity_deg(960 - 300, 540 + 200, 960, 540),
              1e-12);
  EXPECT_DOUBLE_EQ(d.eccentricity_deg(123, 456, 123, 456), 0.0);
}

TEST(FoveationDisplay, CentredViewMapsOntoDisplay) {
  auto view = fov::View::centred(fov::Display::thesis_monitor(), 1024, 1024);
  EXPECT_DOUBLE_EQ(view.origin_x_px, 448);
  EXPECT_DOUBLE_EQ(view.origin_y_px, 28);
  // The viewport centre is the display centre: its edge is 512 px away, atan(512 p / 0.6 m).
  double edge = fov::rad_to_deg(std::atan(512 * view.display.pitch_x_m() / 0.6));
  EXPECT_NEAR(view.eccentricity_deg(0, 512, 512, 512), edge, 1e-9);
  EXPECT_NEAR(edge, 13.28, 0.01);
}

TEST(FoveationAcuity, PublishedConstants) {
  fov::AcuityParams p;
  EXPECT_NEAR(fov::mar_deg(p, 0), 1.0 / 48, 1e-12);
  EXPECT_NEAR(fov::mar_deg(p, 10), 1.0 / 48 + 0.275, 1e-12);
  // Geisler-Perry at the fovea: e2 ln(64) / (alpha e2) = ln(64) / 0.106 = 39.234 cpd.
  EXPECT_NEAR(fov::gp_cutoff_cpd(p, 0), 39.234, 1e-3);
  // A user who sees twice as fine halves the MAR.
  p.user_scale = 2;
  EXPECT_NEAR(fov::mar_deg(p, 10), (1.0 / 48 + 0.275) / 2, 1e-12);
}

TEST(FoveationAcuity, DensityIsMonotoneAndBounded) {
  const double pixel_deg = fov::Display::thesis_monitor().pixel_angle_deg();
  for (auto model : {fov::AcuityModel::linear_mar, fov::AcuityModel::geisler_perry, fov::AcuityModel::gaussian}) {
    fov::AcuityParams p;
    p.model = model;
    double previous = 2;
    for (double e = 0; e <= 40; e += 0.25) {
      double d = fov::sampling_density(p, e, pixel_deg);
      EXPECT_LE(d, previous + 1e-15) << fov::to_string(model) << " at " << e;
      EXPECT_GE(d, p.density_floor);
      EXPECT_LE(d, 1.0);
      previous = d;
    }
    EXPECT_DOUBLE_EQ(fov::sampling_density(p, 0, pixel_deg), 1.0) << fov::to_string(model);
  }
}

TEST(FoveationAcuity, ModelsByHand) {
  const double px = fov::Display::thesis_monitor().pixel_angle_deg();  // 0.026424 deg
  fov::AcuityParams p;
  p.model = fov::AcuityModel::linear_mar;
  // At 10 deg: (0.026424 / 0.295833)^2 = 0.0079783.
  EXPECT_NEAR(fov::sampling_density(p, 10, px), 0.0079783, 2e-6);
  p.model = fov::AcuityModel::geisler_perry;
  // At 10 deg: fc = 2.3 ln 64 / (0.106 * 12.3) = 7.3366 cpd; (2 fc px)^2 = 0.15034.
  EXPECT_NEAR(fov::sampling_density(p, 10, px), 0.15034, 1e-4);
  p.model = fov::AcuityModel::gaussian;
  // At 3.5 deg: exp(-(1.0)^2 / (2 * 1.0^2)) = 0.60653.
  EXPECT_NEAR(fov::sampling_density(p, 3.5, px), 0.60653, 1e-5);
  EXPECT_DOUBLE_EQ(fov::sampling_density(p, 2.5, px), 1.0);
}

TEST(FoveationAcuity, StepFactorGrowsWithEccentricity) {
  fov::AcuityParams p;
  EXPECT_DOUBLE_EQ(fov::step_factor(p, 0), 1.0);
  EXPECT_DOUBLE_EQ(fov::step_factor(p, 2.5), 1.0);
  // At 10 deg: (1/48 + 0.275) / (1/48 + 0.06875) = 0.295833 / 0.089583 = 3.3023.
  EXPECT_NEAR(fov::step_factor(p, 10), 3.3023, 1e-4);
  EXPECT_DOUBLE_EQ(fov::step_factor(p, 40), p.max_step_factor);
}

// step_start_deg = 1: inside the fovea the MAR ratio to MAR(1 deg); beyond the edge at least
// the edge's value, then the usual curve once it is larger.
TEST(FoveationAcuity, StepFactorsStartingInsideTheFovea) {
  fov::AcuityParams p;
  p.step_start_deg = 1.0;
  EXPECT_DOUBLE_EQ(fov::step_factor(p, 0.5), 1.0);
  EXPECT_DOUBLE_EQ(fov::step_factor(p, 1.0), 1.0);
  // At 2: (1/48 + 0.055) / (1/48 + 0.0275) = 0.075833 / 0.048333 = 1.568966.
  EXPECT_NEAR(fov::step_factor(p, 2.0), 1.568966, 1e-6);
  // At the edge 2.5 and beyond: 0.089583 / 0.048333 = 1.853448, while the usual curve is lower
  // (at 4 deg: (1/48 + 0.11) / 0.089583 = 1.460465).
  EXPECT_NEAR(fov::step_factor(p, 2.5), 1.853448, 1e-6);
  EXPECT_NEAR(fov::step_factor(p, 4.0), 1.853448, 1e-6);
  // At 10 deg the usual curve (3.3023) is larger: the periphery steps as without the early start.
  EXPECT_NEAR(fov::step_factor(p, 10), 3.3023, 1e-4);
  EXPECT_DOUBLE_EQ(fov::step_factor(p, 40), p.max_step_factor);
}

// mar_samples = K caps the density at (K * pixel / MAR(e))^2.
TEST(FoveationAcuity, DensityCappedBySamplesPerMinimumAngleOfResolution) {
  fov::AcuityParams p;
  p.mar_samples = 2.5;
  const double px = 0.0264;
  // Centre: (2.5 * 0.0264 / (1/48))^2 = 3.168^2 > 1: one ray per pixel.
  EXPECT_DOUBLE_EQ(fov::sampling_density(p, 0, px), 1.0);
  // 2.5 deg: (2.5 * 0.0264 / 0.0895833)^2 = 0.736744^2 = 0.542792 (the gaussian model says 1).
  EXPECT_NEAR(fov::sampling_density(p, 2.5, px), 0.542792, 1e-6);
  // 3.5 deg: MAR 0.117083, (0.066 / 0.117083)^2 = 0.317759, below the gaussian's 0.60653.
  EXPECT_NEAR(fov::sampling_density(p, 3.5, px), 0.317759, 1e-6);
  // Far out the floor still holds.
  EXPECT_DOUBLE_EQ(fov::sampling_density(p, 20, px), p.density_floor);
}

TEST(FoveationMaps, DefaultMaskBudgetMeetsTheThesisFigure) {
  // The thesis' set-up: fewer than 8% of a 1024^2 viewport's pixels get a ray, and the fovea
  // (2.5 deg) gets one ray per pixel.
  auto view = fov::View::centred(fov::Display::thesis_monitor(), 1024, 1024);
  fov::AcuityParams p;
  double rays = fov::expected_rays_on_viewport(view, p, 512, 512);
  EXPECT_LT(rays / (1024.0 * 1024.0), 0.08);
  EXPECT_GT(rays / (1024.0 * 1024.0), 0.03);
  EXPECT_NEAR(fov::mean_density_within(view, p, 512, 512, 2.5), 1.0, 1e-9);
}

TEST(FoveationMaps, DensityMapIsCentredAndSymmetric) {
  // A 2W x 2H mask for a 256^2 viewport: its corner is 362 px (9.5 deg) from the centre, where
  // the Gaussian model has reached its floor.
  auto view = fov::View::centred(fov::Display::thesis_monitor(), 256, 256);
  fov::AcuityParams p;
  auto m = fov::density_map(view, p, 512, 512, 256, 256);
  ASSERT_EQ(m.phi.size(), 512u * 512u);
  EXPECT_FLOAT_EQ(m.at(256, 256), 1.0f);
  EXPECT_FLOAT_EQ(m.at(0, 0), static_cast<float>(p.density_floor));
  for (int i = 0; i < 512; i += 7) {
    EXPECT_FLOAT_EQ(m.at(i, 200), m.at(511 - i, 200)) << i;  // left-right mirror about the centre
    EXPECT_FLOAT_EQ(m.at(200, i), m.at(200, 511 - i)) << i;
  }
  for (int x = 256; x < 511; ++x) EXPECT_GE(m.at(x, 256), m.at(x + 1, 256));
}

TEST(FoveationWall, RegionSeenFromOneMetre) {
  auto wall = fov::Wall::thesis();  // 1800 px/m across, 1820.4 px/m up
  // Head 1 m in front of (1.5, 1.6): the region spans 1 m * tan(25 deg) = 0.46631 m each way.
  auto r = fov::foveal_region(wall, {1.5, 1.6, 1.0});
  EXPECT_NEAR(r.x0, (1.5 - 0.46631) * 1800, 0.1);
  EXPECT_NEAR(r.x1, (1.5 + 0.46631) * 1800, 0.1);
  EXPECT_NEAR(r.y0, (2.25 - 1.6 - 0.46631) * 4096 / 2.25, 0.1);
  EXPECT_NEAR(r.y1, (2.25 - 1.6 + 0.46631) * 4096 / 2.25, 0.1);
}

TEST(FoveationWall, RegionGrowsWithDistanceAndClipsToTheWall) {
  auto wall = fov::Wall::thesis();
  auto near = fov::foveal_region(wall, {3.0, 1.1, 1.0});
  auto far = fov::foveal_region(wall, {3.0, 1.1, 2.0});
  EXPECT_NEAR(far.x1 - far.x0, 2 * (near.x1 - near.x0), 0.5);
  auto huge = fov::foveal_region(wall, {0.2, 1.1, 4.0});  // 1.87 m half-width from x = 0.2 m
  EXPECT_DOUBLE_EQ(huge.x0, 0.0);
  EXPECT_DOUBLE_EQ(huge.y0, 0.0);
  EXPECT_DOUBLE_EQ(huge.y1, 4096.0);
  EXPECT_TRUE(fov::foveal_region(wall, {3.0, 1.1, -1.0}).empty());  // behind the wall
  EXPECT_TRUE(fov::foveal_region(wall, {30.0, 1.1, 1.0}).empty());  // beside it, looking at nothing
}

TEST(FoveationWall, ObliqueViewStretchesTheRegion) {
  auto wall = fov::Wall::thesis();
  auto straight = fov::foveal_region(wall, {3.0, 1.1, 1.0});
  auto oblique = fov::foveal_region(wall, {3.0, 1.1, 1.0}, fov::Vec3{4.0, 1.1, 0.0});
  EXPECT_GT(oblique.x1 - oblique.x0, straight.x1 - straight.x0);
  EXPECT_GT(oblique.centre_x(), straight.centre_x());
}

TEST(FoveationWall, GazeCentredRegionKeepsItsCentreOnTheGazePoint) {
  auto wall = fov::Wall::thesis();  // 1800 px/m across, 4096 / 2.25 = 1820.44 px/m up
  // Looking straight at (3, 1.125) from 2 m: half-sizes 2 m * tan(25 deg) = 0.93262 m, as the
  // clipped box of the view pyramid (which it fits inside the wall here).
  auto r = fov::gaze_centred_region(wall, {3.0, 1.125, 2.0});
  EXPECT_NEAR(r.x0, (3 - 0.93262) * 1800, 0.1);
  EXPECT_NEAR(r.x1, (3 + 0.93262) * 1800, 0.1);
  EXPECT_NEAR(r.y0, (2.25 - 1.125 - 0.93262) * 4096 / 2.25, 0.1);
  EXPECT_NEAR(r.y1, (2.25 - 1.125 + 0.93262) * 4096 / 2.25, 0.1);
  // From (1, 1.7, 2) at (4, 1.125): distance sqrt(9 + 0.330625 + 4) = 3.65111 m, half-size
  // 1.70254 m; the centre stays the gaze point (7200, 2048) although the region reaches past the
  // wall's top and bottom (not clipped), where the clipped pyramid box's centre moves away.
  auto o = fov::gaze_centred_region(wall, {1.0, 1.7, 2.0}, fov::Vec3{4.0, 1.125, 0.0});
  EXPECT_NEAR(o.centre_x(), 7200, 1e-6);
  EXPECT_NEAR(o.centre_y(), 2048, 1e-6);
  EXPECT_NEAR(o.x1 - o.x0, 2 * 1.70254 * 1800, 0.5);
  EXPECT_LT(o.y0, 0);
  EXPECT_GT(o.y1, 4096);
  auto clipped = fov::foveal_region(wall, {1.0, 1.7, 2.0}, fov::Vec3{4.0, 1.125, 0.0});
  EXPECT_GT(std::abs(clipped.centre_x() - 7200), 100);
  EXPECT_TRUE(fov::gaze_centred_region(wall, {3.0, 1.1, -1.0}).empty());  // behind the wall
}

TEST(FoveationQp, FallOffIsMonotone) {
  fov::QpMapParams p;
  EXPECT_EQ(fov::qp_at_normalised_distance(p, 0), p.best_qp);
  EXPECT_EQ(fov::qp_at_normalised_distance(p, p.core_radius), p.best_qp);
  EXPECT_EQ(fov::qp_at_normalised_distance(p, 1.0), p.worst_qp);
  EXPECT_EQ(fov::qp_at_normalised_distance(p, 5.0), p.worst_qp);
  int previous = p.best_qp;
  for (double r = 0; r <= 1.0; r += 0.01) {
    int q = fov::qp_at_normalised_distance(p, r);
    EXPECT_GE(q, previous);
    previous = q;
  }
  // Hyperbolic: half the quality range is gone well before half the way to the edge.
  // q(r) = 1/(1 + (r - 0.2)/0.15); q(1) = 0.15789; at r = 0.4: (0.42857 - 0.15789)/0.84211 = 0.3214.
  EXPECT_EQ(fov::qp_at_normalised_distance(p, 0.4), static_cast<int>(std::lround(51 - 0.3214 * 30)));
}

TEST(FoveationQp, TwoUsersTakeTheBestOfBoth) {
  fov::QpMapParams p;
  // A 320 x 160 frame (20 x 10 macroblocks); two overlapping regions.
  fov::PixelRect a{0, 0, 192, 160};     // centre (96, 80)
  fov::PixelRect b{128, 0, 320, 160};   // centre (224, 80)
  auto only_a = fov::qp_map(320, 160, {a}, p);
  auto only_b = fov::qp_map(320, 160, {b}, p);
  auto both = fov::qp_map(320, 160, {a, b}, p);
  ASSERT_EQ(both.mb_width, 20);
  ASSERT_EQ(both.mb_height, 10);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 20; ++x) EXPECT_EQ(both.at(x, y), std::min(only_a.at(x, y), only_b.at(x, y)));
  EXPECT_EQ(both.at(6, 5), p.best_qp);   // MB [96, 112) x [80, 96) holds a's centre
  EXPECT_EQ(both.at(13, 5), p.best_qp);  // MB [208, 224) x [80, 96) touches b's centre
  EXPECT_EQ(only_a.at(19, 0), p.worst_qp);
  EXPECT_EQ(fov::qp_map(320, 160, {}, p).at(10, 5), p.worst_qp);
}

TEST(FoveationQp, PartialMacroblocksAreCovered) {
  auto m = fov::qp_map(1200, 4096, {fov::PixelRect{1100, 4000, 1300, 4200}}, {});
  EXPECT_EQ(m.mb_width, 75);
  EXPECT_EQ(m.mb_height, 256);
  // The last MB, clipped to the frame, reaches (1200, 4096): 4 px from the region centre (1200,
  // 4100) of a 100-px half-size, r = 0.04, inside the core.
  EXPECT_EQ(m.at(74, 255), fov::QpMapParams{}.best_qp);
  EXPECT_EQ(m.at(74, 248), fov::QpMapParams{}.worst_qp);  // reaches y = 3984 at best: r > 1
}

// Hand-derived maps. Parameters: best 20, worst 50, core 0.2, fall-off 0.15, so
// q(r) = 1 / (1 + (r - 0.2) / 0.15), q(1) = 0.157895 and QP(r) = 50 - 30 (q(r) - q(1)) / (1 - q(1)),
// rounded; r is the normalised distance from the region centre to the macroblock's nearest point.
namespace {
fov::QpMapParams hand_params() { return {.best_qp = 20, .worst_qp = 50, .core_radius = 0.2, .falloff = 0.15}; }

void expect_map(const fov::QpMap& m, const std::vector<std::vector<int>>& rows) {
  ASSERT_EQ(m.mb_height, static_cast<int>(rows.size()));
  for (int y = 0; y < m.mb_height; ++y) {
    ASSERT_EQ(m.mb_width, static_cast<int>(rows[static_cast<std::size_t>(y)].size()));
    for (int x = 0; x < m.mb_width; ++x) EXPECT_EQ(m.at(x, y), rows[static_cast<std::size_t>(y)][static_cast<std::size_t>(x)]) << "MB " << x << "," << y;
  }
}
}  // namespace

TEST(FoveationQp, RegionSmallerThanAMacroblockStillGetsTheBestQp) {
  // 6 x 6 px region, centre (23, 23) inside MB (1, 1). The MB centre (24, 24) is at r = 1/3 from
  // it, past the core (0.2): the old centre sampling gave that MB QP 43 and no MB the best.
  expect_map(fov::qp_map(64, 64, {fov::PixelRect{20, 20, 26, 26}}, hand_params()),
             {{50, 50, 50, 50}, {50, 20, 50, 50}, {50, 50, 50, 50}, {50, 50, 50, 50}});
  // Centred on a macroblock corner (16, 16): the four MBs that share the corner all hold it.
  expect_map(fov::qp_map(64, 64, {fov::PixelRect{14, 14, 18, 18}}, hand_params()),
             {{20, 20, 50, 50}, {20, 20, 50, 50}, {50, 50, 50, 50}, {50, 50, 50, 50}});
}

TEST(FoveationQp, RegionOfOneMacroblock) {
  // Aligned with MB (1, 1): its neighbours' nearest points lie on the region's edge (r = 1).
  expect_map(fov::qp_map(64, 64, {fov::PixelRect{16, 16, 32, 32}}, hand_params()),
             {{50, 50, 50, 50}, {50, 20, 50, 50}, {50, 50, 50, 50}, {50, 50, 50, 50}});
  // Half a macroblock off: centre (16, 16) on the corner of four MBs.
  expect_map(fov::qp_map(64, 64, {fov::PixelRect{8, 8, 24, 24}}, hand_params()),
             {{20, 20, 50, 50}, {20, 20, 50, 50}, {50, 50, 50, 50}, {50, 50, 50, 50}});
}

TEST(FoveationQp, RegionLargerThanAMacroblock) {
  // The whole 128 x 64 frame: centre (64, 32), half-sizes 64 x 32 px. MB (5, 1)'s nearest point
  // is (80, 32): r = 0.25, q = 0.75, QP 50 - 30 * 0.703125 = 28.9 -> 29. MB (6, 1): r = 0.5,
  // q = 1/3, QP 43.75 -> 44; MB (7, 1): r = 0.75, QP 47.99 -> 48. Row 0's nearest y is 16
  // (dy = 0.5): r = 0.5 -> 44, sqrt(0.25^2 + 0.5^2) = 0.559 -> 45.13 -> 45, 0.707 -> 47.49 -> 47,
  // 0.901 -> 49.35 -> 49.
  expect_map(fov::qp_map(128, 64, {fov::PixelRect{0, 0, 128, 64}}, hand_params()),
             {{49, 47, 45, 44, 44, 45, 47, 49},
              {48, 44, 29, 20, 20, 29, 44, 48},
              {48, 44, 29, 20, 20, 29, 44, 48},
              {49, 47, 45, 44, 44, 45, 47, 49}});
}

// Acuity maps by hand. A 1.6 x 1.6 m wall of 160 x 160 px (1 cm pixels, 10 x 10 macroblocks),
// linear MAR 0.6 deg + 0.1 deg per deg of eccentricity, relation QP 20/30/40/50 for detail
// 1/2/4/7 px. A macroblock is judged at its point nearest the gaze point (80, 80) px, the corner
// of MBs 4 and 5; a point d metres to its side seen from distance z: e = atan(d / z), a pixel
// subtends 0.01 / hypot(d, z) rad, detail = (0.6 + 0.1 e) / that in degrees.
namespace {
fov::AcuityQpParams hand_acuity() {
  fov::AcuityQpParams p;
  p.acuity.model = fov::AcuityModel::linear_mar;
  p.acuity.mar_w0_deg = 0.6;
  p.acuity.mar_slope = 0.1;
  p.best_qp = 0;
  p.worst_qp = 51;
  p.relation = {.qp = {20, 30, 40, 50}, .detail_px = {1, 2, 4, 7}};
  return p;
}
const fov::Wall kHandWall{160, 160, 1.6, 1.6};
}  // namespace

TEST(FoveationAcuityQp, RelationLookup) {
  const auto r = hand_acuity().relation;
  ASSERT_TRUE(r.valid());
  EXPECT_EQ(r.coarsest_qp_within(0.5), 20);  // finer than any entry: the finest QP
  EXPECT_EQ(r.coarsest_qp_within(1.0), 20);
  EXPECT_EQ(r.coarsest_qp_within(3.9), 30);
  EXPECT_EQ(r.coarsest_qp_within(100), 50);
  EXPECT_FALSE((fov::QpDetailRelation{.qp = {30, 20}, .detail_px = {1, 2}}.valid()));
  EXPECT_FALSE((fov::QpDetailRelation{.qp = {20, 30}, .detail_px = {2, 1}}.valid()));
  EXPECT_TRUE(fov::QpDetailRelation::measured_default().valid());
}

TEST(FoveationAcuityQp, NearViewerGetsASmallSharpCore) {
  // From 1 m: d = 0 -> 1.047 px (QP 20); 0.16 m: e = 9.09 deg, 2.667 px (30); 0.32 m: 17.74 deg,
  // 4.351 px (40); 0.48 m: 25.64 deg, 6.126 px (40); 0.64 m: 32.62 deg, 8.003 px (50).
  const fov::Viewer near{{0.8, 0.8, 1.0}, {0.8, 0.8, 0.0}};
  auto m = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {near}, hand_acuity());
  ASSERT_EQ(m.mb_width, 10);
  ASSERT_EQ(m.mb_height, 10);
  const std::vector<int> row = {50, 40, 40, 30, 20, 20, 30, 40, 40, 50};
  for (int x = 0; x < 10; ++x) {
    EXPECT_EQ(m.at(x, 4), row[static_cast<std::size_t>(x)]) << x;
    EXPECT_EQ(m.at(x, 5), row[static_cast<std::size_t>(x)]) << x;
    EXPECT_EQ(m.at(4, x), row[static_cast<std::size_t>(x)]) << x;  // the same along the column
  }
  // A node starting at wall pixel (80, 0): the same wall, its own macroblock grid.
  auto node = fov::acuity_qp_map(kHandWall, 80, 0, 80, 160, {near}, hand_acuity());
  ASSERT_EQ(node.mb_width, 5);
  for (int x = 0; x < 5; ++x) EXPECT_EQ(node.at(x, 5), row[static_cast<std::size_t>(x + 5)]) << x;
}

TEST(FoveationAcuityQp, FarViewerGetsACoarserMapAndTwoViewersTheFinest) {
  // From 4 m: d = 0 -> 4.189 px (QP 40); 0.16 m: 5.793 px (40); 0.32 m: 7.406 px (50).
  const fov::Viewer far{{0.8, 0.8, 4.0}, {0.8, 0.8, 0.0}};
  auto m = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {far}, hand_acuity());
  const std::vector<int> row = {50, 50, 50, 40, 40, 40, 40, 50, 50, 50};
  for (int x = 0; x < 10; ++x) EXPECT_EQ(m.at(x, 5), row[static_cast<std::size_t>(x)]) << x;
  // Beside a near viewer looking at the top-left corner, every macroblock takes the finer need.
  const fov::Viewer corner{{0.0, 1.6, 1.0}, {0.0, 1.6, 0.0}};
  auto c = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {corner}, hand_acuity());
  auto both = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {far, corner}, hand_acuity());
  EXPECT_EQ(c.at(0, 0), 20);  // (0, 0) px is the gaze point itself
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) EXPECT_EQ(both.at(x, y), std::min(m.at(x, y), c.at(x, y)));
  // From 0.5 m the gaze point's detail is 0.6 / 1.146 = 0.52 px, finer than a pixel: the display
  // cannot show it, so single pixels (QP 20) are kept, not the relation's sub-pixel entry (QP 10).
  auto sub = hand_acuity();
  sub.relation = {.qp = {10, 20, 30, 40, 50}, .detail_px = {0.5, 1, 2, 4, 7}};
  const fov::Viewer very_near{{0.8, 0.8, 0.5}, {0.8, 0.8, 0.0}};
  EXPECT_EQ(fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {very_near}, sub).at(4, 4), 20);
  // Bounds and viewers behind the wall.
  auto bounded = hand_acuity();
  bounded.best_qp = 25;
  bounded.worst_qp = 45;
  auto b = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {fov::Viewer{{0.8, 0.8, 1.0}, {0.8, 0.8, 0.0}}}, bounded);
  EXPECT_EQ(b.at(4, 4), 25);
  EXPECT_EQ(b.at(0, 4), 45);
  auto none = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {fov::Viewer{{0.8, 0.8, -1.0}, {0.8, 0.8, 0.0}}}, bounded);
  EXPECT_EQ(none.at(4, 4), 45);
}

TEST(FoveationAcuityQp, FovealFloorCapsTheQpWithinItsEccentricity) {
  // The far viewer above (4 m, 10 mm pixels): row 5 is 50, 50, 50, 40, 40, 40, 40, 50, 50, 50.
  // Macroblocks 3..6 reach within 0.16 m of the gaze (atan(0.16 / 4) = 2.29 deg <= 2.5), 2 and 7
  // only 0.32 m (4.57 deg): a floor of QP 35 within 2.5 deg caps 3..6 and leaves the rest.
  const fov::Viewer far{{0.8, 0.8, 4.0}, {0.8, 0.8, 0.0}};
  auto p = hand_acuity();
  p.floor_deg = 2.5;
  p.floor_qp = 35;
  auto m = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {far}, p);
  const std::vector<int> row = {50, 50, 50, 35, 35, 35, 35, 50, 50, 50};
  for (int x = 0; x < 10; ++x) EXPECT_EQ(m.at(x, 5), row[static_cast<std::size_t>(x)]) << x;
  p.floor_qp = 45;  // a floor coarser than the map changes nothing
  auto n = fov::acuity_qp_map(kHandWall, 0, 0, 160, 160, {far}, p);
  EXPECT_EQ(n.at(4, 5), 40);
  EXPECT_EQ(n.at(3, 5), 40);
}

TEST(FoveationAcuityQp, DefaultRelationIsTheMeasuredOne) {
  // The table compiled into foveation is the one `gazecast-bench qp-detail` wrote.
  std::ifstream in(std::string(GAZECAST_SOURCE_DIR) + "/docs/benchmarks/data/qp_detail.json");
  ASSERT_TRUE(in) << "docs/benchmarks/data/qp_detail.json missing";
  const auto j = nlohmann::json::parse(in);
  const auto r = fov::QpDetailRelation::measured_default();
  EXPECT_EQ(j["relation"]["qp"].get<std::vector<int>>(), r.qp);
  EXPECT_EQ(j["relation"]["detail_px"].get<std::vector<double>>(), r.detail_px);
  // The RMS table: 255 x 10^(-PSNR/20) of the worse class per QP and block size (4 digits kept).
  const auto scales = j["config"]["scales_px"].get<std::vector<double>>();
  ASSERT_EQ(r.scales_px, scales);
  ASSERT_EQ(r.rms.size(), r.qp.size());
  const auto& classes = j["classes"];
  for (std::size_t i = 0; i < r.qp.size(); ++i)
    for (std::size_t k = 0; k < scales.size(); ++k) {
      double worst = 1e9;
      for (const auto& [name, rows] : classes.items()) {
        ASSERT_EQ(rows[i]["qp"].get<int>(), r.qp[i]);
        worst = std::min(worst, rows[i]["block_mean_psnr_db"][std::to_string(static_cast<int>(scales[k]))].get<double>());
      }
      EXPECT_NEAR(r.rms[i][k], 255 * std::pow(10.0, -worst / 20), 5e-4 * r.rms[i][k]) << "QP " << r.qp[i] << ", " << scales[k] << " px";
    }
  // At CT0 the table gives detail_px again.
  for (double px : {1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0, 24.0, 32.0, 48.0, 64.0, 100.0})
    EXPECT_EQ(r.coarsest_qp_within(px, fov::QpDetailRelation::kCt0Rms), r.coarsest_qp_within(px)) << px;
}

// AcuityQpParams::Threshold::eccentric: the threshold rises with eccentricity as Geisler-Perry's
// CT0 exp(alpha f e / e2) at f = 1 / (2 MAR(e)); a hand-made RMS table then gives the QPs.
TEST(FoveationAcuityQp, EccentricThresholdRisesWithEccentricityAndCoarsensThePeriphery) {
  fov::AcuityQpParams p;  // linear MAR 1/48 deg + 0.0275 e; alpha 0.106, e2 2.3 deg
  EXPECT_DOUBLE_EQ(fov::visibility_threshold_rms(p, 10.0), 255.0 / 64);  // foveal: CT0 everywhere
  p.threshold = fov::AcuityQpParams::Threshold::eccentric;
  EXPECT_NEAR(fov::visibility_threshold_rms(p, 0.0), 255.0 / 64, 1e-12);
  // 2.5 deg: MAR 0.0895833 deg, f = 5.58140 c/deg, exp(0.106 * 5.58140 * 2.5 / 2.3) = 1.90232.
  EXPECT_NEAR(fov::visibility_threshold_rms(p, 2.5), 3.984375 * 1.90232, 1e-3);
  // 20 deg: MAR 0.570833 deg, f = 0.875912 c/deg, rise 2.24199.
  EXPECT_NEAR(fov::visibility_threshold_rms(p, 20.0), 3.984375 * 2.24199, 1e-3);
  fov::QpDetailRelation r{.qp = {20, 30, 40, 50}, .detail_px = {1, 2, 4, 8}, .scales_px = {1, 2, 4, 8},
                          .rms = {{2, 1, 1, 1}, {6, 3, 2, 1}, {12, 6, 3.5, 2}, {20, 9, 5, 3}}};
  ASSERT_TRUE(r.valid());
  // At CT0 (3.98): details 1, 2, 4, 8 px, as detail_px. At 7.58 (2.5 deg): 1, 1, 2, 4 px.
  EXPECT_EQ(r.coarsest_qp_within(2, 3.984375), 30);
  EXPECT_EQ(r.coarsest_qp_within(2, 7.5795), 40);
  EXPECT_EQ(r.coarsest_qp_within(1, 7.5795), 30);
  EXPECT_EQ(r.coarsest_qp_within(4, 7.5795), 50);
  EXPECT_EQ(r.coarsest_qp_within(0.5, 7.5795), 20);  // finer than any: the finest QP
  // Running maximum over QP: a coarser QP never counts as keeping finer detail.
  fov::QpDetailRelation bumpy{.qp = {20, 30}, .detail_px = {1, 2}, .scales_px = {1, 2}, .rms = {{5, 1}, {3, 1}}};
  EXPECT_EQ(bumpy.coarsest_qp_within(1, 4), 20);
  // A viewer 1 m before the thesis wall looking at (3, 1.125): the macroblock holding the gaze
  // point keeps CT0 (QP 23, single pixels). The one 20 deg to the side (0.364 m, 1.064 m from the
  // eye; a pixel there subtends 0.0299 deg) needs MAR(20) / 0.0299 = 19.1 px: at CT0 the measured
  // relation's QP 44 (16 px), at 8.93 RMS (29.1 dB) QP 50, whose 16-px block means are at 29.5 dB
  // (docs/benchmarks/data/qp_detail.json).
  const auto wall = fov::Wall::thesis();
  const fov::Viewer v{{3.0, 1.125, 1.0}, {3.0, 1.125, 0.0}};
  fov::AcuityQpParams foveal;
  auto fm = fov::acuity_qp_map(wall, 0, 0, 10800, 4096, {v}, foveal);
  auto em = fov::acuity_qp_map(wall, 0, 0, 10800, 4096, {v}, p);
  const int gx = 5400 / 16, gy = 2048 / 16;
  EXPECT_EQ(fm.at(gx, gy), 23);
  EXPECT_EQ(em.at(gx, gy), 23);
  const int side = static_cast<int>(std::tan(20.0 * std::acos(-1.0) / 180) * 1800 / 16);  // 20 deg to the right
  EXPECT_EQ(fm.at(gx + side, gy), 44);
  EXPECT_EQ(em.at(gx + side, gy), 50);
  EXPECT_GT(em.at(gx + side, gy), fm.at(gx + side, gy));
  for (std::size_t i = 0; i < em.qp.size(); ++i) ASSERT_GE(em.qp[i], fm.qp[i]);  // never finer anywhere
}

// The prefilter's detail map by hand, on the thesis wall (10800 x 4096 px, 6 x 2.25 m; pitch
// max(6 / 10800, 2.25 / 4096) = 0.5556 mm), default linear MAR (1/48 deg + 0.0275 deg/deg). The
// viewer looks at wall pixel (5408, 2048), a macroblock corner; along macroblock row 128 the
// point nearest the gaze is d px to its side: e = atan(d / 1800 / z), pixel angle 0.5556 mm /
// hypot(d / 1800, z), detail = MAR(e) / pixel angle; 1 within the 2.5 deg fovea.
//   d (px):            176     448     896     3584
//   from 1 m: e =      5.58    13.98   26.46   63.33 deg   detail 5.505  13.117  26.269  123.371
//   from 6 m: e =      0.93    2.38    4.74    18.36 deg   detail 1      1       28.609  104.404
// The viewer at 1 m keeps only a small sharp core (everything from 176 px on is coarser than a
// pixel); from 6 m the fovea covers 448 px and more, the periphery is coarse.
TEST(FoveationAcuityDetail, NearViewerKeepsASmallSharpCoreAndFarViewerAWiderFovea) {
  const fov::Wall wall = fov::Wall::thesis();
  fov::AcuityParams acuity;
  acuity.model = fov::AcuityModel::linear_mar;
  const double gx = 5408.0 / 1800.0, gy = 1.125;
  const int mbs[] = {349, 366, 394, 562};  // first pixel 5408 + d
  const double near_want[] = {5.505, 13.117, 26.269, 123.371};
  const double far_want[] = {1.0, 1.0, 28.609, 104.404};
  auto near = fov::acuity_detail_map(wall, 0, 0, 10800, 4096, {fov::Viewer{{gx, gy, 1.0}, {gx, gy, 0.0}}}, acuity, 2.5);
  auto far = fov::acuity_detail_map(wall, 0, 0, 10800, 4096, {fov::Viewer{{gx, gy, 6.0}, {gx, gy, 0.0}}}, acuity, 2.5);
  ASSERT_EQ(near.mb_width, 675);
  ASSERT_EQ(near.mb_height, 256);
  auto at = [](const fov::DetailMap& m, int x, int y) { return m.detail_px[static_cast<std::size_t>(y) * m.mb_width + x]; };
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(at(near, mbs[i], 128), near_want[i], 2e-3 * near_want[i]) << mbs[i];
    EXPECT_NEAR(at(far, mbs[i], 128), far_want[i], 2e-3 * far_want[i]) << mbs[i];
  }
  // The gaze corner's four macroblocks are the fovea for both.
  for (int x : {337, 338})
    for (int y : {127, 128}) {
      EXPECT_EQ(at(near, x, y), 1.0f);
      EXPECT_EQ(at(far, x, y), 1.0f);
    }
  // Two viewers: the finer need; nobody in front of the wall: nothing may be removed.
  auto both = fov::acuity_detail_map(wall, 0, 0, 10800, 4096,
                                     {fov::Viewer{{gx, gy, 1.0}, {gx, gy, 0.0}}, fov::Viewer{{gx, gy, 6.0}, {gx, gy, 0.0}}}, acuity, 2.5);
  EXPECT_EQ(at(both, 366, 128), 1.0f);
  EXPECT_NEAR(at(both, 394, 128), 26.269, 0.06);
  auto none = fov::acuity_detail_map(wall, 0, 0, 10800, 4096, {fov::Viewer{{gx, gy, -1.0}, {gx, gy, 0.0}}}, acuity, 2.5);
  EXPECT_EQ(*std::max_element(none.detail_px.begin(), none.detail_px.end()), 1.0f);
}
