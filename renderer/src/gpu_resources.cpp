#include "gazecast/renderer/gpu_resources.hpp"

#include <cstring>

namespace gazecast::renderer {

Result<Buffer> Buffer::create(const VulkanContext& ctx, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use) {
  Buffer b;
  b.device_ = ctx.device();
  b.size_ = size;
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = size > 0 ? size : 16;
  info.usage = usage;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VkResult r = vkCreateBuffer(b.device_, &info, nullptr, &b.buffer_);
  if (r != VK_SUCCESS) return vk_error("vkCreateBuffer (" + std::to_string(size) + " bytes)", r);
  VkMemoryRequirements req{};
  vkGetBufferMemoryRequirements(b.device_, b.buffer_, &req);
  Result<std::uint32_t> type = Error{""};
  switch (use) {
    case MemoryUse::device:
      type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
      if (!type) type = ctx.find_memory_type(req.memoryTypeBits, 0);
      break;
    case MemoryUse::upload:
      type = ctx.find_memory_type(req.memoryTypeBits,
                                  VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
      break;
    case MemoryUse::readback:
      type = ctx.find_memory_type(req.memoryTypeBits,
                                  VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_CACHED_BIT);
      if (!type) {
        type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT);
      }
      break;
  }
  if (!type) return type.error().wrap("allocating a buffer");
  VkPhysicalDeviceMemoryProperties mem{};
  vkGetPhysicalDeviceMemoryProperties(ctx.physical_device(), &mem);
  b.coherent_ = mem.memoryTypes[*type].propertyFlags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  alloc.allocationSize = req.size;
  alloc.memoryTypeIndex = *type;
  r = vkAllocateMemory(b.device_, &alloc, nullptr, &b.memory_);
  if (r != VK_SUCCESS) return vk_error("vkAllocateMemory (" + std::to_string(req.size) + " bytes)", r);
  vkBindBufferMemory(b.device_, b.buffer_, b.memory_, 0);
  if (use != MemoryUse::device) {
    r = vkMapMemory(b.device_, b.memory_, 0, VK_WHOLE_SIZE, 0, &b.mapped_);
    if (r != VK_SUCCESS) return vk_error("vkMapMemory", r);
  }
  return b;
}

Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }

Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    destroy();
    device_ = o.device_;
    buffer_ = std::exchange(o.buffer_, VK_NULL_HANDLE);
    memory_ = std::exchange(o.memory_, VK_NULL_HANDLE);
    size_ = std::exchange(o.size_, 0);
    mapped_ = std::exchange(o.mapped_, nullptr);
    coherent_ = o.coherent_;
  }
  return *this;
}

Buffer::~Buffer() { destroy(); }

void Buffer::destroy() {
  if (buffer_) vkDestroyBuffer(device_, buffer_, nullptr);
  if (memory_) vkFreeMemory(device_, memory_, nullptr);  // unmaps implicitly
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
}

void Buffer::write(const void* data, std::size_t bytes, std::size_t offset) {
  if (!mapped_ || bytes == 0) return;
  std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
  if (!coherent_) {
    VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
    range.memory = memory_;
    range.offset = 0;
    range.size = VK_WHOLE_SIZE;
    vkFlushMappedMemoryRanges(device_, 1, &range);
  }
}

void Buffer::invalidate() const {
  if (!mapped_ || coherent_) return;
  VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
  range.memory = memory_;
  range.offset = 0;
  range.size = VK_WHOLE_SIZE;
  vkInvalidateMappedMemoryRanges(device_, 1, &range);
}

Result<Buffer> upload_buffer(const VulkanContext& ctx, std::span<const std::byte> bytes, VkBufferUsageFlags usage) {
  auto staging = Buffer::create(ctx, bytes.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::upload);
  if (!staging) return staging.error();
  staging->write(bytes.data(), bytes.size());
  auto buffer = Buffer::create(ctx, bytes.size(), usage | VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::device);
  if (!buffer) return buffer.error();
  VkBuffer src = staging->get(), dst = buffer->get();
  VkDeviceSize size = bytes.size();
  auto s = ctx.submit_and_wait([&](VkCommandBuffer cmd) {
    VkBufferCopy region{0, 0, size};
    if (size > 0) vkCmdCopyBuffer(cmd, src, dst, 1, &region);
  });
  if (!s) return s.error();
  return std::move(buffer).value();
}

Result<Image> Image::create(const VulkanContext& ctx, const Desc& desc) {
  Image img;
  img.device_ = ctx.device();
  img.desc_ = desc;
  VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
  info.imageType = desc.type;
  info.format = desc.format;
  info.extent = desc.extent;
  info.mipLevels = 1;
  info.arrayLayers = 1;
  info.samples = VK_SAMPLE_COUNT_1_BIT;
  info.tiling = VK_IMAGE_TILING_OPTIMAL;
  info.usage = desc.usage;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  VkResult r = vkCreateImage(img.device_, &info, nullptr, &img.image_);
  if (r != VK_SUCCESS) {
    return vk_error("vkCreateImage " + std::to_string(desc.extent.width) + "x" + std::to_string(desc.extent.height) +
                        "x" + std::to_string(desc.extent.depth),
                    r);
  }
  VkMemoryRequirements req{};
  vkGetImageMemoryRequirements(img.device_, img.image_, &req);
  auto type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
  if (!type) type = ctx.find_memory_type(req.memoryTypeBits, 0);
  if (!type) return type.error().wrap("allocating an image");
  VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  alloc.allocationSize = req.size;
  alloc.memoryTypeIndex = *type;
  r = vkAllocateMemory(img.device_, &alloc, nullptr, &img.memory_);
  if (r != VK_SUCCESS) return vk_error("vkAllocateMemory for an image (" + std::to_string(req.size) + " bytes)", r);
  vkBindImageMemory(img.device_, img.image_, img.memory_, 0);
  VkImageViewCreateInfo v{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
  v.image = img.image_;
  v.viewType = desc.type == VK_IMAGE_TYPE_3D   ? VK_IMAGE_VIEW_TYPE_3D
               : desc.type == VK_IMAGE_TYPE_1D ? VK_IMAGE_VIEW_TYPE_1D
                                               : VK_IMAGE_VIEW_TYPE_2D;
  v.format = desc.format;
  v.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  r = vkCreateImageView(img.device_, &v, nullptr, &img.view_);
  if (r != VK_SUCCESS) return vk_error("vkCreateImageView", r);
  return img;
}

Image::Image(Image&& o) noexcept { *this = std::move(o); }

Image& Image::operator=(Image&& o) noexcept {
  if (this != &o) {
    destroy();
    device_ = o.device_;
    image_ = std::exchange(o.image_, VK_NULL_HANDLE);
    view_ = std::exchange(o.view_, VK_NULL_HANDLE);
    memory_ = std::exchange(o.memory_, VK_NULL_HANDLE);
    desc_ = o.desc_;
  }
  return *this;
}

Image::~Image() { destroy(); }

void Image::destroy() {
  if (view_) vkDestroyImageView(device_, view_, nullptr);
  if (image_) vkDestroyImage(device_, image_, nullptr);
  if (memory_) vkFreeMemory(device_, memory_, nullptr);
  view_ = VK_NULL_HANDLE;
  image_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
}

void transition_image(VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to,
                      VkAccessFlags src_access, VkAccessFlags dst_access, VkPipelineStageFlags src_stage,
                      VkPipelineStageFlags dst_stage) {
  VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  b.srcAccessMask = src_access;
  b.dstAccessMask = dst_access;
  b.oldLayout = from;
  b.newLayout = to;
  b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.image = image;
  b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

Result<UniqueShaderModule> create_shader_module(const VulkanContext& ctx, std::span<const std::uint32_t> spirv) {
  VkShaderModuleCreateInfo info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  info.codeSize = spirv.size_bytes();
  info.pCode = spirv.data();
  VkShaderModule m = VK_NULL_HANDLE;
  VkResult r = vkCreateShaderModule(ctx.device(), &info, nullptr, &m);
  if (r != VK_SUCCESS) return vk_error("vkCreateShaderModule", r);
  return UniqueShaderModule(ctx.device(), m);
}

}  // namespace gazecast::renderer
