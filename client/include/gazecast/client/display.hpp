#pragma once
// A node's window: GLFW (X11; under CI, Xvfb), the decoded picture drawn 1:1 with
// glDrawPixels. The GL entry points are fetched through GLFW, so nothing links libGL directly.
#include <array>
#include <memory>
#include <string>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

class Window {
 public:
  static Result<Window> open(int width, int height, const std::string& title, int x, int y);
  Window(Window&&) noexcept;
  Window& operator=(Window&&) noexcept;
  ~Window();
  // Draws into the back buffer and waits until GL is done (glFinish), so the swap that follows
  // the barrier is only the flip.
  void draw(const ImageRGBA8& image);
  void swap();
  bool should_close() const;
  // The cursor in window pixels (top-left origin), as of the last swap's event poll.
  std::array<double, 2> cursor() const;

 private:
  struct Impl;
  explicit Window(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gazecast::client
