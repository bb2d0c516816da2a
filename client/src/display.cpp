#include "gazecast/client/display.hpp"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

namespace gazecast::client {
namespace {
using GLenum = unsigned int;
using GLbitfield = unsigned int;
using GLint = int;
using GLsizei = int;
using GLfloat = float;
constexpr GLenum kRgba = 0x1908, kUnsignedByte = 0x1401;
constexpr GLbitfield kColorBufferBit = 0x00004000;
}  // namespace

struct Window::Impl {
  GLFWwindow* window = nullptr;
  void (*viewport)(GLint, GLint, GLsizei, GLsizei) = nullptr;
  void (*clear)(GLbitfield) = nullptr;
  void (*raster_pos)(GLfloat, GLfloat) = nullptr;
  void (*pixel_zoom)(GLfloat, GLfloat) = nullptr;
  void (*draw_pixels)(GLsizei, GLsizei, GLenum, GLenum, const void*) = nullptr;
  void (*finish)() = nullptr;
  ~Impl() {
    if (window) glfwDestroyWindow(window);
    glfwTerminate();
  }
};

Window::Window(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Window::Window(Window&&) noexcept = default;
Window& Window::operator=(Window&&) noexcept = default;
Window::~Window() = default;

Result<Window> Window::open(int width, int height, const std::string& title, int x, int y) {
  if (!glfwInit()) return Error{"GLFW: init failed (no display? set DISPLAY, e.g. to an Xvfb server)"};
  auto impl = std::make_unique<Impl>();
  glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 2);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 1);
  impl->window = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
  if (!impl->window) return Error{"GLFW: could not create a " + std::to_string(width) + "x" + std::to_string(height) + " window"};
  glfwSetWindowPos(impl->window, x, y);
  glfwMakeContextCurrent(impl->window);
  glfwSwapInterval(0);  // the swap barrier paces the wall, not the monitor
  auto load = [](const char* name) { return glfwGetProcAddress(name); };
  impl->viewport = reinterpret_cast<decltype(impl->viewport)>(load("glViewport"));
  impl->clear = reinterpret_cast<decltype(impl->clear)>(load("glClear"));
  impl->raster_pos = reinterpret_cast<decltype(impl->raster_pos)>(load("glRasterPos2f"));
  impl->pixel_zoom = reinterpret_cast<decltype(impl->pixel_zoom)>(load("glPixelZoom"));
  impl->draw_pixels = reinterpret_cast<decltype(impl->draw_pixels)>(load("glDrawPixels"));
  impl->finish = reinterpret_cast<decltype(impl->finish)>(load("glFinish"));
  if (!impl->viewport || !impl->clear || !impl->raster_pos || !impl->pixel_zoom || !impl->draw_pixels || !impl->finish)
    return Error{"OpenGL: a GL 1.x entry point is missing"};
  return Window(std::move(impl));
}

void Window::draw(const ImageRGBA8& image) {
  Impl& s = *impl_;
  glfwPollEvents();
  int fw = 0, fh = 0;
  glfwGetFramebufferSize(s.window, &fw, &fh);
  s.viewport(0, 0, fw, fh);
  s.clear(kColorBufferBit);
  s.raster_pos(-1.0f, 1.0f);   // top-left corner...
  s.pixel_zoom(1.0f, -1.0f);   // ...rows drawn downwards: our images are top row first
  s.draw_pixels(image.width, image.height, kRgba, kUnsignedByte, image.pixels.data());
  s.finish();
}

void Window::swap() { glfwSwapBuffers(impl_->window); }
bool Window::should_close() const { return glfwWindowShouldClose(impl_->window) != 0; }

std::array<double, 2> Window::cursor() const {
  std::array<double, 2> p{0, 0};
  glfwGetCursorPos(impl_->window, &p[0], &p[1]);
  return p;
}

}  // namespace gazecast::client
