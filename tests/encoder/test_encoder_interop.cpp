// The streams are real H.264: the stock ffmpeg CLI decodes a written .264 file (Annex B).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "gazecast/common/files.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/foveation/maps.hpp"

using namespace gazecast;
using namespace gazecast::encoder;
namespace fs = std::filesystem;

TEST(Interop, FfmpegCliDecodesAWrittenStream) {
  const std::string ffmpeg = GAZECAST_FFMPEG_CLI;
  ASSERT_FALSE(ffmpeg.empty() || ffmpeg.find("NOTFOUND") != std::string::npos)
      << "the ffmpeg CLI was not found at configure time (Debian package 'ffmpeg')";
  fs::path dir = fs::temp_directory_path() / ("gazecast_interop_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  EncoderConfig c;
  c.width = 320;
  c.height = 240;
  c.fps = 30;
  c.base_qp = 51;
  c.threads = 1;
  auto enc = H264Encoder::create(c);
  ASSERT_TRUE(enc.ok()) << enc.error().message;
  SyntheticScene scene(256, 5);
  foveation::QpMap map = foveation::qp_map(c.width, c.height, {{40, 20, 280, 220}}, {});
  std::vector<std::uint8_t> stream;
  const int frames = 12;
  ImageRGBA8 img;
  for (int i = 0; i < frames; ++i) {
    if (i == 7) enc->request_keyframe();
    scene.render(i, c.fps, c.width, c.height, img);
    auto f = enc->encode(RgbaView::of(img), &map);
    ASSERT_TRUE(f.ok()) << f.error().message;
    stream.insert(stream.end(), f->data.begin(), f->data.end());
  }
  fs::path h264 = dir / "node0.264", yuv = dir / "out.yuv", log = dir / "ffmpeg.log";
  ASSERT_TRUE(write_file_atomic(h264, stream).ok());
  std::string cmd = "'" + ffmpeg + "' -nostdin -v error -xerror -f h264 -i '" + h264.string() +
                    "' -f rawvideo -pix_fmt yuv420p -y '" + yuv.string() + "' 2> '" + log.string() + "'";
  int rc = std::system(cmd.c_str());
  std::ifstream errs(log);
  std::string messages((std::istreambuf_iterator<char>(errs)), std::istreambuf_iterator<char>());
  EXPECT_EQ(rc, 0) << cmd << "\n" << messages;
  EXPECT_TRUE(messages.empty()) << messages;
  ASSERT_TRUE(fs::exists(yuv));
  EXPECT_EQ(fs::file_size(yuv), static_cast<std::uintmax_t>(frames) * 320 * 240 * 3 / 2);
  fs::remove_all(dir);
}
