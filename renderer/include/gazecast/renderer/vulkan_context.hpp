#pragma once
// The one Vulkan context of a process: instance, debug messenger (into gazecast::log), the chosen
// physical device, a logical device with one queue that does compute, transfer and (where the
// device has it) graphics, and a command pool. Everything else takes it by reference.
//
// Device choice: `auto` prefers a real GPU (discrete > integrated > virtual) and falls back to a
// CPU implementation (Mesa lavapipe); `gpu` and `cpu` insist on one kind; a number picks that
// index of vkEnumeratePhysicalDevices; any other text picks the first device whose name contains
// it. The same code runs on lavapipe and on any GPU.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast::renderer {

// Turns a VkResult into text ("VK_ERROR_OUT_OF_DEVICE_MEMORY").
const char* vk_result_name(VkResult r);
// Error{"<what>: VK_..."} for a failed call.
Error vk_error(const std::string& what, VkResult r);

enum class Validation { automatic, on, off };  // automatic: on in debug builds when installed

struct ContextOptions {
  std::string device = "auto";  // auto | gpu | cpu | <index> | <name substring>
  Validation validation = Validation::automatic;
  // Extra instance extensions (a window system's, from glfwGetRequiredInstanceExtensions).
  std::vector<std::string> instance_extensions;
  bool swapchain = false;  // enable VK_KHR_swapchain on the device (the viewer)
};

struct DeviceInfo {
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  std::uint32_t api_version = 0;
  bool is_cpu() const { return type == VK_PHYSICAL_DEVICE_TYPE_CPU; }
};

// Lists the physical devices the loader sees (for --list-devices); an error if there is no
// Vulkan at all.
Result<std::vector<DeviceInfo>> list_devices();

class VulkanContext {
 public:
  static Result<VulkanContext> create(const ContextOptions& options = {});
  VulkanContext(VulkanContext&& other) noexcept;
  VulkanContext& operator=(VulkanContext&& other) noexcept;
  VulkanContext(const VulkanContext&) = delete;
  VulkanContext& operator=(const VulkanContext&) = delete;
  ~VulkanContext();

  VkInstance instance() const { return instance_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  VkDevice device() const { return device_; }
  VkQueue queue() const { return queue_; }
  std::uint32_t queue_family() const { return queue_family_; }
  VkCommandPool command_pool() const { return pool_; }
  const DeviceInfo& info() const { return info_; }
  const VkPhysicalDeviceProperties& properties() const { return properties_; }
  bool queue_has_graphics() const { return queue_graphics_; }
  bool validation_enabled() const { return validation_; }

  // GPU timestamps: 0 valid bits means the queue cannot time passes; period is ns per tick.
  std::uint32_t timestamp_valid_bits() const { return timestamp_bits_; }
  double timestamp_period_ns() const { return properties_.limits.timestampPeriod; }

  // A memory type index with the given bits set among `type_bits`; an error if none.
  Result<std::uint32_t> find_memory_type(std::uint32_t type_bits, VkMemoryPropertyFlags wanted) const;
  // Whether a format can be sampled with linear filtering from optimally tiled images.
  bool supports_linear_filter(VkFormat format) const;
  bool supports_optimal_features(VkFormat format, VkFormatFeatureFlags features) const;

  // Records `record` into a fresh command buffer, submits it and waits (uploads, readbacks).
  Status submit_and_wait(const std::function<void(VkCommandBuffer)>& record) const;

 private:
  VulkanContext() = default;
  void destroy();

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  std::uint32_t queue_family_ = 0;
  bool queue_graphics_ = false;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  VkPhysicalDeviceProperties properties_{};
  DeviceInfo info_;
  std::uint32_t timestamp_bits_ = 0;
  bool validation_ = false;
};

}  // namespace gazecast::renderer
