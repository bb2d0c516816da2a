// The targets, checked on the real configuration: a 1024x1024 screen (2048x2048 mask)
// on the thesis' 24" 1920x1080 monitor at 60 cm, built with gazecast-stipple's defaults.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "gazecast/stippling/mask.hpp"
#include "mask_figures.hpp"

namespace fs = std::filesystem;

TEST(StipplingAcceptance, ThesisMonitor1024MeetsTheTargets) {
  const auto dir = fs::temp_directory_path() / ("gazecast_stipple_accept_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string cmd = std::string(GAZECAST_BIN_DIR) + "/gazecast-stipple --width 1024 --height 1024 --quiet --out " +
                          (dir / "m.mask").string() + " --stats " + (dir / "s.json").string();
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd;
  std::ifstream in(dir / "s.json");
  const auto s = nlohmann::json::parse(in);
  // The targets on what the mask file holds (recomputed from its rays and neighbour words with
  // the foveation module's geometry), not on the tool's own statistics.
  auto m = gazecast::stippling::load_sampling_mask(dir / "m.mask", {1024, 1024});
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->mask_width, 2048);
  const auto f = gazecast::stippling::testing::mask_figures(*m, {0.0, 1e9});
  EXPECT_LE(f.on_screen_fraction(*m), 0.08);
  ASSERT_GT(f.fovea_pixels, 0);
  EXPECT_GE(f.fovea_rays / f.fovea_pixels, 1.0 / 1.5);
  EXPECT_LE(static_cast<double>(f.gpu_bytes), 256.0 * 1024 * 1024);
  EXPECT_TRUE(gazecast::stippling::validate_sampling_mask(*m).ok());
  // And the statistics report the same mask.
  EXPECT_EQ(s["rays_total"].get<std::size_t>(), m->ray_count());
  EXPECT_DOUBLE_EQ(s["rays_on_screen_fraction"].get<double>(), f.on_screen_fraction(*m));
  EXPECT_DOUBLE_EQ(s["fovea_rays_per_pixel"].get<double>(), f.fovea_rays / f.fovea_pixels);
  EXPECT_EQ(s["weights_gpu_bytes"].get<std::size_t>(), f.gpu_bytes);
  // Convergence and the weight a pixel lost to the slot limit are not in the file: from the stats.
  EXPECT_TRUE(s["converged"].get<bool>());
  EXPECT_EQ(s["iterations"].get<std::uint32_t>(), m->iterations);
  EXPECT_LT(s["max_dropped_weight"].get<double>(), 0.05);
#if defined(NDEBUG) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
  EXPECT_LE(s["seconds"].get<double>(), 60.0) << "the 2-core build target";
#endif
  fs::remove_all(dir);
}
