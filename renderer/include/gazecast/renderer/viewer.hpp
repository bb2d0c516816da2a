#pragma once
// The desktop viewer: a GLFW window (X11 here, any window system GLFW supports elsewhere) that
// presents the dense raycast through a swapchain. Left drag orbits, right drag or the wheel
// zooms, keys 1-9 pick transfer-function presets, E / S / L toggle early termination, empty-space
// skipping and shading, Esc quits. The title shows the frame time.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::renderer {

struct ViewerOptions {
  int width = 768;
  int height = 768;
  std::string title = "gazecast-render";
  int max_frames = 0;                  // stop after this many presented frames (0: until closed)
  std::filesystem::path screenshot;    // write the last presented swapchain image here (PNG)
  bool spin = false;                   // turn the camera a little every frame (demos, tests)
  // Called after each frame was presented and its fence signalled, with the frame count so far
  // (tests read the X server's framebuffer here while the window is still up).
  std::function<void(int)> on_present;
  RenderOptions render;
  ContextOptions context;
};

struct ViewerReport {
  int frames_presented = 0;
  double mean_frame_ms = 0;
};

Result<ViewerReport> run_viewer(const ViewerOptions& options, const Volume& volume, const TransferFunction& tf,
                                const Camera& camera);

}  // namespace gazecast::renderer
