#pragma once
// Window and swapchain plumbing shared by the dense viewer (viewer.cpp) and the foveated
// desktop session (foveated_session.cpp): GLFW lifetime, RAII window/surface/swapchain, and a
// swapchain whose images are blit destinations (the compute output is blitted onto them).
// Internal to the renderer module; not a public header.
#define GLFW_INCLUDE_NONE
#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <vector>

#include "gazecast/common/log.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/renderer/gpu_resources.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::renderer::detail {

struct GlfwSession {
  bool ok = false;
  GlfwSession() {
    glfwSetErrorCallback([](int code, const char* msg) { log::warn("glfw: ", msg, " (", code, ")"); });
    ok = glfwInit() == GLFW_TRUE;
  }
  ~GlfwSession() {
    if (ok) glfwTerminate();
  }
  GlfwSession(const GlfwSession&) = delete;
  GlfwSession& operator=(const GlfwSession&) = delete;
};

struct Window {
  GLFWwindow* w = nullptr;
  ~Window() {
    if (w) glfwDestroyWindow(w);
  }
};

struct Surface {
  VkInstance instance = VK_NULL_HANDLE;
  VkSurfaceKHR s = VK_NULL_HANDLE;
  ~Surface() {
    if (s) vkDestroySurfaceKHR(instance, s, nullptr);
  }
};

struct Swapchain {
  VkDevice device = VK_NULL_HANDLE;
  VkSwapchainKHR sc = VK_NULL_HANDLE;
  VkFormat format = VK_FORMAT_UNDEFINED;
  VkExtent2D extent{};
  bool can_read = false;
  std::vector<VkImage> images;
  std::vector<UniqueSemaphore> rendered;  // one per image: signalled by the frame, waited by present
  void destroy() {
    rendered.clear();
    if (sc) vkDestroySwapchainKHR(device, sc, nullptr);
    sc = VK_NULL_HANDLE;
    images.clear();
  }
  ~Swapchain() { destroy(); }
};

// (Re)creates `out` for the window's current size: FIFO unless mailbox or immediate is offered,
// a B8G8R8A8/R8G8B8A8 format that can be blitted to. With `want_readback` the images are also
// transfer sources where the surface allows it (out.can_read), for screenshots in tests.
// `who` names the caller in errors and logs ("viewer", "view").
Status create_swapchain(const VulkanContext& ctx, VkSurfaceKHR surface, GLFWwindow* window, Swapchain& out,
                        const char* who, bool want_readback);

// What one frame in flight needs: a command buffer from the context's pool, the semaphore the
// swapchain image's acquisition signals, and the fence the submission signals.
struct FrameSync {
  VkDevice device = VK_NULL_HANDLE;
  VkCommandPool pool = VK_NULL_HANDLE;
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  UniqueSemaphore acquired;
  UniqueFence fence;
  FrameSync() = default;
  FrameSync(const FrameSync&) = delete;
  FrameSync& operator=(const FrameSync&) = delete;
  ~FrameSync() {
    if (cmd) vkFreeCommandBuffers(device, pool, 1, &cmd);
  }
};

// Fills `out` (a fresh FrameSync); `who` names the caller in errors.
Status create_frame_sync(const VulkanContext& ctx, FrameSync& out, const char* who);

// Submits the frame's command buffer (waiting for `acquired` at the transfer stage, signalling
// the image's `rendered` semaphore and `fence`), presents image `index` and waits for the fence.
// Returns true when the swapchain is out of date or suboptimal and should be recreated.
Result<bool> submit_present_wait(const VulkanContext& ctx, const Swapchain& swapchain, VkCommandBuffer cmd,
                                 VkSemaphore acquired, std::uint32_t index, VkFence fence, const char* who);

}  // namespace gazecast::renderer::detail
