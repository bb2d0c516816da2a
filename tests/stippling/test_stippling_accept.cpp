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
  EXPECT_LE(s["rays_on_screen_fraction"].get<double>(), 0.08);
  EXPECT_GE(s["fovea_rays_per_pixel"].get<double>(), 1.0 / 1.5);
  EXPECT_LE(s["weights_gpu_bytes"].get<double>(), 256.0 * 1024 * 1024);
  EXPECT_TRUE(s["converged"].get<bool>());
  EXPECT_LT(s["max_dropped_weight"].get<double>(), 0.05);
#if defined(NDEBUG) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
  EXPECT_LE(s["seconds"].get<double>(), 60.0) << "the 2-core build target";
#endif
  auto m = gazecast::stippling::load_sampling_mask(dir / "m.mask", {1024, 1024});
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->mask_width, 2048);
  EXPECT_EQ(m->ray_count(), s["rays_total"].get<std::size_t>());
  fs::remove_all(dir);
}
