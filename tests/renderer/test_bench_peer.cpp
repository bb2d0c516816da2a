// gazecast-bench peer (issue 19) as the checks call it, at 128x128 on two boxes (label integration):
// the JSON contract, figures recomputed from the report's own raw frames, VTK's images of the
// same scene close to gazecast's (so camera, placement and transfer-function conversion are
// right), and a clear message when VTK cannot be started.
#include <gtest/gtest.h>

#include "gazecast_test/cli.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

gazecast::test::CommandResult bench(const std::string& args) {
  return gazecast::test::run_command(std::string(GAZECAST_BIN_DIR) + "/gazecast-bench peer " + args);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

const json* find(const json& doc, const std::string& name) {
  for (const auto& r : doc["renderers"])
    if (r["name"] == name) return &r;
  return nullptr;
}

}  // namespace

// Two boxes at one corner and across the middle of a 32^3 volume: no symmetry, so a flipped axis,
// a misplaced volume or a wrong camera moves them in VTK's image.
fs::path write_asymmetric_volume(const fs::path& dir) {
  const int n = 32;
  std::string voxels(static_cast<std::size_t>(n) * n * n, '\0');
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        char v = 0;
        if (x >= 4 && x < 14 && y >= 18 && y < 28 && z >= 4 && z < 12) v = static_cast<char>(200);
        else if (x >= 14 && x < 28 && y >= 8 && y < 12 && z >= 14 && z < 26) v = static_cast<char>(90);
        voxels[(static_cast<std::size_t>(z) * n + y) * n + x] = v;
      }
  std::ofstream(dir / "boxes.raw", std::ios::binary) << voxels;
  std::ofstream(dir / "boxes.dat") << "ObjectFileName: boxes.raw\nResolution: 32 32 32\nFormat: UCHAR\n";
  return dir / "boxes.dat";
}

TEST(renderer_bench_peer, FourRenderersSideBySide) {
  auto dir = gazecast::test::scratch_dir("gazecast-bench-peer", "four");
  auto out = dir / "peer.json";
  auto volume = write_asymmetric_volume(dir);
  // Unshaded: VTK's fixed-point mapper shades differently (docs/benchmarks/peers.md), its
  // classification and compositing must agree with gazecast's.
  auto r = bench("--volume " + volume.string() + " --resolution 128x128 --frames 3 --warmup 1 --gazes 2 --no-shading "
                 "--mask-cache " + (dir / "masks").string() + " --json " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(out);
  ASSERT_TRUE(in) << r.output;
  json doc = json::parse(in);
  EXPECT_EQ(doc["volume"], volume.string());
  EXPECT_EQ(doc["resolution"], "128x128");
  ASSERT_TRUE(doc["skipped"].empty()) << doc["skipped"].dump() << "\n" << r.output;
  for (const char* name : {"gazecast-dense", "gazecast-foveated", "vtk-cpu", "vtk-gpu"}) {
    const json* e = find(doc, name);
    ASSERT_NE(e, nullptr) << name;
    std::vector<double> frames = (*e)["frame_ms"]["frames"].get<std::vector<double>>();
    ASSERT_EQ(frames.size(), 3u) << name;
    for (double f : frames) EXPECT_GT(f, 0.0) << name;
    EXPECT_DOUBLE_EQ((*e)["frame_ms"]["median"].get<double>(), median(frames)) << name;
    double p95 = (*e)["frame_ms"]["p95"].get<double>();
    EXPECT_GE(p95, median(frames)) << name;
    EXPECT_LE(p95, *std::max_element(frames.begin(), frames.end())) << name;
    double ssim = (*e)["ssim_vs_dense"].get<double>();
    EXPECT_GE(ssim, 0.0) << name;
    EXPECT_LE(ssim, 1.0) << name;
    EXPECT_TRUE(fs::is_regular_file((*e)["image"].get<std::string>())) << name;
  }
  EXPECT_EQ((*find(doc, "gazecast-dense"))["ssim_vs_dense"].get<double>(), 1.0);
  // The same boxes from the same camera with the same classification: VTK draws them where and
  // as gazecast does. Measured: SSIM 0.997 / 0.9998, PSNR 39.8 / 56.5 dB (cpu / gpu); with VTK's
  // rows in the other order 0.85 and 14 dB, with twice the opacity unit distance 0.984 and 32.5 dB.
  for (const char* name : {"vtk-cpu", "vtk-gpu"}) {
    EXPECT_GE((*find(doc, name))["ssim_vs_dense"].get<double>(), 0.99) << name;
    EXPECT_GE((*find(doc, name))["psnr_vs_dense_db"].get<double>(), 36.0) << name;
  }
  // Each ratio is the quotient of the two medians of this run.
  auto med = [&](const char* n) { return median((*find(doc, n))["frame_ms"]["frames"].get<std::vector<double>>()); };
  EXPECT_NEAR(doc["ratios"]["vtk-cpu_over_gazecast-dense"].get<double>(), med("vtk-cpu") / med("gazecast-dense"), 1e-9);
  EXPECT_NEAR(doc["ratios"]["vtk-cpu_over_gazecast-foveated"].get<double>(), med("vtk-cpu") / med("gazecast-foveated"),
              1e-9);
  EXPECT_TRUE(fs::is_regular_file(dir / "peer-images" / "side-by-side.png"));
  EXPECT_FALSE(fs::exists(dir / "peer-images" / "volume.raw"));  // the volume handed to VTK is removed
}

TEST(renderer_bench_peer, SaysWhenVtkCannotStart) {
  auto dir = gazecast::test::scratch_dir("gazecast-bench-peer", "novtk");
  auto out = dir / "peer.json";
  auto r = bench("--volume synthetic:sphere:32 --resolution 32x32 --frames 1 --warmup 0 "
                 "--renderers gazecast-dense,vtk-cpu --python /nonexistent/python3 --json " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("vtk-cpu and vtk-gpu are skipped"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("/nonexistent/python3"), std::string::npos) << r.output;
  std::ifstream in(out);
  json doc = json::parse(in);
  ASSERT_EQ(doc["skipped"].size(), 1u);
  EXPECT_EQ(find(doc, "vtk-cpu"), nullptr);
  EXPECT_NE(find(doc, "gazecast-dense"), nullptr);
}

TEST(renderer_bench_peer, RejectsAnUnknownRenderer) {
  auto dir = gazecast::test::scratch_dir("gazecast-bench-peer", "bad");
  auto r = bench("--volume synthetic:sphere:32 --resolution 32x32 --renderers gazecast-dense,paraview --json " +
                 (dir / "p.json").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("paraview"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "p.json"));
}
