// The viewer under Xvfb (label integration): the test starts its own X server on a free display
// with its framebuffer in a file, runs the viewer for a few frames, and checks that frames were
// presented, that the swapchain screenshot is not blank, and that the X server's framebuffer
// shows the picture while the window is up. It kills the server afterwards.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/renderer/viewer.hpp"

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;

namespace {

class Xvfb {
 public:
  explicit Xvfb(const fs::path& fbdir) {
    fs::create_directories(fbdir);
    for (int n = 100 + static_cast<int>(::getpid() % 50); n < 400; n += 7) {
      if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n)) || fs::exists("/tmp/.X" + std::to_string(n) + "-lock")) continue;
      pid_t pid = ::fork();
      if (pid == 0) {
        std::string display = ":" + std::to_string(n);
        std::string dir = fbdir.string();
        ::execl(GAZECAST_XVFB, "Xvfb", display.c_str(), "-screen", "0", "320x240x24", "-fbdir", dir.c_str(), "-br",
                "-nolisten", "tcp", static_cast<char*>(nullptr));
        ::_exit(127);
      }
      if (pid < 0) continue;
      // Ready when its socket appears; gone if it lost the race for the display.
      for (int i = 0; i < 100; ++i) {
        int status = 0;
        if (::waitpid(pid, &status, WNOHANG) == pid) {
          pid = -1;
          break;
        }
        if (fs::exists("/tmp/.X11-unix/X" + std::to_string(n))) {
          pid_ = pid;
          display_ = n;
          framebuffer_ = fbdir / "Xvfb_screen0";
          return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      if (pid > 0) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, nullptr, 0);
      }
    }
  }
  ~Xvfb() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int status = 0;
      for (int i = 0; i < 50 && ::waitpid(pid_, &status, WNOHANG) == 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      if (::waitpid(pid_, &status, WNOHANG) == 0) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
      }
    }
  }
  Xvfb(const Xvfb&) = delete;
  Xvfb& operator=(const Xvfb&) = delete;
  bool running() const { return pid_ > 0; }
  int display() const { return display_; }
  const fs::path& framebuffer() const { return framebuffer_; }

 private:
  pid_t pid_ = -1;
  int display_ = -1;
  fs::path framebuffer_;
};

std::uint32_t be32(const std::vector<char>& b, std::size_t off) {
  auto u = [&](std::size_t i) { return static_cast<std::uint32_t>(static_cast<unsigned char>(b[off + i])); };
  return (u(0) << 24) | (u(1) << 16) | (u(2) << 8) | u(3);
}

// Non-black pixels in the top-left w x h of an XWD dump (Xvfb -fbdir writes one, 32 bpp here).
int lit_pixels_in_xwd(const fs::path& path, int w, int h) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (b.size() < 100) return -1;
  std::uint32_t header = be32(b, 0), bpp = be32(b, 44), stride = be32(b, 48), ncolors = be32(b, 76);
  std::uint32_t width = be32(b, 16), height = be32(b, 20);
  if (bpp != 32) return -2;
  std::size_t data = header + static_cast<std::size_t>(ncolors) * 12;
  int lit = 0;
  for (int y = 0; y < h && y < static_cast<int>(height); ++y)
    for (int x = 0; x < w && x < static_cast<int>(width); ++x) {
      std::size_t off = data + static_cast<std::size_t>(y) * stride + static_cast<std::size_t>(x) * 4;
      if (off + 4 > b.size()) return lit;
      std::uint32_t px;
      std::memcpy(&px, b.data() + off, 4);
      if ((px & 0xffffffu) != 0) ++lit;
    }
  return lit;
}

}  // namespace

TEST(renderer_window, PresentsFramesUnderXvfb) {
  ASSERT_TRUE(std::strlen(GAZECAST_XVFB) > 0) << "Xvfb was not found at configure time (Debian package xvfb)";
  fs::path dir = fs::temp_directory_path() / ("gazecast-window-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  {
    Xvfb x(dir / "fb");
    ASSERT_TRUE(x.running()) << "could not start Xvfb on a free display";
    ::setenv("DISPLAY", (":" + std::to_string(x.display())).c_str(), 1);

    auto volume = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 48);
    auto tf = gr::preset("default").value();
    gr::ViewerOptions o;
    o.width = 160;
    o.height = 128;
    o.max_frames = 6;
    o.spin = true;
    o.screenshot = dir / "shot.png";
    int lit_on_screen = -1;
    o.on_present = [&](int frame) {
      if (frame != o.max_frames - 1) return;
      // The server may still be drawing the last frame; poll its framebuffer for a moment.
      for (int i = 0; i < 40 && lit_on_screen < 200; ++i) {
        lit_on_screen = lit_pixels_in_xwd(x.framebuffer(), o.width, o.height);
        if (lit_on_screen < 200) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    };
    auto cam = gr::frame_box(volume.half_extent(), static_cast<float>(o.width) / static_cast<float>(o.height));
    auto report = gr::run_viewer(o, volume, tf, cam);
    ASSERT_TRUE(report) << report.error().message;
    EXPECT_EQ(report->frames_presented, 6);
    EXPECT_GT(report->mean_frame_ms, 0.0);

    auto shot = gazecast::read_png(o.screenshot);
    ASSERT_TRUE(shot) << shot.error().message;
    EXPECT_EQ(shot->width, 160);
    EXPECT_EQ(shot->height, 128);
    int lit = 0, bright = 0;
    for (std::size_t i = 0; i < shot->pixels.size(); i += 4) {
      int sum = shot->pixels[i] + shot->pixels[i + 1] + shot->pixels[i + 2];
      lit += sum > 30;
      bright += sum > 300;
    }
    EXPECT_GT(lit, 160 * 128 / 20) << "the swapchain screenshot is (nearly) blank";
    EXPECT_GT(bright, 20);
    EXPECT_GT(lit_on_screen, 200) << "the X server's framebuffer does not show the frame";
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
}
