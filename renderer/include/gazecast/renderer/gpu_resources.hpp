#pragma once
// RAII, move-only wrappers for the Vulkan objects the renderer (and the foveated path built on
// it) allocates: buffers, images with their view, samplers, pipelines. Each owns its memory and
// destroys itself against the context's device; the context must outlive them.
#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::renderer {

// A move-only owner of one handle and the function that destroys it.
template <class Handle, void (*Destroy)(VkDevice, Handle, const VkAllocationCallbacks*)>
class UniqueHandle {
 public:
  UniqueHandle() = default;
  UniqueHandle(VkDevice device, Handle h) : device_(device), h_(h) {}
  UniqueHandle(UniqueHandle&& o) noexcept : device_(o.device_), h_(std::exchange(o.h_, Handle{})) {}
  UniqueHandle& operator=(UniqueHandle&& o) noexcept {
    if (this != &o) {
      reset();
      device_ = o.device_;
      h_ = std::exchange(o.h_, Handle{});
    }
    return *this;
  }
  UniqueHandle(const UniqueHandle&) = delete;
  UniqueHandle& operator=(const UniqueHandle&) = delete;
  ~UniqueHandle() { reset(); }
  void reset() {
    if (h_ != Handle{}) Destroy(device_, h_, nullptr);
    h_ = Handle{};
  }
  Handle get() const { return h_; }
  explicit operator bool() const { return h_ != Handle{}; }

 private:
  VkDevice device_ = VK_NULL_HANDLE;
  Handle h_{};
};

using UniqueSampler = UniqueHandle<VkSampler, vkDestroySampler>;
using UniqueShaderModule = UniqueHandle<VkShaderModule, vkDestroyShaderModule>;
using UniquePipeline = UniqueHandle<VkPipeline, vkDestroyPipeline>;
using UniquePipelineLayout = UniqueHandle<VkPipelineLayout, vkDestroyPipelineLayout>;
using UniqueDescriptorSetLayout = UniqueHandle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using UniqueDescriptorPool = UniqueHandle<VkDescriptorPool, vkDestroyDescriptorPool>;
using UniqueQueryPool = UniqueHandle<VkQueryPool, vkDestroyQueryPool>;
using UniqueFence = UniqueHandle<VkFence, vkDestroyFence>;
using UniqueSemaphore = UniqueHandle<VkSemaphore, vkDestroySemaphore>;
using UniqueBufferView = UniqueHandle<VkBufferView, vkDestroyBufferView>;

enum class MemoryUse {
  device,    // device-local, filled by copies or shaders
  upload,    // host-visible, coherent, persistently mapped: uniforms, staging
  readback,  // host-visible (cached where possible), persistently mapped
};

class Buffer {
 public:
  static Result<Buffer> create(const VulkanContext& ctx, VkDeviceSize size, VkBufferUsageFlags usage,
                               MemoryUse use);
  Buffer() = default;
  Buffer(Buffer&& o) noexcept;
  Buffer& operator=(Buffer&& o) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer();

  VkBuffer get() const { return buffer_; }
  VkDeviceSize size() const { return size_; }
  void* mapped() const { return mapped_; }  // null for device memory
  explicit operator bool() const { return buffer_ != VK_NULL_HANDLE; }
  // For host-visible buffers: copy bytes in at an offset (coherent memory: no flush needed).
  void write(const void* data, std::size_t bytes, std::size_t offset = 0);
  // Invalidates a non-coherent mapping before the host reads it.
  void invalidate() const;

 private:
  void destroy();
  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
  bool coherent_ = true;
};

// Uploads bytes into a new device-local buffer through a staging buffer.
Result<Buffer> upload_buffer(const VulkanContext& ctx, std::span<const std::byte> bytes, VkBufferUsageFlags usage);

// A device-local image (1D, 2D or 3D) with one mip level and a view of it.
class Image {
 public:
  struct Desc {
    VkImageType type = VK_IMAGE_TYPE_2D;
    VkFormat format = VK_FORMAT_R8G8B8A8_UNORM;
    VkExtent3D extent{1, 1, 1};
    VkImageUsageFlags usage = 0;
  };
  static Result<Image> create(const VulkanContext& ctx, const Desc& desc);
  Image() = default;
  Image(Image&& o) noexcept;
  Image& operator=(Image&& o) noexcept;
  Image(const Image&) = delete;
  Image& operator=(const Image&) = delete;
  ~Image();

  VkImage get() const { return image_; }
  VkImageView view() const { return view_; }
  const Desc& desc() const { return desc_; }
  explicit operator bool() const { return image_ != VK_NULL_HANDLE; }

 private:
  void destroy();
  VkDevice device_ = VK_NULL_HANDLE;
  VkImage image_ = VK_NULL_HANDLE;
  VkImageView view_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  Desc desc_;
};

// Records a full-image layout transition with a conservative barrier (all commands).
void transition_image(VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to,
                      VkAccessFlags src_access, VkAccessFlags dst_access,
                      VkPipelineStageFlags src_stage = VK_PIPELINE_STAGE_ALL_COMMANDS_BIT,
                      VkPipelineStageFlags dst_stage = VK_PIPELINE_STAGE_ALL_COMMANDS_BIT);

// A compute pipeline from embedded SPIR-V with one descriptor set layout.
Result<UniqueShaderModule> create_shader_module(const VulkanContext& ctx, std::span<const std::uint32_t> spirv);

}  // namespace gazecast::renderer
