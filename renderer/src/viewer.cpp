#include "gazecast/renderer/viewer.hpp"

#include "window_swapchain.hpp"

#define GLFW_INCLUDE_NONE
#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

#include "gazecast/common/log.hpp"

namespace gazecast::renderer {
namespace {

using detail::create_frame_sync;
using detail::create_swapchain;
using detail::FrameSync;
using detail::GlfwSession;
using detail::Surface;
using detail::Swapchain;
using detail::Window;

// Input state shared with the GLFW callbacks.
struct Controls {
  Camera camera;
  RenderOptions options;
  std::vector<std::string> presets;
  int preset_request = -1;
  bool dragging_orbit = false, dragging_zoom = false;
  double last_x = 0, last_y = 0;
  bool changed = true;
};


Controls* controls_of(GLFWwindow* w) { return static_cast<Controls*>(glfwGetWindowUserPointer(w)); }

void install_callbacks(GLFWwindow* window) {
  glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int) {
    Controls* c = controls_of(w);
    bool down = action == GLFW_PRESS;
    if (button == GLFW_MOUSE_BUTTON_LEFT) c->dragging_orbit = down;
    if (button == GLFW_MOUSE_BUTTON_RIGHT) c->dragging_zoom = down;
    glfwGetCursorPos(w, &c->last_x, &c->last_y);
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
    Controls* c = controls_of(w);
    double dx = x - c->last_x, dy = y - c->last_y;
    c->last_x = x;
    c->last_y = y;
    if (c->dragging_orbit) {
      c->camera.azimuth_deg -= static_cast<float>(dx * 0.4);
      c->camera.elevation_deg = std::clamp(c->camera.elevation_deg + static_cast<float>(dy * 0.4), -89.0f, 89.0f);
      c->changed = true;
    } else if (c->dragging_zoom) {
      c->camera.distance = std::clamp(c->camera.distance * static_cast<float>(std::exp(dy * 0.01)), 0.3f, 50.0f);
      c->changed = true;
    }
  });
  glfwSetScrollCallback(window, [](GLFWwindow* w, double, double yoff) {
    Controls* c = controls_of(w);
    c->camera.distance = std::clamp(c->camera.distance * static_cast<float>(std::pow(0.9, yoff)), 0.3f, 50.0f);
    c->changed = true;
  });
  glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int) {
    if (action != GLFW_PRESS) return;
    Controls* c = controls_of(w);
    if (key == GLFW_KEY_ESCAPE || key == GLFW_KEY_Q) glfwSetWindowShouldClose(w, GLFW_TRUE);
    if (key >= GLFW_KEY_1 && key <= GLFW_KEY_9) {
      int i = key - GLFW_KEY_1;
      if (i < static_cast<int>(c->presets.size())) c->preset_request = i;
    }
    if (key == GLFW_KEY_E) c->options.early_termination = !c->options.early_termination;
    if (key == GLFW_KEY_S) c->options.empty_space_skipping = !c->options.empty_space_skipping;
    if (key == GLFW_KEY_L) c->options.shading = !c->options.shading;
    c->changed = true;
  });
}

}  // namespace

Result<ViewerReport> run_viewer(const ViewerOptions& options, const Volume& volume, const TransferFunction& tf,
                                const Camera& camera) {
  GlfwSession glfw;
  if (!glfw.ok) return Error{"viewer: GLFW could not start (is DISPLAY set and an X server running?)"};
  if (!glfwVulkanSupported()) return Error{"viewer: GLFW finds no Vulkan loader"};
  glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_TRUE);
  Window window;
  window.w = glfwCreateWindow(options.width, options.height, options.title.c_str(), nullptr, nullptr);
  if (!window.w) return Error{"viewer: could not create a " + std::to_string(options.width) + "x" +
                              std::to_string(options.height) + " window"};
  ContextOptions co = options.context;
  std::uint32_t n_ext = 0;
  const char** exts = glfwGetRequiredInstanceExtensions(&n_ext);
  if (!exts) return Error{"viewer: GLFW reports no Vulkan surface extensions for this window system"};
  for (std::uint32_t i = 0; i < n_ext; ++i) co.instance_extensions.emplace_back(exts[i]);
  co.swapchain = true;
  auto ctx = VulkanContext::create(co);
  if (!ctx) return ctx.error().wrap("viewer");
  if (!ctx->queue_has_graphics()) return Error{"viewer: the chosen device's queue cannot blit (no graphics queue)"};
  Surface surface{ctx->instance()};
  VkResult r = glfwCreateWindowSurface(ctx->instance(), window.w, nullptr, &surface.s);
  if (r != VK_SUCCESS) return vk_error("viewer: glfwCreateWindowSurface", r);
  VkBool32 present_ok = VK_FALSE;
  vkGetPhysicalDeviceSurfaceSupportKHR(ctx->physical_device(), ctx->queue_family(), surface.s, &present_ok);
  if (!present_ok) return Error{"viewer: the device's queue cannot present to this window"};
  if (!ctx->supports_optimal_features(VK_FORMAT_R8G8B8A8_UNORM, VK_FORMAT_FEATURE_BLIT_SRC_BIT)) {
    return Error{"viewer: RGBA8 images cannot be blit sources on this device"};
  }

  auto renderer = Renderer::create(*ctx, volume, tf);
  if (!renderer) return renderer.error();

  // Declared after the renderer's context so it is destroyed before it.
  Swapchain swapchain;
  if (auto s = create_swapchain(*ctx, surface.s, window.w, swapchain, "viewer", true); !s) return s.error();

  Controls controls;
  controls.camera = camera;
  controls.options = options.render;
  controls.options.readback = false;
  controls.presets = preset_names();
  glfwSetWindowUserPointer(window.w, &controls);
  install_callbacks(window.w);

  VkDevice dev = ctx->device();
  FrameSync frame;
  if (auto s = create_frame_sync(*ctx, frame, "viewer"); !s) return s.error();
  VkCommandBuffer cmd = frame.cmd;

  std::optional<Buffer> shot;
  ViewerReport report;
  double total_ms = 0;
  double smoothed_ms = 0;
  auto last_title = std::chrono::steady_clock::now();
  bool need_recreate = false;

  while (!glfwWindowShouldClose(window.w)) {
    glfwPollEvents();
    if (controls.preset_request >= 0) {
      auto p = preset(controls.presets[static_cast<std::size_t>(controls.preset_request)]);
      controls.preset_request = -1;
      if (p) {
        if (auto s = renderer->set_transfer_function(*p); !s) return s.error();
        log::info("viewer: transfer function ", p->name);
      }
    }
    if (options.spin) controls.camera.azimuth_deg += 3.0f;
    int fw = 0, fh = 0;
    glfwGetFramebufferSize(window.w, &fw, &fh);
    if (fw == 0 || fh == 0) {
      glfwWaitEvents();
      continue;
    }
    if (need_recreate || static_cast<std::uint32_t>(fw) != swapchain.extent.width ||
        static_cast<std::uint32_t>(fh) != swapchain.extent.height) {
      vkDeviceWaitIdle(dev);
      if (auto s = create_swapchain(*ctx, surface.s, window.w, swapchain, "viewer", true); !s) return s.error();
      need_recreate = false;
    }
    int w = static_cast<int>(swapchain.extent.width), h = static_cast<int>(swapchain.extent.height);
    if (auto s = renderer->resize(w, h); !s) return s.error();

    auto t0 = std::chrono::steady_clock::now();
    std::uint32_t index = 0;
    r = vkAcquireNextImageKHR(dev, swapchain.sc, UINT64_MAX, frame.acquired.get(), VK_NULL_HANDLE, &index);
    if (r == VK_ERROR_OUT_OF_DATE_KHR) {
      need_recreate = true;
      continue;
    }
    if (r != VK_SUCCESS && r != VK_SUBOPTIMAL_KHR) return vk_error("vkAcquireNextImageKHR", r);
    bool last = options.max_frames > 0 && report.frames_presented + 1 >= options.max_frames;
    bool take_shot = last && !options.screenshot.empty() && swapchain.can_read;
    if (take_shot && !shot) {
      auto b = Buffer::create(*ctx, static_cast<VkDeviceSize>(w) * h * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback);
      if (!b) return b.error();
      shot = std::move(b).value();
    }
    VkImage target = swapchain.images[index];

    vkResetCommandBuffer(cmd, 0);
    VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    vkBeginCommandBuffer(cmd, &bi);
    if (auto s = renderer->record_dense(cmd, controls.camera, controls.options); !s) return s.error();
    transition_image(cmd, target, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
                     VK_ACCESS_TRANSFER_WRITE_BIT);
    VkImageBlit blit{};
    blit.srcSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    blit.srcOffsets[1] = {w, h, 1};
    blit.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    blit.dstOffsets[1] = {w, h, 1};
    vkCmdBlitImage(cmd, renderer->output_image().get(), VK_IMAGE_LAYOUT_GENERAL, target,
                   VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &blit, VK_FILTER_NEAREST);
    VkImageLayout layout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
    if (take_shot) {
      transition_image(cmd, target, layout, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_ACCESS_TRANSFER_WRITE_BIT,
                       VK_ACCESS_TRANSFER_READ_BIT);
      layout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
      VkBufferImageCopy region{};
      region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
      region.imageExtent = {static_cast<std::uint32_t>(w), static_cast<std::uint32_t>(h), 1};
      vkCmdCopyImageToBuffer(cmd, target, layout, shot->get(), 1, &region);
    }
    transition_image(cmd, target, layout, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
                     VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT, 0);
    vkEndCommandBuffer(cmd);

    auto presented = submit_present_wait(*ctx, swapchain, cmd, frame.acquired.get(), index, frame.fence.get(), "viewer");
    if (!presented) return presented.error();
    if (*presented) need_recreate = true;
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    FrameStats gpu = renderer->read_timings();
    ++report.frames_presented;
    total_ms += ms;
    smoothed_ms = report.frames_presented == 1 ? ms : 0.8 * smoothed_ms + 0.2 * ms;

    auto now = std::chrono::steady_clock::now();
    if (now - last_title > std::chrono::milliseconds(250) || report.frames_presented == 1) {
      last_title = now;
      char title[256];
      std::snprintf(title, sizeof(title), "%s - %.1f ms/frame (raycast %.1f ms GPU) - %s%s%s%s", options.title.c_str(),
                    smoothed_ms, gpu.raycast_gpu_ms, renderer->transfer_function().name.c_str(),
                    controls.options.early_termination ? " ET" : "", controls.options.empty_space_skipping ? " ESS" : "",
                    controls.options.shading ? " shaded" : "");
      glfwSetWindowTitle(window.w, title);
    }
    if (take_shot) {
      shot->invalidate();
      ImageRGBA8 img(w, h);
      std::memcpy(img.pixels.data(), shot->mapped(), img.pixels.size());
      bool bgr = swapchain.format == VK_FORMAT_B8G8R8A8_UNORM || swapchain.format == VK_FORMAT_B8G8R8A8_SRGB;
      for (std::size_t i = 0; i < img.pixels.size(); i += 4) {
        if (bgr) std::swap(img.pixels[i], img.pixels[i + 2]);
        img.pixels[i + 3] = 255;
      }
      if (auto s = write_png(options.screenshot, img); !s) return s.error();
      log::info("viewer: screenshot of the presented swapchain image written to ", options.screenshot.string());
    } else if (last && !options.screenshot.empty()) {
      return Error{"viewer: the swapchain images cannot be read back (no TRANSFER_SRC usage); no screenshot"};
    }
    if (options.on_present) options.on_present(report.frames_presented);
    if (last) break;
  }
  vkDeviceWaitIdle(dev);
  report.mean_frame_ms = report.frames_presented ? total_ms / report.frames_presented : 0;
  return report;
}

}  // namespace gazecast::renderer
