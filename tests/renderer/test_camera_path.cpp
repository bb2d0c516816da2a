// Unit tests of camera paths / interaction sequences (issue 15): parsing and its messages,
// interpolation, transfer-function steps, the writer's round trip, the shipped sequences.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "gazecast/renderer/camera_path.hpp"
#include "gazecast/renderer/transfer_function.hpp"

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;

namespace {

constexpr const char* kHeader = "gazecast-sequence 1\n";

double dist(const gr::Vec3f& a, const gr::Vec3f& b) {
  return std::sqrt(double(a[0] - b[0]) * (a[0] - b[0]) + double(a[1] - b[1]) * (a[1] - b[1]) +
                   double(a[2] - b[2]) * (a[2] - b[2]));
}

void expect_error(const std::string& text, const std::string& fragment) {
  auto r = gr::parse_camera_path(text, "p.seq");
  ASSERT_FALSE(r.ok()) << "expected an error for:\n" << text;
  EXPECT_NE(r.error().message.find(fragment), std::string::npos) << r.error().message;
}

}  // namespace

TEST(CameraPath, ParsesKeysVolumeAndSwitches) {
  std::string text = std::string(kHeader) +
                     "# a comment\n"
                     "volume synthetic:sphere:64\n"
                     "key 0   0 0 3   0 0 0   0 1 0   35  bone   # trailing comment\n"
                     "\n"
                     "key 1.5 3 0 0   0.1 0 0 0 1 0   40\n"
                     "key 2   0 3 0.5 0 0 0   0 0 1   30  tissue\n";
  auto r = gr::parse_camera_path(text, "p.seq");
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& p = *r;
  EXPECT_EQ(p.volume, "synthetic:sphere:64");
  ASSERT_EQ(p.keys.size(), 3u);
  EXPECT_DOUBLE_EQ(p.keys[1].time_s, 1.5);
  EXPECT_FLOAT_EQ(p.keys[1].target[0], 0.1f);
  EXPECT_FLOAT_EQ(p.keys[2].up[2], 1.0f);
  EXPECT_FLOAT_EQ(p.keys[1].fov_y_deg, 40.0f);
  EXPECT_EQ(p.keys[0].transfer_function, "bone");
  EXPECT_EQ(p.keys[1].transfer_function, "");
  EXPECT_DOUBLE_EQ(p.duration_s(), 2.0);
}

TEST(CameraPath, KeysAreReproducedExactlyAtTheirTimes) {
  auto p = gr::parse_camera_path(std::string(kHeader) +
                                     "key 0 0.5 0.8 2.2  0.1 -0.1 0  0 1 0  35\n"
                                     "key 4 -2 -0.5 0.3  0 0.2 0.1  0.2 1 0  50\n",
                                 "p.seq")
               .value();
  for (const auto& k : p.keys) {
    auto cam = p.camera_at(k.time_s);
    EXPECT_LT(dist(cam.eye(), k.eye), 1e-5);
    EXPECT_LT(dist(cam.target, k.target), 1e-6);
    EXPECT_FLOAT_EQ(cam.fov_y_deg, k.fov_y_deg);
  }
  // Clamped outside the keys.
  EXPECT_LT(dist(p.camera_at(-1).eye(), p.keys[0].eye), 1e-5);
  EXPECT_LT(dist(p.camera_at(99).eye(), p.keys[1].eye), 1e-5);
}

TEST(CameraPath, InterpolatesAsAnOrbitAboutTheTarget) {
  // Eye on +z at distance 2, then on -z at distance 4 (azimuth 180): a straight line would pass
  // through the target; the orbit goes round it, the short way, with the distance in between.
  auto p = gr::parse_camera_path(std::string(kHeader) +
                                     "key 0  0 0 2   0 0 0  0 1 0  30\n"
                                     "key 2  0.0001 0 -4  0 0 0  0 1 0  50\n",
                                 "p.seq")
               .value();
  auto mid = p.camera_at(1.0);
  EXPECT_NEAR(mid.distance, 3.0f, 1e-3);
  EXPECT_NEAR(mid.fov_y_deg, 40.0f, 1e-4);
  auto e = mid.eye();
  EXPECT_NEAR(std::fabs(e[0]), 3.0, 1e-2);  // a quarter turn: on the x axis
  EXPECT_NEAR(e[1], 0.0, 1e-5);
  EXPECT_NEAR(e[2], 0.0, 1e-2);
  // The shorter way: the second key's azimuth is just under 180 (eye x > 0), so x is > 0.
  EXPECT_GT(e[0], 0.0f);
  // Nowhere on the way closer to the target than the nearer key.
  for (int i = 0; i <= 20; ++i) EXPECT_GE(dist(p.camera_at(0.1 * i).eye(), {0, 0, 0}), 2.0 - 1e-4);
}

TEST(CameraPath, AzimuthTakesTheShortWayAcrossMinus180) {
  // Azimuth 170 to -170: 20 degrees through 180, not 340 through 0.
  auto eye_at = [](float az_deg) {
    float a = az_deg * 3.14159265f / 180.0f;
    return std::to_string(2 * std::sin(a)) + " 0 " + std::to_string(2 * std::cos(a));
  };
  auto p = gr::parse_camera_path(std::string(kHeader) + "key 0 " + eye_at(170) + " 0 0 0 0 1 0 35\nkey 1 " +
                                     eye_at(-170) + " 0 0 0 0 1 0 35\n",
                                 "p.seq")
               .value();
  auto e = p.camera_at(0.5).eye();
  EXPECT_NEAR(e[0], 0.0, 1e-3);
  EXPECT_NEAR(e[2], -2.0, 1e-3);
}

TEST(CameraPath, TransferFunctionSwitchesAreSteps) {
  auto p = gr::parse_camera_path(std::string(kHeader) +
                                     "key 0 0 0 3 0 0 0 0 1 0 35\n"
                                     "key 1 0 0 3 0 0 0 0 1 0 35 bone\n"
                                     "key 2 0 0 3 0 0 0 0 1 0 35\n"
                                     "key 3 0 0 3 0 0 0 0 1 0 35 tissue\n",
                                 "p.seq")
               .value();
  EXPECT_FALSE(p.transfer_function_at(0.5).has_value());
  EXPECT_EQ(p.transfer_function_key_at(0.5), -1);
  EXPECT_EQ(p.transfer_function_at(1.0).value(), "bone");
  EXPECT_EQ(p.transfer_function_at(2.99).value(), "bone");
  EXPECT_EQ(p.transfer_function_key_at(2.99), 1);
  EXPECT_EQ(p.transfer_function_at(3.0).value(), "tissue");
  EXPECT_EQ(p.transfer_function_at(100).value(), "tissue");
}

TEST(CameraPath, UpVectorRollsTheCamera) {
  auto p = gr::parse_camera_path(std::string(kHeader) + "key 0 0 0 3 0 0 0 1 0 0 35\n", "p.seq").value();
  gr::Vec3f r, u, f;
  p.camera_at(0).basis(r, u, f);
  EXPECT_NEAR(u[0], 1.0, 1e-5);  // screen up is world +x
  EXPECT_NEAR(f[2], -1.0, 1e-5);
}

TEST(CameraPath, RelativeTransferFunctionFilesResolveAgainstTheFile) {
  fs::path dir = fs::temp_directory_path() / ("gazecast-campath-" + std::to_string(::getpid()));
  fs::create_directories(dir / "tf");
  {
    std::ofstream(dir / "tf" / "ramp.txt") << "0 0 0 0 0\n1 1 1 1 0.5\n";
    std::ofstream(dir / "a.seq") << kHeader << "key 0 0 0 3 0 0 0 0 1 0 35 tf/ramp.txt\n";
    std::ofstream(dir / "b.seq") << kHeader << "key 0 0 0 3 0 0 0 0 1 0 35\nkey 1 0 0 3 0 0 0 0 1 0 35 tf/none.txt\n";
  }
  auto a = gr::load_camera_path(dir / "a.seq");
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(fs::path(a->keys[0].transfer_function), dir / "tf" / "ramp.txt");
  EXPECT_TRUE(gr::transfer_function_from_spec(a->keys[0].transfer_function).ok());
  auto b = gr::load_camera_path(dir / "b.seq");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().message.find((dir / "b.seq").string() + ":3:"), std::string::npos) << b.error().message;
  EXPECT_NE(b.error().message.find("none.txt"), std::string::npos) << b.error().message;
  fs::remove_all(dir);
}

TEST(CameraPath, BadInputNamesFileAndLine) {
  expect_error("", "p.seq: empty file");
  expect_error("# only a comment\n", "p.seq: empty file");
  expect_error("key 0 0 0 3 0 0 0 0 1 0 35\n", "p.seq:1: expected the header");
  expect_error("gazecast-sequence 2\n", "p.seq:1: unsupported version");
  expect_error(std::string(kHeader), "p.seq: no key frames");
  expect_error(std::string(kHeader) + "camera 0 0 0\n", "p.seq:2: unknown line 'camera'");
  expect_error(std::string(kHeader) + "\nkey 0 0 0 3 0 0 0 0 1\n", "p.seq:3: a key needs 11 numbers");
  expect_error(std::string(kHeader) + "key 0 0 0 3 0 0 zero 0 1 0 35\n", "p.seq:2: 'zero' is not a number (field 7)");
  expect_error(std::string(kHeader) + "key 0 0 0 3 0 0 0 0 1 0 nan\n", "p.seq:2: 'nan' is not a number");
  expect_error(std::string(kHeader) + "key -1 0 0 3 0 0 0 0 1 0 35\n", "p.seq:2: time must be");
  expect_error(std::string(kHeader) + "key 0 0 0 0 0 0 0 0 1 0 35\n", "p.seq:2: eye and target are the same point");
  expect_error(std::string(kHeader) + "key 0 0 0 3 0 0 0 0 0 0 35\n", "p.seq:2: up is the zero vector");
  expect_error(std::string(kHeader) + "key 0 0 0 3 0 0 0 0 0 2 35\n", "p.seq:2: up points along the view");
  expect_error(std::string(kHeader) + "key 0 0 0 3 0 0 0 0 1 0 180\n", "p.seq:2: field of view");
  expect_error(std::string(kHeader) + "key 1 0 0 3 0 0 0 0 1 0 35\nkey 1 0 0 2 0 0 0 0 1 0 35\n",
               "p.seq:3: time 1 is not after");
  expect_error(std::string(kHeader) + "key 0 0 0 3 0 0 0 0 1 0 35 nosuchpreset\n",
               "p.seq:2: transfer function 'nosuchpreset' is neither a preset");
  expect_error(std::string(kHeader) + "volume\n", "p.seq:2: 'volume' needs a data set");
}

TEST(CameraPath, WriterRoundTrips) {
  gr::CameraPath p;
  p.volume = "synthetic:mandelbulb:128";
  gr::Camera c;
  c.azimuth_deg = 123.4f;
  c.elevation_deg = -12.5f;
  c.distance = 1.75f;
  c.fov_y_deg = 41.0f;
  c.target = {0.05f, -0.02f, 0.1f};
  p.keys.push_back(gr::key_from_camera(0.0, c));
  c.up = {0.1f, 1.0f, 0.0f};
  p.keys.push_back(gr::key_from_camera(1.0 / 3.0, c));
  p.keys.back().transfer_function = "bone";
  fs::path file = fs::temp_directory_path() / ("gazecast-campath-rt-" + std::to_string(::getpid()) + ".seq");
  ASSERT_TRUE(gr::save_camera_path(file, p).ok());
  auto q = gr::load_camera_path(file);
  ASSERT_TRUE(q.ok()) << q.error().message;
  EXPECT_EQ(q->volume, p.volume);
  ASSERT_EQ(q->keys.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_NEAR(q->keys[i].time_s, p.keys[i].time_s, 1e-6);
    EXPECT_LT(dist(q->keys[i].eye, p.keys[i].eye), 1e-5);
    EXPECT_LT(dist(q->keys[i].up, p.keys[i].up), 1e-6);
    EXPECT_EQ(q->keys[i].transfer_function, p.keys[i].transfer_function);
  }
  auto back = q->camera_at(0.0);
  EXPECT_NEAR(back.azimuth_deg, 123.4f, 1e-3);
  EXPECT_NEAR(back.elevation_deg, -12.5f, 1e-3);
  EXPECT_NEAR(back.distance, 1.75f, 1e-5);
  fs::remove(file);

  // An invalid path is refused and leaves no file.
  gr::CameraPath bad;
  EXPECT_FALSE(gr::save_camera_path(file, bad).ok());
  EXPECT_FALSE(fs::exists(file));
}

TEST(CameraPath, ShippedSequencesAre30sWithTwoTransferFunctionChanges) {
  for (const char* name : {"mandelbulb.seq", "highfreq.seq", "mri.seq"}) {
    fs::path file = fs::path(GAZECAST_SOURCE_DIR) / "renderer" / "sequences" / name;
    auto p = gr::load_camera_path(file);
    ASSERT_TRUE(p.ok()) << p.error().message;
    EXPECT_FALSE(p->volume.empty()) << name;
    EXPECT_DOUBLE_EQ(p->duration_s(), 30.0) << name;
    int switches = 0;
    double min_d = 1e9, max_d = 0, az_travel = 0;
    for (std::size_t i = 0; i < p->keys.size(); ++i) {
      if (!p->keys[i].transfer_function.empty()) ++switches;
      double d = dist(p->keys[i].eye, p->keys[i].target);
      min_d = std::min(min_d, d);
      max_d = std::max(max_d, d);
    }
    for (int i = 1; i <= 300; ++i) {
      double a = p->camera_at(0.1 * (i - 1)).azimuth_deg, b = p->camera_at(0.1 * i).azimuth_deg;
      double step = std::fabs(b - a);
      az_travel += std::min(step, 360.0 - step);
    }
    EXPECT_GE(switches - 1, 2) << name << ": the first key sets the function, at least two changes follow";
    EXPECT_GT(max_d / min_d, 1.5) << name << ": zooms";
    EXPECT_GT(az_travel, 180.0) << name << ": rotates";
  }
}
