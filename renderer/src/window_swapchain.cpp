#include "window_swapchain.hpp"

#include <algorithm>
#include <string>

namespace gazecast::renderer::detail {

Status create_swapchain(const VulkanContext& ctx, VkSurfaceKHR surface, GLFWwindow* window, Swapchain& out,
                        const char* who, bool want_readback) {
  const std::string prefix = std::string(who) + ": ";
  VkPhysicalDevice pd = ctx.physical_device();
  VkSurfaceCapabilitiesKHR caps{};
  VkResult r = vkGetPhysicalDeviceSurfaceCapabilitiesKHR(pd, surface, &caps);
  if (r != VK_SUCCESS) return vk_error("vkGetPhysicalDeviceSurfaceCapabilitiesKHR", r);
  if (!(caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_DST_BIT)) {
    return Error{prefix + "swapchain images cannot be transfer destinations on this device"};
  }
  std::uint32_t n = 0;
  vkGetPhysicalDeviceSurfaceFormatsKHR(pd, surface, &n, nullptr);
  std::vector<VkSurfaceFormatKHR> formats(n);
  vkGetPhysicalDeviceSurfaceFormatsKHR(pd, surface, &n, formats.data());
  if (formats.empty()) return Error{prefix + "the surface offers no formats"};
  VkSurfaceFormatKHR chosen = formats[0];
  for (const auto& f : formats) {
    if ((f.format == VK_FORMAT_B8G8R8A8_UNORM || f.format == VK_FORMAT_R8G8B8A8_UNORM) &&
        ctx.supports_optimal_features(f.format, VK_FORMAT_FEATURE_BLIT_DST_BIT)) {
      chosen = f;
      break;
    }
  }
  if (!ctx.supports_optimal_features(chosen.format, VK_FORMAT_FEATURE_BLIT_DST_BIT)) {
    return Error{prefix + "no swapchain format can be a blit destination"};
  }
  vkGetPhysicalDeviceSurfacePresentModesKHR(pd, surface, &n, nullptr);
  std::vector<VkPresentModeKHR> modes(n);
  vkGetPhysicalDeviceSurfacePresentModesKHR(pd, surface, &n, modes.data());
  VkPresentModeKHR mode = VK_PRESENT_MODE_FIFO_KHR;  // always available
  for (VkPresentModeKHR m : {VK_PRESENT_MODE_MAILBOX_KHR, VK_PRESENT_MODE_IMMEDIATE_KHR}) {
    if (std::find(modes.begin(), modes.end(), m) != modes.end()) {
      mode = m;
      break;
    }
  }
  VkExtent2D extent = caps.currentExtent;
  if (extent.width == 0xFFFFFFFFu) {
    int w = 0, h = 0;
    glfwGetFramebufferSize(window, &w, &h);
    extent = {std::clamp(static_cast<std::uint32_t>(w), caps.minImageExtent.width, caps.maxImageExtent.width),
              std::clamp(static_cast<std::uint32_t>(h), caps.minImageExtent.height, caps.maxImageExtent.height)};
  }
  if (extent.width == 0 || extent.height == 0) return Error{prefix + "the window has no area"};
  std::uint32_t count = caps.minImageCount + 1;
  if (caps.maxImageCount > 0) count = std::min(count, caps.maxImageCount);
  out.can_read = want_readback && (caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_SRC_BIT);
  VkSwapchainCreateInfoKHR ci{VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR};
  ci.surface = surface;
  ci.minImageCount = count;
  ci.imageFormat = chosen.format;
  ci.imageColorSpace = chosen.colorSpace;
  ci.imageExtent = extent;
  ci.imageArrayLayers = 1;
  ci.imageUsage = VK_IMAGE_USAGE_TRANSFER_DST_BIT | (out.can_read ? VK_IMAGE_USAGE_TRANSFER_SRC_BIT : 0);
  ci.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
  ci.preTransform = caps.currentTransform;
  ci.compositeAlpha = (caps.supportedCompositeAlpha & VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR)
                          ? VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR
                          : static_cast<VkCompositeAlphaFlagBitsKHR>(caps.supportedCompositeAlpha & -caps.supportedCompositeAlpha);
  ci.presentMode = mode;
  ci.clipped = VK_TRUE;
  ci.oldSwapchain = out.sc;
  VkSwapchainKHR sc = VK_NULL_HANDLE;
  r = vkCreateSwapchainKHR(ctx.device(), &ci, nullptr, &sc);
  if (r != VK_SUCCESS) return vk_error("vkCreateSwapchainKHR", r);
  out.destroy();
  out.device = ctx.device();
  out.sc = sc;
  out.format = chosen.format;
  out.extent = extent;
  vkGetSwapchainImagesKHR(ctx.device(), sc, &n, nullptr);
  out.images.resize(n);
  vkGetSwapchainImagesKHR(ctx.device(), sc, &n, out.images.data());
  for (std::uint32_t i = 0; i < n; ++i) {
    VkSemaphoreCreateInfo si{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
    VkSemaphore s = VK_NULL_HANDLE;
    r = vkCreateSemaphore(ctx.device(), &si, nullptr, &s);
    if (r != VK_SUCCESS) return vk_error("vkCreateSemaphore", r);
    out.rendered.emplace_back(ctx.device(), s);
  }
  log::info(who, ": swapchain ", extent.width, "x", extent.height, ", ", n, " images, present mode ",
            mode == VK_PRESENT_MODE_MAILBOX_KHR ? "mailbox" : mode == VK_PRESENT_MODE_IMMEDIATE_KHR ? "immediate" : "fifo");
  return ok_status();
}

Status create_frame_sync(const VulkanContext& ctx, FrameSync& out, const char* who) {
  VkDevice dev = ctx.device();
  out.device = dev;
  out.pool = ctx.command_pool();
  VkCommandBufferAllocateInfo ca{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ca.commandPool = out.pool;
  ca.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ca.commandBufferCount = 1;
  VkResult r = vkAllocateCommandBuffers(dev, &ca, &out.cmd);
  if (r != VK_SUCCESS) {
    out.cmd = VK_NULL_HANDLE;
    return vk_error(std::string(who) + ": vkAllocateCommandBuffers", r);
  }
  VkSemaphoreCreateInfo si{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
  VkSemaphore acq = VK_NULL_HANDLE;
  r = vkCreateSemaphore(dev, &si, nullptr, &acq);
  if (r != VK_SUCCESS) return vk_error(std::string(who) + ": vkCreateSemaphore", r);
  out.acquired = UniqueSemaphore(dev, acq);
  VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence f = VK_NULL_HANDLE;
  r = vkCreateFence(dev, &fi, nullptr, &f);
  if (r != VK_SUCCESS) return vk_error(std::string(who) + ": vkCreateFence", r);
  out.fence = UniqueFence(dev, f);
  return ok_status();
}

Result<bool> submit_present_wait(const VulkanContext& ctx, const Swapchain& swapchain, VkCommandBuffer cmd,
                                 VkSemaphore acquired, std::uint32_t index, VkFence fence, const char* who) {
  VkDevice dev = ctx.device();
  VkSemaphore signal = swapchain.rendered[index].get();
  VkPipelineStageFlags wait_stage = VK_PIPELINE_STAGE_TRANSFER_BIT;
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.waitSemaphoreCount = 1;
  submit.pWaitSemaphores = &acquired;
  submit.pWaitDstStageMask = &wait_stage;
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &cmd;
  submit.signalSemaphoreCount = 1;
  submit.pSignalSemaphores = &signal;
  vkResetFences(dev, 1, &fence);
  VkResult r = vkQueueSubmit(ctx.queue(), 1, &submit, fence);
  if (r != VK_SUCCESS) return vk_error(std::string(who) + ": vkQueueSubmit", r);
  VkPresentInfoKHR present{VK_STRUCTURE_TYPE_PRESENT_INFO_KHR};
  present.waitSemaphoreCount = 1;
  present.pWaitSemaphores = &signal;
  present.swapchainCount = 1;
  present.pSwapchains = &swapchain.sc;
  present.pImageIndices = &index;
  r = vkQueuePresentKHR(ctx.queue(), &present);
  bool recreate = false;
  if (r == VK_ERROR_OUT_OF_DATE_KHR || r == VK_SUBOPTIMAL_KHR) {
    recreate = true;
  } else if (r != VK_SUCCESS) {
    return vk_error(std::string(who) + ": vkQueuePresentKHR", r);
  }
  r = vkWaitForFences(dev, 1, &fence, VK_TRUE, UINT64_MAX);
  if (r != VK_SUCCESS) return vk_error(std::string(who) + ": vkWaitForFences", r);
  return recreate;
}

}  // namespace gazecast::renderer::detail
