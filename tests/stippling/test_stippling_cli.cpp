// Runs the built gazecast-stipple: the interface the checks and the benchmark use.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "gazecast/stippling/mask.hpp"

namespace fs = std::filesystem;
namespace st = gazecast::stippling;

namespace {

int run(const std::string& args) {
  const std::string cmd = std::string(GAZECAST_BIN_DIR) + "/gazecast-stipple " + args;
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

fs::path temp_dir(const std::string& name) {
  auto d = fs::temp_directory_path() / ("gazecast_stipple_cli_" + std::to_string(::getpid()) + "_" + name);
  fs::create_directories(d);
  return d;
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

}  // namespace

TEST(StipplingCli, BuildsASmallMaskWithStatsAndPreviews) {
  const auto dir = temp_dir("small");
  const std::string args = "--width 64 --height 48 --display-width 256 --display-height 256 --diagonal 28 --seed 5 --quiet";
  ASSERT_EQ(run(args + " --out " + (dir / "m.mask").string() + " --stats " + (dir / "s.json").string() + " --preview " +
                (dir / "png").string()),
            0);
  auto s = read_json(dir / "s.json");
  for (const char* key : {"rays_total", "rays_on_screen_fraction", "fovea_rays_per_pixel", "weights_gpu_bytes",
                          "max_dropped_weight", "iterations", "seconds", "stage_seconds"})
    EXPECT_TRUE(s.contains(key)) << key;
  auto m = st::load_sampling_mask(dir / "m.mask", {64, 48});
  ASSERT_TRUE(m.ok()) << m.error().message;
  EXPECT_EQ(m->mask_width, 128);
  EXPECT_EQ(m->mask_height, 96);
  EXPECT_EQ(m->ray_count(), s["rays_total"].get<std::size_t>());
  EXPECT_EQ(m->weights_gpu_bytes(), s["weights_gpu_bytes"].get<std::size_t>());
  for (const char* png : {"density.png", "voronoi.png", "morton.png", "neighbours.png"})
    EXPECT_TRUE(fs::exists(dir / "png" / png)) << png;
  // The same command gives the same file.
  ASSERT_EQ(run(args + " --out " + (dir / "again.mask").string()), 0);
  auto a = st::load_sampling_mask(dir / "m.mask");
  auto b = st::load_sampling_mask(dir / "again.mask");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(st::serialise_sampling_mask(*a), st::serialise_sampling_mask(*b));
  fs::remove_all(dir);
}

TEST(StipplingCli, ConfigFileGivesTheSameMaskAsFlags) {
  const auto dir = temp_dir("config");
  {
    std::ofstream cfg(dir / "stipple.toml");
    cfg << "width = 40\nheight = 40\ndisplay-width = 256\ndisplay-height = 256\ndiagonal = 28\nseed = 9\n";
  }
  ASSERT_EQ(run("--config " + (dir / "stipple.toml").string() + " --quiet --out " + (dir / "a.mask").string()), 0);
  ASSERT_EQ(run("--width 40 --height 40 --display-width 256 --display-height 256 --diagonal 28 --seed 9 --quiet --out " +
                (dir / "b.mask").string()),
            0);
  auto a = st::load_sampling_mask(dir / "a.mask");
  auto b = st::load_sampling_mask(dir / "b.mask");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(st::serialise_sampling_mask(*a), st::serialise_sampling_mask(*b));
  fs::remove_all(dir);
}

TEST(StipplingCli, BadArgumentsExitWithUsageCode) {
  EXPECT_EQ(run("--width 0 --quiet 2>/dev/null"), 2);
  EXPECT_EQ(run("--no-such-flag 2>/dev/null"), 2);
  EXPECT_EQ(run("--width 64 --height 64 --acuity nonsense --quiet 2>/dev/null"), 1);
}
