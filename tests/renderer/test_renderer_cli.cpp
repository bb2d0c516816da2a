// gazecast-render as the checks call it (label integration): the interface contract
// `--volume FILE --width W --height H --out IMAGE.png` on real and descriptor-based volumes, and
// a clear non-zero exit for a broken file.
#include <gtest/gtest.h>

#include "gazecast_test/cli.hpp"

#include <filesystem>
#include <fstream>
#include <string>

#include "gazecast/common/image.hpp"

namespace fs = std::filesystem;

namespace {

using gazecast::test::CommandResult;

CommandResult run(const std::string& args) {
  return gazecast::test::run_command(std::string(GAZECAST_BIN_DIR) + "/gazecast-render " + args);
}

fs::path temp_dir(const std::string& name) { return gazecast::test::scratch_dir("gazecast-cli", name); }

// Fraction of pixels that are not the background, and whether the image has more than one colour.
double coverage(const gazecast::ImageRGBA8& img) {
  int lit = 0;
  for (std::size_t i = 0; i < img.pixels.size(); i += 4) lit += img.pixels[i] + img.pixels[i + 1] + img.pixels[i + 2] > 30;
  return static_cast<double>(lit) / (img.width * img.height);
}

}  // namespace

TEST(renderer_cli, RendersRealMriToPng) {
  auto dir = temp_dir("mri");
  auto out = dir / "ch2.png";
  auto r = run("--volume /usr/share/mricron/templates/ch2.nii.gz --width 160 --height 120 --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  auto img = gazecast::read_png(out);
  ASSERT_TRUE(img) << img.error().message;
  EXPECT_EQ(img->width, 160);
  EXPECT_EQ(img->height, 120);
  // The default camera frames the whole head: it covers a good part of the image, and the
  // border rows stay background.
  EXPECT_GT(coverage(*img), 0.15);
  for (int x = 0; x < img->width; ++x) {
    EXPECT_LT(img->at(x, 0)[0], 30) << "top row should be background";
    EXPECT_LT(img->at(x, img->height - 1)[0], 30) << "bottom row should be background";
  }
  fs::remove_all(dir);
}

TEST(renderer_cli, RendersDatDescriptorAndSynthetic) {
  auto dir = temp_dir("dat");
  {
    std::ofstream raw(dir / "ball.raw", std::ios::binary);
    for (int z = 0; z < 32; ++z)
      for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) {
          double dx = x - 15.5, dy = y - 15.5, dz = (z - 15.5) * 2.0;  // SliceThickness 2 in z
          raw.put(static_cast<char>(dx * dx + dy * dy + dz * dz < 14.0 * 14.0 ? 200 : 0));
        }
    std::ofstream dat(dir / "ball.dat");
    dat << "ObjectFileName: ball.raw\nResolution: 32 32 32\nSliceThickness: 1 1 2\nFormat: UCHAR\n";
  }
  auto r = run("--volume " + (dir / "ball.dat").string() + " --width 96 --height 96 --out " + (dir / "ball.png").string());
  ASSERT_EQ(r.code, 0) << r.output;
  auto img = gazecast::read_png(dir / "ball.png");
  ASSERT_TRUE(img) << img.error().message;
  EXPECT_GT(coverage(*img), 0.05);
  auto s = run("--volume synthetic:highfreq:32 --width 64 --height 64 --tf rainbow --out " + (dir / "hf.png").string());
  ASSERT_EQ(s.code, 0) << s.output;
  EXPECT_TRUE(fs::exists(dir / "hf.png"));
  fs::remove_all(dir);
}

TEST(renderer_cli, BrokenInputsFailClearly) {
  auto dir = temp_dir("bad");
  {
    std::ofstream dat(dir / "bad.dat");
    dat << "ObjectFileName: missing.raw\nResolution: 8 8 8\nFormat: UCHAR\n";
  }
  auto r = run("--volume " + (dir / "bad.dat").string() + " --width 32 --height 32 --out " + (dir / "x.png").string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("missing.raw"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "x.png"));
  auto u = run("--volume synthetic:sphere:16 --width 0 --height 32 --out " + (dir / "y.png").string());
  EXPECT_EQ(u.code, 2) << u.output;
  auto t = run("--volume synthetic:sphere:16 --tf no-such-preset --out " + (dir / "z.png").string());
  EXPECT_EQ(t.code, 1) << t.output;
  EXPECT_NE(t.output.find("no-such-preset"), std::string::npos) << t.output;
  fs::remove_all(dir);
}

TEST(renderer_cli, DeviceSelection) {
  auto dir = temp_dir("device");
  // lavapipe (or any CPU implementation) is always installed where the tests run.
  auto cpu = run("--device cpu --volume synthetic:sphere:16 --width 16 --height 16 --out " + (dir / "c.png").string());
  EXPECT_EQ(cpu.code, 0) << cpu.output;
  EXPECT_NE(cpu.output.find("CPU"), std::string::npos) << cpu.output;
  auto none = run("--device no-such-device --volume synthetic:sphere:16 --out " + (dir / "n.png").string());
  EXPECT_EQ(none.code, 1) << none.output;
  EXPECT_NE(none.output.find("no Vulkan device matches --device 'no-such-device'"), std::string::npos) << none.output;
  EXPECT_NE(none.output.find("devices: [0]"), std::string::npos) << "the message should list the devices";
  auto list = run("--list-devices");
  EXPECT_EQ(list.code, 0) << list.output;
  fs::remove_all(dir);
}
